//! Criterion benchmarks of the wind and of the random disturbances of an episode: building
//! a Dryden field, sampling it, one env reset at severe gusts (the disturbance draw is most
//! of it) and the inverse FFT of the turbulence: the crate's radix-4 transform against
//! rustfft, side by side.
//! Results: BENCHMARKS.md, "Wind and disturbances".

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hawkmoth::disturbance::fft::inverse_fft;
use hawkmoth::disturbance::{DrydenConfig, GustConfig, WindConfig, WindField};
use hawkmoth::env::{EnvConfig, GustLevel, HoverEnv};
use nalgebra::Complex;
use rustfft::FftPlanner;

/// The default turbulence plus a steady wind and three gusts.
fn wind_config() -> WindConfig {
    WindConfig {
        steady_mps: [0.3, -0.1, 0.0],
        gusts: (0..3)
            .map(|i| GustConfig {
                start_s: 0.5 * i as f64,
                duration_s: 0.2,
                peak_mps: [0.5, 0.0, 0.1],
            })
            .collect(),
        turbulence: Some(DrydenConfig {
            convection_heading_rad: 0.4,
            ..Default::default()
        }),
    }
}

fn bench_wind(c: &mut Criterion) {
    let cfg = wind_config();
    c.bench_function("wind field: build (default Dryden, 8192 points)", |b| {
        b.iter(|| black_box(WindField::new(black_box(&cfg)).unwrap()))
    });
    let field = WindField::new(&cfg).unwrap();
    let times: Vec<f64> = (0..1024)
        .map(|i| (i as f64 * 0.754_877_666_246_692_7).fract() * 5.0)
        .collect();
    c.bench_function("wind field: velocity (per sample)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(field.velocity(black_box(times[i])))
        })
    });
    let mut env = HoverEnv::new(
        EnvConfig {
            gust: GustLevel::Severe,
            ..Default::default()
        },
        0,
    )
    .unwrap();
    c.bench_function("env reset (severe gusts, a new episode)", |b| {
        b.iter(|| env.reset(None).unwrap())
    });
}

fn bench_fft(c: &mut Criterion) {
    let n = 8192;
    let input: Vec<Complex<f64>> = (0..n)
        .map(|i| Complex::new((i as f64 * 0.3).sin(), (i as f64 * 0.11).cos()))
        .collect();
    let mut buf = input.clone();
    c.bench_function(
        "inverse fft 8192: hand-written radix-4 (twiddles cached)",
        |b| {
            b.iter(|| {
                buf.copy_from_slice(&input);
                inverse_fft(&mut buf);
                black_box(buf[1])
            })
        },
    );
    let plan = FftPlanner::new().plan_fft_inverse(n);
    let mut scratch = vec![Complex::new(0.0, 0.0); plan.get_inplace_scratch_len()];
    c.bench_function("inverse fft 8192: rustfft (plan cached)", |b| {
        b.iter(|| {
            buf.copy_from_slice(&input);
            plan.process_with_scratch(&mut buf, &mut scratch);
            black_box(buf[1])
        })
    });
    // how far apart the two are (printed with the results)
    let mut a = input.clone();
    inverse_fft(&mut a);
    let mut r = input.clone();
    plan.process_with_scratch(&mut r, &mut scratch);
    let scale = a.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let diff = a
        .iter()
        .zip(&r)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max);
    let same = a.iter().zip(&r).filter(|(x, y)| x == y).count();
    eprintln!(
        "radix-4 vs rustfft: max |difference| {diff:.2e} of max |z| {scale:.2e}, \
         {same} of {n} values bit-identical"
    );
}

criterion_group!(benches, bench_wind, bench_fft);
criterion_main!(benches);
