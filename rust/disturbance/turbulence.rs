//! The sampled realisation of a [`DrydenConfig`] (random-phase method, see its docs): one
//! inverse FFT per axis on a uniform grid of N points, evaluated with cubic Hermite
//! interpolation (C¹, periodic wrap).
//!
//! **Memory.** A grid cell holds the interpolant's coefficients, 96 bytes; a full period at
//! the defaults is 8192 cells, 768 KiB. A field built for a known horizon
//! ([`Turbulence::new`] with `cover_s`) keeps only the cells up to that horizon (at the
//! env's default 150 wingbeats, 4.8 s: 310 cells, 29 KiB) and builds the full period only
//! if it is ever evaluated outside them (after the horizon or before t = 0). Either way the
//! memory is bounded by one period, whatever the horizon; the values are the same bits.

use std::f64::consts::TAU;
use std::fmt;
use std::sync::{Arc, OnceLock};

use nalgebra::{Complex, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::fft::inverse_fft;
use super::DrydenConfig;

/// One grid cell of the turbulence: the cubic Hermite interpolant through the values and
/// exact slopes at its two ends, as polynomial coefficients in the position s ∈ [0, 1] of
/// the cell, `v(s) = c[0] + s (c[1] + s (c[2] + s c[3]))` per axis, m/s. 96 bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Cell {
    pub(crate) c: [[f64; 3]; 4],
}

/// Bytes of one [`Cell`].
pub const CELL_BYTES: usize = std::mem::size_of::<Cell>();

/// The sampled turbulence realisation.
#[derive(Clone)]
pub(crate) struct Turbulence {
    pub(crate) config: DrydenConfig,
    /// Grid step, s.
    dt: f64,
    /// 1 / grid step, 1/s.
    inv_dt: f64,
    /// N − 1 (N a power of two).
    mask: usize,
    /// The first cells of one period (all N, or those covering the horizon the field was
    /// built for). Shared, so cloning a field (checkpointing a simulator) is cheap.
    cells: Arc<[Cell]>,
    /// All N cells, built on the first evaluation outside `cells` (shared by clones made
    /// after it).
    full: OnceLock<Arc<[Cell]>>,
    /// Time-averaged variance of the realisation over one period, (m/s)², per component
    /// u, v, w.
    pub(crate) variance: [f64; 3],
}

impl fmt::Debug for Turbulence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Turbulence")
            .field("config", &self.config)
            .field("grid_points", &(self.mask + 1))
            .field("grid_step_s", &self.dt)
            .field("cells_kept", &self.cells.len())
            .field("variance", &self.variance)
            .finish_non_exhaustive()
    }
}

/// Cells needed to evaluate times in `[0, cover_s]` on a grid of `n` cells of `dt` s (all
/// `n` without a horizon): the cell of `cover_s` and two more for rounding at its end.
fn cells_to_keep(n: usize, dt: f64, cover_s: Option<f64>) -> usize {
    match cover_s {
        Some(c) if c.is_finite() && c >= 0.0 => {
            let cells = (c / dt).ceil();
            if cells + 2.0 < n as f64 {
                cells as usize + 2
            } else {
                n
            }
        }
        Some(_) | None => n,
    }
}

impl Turbulence {
    /// The realisation of a validated `config`, keeping the cells of `[0, cover_s]` (all of
    /// one period for `None` or a horizon of a period or more).
    pub(crate) fn new(config: &DrydenConfig, cover_s: Option<f64>) -> Turbulence {
        let n = config.grid_points();
        let dt = config.grid_step_s();
        let keep = cells_to_keep(n, dt, cover_s);
        let (cells, variance) = sample(config, keep);
        Turbulence {
            config: config.clone(),
            dt,
            inv_dt: n as f64 / config.period_s,
            mask: n - 1,
            cells,
            full: OnceLock::new(),
            variance,
        }
    }

    /// The same realisation with `seed` (the same cells kept).
    pub(crate) fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        let (cells, variance) = sample(&self.config, self.cells.len());
        self.cells = cells;
        self.variance = variance;
        self.full = OnceLock::new();
    }

    /// Heap bytes held: the kept cells, plus the full period if it was built.
    pub(crate) fn heap_bytes(&self) -> usize {
        let full = self.full.get().map_or(0, |c| c.len());
        (self.cells.len() + full) * CELL_BYTES
    }

    /// Number of cells kept for the horizon (N when the whole period is kept).
    #[cfg(test)]
    pub(crate) fn cells_kept(&self) -> usize {
        self.cells.len()
    }

    /// Cell `i` (0 … N − 1) of the period.
    #[inline(always)]
    pub(crate) fn cell(&self, i: usize) -> &Cell {
        match self.cells.get(i) {
            Some(c) => c,
            None => self.full_cell(i),
        }
    }

    /// Cell `i` from the full period, built on first use.
    #[inline(never)]
    #[cold]
    fn full_cell(&self, i: usize) -> &Cell {
        let full = self
            .full
            .get_or_init(|| sample(&self.config, self.mask + 1).0);
        &full[i & self.mask]
    }

    /// Cell index (wrapped into 0 … N − 1) and position s ∈ [0, 1] in the cell for time `t`.
    #[inline(always)]
    fn locate(&self, t: f64) -> (usize, f64) {
        // 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits (valid for
        // |u| < 2⁵¹, i.e. |t| < 2⁵¹ grid steps); rounding u − ½ gives floor(u), except that
        // an integer u may land at s = 1 of the previous cell, which gives the same value to
        // rounding (and always the same cell for the same t). Cheaper than `floor` on
        // baseline x86-64 and than a saturating float-to-int cast.
        const ROUND: f64 = 6_755_399_441_055_744.0;
        let u = t * self.inv_dt;
        let r = (u - 0.5) + ROUND;
        let c = r - ROUND;
        // The mantissa field of r holds 2⁵¹ + c, and N divides 2⁵¹, so masking gives c mod N,
        // a periodic wrap also for t < 0. NaN gives some valid index and a NaN s (so a NaN
        // result, never a panic).
        let i = (r.to_bits() as usize) & self.mask;
        (i, u - c)
    }

    /// Turbulence velocity at `t` (s), m/s.
    #[inline(always)]
    pub(crate) fn velocity(&self, t: f64) -> Vector3<f64> {
        let (i, s) = self.locate(t);
        let c = &self.cell(i).c;
        Vector3::new(
            c[0][0] + s * (c[1][0] + s * (c[2][0] + s * c[3][0])),
            c[0][1] + s * (c[1][1] + s * (c[2][1] + s * c[3][1])),
            c[0][2] + s * (c[1][2] + s * (c[2][2] + s * c[3][2])),
        )
    }

    /// Exact time derivative of [`Turbulence::velocity`] at `t` (s), m/s².
    #[inline(always)]
    pub(crate) fn acceleration(&self, t: f64) -> Vector3<f64> {
        let (i, s) = self.locate(t);
        let c = &self.cell(i).c;
        let k = self.inv_dt;
        Vector3::new(
            k * (c[1][0] + s * (2.0 * c[2][0] + 3.0 * s * c[3][0])),
            k * (c[1][1] + s * (2.0 * c[2][1] + 3.0 * s * c[3][1])),
            k * (c[1][2] + s * (2.0 * c[2][2] + 3.0 * s * c[3][2])),
        )
    }
}

/// A uniformly distributed random phase factor `e^{iφ}`, by rejection sampling in the unit
/// disc (no trigonometric call, so the phases are bit-identical on every platform).
pub(crate) fn random_phasor(rng: &mut ChaCha8Rng) -> Complex<f64> {
    loop {
        let x = 2.0 * rng.random::<f64>() - 1.0;
        let y = 2.0 * rng.random::<f64>() - 1.0;
        let r2 = x * x + y * y;
        // The annulus 1e-6 ≤ r² ≤ 1 is rotation invariant, so the angle stays uniform; tiny
        // radii are rejected only to keep the normalisation accurate.
        if (1e-6..=1.0).contains(&r2) {
            let inv = 1.0 / r2.sqrt();
            return Complex::new(x * inv, y * inv);
        }
    }
}

/// The first `keep` (≤ N) cells of the realisation of `config` and the variance of each
/// axis over one period, (m/s)².
fn sample(config: &DrydenConfig, keep: usize) -> (Arc<[Cell]>, [f64; 3]) {
    let n = config.grid_points();
    debug_assert!(n.is_power_of_two() && keep <= n);
    let k_max = config.harmonics();
    debug_assert!(2 * k_max < n);
    let dw = TAU / config.period_s;
    let dt = config.period_s / n as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut buf = vec![Complex::new(0.0, 0.0); n];
    // built in place (a Vec converted into an Arc would copy the cells)
    let mut shared: Arc<[Cell]> = std::iter::repeat_n(Cell::default(), keep).collect();
    let cells = Arc::get_mut(&mut shared).expect("a fresh Arc is unique");
    let mut variance = [0.0; 3];
    for (axis, var) in variance.iter_mut().enumerate() {
        if axis > 0 {
            buf.fill(Complex::new(0.0, 0.0));
        }
        // Spectrum X_k = (A_k/2) e^{iφ_k} (Hermitian), slope spectrum i ω_k dt X_k; packed as
        // Z = X + i·(slope spectrum) so that one inverse FFT gives value + i·dt·slope.
        for (k, s_k) in (1..=k_max).zip(config.band_variances(axis)) {
            let x = random_phasor(&mut rng) * (0.5 * (2.0 * s_k).sqrt());
            *var += s_k;
            let wd = k as f64 * dw * dt;
            buf[k] = x * (1.0 - wd);
            buf[n - k] = x.conj() * (1.0 + wd);
        }
        inverse_fft(&mut buf);
        // Cubic Hermite coefficients of each cell from the values v and scaled slopes m
        // (= dt · dv/dt) at its ends; the last cell wraps to the first point.
        for (j, cell) in cells.iter_mut().enumerate() {
            let (z0, z1) = (buf[j], buf[(j + 1) & (n - 1)]);
            let (v0, m0, v1, m1) = (z0.re, z0.im, z1.re, z1.im);
            cell.c[0][axis] = v0;
            cell.c[1][axis] = m0;
            cell.c[2][axis] = 3.0 * (v1 - v0) - 2.0 * m0 - m1;
            cell.c[3][axis] = 2.0 * (v0 - v1) + m0 + m1;
        }
    }
    let heading = config.convection_heading_rad;
    if heading != 0.0 {
        let (sn, cs) = heading.sin_cos();
        // the coefficients are linear in the signal, so rotating them rotates (u, v)
        for cell in cells.iter_mut() {
            for q in cell.c.iter_mut() {
                let (u, v) = (q[0], q[1]);
                q[0] = cs * u - sn * v;
                q[1] = sn * u + cs * v;
            }
        }
    }
    (shared, variance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::dryden::{anisotropic, dryden_cdf};
    use crate::disturbance::test_support::turbulent_field as field;
    use crate::disturbance::WindField;
    use std::f64::consts::PI;

    /// Direct sum of the Fourier series (independent of the FFT and the interpolation).
    fn direct_sum(cfg: &DrydenConfig, t: f64) -> [f64; 3] {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let dw = TAU / cfg.period_s;
        let mut out = [0.0; 3];
        for (axis, o) in out.iter_mut().enumerate() {
            for (k, s) in (1..=cfg.harmonics()).zip(cfg.band_variances(axis)) {
                let p = random_phasor(&mut rng) * Complex::from_polar(1.0, k as f64 * dw * t);
                *o += (2.0 * s).sqrt() * p.re;
            }
        }
        out
    }

    #[test]
    fn grid_matches_the_fourier_series() {
        let cfg = DrydenConfig {
            period_s: 16.0,
            ..anisotropic()
        };
        let w = field(cfg.clone());
        let turb = w.turbulence.as_ref().unwrap();
        let dt = cfg.grid_step_s();
        let mut max_grid_err: f64 = 0.0;
        let mut max_off_err: f64 = 0.0;
        for j in [0usize, 1, 17, 500, cfg.grid_points() - 1] {
            let t = j as f64 * dt;
            let exact = direct_sum(&cfg, t);
            for (axis, e) in exact.iter().enumerate() {
                max_grid_err = max_grid_err.max((turb.cell(j).c[0][axis] - e).abs());
            }
            // Off-grid: interpolation error.
            let t = (j as f64 + 0.37) * dt;
            let exact = direct_sum(&cfg, t);
            let v = w.velocity(t);
            for (axis, e) in exact.iter().enumerate() {
                let rel = (v[axis] - e).abs() / cfg.intensity_mps[axis];
                max_off_err = max_off_err.max(rel);
            }
        }
        assert!(max_grid_err < 1e-12, "{max_grid_err}");
        assert!(max_off_err < 2e-3, "{max_off_err}");
        // slopes: exact derivative at knots
        let eps = 1e-6;
        let t = 5.0 * dt;
        let a = direct_sum(&cfg, t + eps);
        let b = direct_sum(&cfg, t - eps);
        for axis in 0..3 {
            let fd = (a[axis] - b[axis]) / (2.0 * eps);
            assert!((turb.cell(5).c[1][axis] / dt - fd).abs() < 1e-6 * (1.0 + fd.abs()));
        }
    }

    #[test]
    fn same_seed_same_wind_different_seed_different_wind() {
        let a = field(anisotropic());
        let b = field(anisotropic());
        let c = field(DrydenConfig {
            seed: 8,
            ..anisotropic()
        });
        let mut diff: f64 = 0.0;
        for i in 0..1000 {
            let t = i as f64 * 0.0123;
            assert_eq!(a.velocity(t), b.velocity(t));
            diff = diff.max((a.velocity(t) - c.velocity(t)).norm());
        }
        assert!(diff > 0.05, "{diff}");
        // reseeding gives the same as building with that seed, shared grid or not
        let mut d = a.clone();
        d.reseed(8);
        let mut e = field(anisotropic());
        e.reseed(8);
        for i in 0..100 {
            let t = i as f64 * 0.37;
            assert_eq!(d.velocity(t), c.velocity(t));
            assert_eq!(e.velocity(t), c.velocity(t));
            assert_eq!(a.velocity(t), b.velocity(t));
        }
    }

    #[test]
    fn phases_of_one_axis_do_not_depend_on_other_intensities() {
        let a = field(anisotropic());
        let b = field(DrydenConfig {
            intensity_mps: [0.3, 0.0, 0.5],
            ..anisotropic()
        });
        for i in 0..100 {
            let t = i as f64 * 0.41;
            assert_eq!(a.velocity(t).x, b.velocity(t).x);
            assert_eq!(b.velocity(t).y, 0.0);
            assert!((a.velocity(t).z * 5.0 - b.velocity(t).z).abs() < 1e-12);
        }
    }

    #[test]
    fn convection_heading_rotates_u_and_v() {
        let base = anisotropic();
        let a = field(base.clone());
        let psi = 0.7_f64;
        let b = field(DrydenConfig {
            convection_heading_rad: psi,
            ..base.clone()
        });
        let (sn, cs) = psi.sin_cos();
        for i in 0..200 {
            let t = i as f64 * 0.173;
            let (va, vb) = (a.velocity(t), b.velocity(t));
            // u and v of the unrotated field, seen along the rotated axes
            assert!((vb.x - (cs * va.x - sn * va.y)).abs() < 1e-12);
            assert!((vb.y - (sn * va.x + cs * va.y)).abs() < 1e-12);
            assert_eq!(vb.z, va.z);
            let (aa, ab) = (a.acceleration(t), b.acceleration(t));
            assert!((ab.x - (cs * aa.x - sn * aa.y)).abs() < 1e-10);
        }
        // heading π/2: the longitudinal statistics move to Y
        let c = field(DrydenConfig {
            convection_heading_rad: PI / 2.0,
            ..base.clone()
        });
        let rec = record(&c, base.period_s, 20_000);
        let var_y = rec.iter().map(|v| v.y * v.y).sum::<f64>() / rec.len() as f64;
        let var_x = rec.iter().map(|v| v.x * v.x).sum::<f64>() / rec.len() as f64;
        let frac = base.resolved_variance_fraction();
        assert!((var_y / (base.intensity_mps[0].powi(2) * frac[0]) - 1.0).abs() < 2e-3);
        assert!((var_x / (base.intensity_mps[1].powi(2) * frac[1]) - 1.0).abs() < 2e-3);
    }

    /// Samples over exactly one period at an off-grid offset.
    fn record(w: &WindField, period: f64, n: usize) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|i| w.velocity((i as f64 + 0.3125) * period / n as f64))
            .collect()
    }

    #[test]
    fn variance_matches_sigma_squared() {
        for (cfg, whole_band) in [(DrydenConfig::default(), true), (anisotropic(), false)] {
            let w = field(cfg.clone());
            let rec = record(&w, cfg.period_s, 100_000);
            let n = rec.len() as f64;
            let mean: Vector3<f64> = rec.iter().sum::<Vector3<f64>>() / n;
            let frac = cfg.resolved_variance_fraction();
            let var = w.turbulence_variance().unwrap();
            for axis in 0..3 {
                let m = mean[axis];
                let sample = rec.iter().map(|v| (v[axis] - m).powi(2)).sum::<f64>() / n;
                let s2 = cfg.intensity_mps[axis].powi(2);
                let ratio = sample / s2;
                // within a few % of σ² at the defaults (which resolve > 99 % of it), and
                // matching the resolved band closely in any case
                if whole_band {
                    assert!((ratio - 1.0).abs() < 0.03, "axis {axis}: {ratio}");
                }
                assert!(
                    (ratio / frac[axis] - 1.0).abs() < 2e-3,
                    "axis {axis}: {ratio}"
                );
                assert!((var[axis] / s2 - frac[axis]).abs() < 1e-12);
                assert!(m.abs() < 1e-3 * cfg.intensity_mps[axis], "mean {m}");
            }
        }
    }

    #[test]
    fn marginal_distribution_is_close_to_gaussian() {
        // Short correlation time (L/V = 0.05 s) against the 128 s period: about 2500
        // independent samples per realisation, so the sample skewness and kurtosis of a
        // Gaussian process scatter by ≈ 0.05 and 0.1. (All-equal phases would give a spiky,
        // heavy-tailed signal; a single harmonic a kurtosis of 1.5.)
        for seed in [1, 2] {
            let cfg = DrydenConfig {
                length_scale_m: [0.1, 0.1, 0.1],
                airspeed_mps: 2.0,
                seed,
                ..Default::default()
            };
            let w = field(cfg.clone());
            let rec = record(&w, cfg.period_s, 100_000);
            for axis in 0..3 {
                let xs: Vec<f64> = rec.iter().map(|v| v[axis]).collect();
                let n = xs.len() as f64;
                let m2 = xs.iter().map(|x| x * x).sum::<f64>() / n;
                let m3 = xs.iter().map(|x| x.powi(3)).sum::<f64>() / n;
                let m4 = xs.iter().map(|x| x.powi(4)).sum::<f64>() / n;
                let skew = m3 / m2.powf(1.5);
                let kurt = m4 / (m2 * m2);
                assert!(skew.abs() < 0.2, "axis {axis}: skewness {skew}");
                assert!((kurt - 3.0).abs() < 0.35, "axis {axis}: kurtosis {kurt}");
            }
        }
    }

    #[test]
    fn autocorrelation_follows_dryden() {
        let cfg = anisotropic();
        let w = field(cfg.clone());
        let n = 50_000;
        let dt = cfg.period_s / n as f64;
        let rec = record(&w, cfg.period_s, n);
        for lag_s in [0.25, 1.0, 2.0] {
            let lag = (lag_s / dt).round() as usize;
            let tau = lag as f64 * dt;
            let scales = cfg.intensity_mps.iter().zip(cfg.length_scale_m.iter());
            for (axis, (sigma, l)) in scales.enumerate() {
                // periodic record: circular autocorrelation
                let r = rec
                    .iter()
                    .zip(rec.iter().cycle().skip(lag))
                    .map(|(a, b)| a[axis] * b[axis])
                    .sum::<f64>()
                    / n as f64;
                let rho = r / sigma.powi(2);
                let xi = cfg.airspeed_mps * tau / l;
                let expected = if axis == 0 {
                    (-xi).exp()
                } else {
                    (1.0 - 0.5 * xi) * (-xi).exp()
                };
                assert!(
                    (rho - expected).abs() < 0.03,
                    "axis {axis}, τ = {tau}: {rho} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn band_power_follows_the_psd() {
        // Periodogram of a record sampled from `velocity` (so through the interpolation).
        let cfg = anisotropic();
        let w = field(cfg.clone());
        let n = 1 << 15;
        let dt = cfg.period_s / n as f64;
        let dw = TAU / cfg.period_s;
        for axis in 0..3 {
            // forward DFT = conj(inverse DFT of conj)
            let mut buf: Vec<Complex<f64>> = (0..n)
                .map(|i| Complex::new(w.velocity(i as f64 * dt)[axis], 0.0))
                .collect();
            inverse_fft(&mut buf);
            for (f_lo, f_hi) in [(0.05, 0.2), (0.5, 1.5), (3.0, 10.0)] {
                let k_lo = (f_lo * cfg.period_s) as usize;
                let k_hi = (f_hi * cfg.period_s) as usize;
                let power: f64 = (k_lo..k_hi)
                    .map(|k| 2.0 * buf[k].norm_sqr() / (n as f64 * n as f64))
                    .sum();
                let l = cfg.length_scale_m[axis] / cfg.airspeed_mps;
                let exact = cfg.intensity_mps[axis].powi(2)
                    * (dryden_cdf(axis == 0, l * (k_hi as f64 - 0.5) * dw)
                        - dryden_cdf(axis == 0, l * (k_lo as f64 - 0.5) * dw));
                assert!(
                    (power / exact - 1.0).abs() < 0.01,
                    "axis {axis} band {f_lo}-{f_hi} Hz: {power} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn turbulence_is_c1_across_grid_cells() {
        let cfg = anisotropic();
        let w = field(cfg.clone());
        let dt = cfg.grid_step_s();
        let h = 1e-6 * dt;
        let mut max_value_err: f64 = 0.0;
        let mut max_slope_jump: f64 = 0.0;
        let mut max_acc_jump: f64 = 0.0;
        let mut slope_scale: f64 = 0.0;
        for j in 1..2000 {
            let t = j as f64 * dt;
            let (l, c, r) = (w.velocity(t - h), w.velocity(t), w.velocity(t + h));
            let left = (c - l) / h;
            let right = (r - c) / h;
            let acc = w.acceleration(t);
            slope_scale = slope_scale.max(acc.amax());
            // value continuity: both neighbours agree with the knot to first order
            max_value_err = max_value_err
                .max((l - (c - acc * h)).amax())
                .max((r - (c + acc * h)).amax());
            max_slope_jump = max_slope_jump.max((right - left).amax());
            max_acc_jump = max_acc_jump.max((w.acceleration(t + h) - w.acceleration(t - h)).amax());
        }
        // A jump in value would show at O(σ); a piecewise-linear interpolation would jump in
        // slope by O(v'' dt), about 10 % of the slope scale here; the Hermite grid is C¹, so
        // what remains is the O(h v'') of the one-sided differences.
        let sigma = 0.1;
        assert!(max_value_err < 1e-9 * sigma, "{max_value_err}");
        assert!(
            max_slope_jump < 1e-4 * slope_scale,
            "{max_slope_jump} vs {slope_scale}"
        );
        assert!(max_acc_jump < 1e-4 * slope_scale, "{max_acc_jump}");
        eprintln!("C1: value {max_value_err:e}, slope jump {max_slope_jump:e}, acc jump {max_acc_jump:e}, scale {slope_scale:e}");
        // and across the periodic wrap
        let p = cfg.period_s;
        assert!(
            (w.velocity(p - h) - w.velocity(p + h) + w.acceleration(p) * 2.0 * h).amax()
                < 1e-9 * sigma
        );
        assert!((w.acceleration(p - h) - w.acceleration(p + h)).amax() < 1e-4 * slope_scale);
    }

    #[test]
    fn a_field_for_a_horizon_keeps_its_cells_and_the_same_bits() {
        let cfg = DrydenConfig {
            convection_heading_rad: 0.9,
            ..DrydenConfig::default()
        };
        let full = Turbulence::new(&cfg, None);
        let short = Turbulence::new(&cfg, Some(4.8));
        let n = cfg.grid_points();
        assert_eq!(full.cells_kept(), n);
        // 4.8 s of 15.625 ms cells, + 2
        assert_eq!(short.cells_kept(), 310);
        assert_eq!(short.heap_bytes(), 310 * CELL_BYTES);
        assert_eq!(full.heap_bytes(), n * CELL_BYTES);
        let bits = |v: Vector3<f64>| v.map(|x| x.to_bits());
        for i in 0..2000 {
            let t = i as f64 * 0.002_417;
            assert_eq!(bits(short.velocity(t)), bits(full.velocity(t)));
            assert_eq!(bits(short.acceleration(t)), bits(full.acceleration(t)));
        }
        assert_eq!(
            short.heap_bytes(),
            310 * CELL_BYTES,
            "nothing more built inside"
        );
        // outside the horizon (and before 0) the full period is built once, same bits
        for t in [100.0, -0.3, 127.99, 5.0] {
            assert_eq!(bits(short.velocity(t)), bits(full.velocity(t)), "t = {t}");
        }
        assert_eq!(short.heap_bytes(), (310 + n) * CELL_BYTES);
        // horizons of a period or more keep the whole period; reseeding keeps the cells
        assert_eq!(Turbulence::new(&cfg, Some(1e9)).cells_kept(), n);
        let mut r = short.clone();
        r.reseed(5);
        assert_eq!(r.cells_kept(), 310);
        let other = Turbulence::new(
            &DrydenConfig {
                seed: 5,
                ..cfg.clone()
            },
            None,
        );
        assert_eq!(bits(r.velocity(1.0)), bits(other.velocity(1.0)));
    }

    #[test]
    fn phasors_are_uniform_on_the_circle() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 100_000;
        let mut bins = [0usize; 8];
        for _ in 0..n {
            let p = random_phasor(&mut rng);
            assert!((p.norm() - 1.0).abs() < 1e-14);
            let a = p.im.atan2(p.re).rem_euclid(TAU);
            bins[((a / TAU * 8.0) as usize).min(7)] += 1;
        }
        for b in bins {
            let f = b as f64 / n as f64;
            assert!((f - 0.125).abs() < 0.005, "{bins:?}");
        }
    }
}
