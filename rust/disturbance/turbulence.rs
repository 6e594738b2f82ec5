//! The sampled realisation of a [`DrydenConfig`], evaluated with cubic Hermite interpolation
//! on a uniform grid (C¹, periodic wrap). Two syntheses share the grid step and the
//! interpolation:
//!
//! * **Full period** ([`Turbulence::new`] without a horizon, or with one of half a period or
//!   more): the random-phase method of [`DrydenConfig`]'s docs, one inverse FFT of N points
//!   per axis. Analyses use it.
//! * **Episode** ([`Turbulence::new`] with a horizon `cover_s` shorter than half a period;
//!   the env's episodes): an exact Gaussian sample of the same process on the horizon's
//!   window by circulant embedding. The grid autocovariance `c_j` of the full-period field
//!   (`Σ_k S_k cos(ω_k j Δt)`, one FFT of N points per axis, computed once per parameter set
//!   and cached per thread) is mirrored over `L = 2M` points (M ≥ the cells of the horizon);
//!   the DFT of that even sequence gives the eigenvalues `λ_m` of the circulant matrix. In
//!   the stop band above the full field's top band edge `(K + ½)/T_p`, where the exact
//!   spectrum is zero, the truncated covariance only rings (eigenvalues of ±1e-6 of the
//!   largest): those modes are dropped, and M is doubled while the negative eigenvalues
//!   carry more than 1e-4 of the variance. The field is the L-periodic Fourier series
//!   `Σ_m a_m (ξ_m cos ω_m t + η_m sin ω_m t)` over the modes up to the band edge (161 of
//!   M = 320 at the defaults and a 4.9 s horizon), `a_0² = λ_0/L`, `a_m² = 2λ_m/L`, with
//!   independent standard normal ξ, η. At every pair of grid points less than M cells apart
//!   its covariance is `c_j` (the full-period field's) to the dropped stop band: 1.3e-5
//!   (u) and 2.8e-5 (v, w) of the variance at the defaults; it is exactly Gaussian (the
//!   full period's random-phase sum is Gaussian only approximately), its slopes are the
//!   exact derivative of the series, and it is periodic with period `L Δt`. Cost per reseed: one normal draw per mode and quadrature
//!   (321 per axis at the defaults) and one inverse FFT of L points per axis (rustfft, its
//!   SIMD kernels picked at run time, so the values agree across CPU kinds to rounding;
//!   plan cached with the spectrum), against
//!   2K phasors and an N-point FFT per axis for the full period.
//!
//! **Memory.** A grid cell holds the interpolant's coefficients, 96 bytes; a full period at
//! the defaults is 8192 cells, 768 KiB. A field built for a horizon keeps only the cells up to
//! it (at the env's default 150 wingbeats, 4.8 s: 310 cells, 29 KiB) and builds the rest of
//! its period (all N cells of a full-period field, the L cells of an episode field, M = 320
//! and L = 640 there) only if it is ever evaluated outside them, with the same bits.

use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::TAU;
use std::fmt;
use std::sync::{Arc, OnceLock};

use nalgebra::{Complex, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rustfft::{Fft, FftPlanner};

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
    /// Variance per component u, v, w, (m/s)²: over one period of the full-period field
    /// (time average), the process variance `Σ a_m²` of an episode field.
    pub(crate) variance: [f64; 3],
    /// The circulant-embedding spectrum of an episode field (None: full-period field).
    episode: Option<Arc<EpisodeSpectrum>>,
}

impl fmt::Debug for Turbulence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Turbulence")
            .field("config", &self.config)
            .field("grid_points", &(self.mask + 1))
            .field("grid_step_s", &self.dt)
            .field("cells_kept", &self.cells.len())
            .field(
                "episode_period_cells",
                &self.episode.as_ref().map(|e| e.len),
            )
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
        if keep < n {
            if let Some(spectrum) = EpisodeSpectrum::cached(config, keep) {
                let (cells, variance) = spectrum.sample(config, keep);
                return Turbulence {
                    config: config.clone(),
                    dt,
                    inv_dt: n as f64 / config.period_s,
                    mask: EPISODE_MASK,
                    cells,
                    full: OnceLock::new(),
                    variance,
                    episode: Some(spectrum),
                };
            }
        }
        let (cells, variance) = sample(config, keep);
        Turbulence {
            config: config.clone(),
            dt,
            inv_dt: n as f64 / config.period_s,
            mask: n - 1,
            cells,
            full: OnceLock::new(),
            variance,
            episode: None,
        }
    }

    /// The same realisation with `seed` (the same cells kept; an episode field stays one).
    pub(crate) fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        let (cells, variance) = match &self.episode {
            Some(spectrum) => spectrum.sample(&self.config, self.cells.len()),
            None => sample(&self.config, self.cells.len()),
        };
        self.cells = cells;
        self.variance = variance;
        self.full = OnceLock::new();
    }

    /// Period of an episode field, s (None for a full-period field, whose period is
    /// `config.period_s`).
    #[cfg(test)]
    pub(crate) fn episode_period_s(&self) -> Option<f64> {
        self.episode.as_ref().map(|e| e.len as f64 * self.dt)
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

    /// Cell `i` from the full period, built on first use (an episode field: the cell of
    /// the raw index `i`, wrapped into its period).
    #[inline(never)]
    #[cold]
    fn full_cell(&self, i: usize) -> &Cell {
        if let Some(spectrum) = &self.episode {
            // i holds 2⁵¹ + c masked to 51 bits, c = floor(t/Δt): signed c, then mod L
            let c = if i >= 1 << 50 {
                i as i64 - (1_i64 << 51)
            } else {
                i as i64
            };
            let len = spectrum.len;
            let full = self
                .full
                .get_or_init(|| spectrum.sample(&self.config, len).0);
            return &full[c.rem_euclid(len as i64) as usize];
        }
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

/// Index mask of an episode field: the 51 low bits of the rounded grid position (an index
/// outside the kept cells wraps into the period of L cells in the cold path).
const EPISODE_MASK: usize = (1 << 51) - 1;

/// Largest share of the variance that the clipped negative circulant eigenvalues may carry
/// (more doubles the embedding).
const EMBEDDING_TOLERANCE: f64 = 1e-4;

/// Parameter sets whose episode spectrum a thread keeps (the cache is emptied when full).
const EPISODE_CACHE_SIZE: usize = 16;

/// The circulant-embedding spectrum of an episode field (module docs): the same for every
/// seed of a parameter set, so computed once per thread and shared.
pub(crate) struct EpisodeSpectrum {
    /// Period of the field, grid cells (L = 2M).
    len: usize,
    /// Mode amplitudes `a_m`, m = 0 … up to the top band edge (below M), per axis, m/s.
    amplitude: [Vec<f64>; 3],
    /// Process variance `Σ a_m²` per axis, (m/s)².
    variance: [f64; 3],
    /// Inverse FFT of L points.
    fft: Arc<dyn Fft<f64>>,
}

/// Cache key of an episode spectrum: the bits of the spectral parameters and the cells kept.
type SpectrumKey = ([u64; 9], usize);

thread_local! {
    /// This thread's episode spectra by parameter set.
    static EPISODE_SPECTRA: RefCell<HashMap<SpectrumKey, Arc<EpisodeSpectrum>>> =
        RefCell::new(HashMap::new());
}

impl EpisodeSpectrum {
    /// The spectrum for `keep` cells of `config` (from this thread's cache); None when the
    /// embedding needs half a period or more (the full-period synthesis is then as cheap).
    fn cached(config: &DrydenConfig, keep: usize) -> Option<Arc<EpisodeSpectrum>> {
        let i = config.intensity_mps;
        let l = config.length_scale_m;
        let key = (
            [
                i[0].to_bits(),
                i[1].to_bits(),
                i[2].to_bits(),
                l[0].to_bits(),
                l[1].to_bits(),
                l[2].to_bits(),
                config.airspeed_mps.to_bits(),
                config.period_s.to_bits(),
                config.max_frequency_hz.to_bits(),
            ],
            keep,
        );
        let found = EPISODE_SPECTRA.with(|c| c.borrow().get(&key).cloned());
        if found.is_some() {
            return found;
        }
        let s = Arc::new(EpisodeSpectrum::build(config, keep)?);
        EPISODE_SPECTRA.with(|c| {
            let mut c = c.borrow_mut();
            if c.len() >= EPISODE_CACHE_SIZE {
                c.clear();
            }
            c.insert(key, s.clone());
        });
        Some(s)
    }

    /// Computes the spectrum (module docs).
    fn build(config: &DrydenConfig, keep: usize) -> Option<EpisodeSpectrum> {
        let n = config.grid_points();
        let k_max = config.harmonics();
        // grid autocovariance of the full-period field, per axis: c_j = Σ_k S_k cos(2πjk/N)
        let covariance: Vec<Vec<f64>> = (0..3)
            .map(|axis| {
                let mut buf = vec![Complex::new(0.0, 0.0); n];
                for (k, s_k) in (1..=k_max).zip(config.band_variances(axis)) {
                    buf[k] = Complex::new(0.5 * s_k, 0.0);
                    buf[n - k] = Complex::new(0.5 * s_k, 0.0);
                }
                inverse_fft(&mut buf);
                buf.iter().map(|z| z.re).collect()
            })
            .collect();
        // rustfft picks its kernels (AVX, SSE4.1 or scalar) at run time: a seed's episode
        // field is the same bits on every CPU of one kind and agrees to rounding across
        // kinds. (Its scalar planner would round alike everywhere, at 5× the instructions:
        // 195 k of a reset against 35 k.)
        let mut planner = FftPlanner::new();
        // M: the cells kept rounded up to 16 (FFT sizes with small factors), doubled until
        // the embedding is non-negative definite
        let mut m = keep.div_ceil(16) * 16;
        while 2 * m < n {
            let len = 2 * m;
            let forward = planner.plan_fft_forward(len);
            // the modes up to the full field's top band edge (K + ½)/T_p; above it the
            // exact spectrum is zero and the eigenvalues only ring
            let top = ((k_max as f64 + 0.5) * len as f64 / n as f64).floor() as usize;
            let modes = m.min(top + 1);
            let mut ok = true;
            let mut amplitude: [Vec<f64>; 3] = Default::default();
            let mut variance = [0.0; 3];
            for axis in 0..3 {
                let c = &covariance[axis];
                let mut buf: Vec<Complex<f64>> = (0..len)
                    .map(|j| Complex::new(c[j.min(len - j)], 0.0))
                    .collect();
                forward.process(&mut buf);
                let clipped: f64 = buf.iter().map(|z| (-z.re).max(0.0)).sum();
                // Σ λ = L c_0
                if clipped > EMBEDDING_TOLERANCE * len as f64 * c[0] {
                    ok = false;
                    break;
                }
                let scale = 1.0 / len as f64;
                amplitude[axis] = (0..modes)
                    .map(|j| {
                        let lambda = buf[j].re.max(0.0);
                        let weight = if j == 0 { 1.0 } else { 2.0 };
                        (weight * lambda * scale).sqrt()
                    })
                    .collect();
                variance[axis] = amplitude[axis].iter().map(|a| a * a).sum();
            }
            if ok {
                return Some(EpisodeSpectrum {
                    len,
                    amplitude,
                    variance,
                    fft: planner.plan_fft_inverse(len),
                });
            }
            m *= 2;
        }
        None
    }

    /// The first `keep` (≤ L) cells of the realisation of `config.seed` and the process
    /// variance.
    fn sample(&self, config: &DrydenConfig, keep: usize) -> (Arc<[Cell]>, [f64; 3]) {
        let len = self.len;
        debug_assert!(keep <= len);
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let zero = Complex::new(0.0, 0.0);
        let mut scratch = vec![zero; self.fft.get_inplace_scratch_len()];
        let dw = TAU / len as f64;
        let bufs: [Vec<Complex<f64>>; 3] = std::array::from_fn(|axis| {
            let a = &self.amplitude[axis];
            let mut buf = vec![zero; len];
            // the normals are drawn whatever the amplitudes, so each axis's draws do not
            // depend on the other axes' intensities
            let xi0: f64 = rng.sample(StandardNormal);
            buf[0] = Complex::new(a[0] * xi0, 0.0);
            for (j, a_j) in a.iter().enumerate().skip(1) {
                let xi: f64 = rng.sample(StandardNormal);
                let eta: f64 = rng.sample(StandardNormal);
                // v = X e^{iωt} + c.c. = a (ξ cos ωt + η sin ωt); packed with the slope
                // spectrum i ω Δt X as in the full-period synthesis
                let x = Complex::new(0.5 * a_j * xi, -0.5 * a_j * eta);
                let wd = j as f64 * dw;
                buf[j] = x * (1.0 - wd);
                buf[len - j] = x.conj() * (1.0 + wd);
            }
            self.fft.process_with_scratch(&mut buf, &mut scratch);
            buf
        });
        let heading = config.convection_heading_rad;
        let (sn, cs) = heading.sin_cos();
        // one pass: the cubic Hermite coefficients of each cell from the values v and scaled
        // slopes m (= Δt dv/dt) at its ends (the last cell wraps to the first point), with
        // (u, v) rotated by the heading (the coefficients are linear in the signal)
        let cells: Arc<[Cell]> = (0..keep)
            .map(|j| {
                let next = if j + 1 == len { 0 } else { j + 1 };
                let mut c = [[0.0; 3]; 4];
                for (axis, buf) in bufs.iter().enumerate() {
                    let (z0, z1) = (buf[j], buf[next]);
                    let (v0, m0, v1, m1) = (z0.re, z0.im, z1.re, z1.im);
                    c[0][axis] = v0;
                    c[1][axis] = m0;
                    c[2][axis] = 3.0 * (v1 - v0) - 2.0 * m0 - m1;
                    c[3][axis] = 2.0 * (v0 - v1) + m0 + m1;
                }
                if heading != 0.0 {
                    for q in c.iter_mut() {
                        let (u, v) = (q[0], q[1]);
                        q[0] = cs * u - sn * v;
                        q[1] = sn * u + cs * v;
                    }
                }
                Cell { c }
            })
            .collect();
        (cells, self.variance)
    }
}

/// Rotates the (u, v) coefficients of `cells` by the convection heading, rad.
fn rotate(cells: &mut [Cell], heading: f64) {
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
    rotate(cells, config.convection_heading_rad);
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

    /// Grid autocovariance of the full-period field at lag `j` cells, (m/s)², per axis.
    fn full_covariance(cfg: &DrydenConfig, j: usize) -> [f64; 3] {
        let dw = TAU / cfg.period_s;
        let t = j as f64 * cfg.grid_step_s();
        std::array::from_fn(|axis| {
            (1..=cfg.harmonics())
                .zip(cfg.band_variances(axis))
                .map(|(k, s)| s * (k as f64 * dw * t).cos())
                .sum()
        })
    }

    #[test]
    fn an_episode_field_embeds_the_full_period_covariance_exactly() {
        // the env's default: 150 wingbeats + 2, 4.9 s; and a longer, anisotropic case
        for (cfg, cover, expect_m) in [
            (DrydenConfig::default(), 4.9, 320),
            (anisotropic(), 20.0, 1296),
        ] {
            let t = Turbulence::new(&cfg, Some(cover));
            let spectrum = t.episode.as_ref().expect("an episode field");
            let m = spectrum.len / 2;
            assert_eq!(m, expect_m, "M");
            let keep = cells_to_keep(cfg.grid_points(), cfg.grid_step_s(), Some(cover));
            assert!(m >= keep);
            assert_eq!(t.cells_kept(), keep);
            // Σ a_m² cos(2π m j / L) reproduces the grid covariance of the full-period
            // field at every lag of the window up to the dropped stop band (2.8e-5 of the
            // variance at the defaults; checked at 1e-4)
            for j in [0usize, 1, 2, 7, 64, 200, m - 1] {
                let exact = full_covariance(&cfg, j);
                for axis in 0..3 {
                    let a = &spectrum.amplitude[axis];
                    let c: f64 = a
                        .iter()
                        .enumerate()
                        .map(|(q, a)| a * a * (TAU * (q * j) as f64 / spectrum.len as f64).cos())
                        .sum();
                    let scale = full_covariance(&cfg, 0)[axis];
                    assert!(
                        (c - exact[axis]).abs() < 1e-4 * scale,
                        "axis {axis}, lag {j}: {c} vs {}",
                        exact[axis]
                    );
                }
            }
            let frac = cfg.resolved_variance_fraction();
            for axis in 0..3 {
                let s2 = cfg.intensity_mps[axis].powi(2) * frac[axis];
                assert!(
                    (t.variance[axis] / s2 - 1.0).abs() < 1e-4,
                    "{:?}",
                    t.variance
                );
            }
        }
        // a horizon of half a period or more: the full-period synthesis (its cells up to
        // the horizon, 70 s / 15.625 ms + 2)
        let long = Turbulence::new(&DrydenConfig::default(), Some(70.0));
        assert!(long.episode.is_none());
        assert_eq!(long.cells_kept(), 4482);
    }

    /// Episode fields of seeds 0 … n − 1 of `cfg` over `cover` s.
    fn episodes(cfg: &DrydenConfig, cover: f64, n: u64) -> Vec<Turbulence> {
        let mut t = Turbulence::new(cfg, Some(cover));
        (0..n)
            .map(|seed| {
                t.reseed(seed);
                t.clone()
            })
            .collect()
    }

    #[test]
    fn episode_fields_have_the_dryden_statistics_across_seeds() {
        // 2000 episodes of 4.9 s, sampled at 0.37 s steps off the grid (so through the
        // interpolation). Across seeds the values at a time are independent Gaussian draws:
        // the sample variance of 2000 × 13 (correlated) values scatters by a few %.
        let cfg = anisotropic();
        let fields = episodes(&cfg, 4.9, 2000);
        let times: Vec<f64> = (0..13).map(|i| 0.011 + 0.37 * i as f64).collect();
        let frac = cfg.resolved_variance_fraction();
        for axis in 0..3 {
            let s2 = cfg.intensity_mps[axis].powi(2);
            let xs: Vec<f64> = fields
                .iter()
                .flat_map(|f| times.iter().map(move |t| f.velocity(*t)[axis]))
                .collect();
            let n = xs.len() as f64;
            let mean = xs.iter().sum::<f64>() / n;
            let m2 = xs.iter().map(|x| x * x).sum::<f64>() / n;
            let m4 = xs.iter().map(|x| x.powi(4)).sum::<f64>() / n;
            assert!(mean.abs() < 0.1 * cfg.intensity_mps[axis], "mean {mean}");
            assert!(
                (m2 / (s2 * frac[axis]) - 1.0).abs() < 0.08,
                "axis {axis}: {m2}"
            );
            // Gaussian: kurtosis 3 (the random-phase sum of a single seed is only close)
            assert!(
                (m4 / (m2 * m2) - 3.0).abs() < 0.3,
                "axis {axis}: {}",
                m4 / (m2 * m2)
            );
            // the autocorrelation at lags within the window follows Dryden's (the grid
            // covariance is exact; what is left is the scatter of 2000 seeds)
            for lag_s in [0.25, 1.0, 2.0, 4.0] {
                let r: f64 = fields
                    .iter()
                    .map(|f| f.velocity(0.3)[axis] * f.velocity(0.3 + lag_s)[axis])
                    .sum::<f64>()
                    / fields.len() as f64;
                let rho = r / s2;
                let xi = cfg.airspeed_mps * lag_s / cfg.length_scale_m[axis];
                let expected = if axis == 0 {
                    (-xi).exp()
                } else {
                    (1.0 - 0.5 * xi) * (-xi).exp()
                };
                assert!(
                    (rho - expected).abs() < 0.08,
                    "axis {axis}, τ = {lag_s}: {rho} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn an_episode_field_is_periodic_c1_and_deterministic() {
        let cfg = DrydenConfig {
            convection_heading_rad: 0.9,
            ..DrydenConfig::default()
        };
        let a = Turbulence::new(&cfg, Some(4.9));
        let b = Turbulence::new(&cfg, Some(4.9));
        let period = a.episode_period_s().unwrap();
        assert!((period - 640.0 * cfg.grid_step_s()).abs() < 1e-12);
        assert_eq!(a.heap_bytes(), 316 * CELL_BYTES, "the horizon's cells");
        let bits = |v: Vector3<f64>| v.map(|x| x.to_bits());
        let dt = cfg.grid_step_s();
        let h = 1e-6 * dt;
        let mut slope_scale: f64 = 0.0;
        let mut max_jump: f64 = 0.0;
        for i in 0..1500 {
            let t = i as f64 * 0.003_217;
            assert_eq!(bits(a.velocity(t)), bits(b.velocity(t)));
            // periodic, also before 0 and several periods on
            for shift in [-2.0, -1.0, 1.0, 3.0] {
                let d = (a.velocity(t + shift * period) - a.velocity(t)).amax();
                assert!(d < 1e-12, "t = {t}, shift {shift}: {d}");
            }
            // C¹ at the knots: one-sided slopes agree with the exact derivative
            let knot = (i % 640) as f64 * dt;
            let acc = a.acceleration(knot);
            slope_scale = slope_scale.max(acc.amax());
            let left = (a.velocity(knot) - a.velocity(knot - h)) / h;
            let right = (a.velocity(knot + h) - a.velocity(knot)) / h;
            max_jump = max_jump.max((right - left).amax());
        }
        assert!(max_jump < 1e-4 * slope_scale, "{max_jump} vs {slope_scale}");
        // evaluated outside the horizon: the whole period built once
        assert_eq!(a.heap_bytes(), (316 + 640) * CELL_BYTES);
        // reseeding is the same as building with that seed; other seeds differ
        let mut r = a.clone();
        r.reseed(5);
        let other = Turbulence::new(
            &DrydenConfig {
                seed: 5,
                ..cfg.clone()
            },
            Some(4.9),
        );
        for t in [0.0, 1.0, 4.5, 9.0] {
            assert_eq!(bits(r.velocity(t)), bits(other.velocity(t)));
            assert_eq!(bits(r.acceleration(t)), bits(other.acceleration(t)));
        }
        assert!((r.velocity(1.0) - a.velocity(1.0)).amax() > 1e-4);
        // the heading rotates (u, v) as in the full-period field
        let plain = Turbulence::new(&DrydenConfig::default(), Some(4.9));
        let (sn, cs) = 0.9_f64.sin_cos();
        let (va, vb) = (plain.velocity(2.2), a.velocity(2.2));
        assert!((vb.x - (cs * va.x - sn * va.y)).abs() < 1e-12);
        assert_eq!(vb.z, va.z);
    }

    #[test]
    fn the_full_period_field_is_unchanged_by_a_horizon_of_half_a_period() {
        let cfg = DrydenConfig::default();
        let full = Turbulence::new(&cfg, None);
        let half = Turbulence::new(&cfg, Some(64.0));
        assert!(half.episode.is_none());
        let bits = |v: Vector3<f64>| v.map(|x| x.to_bits());
        for t in [0.0, 3.3, 63.0, 100.0, -0.3] {
            assert_eq!(bits(half.velocity(t)), bits(full.velocity(t)), "t = {t}");
        }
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
