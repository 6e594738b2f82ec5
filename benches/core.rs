//! Criterion benchmarks of the physics core: one derivative evaluation, one RK4 step and
//! one wingbeat of the default model (measured kinematics, gravity, aerodynamics, calm).

use criterion::{criterion_group, criterion_main, Criterion};
use hawkmoth::config::ModelConfig;
use hawkmoth::dynamics::ExternalInputs;
use hawkmoth::sim::Simulator;
use hawkmoth::state::State;
use std::hint::black_box;

fn bench_core(c: &mut Criterion) {
    let cfg = ModelConfig::default();
    let mut sim = Simulator::new(&cfg).unwrap();
    let mut y = State::rest();
    y.velocity.x = 0.05;
    y.angular_velocity.y = 1.0;
    sim.set_state(&y).unwrap();

    let angles = sim.kinematics().evaluate(0.0123);
    let ext = ExternalInputs::default();
    let model = sim.model().clone();
    let mut dy = State::zeros();
    c.bench_function("derivative (model only)", |b| {
        b.iter(|| {
            model.derivative(black_box(&y), black_box(&angles), &ext, &mut dy);
            black_box(dy.position.x)
        })
    });

    let tp = model.time_point(&angles, &ext);
    c.bench_function("time point (kinematics part, per node)", |b| {
        b.iter(|| black_box(model.time_point(black_box(&angles), &ext)))
    });
    c.bench_function("derivative at a time point (state part)", |b| {
        b.iter(|| {
            model.derivative_at(black_box(&tp), black_box(&y), &mut dy);
            black_box(dy.position.x)
        })
    });
    let v = nalgebra::Vector3::new(0.05, 0.0, 0.0);
    let w = nalgebra::Vector3::new(0.0, 1.0, 0.0);
    let calm = nalgebra::Vector3::zeros();
    c.bench_function("aerodynamic loads (both wings)", |b| {
        b.iter(|| black_box(model.aero_loads(black_box(&tp.frames), &v, &w, &calm)))
    });

    let kin = sim.kinematics().clone();
    c.bench_function("kinematics evaluate (both wings)", |b| {
        b.iter(|| black_box(kin.evaluate(black_box(0.0123))))
    });

    let start = sim.snapshot();
    c.bench_function("rk4 step", |b| {
        b.iter(|| {
            if sim.step().is_err() {
                sim.restore(&start);
            }
        })
    });

    let n = sim.steps_per_wingbeat() as u64;
    c.bench_function("one wingbeat (default steps)", |b| {
        b.iter(|| {
            sim.restore(&start);
            sim.run_steps(n).unwrap();
            black_box(sim.state().position.x)
        })
    });

    let mut gusty = ModelConfig::default();
    gusty.wind.steady_mps = [0.3, 0.0, 0.1];
    let mut sim_wind = Simulator::new(&gusty).unwrap();
    let start_wind = sim_wind.snapshot();
    c.bench_function("rk4 step (steady wind)", |b| {
        b.iter(|| {
            if sim_wind.step().is_err() {
                sim_wind.restore(&start_wind);
            }
        })
    });
}

/// One control step (20 RK4 steps) of N = 8 hover environments on one thread, gust none, on
/// each lane path this CPU can run: scalar, portable lanes, AVX2/FMA lanes.
fn bench_lanes(c: &mut Criterion) {
    use hawkmoth::batch::{Autoreset, BatchEnv, StepRecord};
    use hawkmoth::env::{EnvConfig, GustLevel};
    use hawkmoth::lanes::LanePath;
    let n = 8;
    let cfg = EnvConfig {
        gust: GustLevel::None,
        ..Default::default()
    };
    let seeds: Vec<u64> = (0..n as u64).collect();
    let mut group = c.benchmark_group("batch control step, N = 8, 1 thread");
    for path in LanePath::ALL.into_iter().filter(|p| p.available()) {
        let mut b = BatchEnv::new(vec![cfg.clone(); n], &seeds, 1, Autoreset::SameStep).unwrap();
        b.set_lane_path(path).unwrap();
        let (od, ad) = (b.obs_dim(), b.action_dim());
        let (mut obs, mut fin) = (vec![0.0f32; n * od], vec![0.0f32; n * od]);
        let mut rec = vec![StepRecord::default(); n];
        let a = vec![0.1; n * ad];
        b.reset(None, &mut obs).unwrap();
        group.bench_function(path.name(), |bench| {
            bench.iter(|| {
                b.step(black_box(&a), &mut obs, &mut fin, &mut rec).unwrap();
                black_box(obs[0])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_core, bench_lanes);
criterion_main!(benches);
