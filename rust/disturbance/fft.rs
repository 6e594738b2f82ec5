//! The unnormalised inverse DFT of the turbulence realisation, `z_j = Σ_k Z_k e^{+2πi jk/n}`
//! for n a power of two: iterative decimation in time (bit reversal, one radix-2 stage when
//! log₂ n is odd, then radix-4 stages). The twiddle factors of each size are cached per
//! thread (16 · 3n/4 bytes), so resetting many environments computes them once per thread.
//!
//! Kept instead of rustfft: benchmarked side by side (`benches/wind.rs`, BENCHMARKS.md
//! "Wind and disturbances") rustfft is 3× faster per transform (≈ 0.6 ms of a 1.6 ms env
//! reset at severe gusts, ≈ 5 % of an episode's compute), but it rounds differently, which
//! would move every seeded turbulent episode (the wind by ~1e-14 of σ, the evaluation by up
//! to 8e-4 relative through the flight dynamics) and so break the report's digest and the
//! bit-for-bit reproduction of the shipped policy's training.

use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::TAU;
use std::rc::Rc;

use nalgebra::Complex;

thread_local! {
    /// This thread's twiddle factors by transform size.
    static TWIDDLES: RefCell<HashMap<usize, Rc<[Complex<f64>]>>> = RefCell::new(HashMap::new());
}

/// In-place unnormalised inverse DFT of `buf`, `z_j = Σ_k Z_k e^{+2πi jk/n}`; `buf.len()`
/// must be a power of two (lengths 0 and 1 are left as they are). Panics otherwise.
pub fn inverse_fft(buf: &mut [Complex<f64>]) {
    let n = buf.len();
    if n < 2 {
        return;
    }
    assert!(
        n.is_power_of_two(),
        "inverse_fft needs a power of two, got {n}"
    );
    let tw = TWIDDLES.with(|t| {
        t.borrow_mut()
            .entry(n)
            .or_insert_with(|| twiddles(n).into())
            .clone()
    });
    radix4(buf, &tw);
}

/// `e^{+2πi j/n}` for j = 0 … 3n/4 − 1 (n a power of two ≥ 4), from n/8 + 1 sine/cosine
/// evaluations and the symmetries of the circle.
pub(crate) fn twiddles(n: usize) -> Vec<Complex<f64>> {
    let len = (3 * n / 4).max(1);
    let mut tw = vec![Complex::new(1.0, 0.0); len];
    let q = n / 4;
    for j in 0..=n / 8 {
        let (s, c) = (TAU * j as f64 / n as f64).sin_cos();
        let points = [
            (j, c, s),
            (q - j, s, c),
            (q + j, -s, c),
            (2 * q - j, -c, s),
            (2 * q + j, -c, -s),
            (3 * q - j, -s, -c),
        ];
        for (idx, re, im) in points {
            if idx < len {
                tw[idx] = Complex::new(re, im);
            }
        }
    }
    tw
}

/// The transform of [`inverse_fft`] with the twiddles `tw` of [`twiddles`].
fn radix4(buf: &mut [Complex<f64>], tw: &[Complex<f64>]) {
    let n = buf.len();
    let shift = usize::BITS - n.trailing_zeros();
    for i in 0..n {
        let j = i.reverse_bits() >> shift;
        if j > i {
            buf.swap(i, j);
        }
    }
    // size of the already transformed blocks
    let mut h = 1;
    if n.trailing_zeros() % 2 == 1 {
        for pair in buf.chunks_exact_mut(2) {
            let (a, b) = (pair[0], pair[1]);
            pair[0] = a + b;
            pair[1] = a - b;
        }
        h = 2;
    }
    // Radix-4 step: four transformed blocks A, B, C, D of size h (in bit-reversed order
    // A, B = the two halves of the first 2h block, C, D of the second) become one of 4h.
    // With ω = e^{2πi j/(4h)}: B' = ω² B, C' = ω C, D' = ω³ D and
    // X_j = A + B' + (C' + D'), X_{j+2h} = A + B' − (C' + D'),
    // X_{j+h} = A − B' + i(C' − D'), X_{j+3h} = A − B' − i(C' − D').
    while h < n {
        let stride = n / (4 * h);
        for block in buf.chunks_exact_mut(4 * h) {
            let (ab, cd) = block.split_at_mut(2 * h);
            let (a, b) = ab.split_at_mut(h);
            let (c, d) = cd.split_at_mut(h);
            for j in 0..h {
                let b1 = b[j] * tw[2 * j * stride];
                let c1 = c[j] * tw[j * stride];
                let d1 = d[j] * tw[3 * j * stride];
                let (s0, s1) = (a[j] + b1, a[j] - b1);
                let (t0, t1) = (c1 + d1, c1 - d1);
                let it1 = Complex::new(-t1.im, t1.re);
                a[j] = s0 + t0;
                c[j] = s0 - t0;
                b[j] = s1 + it1;
                d[j] = s1 - it1;
            }
        }
        h *= 4;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_matches_direct_dft() {
        for n in [1usize, 2, 4, 8, 16, 32, 64, 128, 512] {
            let input: Vec<Complex<f64>> = (0..n)
                .map(|i| Complex::new((i as f64 * 0.3).sin(), (i as f64 * 0.11).cos()))
                .collect();
            let mut out = input.clone();
            inverse_fft(&mut out);
            for (j, o) in out.iter().enumerate() {
                let mut s = Complex::new(0.0, 0.0);
                for (k, x) in input.iter().enumerate() {
                    s += x * Complex::from_polar(1.0, TAU * ((j * k) % n) as f64 / n as f64);
                }
                assert!((s - o).norm() < 1e-10 * n as f64, "n = {n}, j = {j}");
            }
        }
    }

    #[test]
    fn twiddles_are_the_roots_of_unity() {
        let tw = twiddles(1024);
        assert_eq!(tw.len(), 768);
        for (j, w) in tw.iter().enumerate() {
            let exact = Complex::from_polar(1.0, TAU * j as f64 / 1024.0);
            assert!((w - exact).norm() < 1e-15, "{j}");
        }
    }

    #[test]
    fn a_single_harmonic_gives_a_phasor_of_that_frequency() {
        // Z_3 = 1 on 64 points: z_j = e^{2πi 3j/64}
        let n = 64;
        let mut buf = vec![Complex::new(0.0, 0.0); n];
        buf[3] = Complex::new(1.0, 0.0);
        inverse_fft(&mut buf);
        for (j, z) in buf.iter().enumerate() {
            let exact = Complex::from_polar(1.0, TAU * (3 * j) as f64 / n as f64);
            assert!((z - exact).norm() < 1e-14, "{j}");
        }
    }

    #[test]
    #[should_panic(expected = "power of two")]
    fn other_lengths_are_refused() {
        inverse_fft(&mut [Complex::new(0.0, 0.0); 12]);
    }
}
