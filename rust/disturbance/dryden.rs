//! Dryden turbulence parameters (MIL-F-8785C forms): [`DrydenConfig`], its spectra, the
//! discretisation into harmonics and its validation. The realisation is in
//! [`super::turbulence`].

use std::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use super::{check_finite3, join, AXES};
use crate::error::{require_finite, require_positive, CoreError, CoreResult};

/// Default turbulence intensities σ_u, σ_v, σ_w: 0.2 m/s each (m/s).
pub const DEFAULT_TURBULENCE_INTENSITY_MPS: [f64; 3] = [0.2, 0.2, 0.2];
/// Default turbulence length scales L_u, L_v, L_w: 1 m each (m).
pub const DEFAULT_TURBULENCE_LENGTH_SCALE_M: [f64; 3] = [1.0, 1.0, 1.0];
/// Default convection speed V of Taylor's hypothesis: 1 m/s.
pub const DEFAULT_TURBULENCE_AIRSPEED_MPS: f64 = 1.0;
/// Default repetition period of the turbulence realisation: 128 s (≈ 3770 wingbeats).
pub const DEFAULT_TURBULENCE_PERIOD_S: f64 = 128.0;
/// Default highest resolved frequency of the turbulence: 16 Hz (about half the wingbeat
/// frequency).
pub const DEFAULT_TURBULENCE_MAX_FREQUENCY_HZ: f64 = 16.0;
/// Default seed of the turbulence realisation: 0.
pub const DEFAULT_TURBULENCE_SEED: u64 = 0;
/// Minimum number of grid points per period of the highest harmonic (the grid has the
/// smallest power-of-two size that gives at least this many): 4.
pub const TURBULENCE_POINTS_PER_TOP_PERIOD: usize = 4;
/// Largest turbulence grid allowed, points (2²⁰; 96 bytes each, so 96 MiB).
pub const TURBULENCE_MAX_GRID_POINTS: usize = 1 << 20;

/// Continuous Dryden turbulence (MIL-F-8785C forms), frozen turbulence convected at
/// `airspeed_mps` (Taylor's hypothesis), inertial frame.
///
/// The longitudinal component u is horizontal, along the heading `convection_heading_rad`
/// (default: the inertial X axis), the transverse components v horizontal across it and w
/// along Z; for Taylor's picture to be consistent, put the mean wind (or the mean flight
/// velocity relative to the air) along that heading with magnitude `airspeed_mps`. One-sided
/// power spectral densities in temporal angular frequency ω (rad/s), with `Ω = ω/V`:
///
/// * `Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω/V)²)`
/// * `Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω/V)²) / (1 + (L_v ω/V)²)²`, same for w,
///
/// each integrating to σ² over `[0, ∞)`; their autocorrelations are `σ_u² e^{−Vτ/L_u}` and
/// `σ_v² (1 − Vτ/(2L_v)) e^{−Vτ/L_v}`.
///
/// **Realisation** (random-phase method): a periodic signal of period `period_s` = T_p made
/// of the harmonics `ω_k = 2πk/T_p`, k = 1 … K with K = ⌊max_frequency_hz · T_p⌋, each
/// `√(2 S_k) cos(ω_k t + φ_k)` where `S_k` is the exact integral of Φ over
/// `[(k − ½), (k + ½)] 2π/T_p` (for k = 1 over `[0, 1.5] 2π/T_p`, so no low-frequency variance
/// is lost; the mean over a period is zero) and the phases φ_k are uniform, drawn from
/// `ChaCha8Rng::seed_from_u64(seed)` for u (k = 1 … K), then v, then w (as unit phasors, by
/// rejection sampling in the unit disc, so they are bit-identical on every platform; the
/// sampled values agree to rounding). Over one period the
/// realisation has exactly the discretised spectrum: its variance is σ² times
/// [`DrydenConfig::resolved_variance_fraction`] (the variance above `max_frequency_hz` is
/// dropped), and it is close to Gaussian. It is sampled, value and exact slope, by one
/// inverse FFT per axis on a uniform grid of N points ([`DrydenConfig::grid_points`]) and
/// evaluated with cubic Hermite interpolation (C¹, periodic wrap).
///
/// TOML/serde: unknown keys are rejected; omitted keys take the defaults.
///
/// Defaults: σ = 0.2 m/s on each axis (20 % turbulence intensity at V = 1 m/s, a light
/// breeze among vegetation; comparable to the ≈ 0.25 m/s that the study's translational pulse
/// imparts), L = 1 m on each axis (isotropic in the 8785C form; correlation time L/V = 1 s
/// ≈ 30 wingbeats, within the time scales of the flight modes), V = 1 m/s, T_p = 128 s,
/// 16 Hz: 2048 harmonics on a grid of 8192 points (15.6 ms), 99.4 % (u) and 99.0 % (v, w) of
/// the variance resolved, 768 KiB per field (shared between clones).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrydenConfig {
    /// Turbulence intensities `[σ_u, σ_v, σ_w]`, m/s, ≥ 0. Default `[0.2, 0.2, 0.2]`.
    pub intensity_mps: [f64; 3],
    /// Length scales `[L_u, L_v, L_w]`, m, > 0. Default `[1, 1, 1]`.
    pub length_scale_m: [f64; 3],
    /// Mean convection speed V of Taylor's frozen-turbulence hypothesis, m/s, > 0 (it maps
    /// the spatial spectrum onto time). Default 1 m/s.
    pub airspeed_mps: f64,
    /// Seed of the random phases; the same seed gives the same realisation (same phases on
    /// every platform, values equal to rounding). Default 0.
    pub seed: u64,
    /// Repetition period T_p of the realisation, s, > 0. It also sets the frequency
    /// resolution 1/T_p; keep it ≫ L/V (the variance of the lowest band is lumped into the
    /// first harmonic). Default 128 s.
    pub period_s: f64,
    /// Highest resolved frequency, Hz, > 0 (`max_frequency_hz · period_s` ≥ 1). Variance
    /// above it is dropped (≈ 2V/(π L ω_max) of σ_u²). Default 16 Hz.
    pub max_frequency_hz: f64,
    /// Direction of convection (of u), rad, measured about the inertial Z axis (down) from X
    /// towards Y: u lies along `(cos ψ, sin ψ, 0)`, v along `(−sin ψ, cos ψ, 0)`, w along Z.
    /// Set it to the heading of the mean wind. Default 0 (u along X).
    pub convection_heading_rad: f64,
}

impl Default for DrydenConfig {
    fn default() -> Self {
        DrydenConfig {
            intensity_mps: DEFAULT_TURBULENCE_INTENSITY_MPS,
            length_scale_m: DEFAULT_TURBULENCE_LENGTH_SCALE_M,
            airspeed_mps: DEFAULT_TURBULENCE_AIRSPEED_MPS,
            seed: DEFAULT_TURBULENCE_SEED,
            period_s: DEFAULT_TURBULENCE_PERIOD_S,
            max_frequency_hz: DEFAULT_TURBULENCE_MAX_FREQUENCY_HZ,
            convection_heading_rad: 0.0,
        }
    }
}

/// Cumulative fraction of the Dryden variance below the nondimensional frequency
/// `x = L ω / V`: longitudinal `(2/π) atan x`, transverse `(2 atan x − x/(1 + x²))/π`.
#[inline]
pub(crate) fn dryden_cdf(longitudinal: bool, x: f64) -> f64 {
    if longitudinal {
        2.0 / PI * x.atan()
    } else {
        // x/(1 + x²) → 1/x where x² would overflow (a tiny airspeed): the same value
        let tail = if x > 1e150 {
            1.0 / x
        } else {
            x / (1.0 + x * x)
        };
        (2.0 * x.atan() - tail) / PI
    }
}

impl DrydenConfig {
    /// Number of harmonics K = ⌊max_frequency_hz · period_s⌋ (for a validated config).
    pub fn harmonics(&self) -> usize {
        let k = (self.max_frequency_hz * self.period_s * (1.0 + 1e-12)).floor();
        if k.is_finite() && k >= 1.0 {
            k.min(TURBULENCE_MAX_GRID_POINTS as f64) as usize
        } else {
            0
        }
    }

    /// Number of grid points N: the smallest power of two ≥ 4 K (at least 4).
    pub fn grid_points(&self) -> usize {
        (TURBULENCE_POINTS_PER_TOP_PERIOD * self.harmonics().max(1)).next_power_of_two()
    }

    /// Grid step `period_s / grid_points()`, s.
    pub fn grid_step_s(&self) -> f64 {
        self.period_s / self.grid_points() as f64
    }

    /// One-sided Dryden PSD of axis `axis` (0 = u along X, 1 = v along Y, 2 = w along Z) at
    /// the temporal angular frequency `omega_rad_s` (rad/s), in (m/s)²/(rad/s). Panics if
    /// `axis > 2`.
    pub fn psd(&self, axis: usize, omega_rad_s: f64) -> f64 {
        let sigma = self.intensity_mps[axis];
        let l = self.length_scale_m[axis];
        let v = self.airspeed_mps;
        let x = l * omega_rad_s / v;
        let x2 = x * x;
        if axis == 0 {
            sigma * sigma * 2.0 * l / (PI * v) / (1.0 + x2)
        } else {
            sigma * sigma * l / (PI * v) * (1.0 + 3.0 * x2) / ((1.0 + x2) * (1.0 + x2))
        }
    }

    /// Fraction of σ² (per axis u, v, w) that the realisation carries: the Dryden variance
    /// below `(K + ½)/period_s` Hz, dimensionless in (0, 1).
    pub fn resolved_variance_fraction(&self) -> [f64; 3] {
        let w_top = (self.harmonics() as f64 + 0.5) * TAU / self.period_s;
        std::array::from_fn(|axis| {
            dryden_cdf(
                axis == 0,
                self.length_scale_m[axis] * w_top / self.airspeed_mps,
            )
        })
    }

    /// Variance `S_k` ((m/s)²) given to harmonic k = 1 … K of `axis`.
    pub(crate) fn band_variances(&self, axis: usize) -> impl Iterator<Item = f64> + '_ {
        let sigma2 = self.intensity_mps[axis] * self.intensity_mps[axis];
        let scale = self.length_scale_m[axis] * TAU / (self.period_s * self.airspeed_mps);
        let longitudinal = axis == 0;
        let mut lower = 0.0;
        (1..=self.harmonics()).map(move |k| {
            let upper = dryden_cdf(longitudinal, (k as f64 + 0.5) * scale);
            let s = sigma2 * (upper - lower);
            lower = upper;
            s
        })
    }

    /// Checks the turbulence parameters; errors are [`CoreError::Config`] naming
    /// `"{prefix}.intensity_mps"`, `"{prefix}.length_scale_m"`, `"{prefix}.airspeed_mps"`,
    /// `"{prefix}.period_s"` or `"{prefix}.max_frequency_hz"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        let field = join(prefix, "intensity_mps");
        check_finite3(&field, &self.intensity_mps)?;
        for (i, s) in self.intensity_mps.iter().enumerate() {
            if *s < 0.0 {
                return Err(CoreError::config(
                    field,
                    format!("component {i} ({}) must be >= 0, got {s}", AXES[i]),
                ));
            }
        }
        let field = join(prefix, "length_scale_m");
        check_finite3(&field, &self.length_scale_m)?;
        for (i, l) in self.length_scale_m.iter().enumerate() {
            if *l <= 0.0 {
                return Err(CoreError::config(
                    field,
                    format!("component {i} ({}) must be > 0, got {l}", AXES[i]),
                ));
            }
        }
        require_positive(&join(prefix, "airspeed_mps"), self.airspeed_mps)?;
        require_finite(
            &join(prefix, "convection_heading_rad"),
            self.convection_heading_rad,
        )?;
        let period_field = join(prefix, "period_s");
        require_positive(&period_field, self.period_s)?;
        let fmax_field = join(prefix, "max_frequency_hz");
        require_positive(&fmax_field, self.max_frequency_hz)?;
        let product = self.max_frequency_hz * self.period_s;
        if product * (1.0 + 1e-12) < 1.0 {
            return Err(CoreError::config(
                fmax_field,
                format!(
                    "max_frequency_hz × period_s = {product} resolves no harmonic; it must be >= 1"
                ),
            ));
        }
        let max_harmonics = TURBULENCE_MAX_GRID_POINTS / TURBULENCE_POINTS_PER_TOP_PERIOD;
        if product > max_harmonics as f64 {
            return Err(CoreError::config(
                period_field,
                format!(
                    "period_s × max_frequency_hz = {product} harmonics needs more than the \
                     {TURBULENCE_MAX_GRID_POINTS} grid points allowed (at most {max_harmonics} \
                     harmonics); reduce period_s or max_frequency_hz"
                ),
            ));
        }
        Ok(())
    }
}

/// The anisotropic turbulence of the unit tests (σ = 0.3, 0.2, 0.1 m/s; L = 2, 1, 0.5 m;
/// V = 2 m/s; seed 7).
#[cfg(test)]
pub(crate) fn anisotropic() -> DrydenConfig {
    DrydenConfig {
        intensity_mps: [0.3, 0.2, 0.1],
        length_scale_m: [2.0, 1.0, 0.5],
        airspeed_mps: 2.0,
        seed: 7,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_as_documented() {
        let d = DrydenConfig::default();
        assert_eq!(d.harmonics(), 2048);
        assert_eq!(d.grid_points(), 8192);
        assert!((d.grid_step_s() - 0.015625).abs() < 1e-15);
        let f = d.resolved_variance_fraction();
        assert!((f[0] - 0.9937).abs() < 5e-4, "{f:?}");
        assert!((f[1] - 0.9905).abs() < 5e-4 && (f[2] - 0.9905).abs() < 5e-4);
        d.validate("t").unwrap();
    }

    #[test]
    fn psd_integrates_to_sigma_squared() {
        let cfg = anisotropic();
        for axis in 0..3 {
            // ∫ Φ dω with ω = tan(θ)·V/L, θ ∈ [0, π/2): midpoint rule.
            let n = 200_000;
            let scale = cfg.airspeed_mps / cfg.length_scale_m[axis];
            let mut sum = 0.0;
            for i in 0..n {
                let th = (i as f64 + 0.5) / n as f64 * PI / 2.0;
                let w = th.tan() * scale;
                sum += cfg.psd(axis, w) * scale / (th.cos() * th.cos());
            }
            let integral = sum * PI / 2.0 / n as f64;
            let s2 = cfg.intensity_mps[axis].powi(2);
            assert!((integral / s2 - 1.0).abs() < 1e-6, "{axis}: {integral}");
            // band variances are the integral of the PSD
            let total: f64 = cfg.band_variances(axis).sum();
            let frac = cfg.resolved_variance_fraction()[axis];
            assert!((total / s2 - frac).abs() < 1e-12);
        }
    }
}
