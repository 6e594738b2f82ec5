//! Disturbances: body-frame force/moment pulses (MODEL.md §6) and inertial-frame wind
//! (steady wind, discrete "1 − cosine" gusts and continuous Dryden turbulence).
//!
//! # Force and moment pulses
//!
//! [`ForcePulse`] is the study's disturbance: a force and a moment fixed in the **body
//! frame** (x forward, y towards the right wing tip, z down; origin at the body centre of
//! mass), scaled by the cubic smooth step of MODEL.md §6, rising 0 → 1 over the first half
//! of its duration and falling back over the second half. [`StudyDisturbance`] holds the six
//! sets of the study (magnitudes 2 W and 0.1 W c̄, table N).
//!
//! # Wind
//!
//! [`WindField`] gives the wind velocity in the **inertial frame** (X, Y horizontal, Z down;
//! m/s) as a function of time only. The field is **spatially uniform over the moth**: its
//! span is about 0.1 m while the gust and turbulence length scales are metres, so every
//! blade element sees the same wind at a given instant (components whose wavelength V/f
//! is comparable to the span are represented only in this uniform sense; their share of the
//! variance is small at the defaults). The aerodynamics subtract it from the velocity of each
//! strip's aerodynamic point (MODEL.md §4).
//!
//! Evaluation ([`WindField::velocity`], [`WindField::acceleration`]) is O(1), allocation-free
//! and a pure function of `(config, t)`, so a simulator may be checkpointed and restarted at
//! any time, and an RK4 integrator may sample it at any sub-step.

use std::f64::consts::{PI, TAU};
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use nalgebra::{Complex, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{require_finite, require_positive, CoreError, CoreResult};

// ---------------------------------------------------------------------------------------
// Cubic smooth step and force/moment pulses
// ---------------------------------------------------------------------------------------

/// Cubic smooth step of MODEL.md §6: `h = h0 + a Δ²(3 − 2Δ)`, `a = h1 − h0`,
/// `Δ = (t − t0)/(t1 − t0)`, held at `h0` for `t ≤ t0` and at `h1` for `t ≥ t1`.
///
/// Its slope is zero at both ends, so chaining smooth steps gives a C¹ signal. Times in any
/// consistent unit (s in this crate); `h` in the unit of `h0`, `h1`. If `t1 ≤ t0` the step is
/// a jump at `t0`.
#[inline]
pub fn smooth_step(t: f64, t0: f64, t1: f64, h0: f64, h1: f64) -> f64 {
    if t <= t0 {
        h0
    } else if t >= t1 {
        h1
    } else {
        let d = (t - t0) / (t1 - t0);
        h0 + (h1 - h0) * d * d * (3.0 - 2.0 * d)
    }
}

/// A force and moment pulse fixed in the body frame (x forward, y right, z down), applied at
/// the body centre of mass.
///
/// The applied force is `force_body_n · h(t)` and the moment `moment_body_nm · h(t)`, with
/// the shape factor `h` of [`ForcePulse::shape`]. Serialised with the vectors as `[x, y, z]`
/// arrays; `force_body_n` and `moment_body_nm` default to zero when omitted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForcePulse {
    /// Time at which the pulse starts, s. The study starts it at the beginning of a
    /// downstroke of the hover reference. No default (required).
    pub start_s: f64,
    /// Duration of the pulse, s (> 0). The study uses one wingbeat, 1/f = 33.9 ms at
    /// f = 29.46 Hz. No default (required).
    pub duration_s: f64,
    /// Peak force in the body frame, N. Default zero.
    #[serde(default)]
    pub force_body_n: Vector3<f64>,
    /// Peak moment about the body centre of mass in the body frame, N·m. Default zero.
    #[serde(default)]
    pub moment_body_nm: Vector3<f64>,
}

impl ForcePulse {
    /// Time at which the pulse ends, `start_s + duration_s`, s.
    #[inline]
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// Shape factor in [0, 1] (dimensionless) at time `t` (s).
    ///
    /// Cubic smooth step `h = h0 + a Δ²(3 − 2Δ)` ([`smooth_step`]) rising 0 → 1 over the first
    /// half of the duration and falling 1 → 0 over the second half; 0 outside
    /// `(start_s, start_s + duration_s)` and for a non-positive duration. C¹ everywhere
    /// (zero slope at the start, the peak and the end); its integral is `duration_s / 2`.
    #[inline]
    pub fn shape(&self, t: f64) -> f64 {
        let d = self.duration_s;
        let t0 = self.start_s;
        let t1 = t0 + d;
        if d.is_nan() || d <= 0.0 || t.is_nan() || t <= t0 || t >= t1 {
            return 0.0;
        }
        let tm = t0 + 0.5 * d;
        if t < tm {
            smooth_step(t, t0, tm, 0.0, 1.0)
        } else {
            smooth_step(t, tm, t1, 1.0, 0.0)
        }
    }

    /// Whether the pulse acts at time `t` (s), i.e. `start_s < t < start_s + duration_s`.
    #[inline]
    pub fn is_active(&self, t: f64) -> bool {
        t > self.start_s && t < self.end_s()
    }

    /// Body-frame force (N) and moment (N·m) at time `t` (s): the peaks times
    /// [`ForcePulse::shape`].
    #[inline]
    pub fn force_moment(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let h = self.shape(t);
        (self.force_body_n * h, self.moment_body_nm * h)
    }

    /// Total impulse of the pulse: force impulse (N·s) and angular impulse (N·m·s), both
    /// `peak · duration_s / 2` (exact integral of the shape).
    pub fn impulse(&self) -> (Vector3<f64>, Vector3<f64>) {
        let k = 0.5 * self.duration_s.max(0.0);
        (self.force_body_n * k, self.moment_body_nm * k)
    }

    /// Checks that every field is finite and the duration positive; errors name
    /// `"{prefix}.start_s"`, `"{prefix}.duration_s"`, `"{prefix}.force_body_n"` or
    /// `"{prefix}.moment_body_nm"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        require_finite(&join(prefix, "start_s"), self.start_s)?;
        require_positive(&join(prefix, "duration_s"), self.duration_s)?;
        check_finite3(
            &join(prefix, "force_body_n"),
            &[
                self.force_body_n.x,
                self.force_body_n.y,
                self.force_body_n.z,
            ],
        )?;
        check_finite3(
            &join(prefix, "moment_body_nm"),
            &[
                self.moment_body_nm.x,
                self.moment_body_nm.y,
                self.moment_body_nm.z,
            ],
        )
    }
}

/// Magnitude of the study's disturbance forces, in units of the weight W (MODEL.md §6): 2.
pub const STUDY_FORCE_W: f64 = 2.0;

/// Magnitude of the study's disturbance moments, in units of W·c̄ (MODEL.md §6): 0.1.
pub const STUDY_MOMENT_W_CBAR: f64 = 0.1;

/// The six free-flight disturbance sets of the study (MODEL.md §6), each a body-frame
/// pulse lasting one wingbeat. Serialised by [`StudyDisturbance::name`]
/// (`"longitudinal_1"` … `"lateral_3"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StudyDisturbance {
    /// δu and δq in phase: F_x = 2 W, M_y = 0.1 W c̄.
    #[serde(rename = "longitudinal_1")]
    Longitudinal1,
    /// δu and δq out of phase: F_x = 2 W, M_y = −0.1 W c̄.
    #[serde(rename = "longitudinal_2")]
    Longitudinal2,
    /// δw: F_z = 2 W (z down).
    #[serde(rename = "longitudinal_3")]
    Longitudinal3,
    /// δv and δp in phase: F_y = 2 W, M_x = 0.1 W c̄.
    #[serde(rename = "lateral_1")]
    Lateral1,
    /// δv and δp out of phase: F_y = 2 W, M_x = −0.1 W c̄.
    #[serde(rename = "lateral_2")]
    Lateral2,
    /// δp and δr out of phase: M_x = 0.1 W c̄, M_z = −0.1 W c̄.
    #[serde(rename = "lateral_3")]
    Lateral3,
}

impl StudyDisturbance {
    /// All six sets, in the study's order.
    pub const ALL: [Self; 6] = [
        Self::Longitudinal1,
        Self::Longitudinal2,
        Self::Longitudinal3,
        Self::Lateral1,
        Self::Lateral2,
        Self::Lateral3,
    ];

    /// Snake-case name: `"longitudinal_1"`, `"longitudinal_2"`, `"longitudinal_3"`,
    /// `"lateral_1"`, `"lateral_2"`, `"lateral_3"` (the keys of the CLI reports).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Longitudinal1 => "longitudinal_1",
            Self::Longitudinal2 => "longitudinal_2",
            Self::Longitudinal3 => "longitudinal_3",
            Self::Lateral1 => "lateral_1",
            Self::Lateral2 => "lateral_2",
            Self::Lateral3 => "lateral_3",
        }
    }

    /// Parses a [`StudyDisturbance::name`] (ASCII case-insensitive). An unknown name is a
    /// [`CoreError::Config`] naming the field `"disturbance"`.
    pub fn from_name(name: &str) -> CoreResult<Self> {
        let wanted = name.trim();
        Self::ALL
            .iter()
            .copied()
            .find(|d| d.name().eq_ignore_ascii_case(wanted))
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|d| d.name()).collect();
                CoreError::config(
                    "disturbance",
                    format!(
                        "unknown disturbance set `{name}`; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// Whether the set belongs to the longitudinal group (u, w, q).
    pub fn is_longitudinal(&self) -> bool {
        matches!(
            self,
            Self::Longitudinal1 | Self::Longitudinal2 | Self::Longitudinal3
        )
    }

    /// Peak force and moment of the set, nondimensional (table N): the force in units of the
    /// weight W, the moment in units of W·c̄, body frame (x forward, y right, z down).
    pub fn nondimensional(&self) -> ([f64; 3], [f64; 3]) {
        let f = STUDY_FORCE_W;
        let m = STUDY_MOMENT_W_CBAR;
        match self {
            Self::Longitudinal1 => ([f, 0.0, 0.0], [0.0, m, 0.0]),
            Self::Longitudinal2 => ([f, 0.0, 0.0], [0.0, -m, 0.0]),
            Self::Longitudinal3 => ([0.0, 0.0, f], [0.0, 0.0, 0.0]),
            Self::Lateral1 => ([0.0, f, 0.0], [m, 0.0, 0.0]),
            Self::Lateral2 => ([0.0, f, 0.0], [-m, 0.0, 0.0]),
            Self::Lateral3 => ([0.0, 0.0, 0.0], [m, 0.0, -m]),
        }
    }

    /// The non-zero components of [`StudyDisturbance::nondimensional`], labelled
    /// `"Fx"`, `"Fy"`, `"Fz"` (units of W) and `"Mx"`, `"My"`, `"Mz"` (units of W·c̄), in
    /// that order; e.g. `[("Fx", 2.0), ("My", 0.1)]` for `longitudinal_1`.
    pub fn components(&self) -> Vec<(&'static str, f64)> {
        const LABELS: [&str; 6] = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];
        let (f, m) = self.nondimensional();
        LABELS
            .iter()
            .zip(f.iter().chain(m.iter()))
            .filter(|(_, v)| **v != 0.0)
            .map(|(l, v)| (*l, *v))
            .collect()
    }

    /// The dimensional pulse of this set: starting at `start_s` (s), lasting one wingbeat
    /// `wingbeat_s` (s), with the force scaled by `weight_n` (W, N) and the moment by
    /// `weight_n · mean_chord_m` (W·c̄, N·m).
    pub fn pulse(
        &self,
        start_s: f64,
        wingbeat_s: f64,
        weight_n: f64,
        mean_chord_m: f64,
    ) -> ForcePulse {
        let (f, m) = self.nondimensional();
        let moment_unit = weight_n * mean_chord_m;
        ForcePulse {
            start_s,
            duration_s: wingbeat_s,
            force_body_n: Vector3::from(f) * weight_n,
            moment_body_nm: Vector3::from(m) * moment_unit,
        }
    }
}

impl fmt::Display for StudyDisturbance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StudyDisturbance {
    type Err = CoreError;
    fn from_str(s: &str) -> CoreResult<Self> {
        Self::from_name(s)
    }
}

// ---------------------------------------------------------------------------------------
// Wind configuration
// ---------------------------------------------------------------------------------------

/// Wind acting on the moth, inertial frame (X, Y horizontal, Z down), m/s; the sum of a
/// steady wind, discrete gusts and Dryden turbulence. Spatially uniform over the moth (its
/// span, 0.1 m, is small against the length scales, which are metres).
///
/// TOML/serde: unknown keys are rejected; every key may be omitted (defaults: no wind).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Steady wind velocity `[X, Y, Z]`, m/s, inertial frame. Default `[0, 0, 0]`.
    pub steady_mps: [f64; 3],
    /// Discrete "1 − cosine" gusts, added to the steady wind (they may overlap). Default
    /// empty.
    pub gusts: Vec<GustConfig>,
    /// Continuous Dryden turbulence, added to the rest. Default `None` (no turbulence).
    pub turbulence: Option<DrydenConfig>,
}

/// One discrete "1 − cosine" gust, inertial frame:
/// `v(t) = peak_mps · ½ (1 − cos(2π (t − start_s)/duration_s))` for
/// `start_s ≤ t ≤ start_s + duration_s`, zero outside. C¹ (value and slope vanish at both
/// edges); peak at mid-window. All fields are required.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustConfig {
    /// Time at which the gust starts, s.
    pub start_s: f64,
    /// Duration of the gust, s (> 0). A gust of length scale ℓ convected at V lasts ℓ/V.
    pub duration_s: f64,
    /// Peak gust velocity `[X, Y, Z]`, m/s, reached at `start_s + duration_s / 2`.
    pub peak_mps: [f64; 3],
}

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
fn dryden_cdf(longitudinal: bool, x: f64) -> f64 {
    if longitudinal {
        2.0 / PI * x.atan()
    } else {
        (2.0 * x.atan() - x / (1.0 + x * x)) / PI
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
    fn band_variances(&self, axis: usize) -> impl Iterator<Item = f64> + '_ {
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

const AXES: [&str; 3] = ["x", "y", "z"];

/// `prefix.name`, or `name` when the prefix is empty.
fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

fn check_finite3(field: &str, v: &[f64; 3]) -> CoreResult<()> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(CoreError::config(
                field,
                format!("component {i} ({}) must be finite, got {x}", AXES[i]),
            ));
        }
    }
    Ok(())
}

impl WindConfig {
    /// Checks the wind configuration. Errors are [`CoreError::Config`] with the dotted field
    /// under `prefix`, e.g. `"wind.steady_mps"`, `"wind.gusts[0].duration_s"`,
    /// `"wind.turbulence.length_scale_m"` for `prefix = "wind"` (no leading dot when the
    /// prefix is empty).
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        check_finite3(&join(prefix, "steady_mps"), &self.steady_mps)?;
        for (i, g) in self.gusts.iter().enumerate() {
            let p = join(prefix, &format!("gusts[{i}]"));
            require_finite(&join(&p, "start_s"), g.start_s)?;
            require_positive(&join(&p, "duration_s"), g.duration_s)?;
            check_finite3(&join(&p, "peak_mps"), &g.peak_mps)?;
        }
        if let Some(t) = &self.turbulence {
            t.validate(&join(prefix, "turbulence"))?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Wind field
// ---------------------------------------------------------------------------------------

/// A gust prepared for evaluation.
#[derive(Debug, Clone, Copy)]
struct Gust {
    start: f64,
    end: f64,
    /// 2π / duration, rad/s.
    omega: f64,
    /// peak / 2, m/s.
    half_peak: Vector3<f64>,
}

/// One grid cell of the turbulence: the cubic Hermite interpolant through the values and
/// exact slopes at its two ends, as polynomial coefficients in the position s ∈ [0, 1] of
/// the cell, `v(s) = c[0] + s (c[1] + s (c[2] + s c[3]))` per axis, m/s. 96 bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Cell {
    c: [[f64; 3]; 4],
}

/// The sampled turbulence realisation.
#[derive(Clone)]
struct Turbulence {
    config: DrydenConfig,
    /// Grid step, s.
    dt: f64,
    /// 1 / grid step, 1/s.
    inv_dt: f64,
    /// N − 1 (N a power of two).
    mask: usize,
    /// The N cells of one period. Shared, so cloning a field (checkpointing a simulator)
    /// is cheap.
    cells: Arc<[Cell]>,
    /// Time-averaged variance of the realisation over one period, (m/s)², per component
    /// u, v, w.
    variance: [f64; 3],
}

impl fmt::Debug for Turbulence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Turbulence")
            .field("config", &self.config)
            .field("grid_points", &(self.mask + 1))
            .field("grid_step_s", &self.dt)
            .field("variance", &self.variance)
            .finish_non_exhaustive()
    }
}

impl Turbulence {
    fn new(config: &DrydenConfig) -> Turbulence {
        let n = config.grid_points();
        let mut cells: Arc<[Cell]> = std::iter::repeat_n(Cell::default(), n).collect();
        let variance = fill_cells(config, Arc::get_mut(&mut cells).expect("fresh Arc"));
        Turbulence {
            config: config.clone(),
            dt: config.grid_step_s(),
            inv_dt: n as f64 / config.period_s,
            mask: n - 1,
            cells,
            variance,
        }
    }

    fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        if let Some(cells) = Arc::get_mut(&mut self.cells) {
            self.variance = fill_cells(&self.config, cells);
        } else {
            let mut cells: Arc<[Cell]> =
                std::iter::repeat_n(Cell::default(), self.mask + 1).collect();
            self.variance = fill_cells(&self.config, Arc::get_mut(&mut cells).expect("fresh Arc"));
            self.cells = cells;
        }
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

    #[inline(always)]
    fn velocity(&self, t: f64) -> Vector3<f64> {
        let (i, s) = self.locate(t);
        let c = &self.cells[i].c;
        Vector3::new(
            c[0][0] + s * (c[1][0] + s * (c[2][0] + s * c[3][0])),
            c[0][1] + s * (c[1][1] + s * (c[2][1] + s * c[3][1])),
            c[0][2] + s * (c[1][2] + s * (c[2][2] + s * c[3][2])),
        )
    }

    #[inline(always)]
    fn acceleration(&self, t: f64) -> Vector3<f64> {
        let (i, s) = self.locate(t);
        let c = &self.cells[i].c;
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
fn random_phasor(rng: &mut ChaCha8Rng) -> Complex<f64> {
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

/// Fills `cells` (N entries) with the realisation of `config`; returns the variance of
/// each axis over one period, (m/s)².
fn fill_cells(config: &DrydenConfig, cells: &mut [Cell]) -> [f64; 3] {
    let n = cells.len();
    debug_assert!(n.is_power_of_two() && n == config.grid_points());
    let k_max = config.harmonics();
    debug_assert!(2 * k_max < n);
    let dw = TAU / config.period_s;
    let dt = config.period_s / n as f64;
    let twiddles = twiddles(n);
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut buf = vec![Complex::new(0.0, 0.0); n];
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
        inverse_fft(&mut buf, &twiddles);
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
    variance
}

/// `e^{+2πi j/n}` for j = 0 … 3n/4 − 1 (n a power of two ≥ 4), from n/8 + 1 sine/cosine
/// evaluations and the symmetries of the circle.
fn twiddles(n: usize) -> Vec<Complex<f64>> {
    let len = (3 * n / 4).max(1);
    let mut tw = vec![Complex::new(1.0, 0.0); len];
    let q = n / 4;
    if q == 0 {
        return tw;
    }
    for j in 0..=n / 8 {
        let (s, c) = (TAU * j as f64 / n as f64).sin_cos();
        // the eight points ±j, ±(q − j) … of the circle that lie in [0, 3n/4)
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

/// In-place unnormalised inverse DFT, `z_j = Σ_k Z_k e^{+2πi jk/n}`, n a power of two
/// (iterative decimation in time: bit reversal, one radix-2 stage when log₂ n is odd, then
/// radix-4 stages). `tw` from [`twiddles`].
fn inverse_fft(buf: &mut [Complex<f64>], tw: &[Complex<f64>]) {
    let n = buf.len();
    if n < 2 {
        return;
    }
    debug_assert!(n.is_power_of_two() && tw.len() >= 3 * n / 4);
    let shift = usize::BITS - n.trailing_zeros();
    for i in 0..n {
        let j = i.reverse_bits() >> shift;
        if j > i {
            buf.swap(i, j);
        }
    }
    let mut h = 1; // size of the already transformed blocks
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
                let w1 = tw[j * stride];
                let w2 = tw[2 * j * stride];
                let w3 = tw[3 * j * stride];
                let a0 = a[j];
                let b1 = b[j] * w2;
                let c1 = c[j] * w1;
                let d1 = d[j] * w3;
                let s0 = a0 + b1;
                let s1 = a0 - b1;
                let t0 = c1 + d1;
                let t1 = c1 - d1;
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

/// Wind velocity field over time, inertial frame (X, Y horizontal, Z down), m/s, spatially
/// uniform over the moth (span 0.1 m ≪ the length scales, metres). Built from a
/// [`WindConfig`]; evaluation is O(1), allocation-free and a pure function of time.
///
/// Cloning is cheap (the turbulence grid is shared).
#[derive(Debug, Clone)]
pub struct WindField {
    steady: Vector3<f64>,
    /// Sorted by start time.
    gusts: Vec<Gust>,
    turbulence: Option<Turbulence>,
    calm: bool,
}

impl Default for WindField {
    /// Same as [`WindField::calm`].
    fn default() -> Self {
        WindField::calm()
    }
}

impl WindField {
    /// Builds the field of `config`, validating it first (fields named under `"wind"`, e.g.
    /// `"wind.turbulence.airspeed_mps"`). With turbulence, this samples the realisation
    /// (three 8192-point FFTs, well under 1 ms, and 768 KiB at the defaults); gusts and
    /// turbulence of zero amplitude are dropped. To change only the seed, [`WindField::reseed`]
    /// reuses the grid.
    pub fn new(config: &WindConfig) -> CoreResult<WindField> {
        config.validate("wind")?;
        let steady = Vector3::from(config.steady_mps);
        let mut gusts: Vec<Gust> = config
            .gusts
            .iter()
            .filter(|g| g.peak_mps.iter().any(|p| *p != 0.0))
            .map(|g| Gust {
                start: g.start_s,
                end: g.start_s + g.duration_s,
                omega: TAU / g.duration_s,
                half_peak: Vector3::from(g.peak_mps) * 0.5,
            })
            .collect();
        gusts.sort_by(|a, b| a.start.total_cmp(&b.start));
        let turbulence = config
            .turbulence
            .as_ref()
            .filter(|t| t.intensity_mps.iter().any(|s| *s > 0.0))
            .map(Turbulence::new);
        let calm = steady == Vector3::zeros() && gusts.is_empty() && turbulence.is_none();
        Ok(WindField {
            steady,
            gusts,
            turbulence,
            calm,
        })
    }

    /// Still air at all times.
    pub fn calm() -> WindField {
        WindField {
            steady: Vector3::zeros(),
            gusts: Vec::new(),
            turbulence: None,
            calm: true,
        }
    }

    /// Whether the wind is zero at every time, so that callers may skip the wind terms.
    #[inline]
    pub fn is_calm(&self) -> bool {
        self.calm
    }

    /// Wind velocity at time `t` (s), inertial frame, m/s: steady + gusts + turbulence.
    /// The turbulence repeats with its period, also for t < 0.
    #[inline]
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        if self.calm {
            return Vector3::zeros();
        }
        let mut v = self.steady;
        if !self.gusts.is_empty() {
            v += self.gust_velocity(t);
        }
        if let Some(turb) = &self.turbulence {
            v += turb.velocity(t);
        }
        v
    }

    /// Sum of the gusts at `t` (kept out of line so that the turbulence path stays free of
    /// calls).
    #[inline(never)]
    fn gust_velocity(&self, t: f64) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for g in &self.gusts {
            if t < g.start {
                break;
            }
            if t <= g.end {
                v += g.half_peak * (1.0 - (g.omega * (t - g.start)).cos());
            }
        }
        v
    }

    /// Local time derivative of the wind velocity at time `t` (s), inertial frame, m/s²
    /// (exact derivative of [`WindField::velocity`]; continuous in t).
    #[inline]
    pub fn acceleration(&self, t: f64) -> Vector3<f64> {
        if self.calm {
            return Vector3::zeros();
        }
        let mut a = Vector3::zeros();
        if !self.gusts.is_empty() {
            a += self.gust_acceleration(t);
        }
        if let Some(turb) = &self.turbulence {
            a += turb.acceleration(t);
        }
        a
    }

    /// Time derivative of [`WindField::gust_velocity`], m/s².
    #[inline(never)]
    fn gust_acceleration(&self, t: f64) -> Vector3<f64> {
        let mut a = Vector3::zeros();
        for g in &self.gusts {
            if t < g.start {
                break;
            }
            if t <= g.end {
                a += g.half_peak * (g.omega * (g.omega * (t - g.start)).sin());
            }
        }
        a
    }

    /// Replaces the turbulence seed and resamples the realisation in place (reusing the
    /// grid when it is not shared with a clone), as if built with that seed. No effect
    /// without turbulence.
    pub fn reseed(&mut self, seed: u64) {
        if let Some(t) = &mut self.turbulence {
            t.reseed(seed);
        }
    }

    /// Steady wind velocity, inertial frame, m/s.
    pub fn steady_mps(&self) -> Vector3<f64> {
        self.steady
    }

    /// The turbulence parameters in use, if any (None also when all intensities are zero).
    pub fn turbulence_config(&self) -> Option<&DrydenConfig> {
        self.turbulence.as_ref().map(|t| &t.config)
    }

    /// Time-averaged variance of the turbulence over one period, per component u, v, w
    /// (along X, Y, Z when `convection_heading_rad` = 0), (m/s)²: σ² times
    /// [`DrydenConfig::resolved_variance_fraction`]. None without turbulence.
    pub fn turbulence_variance(&self) -> Option<[f64; 3]> {
        self.turbulence.as_ref().map(|t| t.variance)
    }
}

// ---------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.80665;
    const TOTAL_MASS_KG: f64 = 1456.33e-6;
    const CBAR_M: f64 = 18.09e-3;
    const WINGBEAT_S: f64 = 1.0 / 29.46;

    fn weight() -> f64 {
        TOTAL_MASS_KG * G
    }

    fn pulse() -> ForcePulse {
        ForcePulse {
            start_s: 0.2,
            duration_s: WINGBEAT_S,
            force_body_n: Vector3::new(1.0, -2.0, 3.0),
            moment_body_nm: Vector3::new(0.5, 0.0, -0.25),
        }
    }

    fn field(cfg: DrydenConfig) -> WindField {
        WindField::new(&WindConfig {
            turbulence: Some(cfg),
            ..Default::default()
        })
        .unwrap()
    }

    fn config_field(r: CoreResult<()>) -> String {
        match r {
            Err(CoreError::Config { field, .. }) => field,
            other => panic!("expected a Config error, got {other:?}"),
        }
    }

    // ------------------------------------------------------------------ pulses

    #[test]
    fn pulse_is_zero_outside_window() {
        let p = pulse();
        for t in [-1.0, 0.0, 0.1, p.start_s, p.end_s(), p.end_s() + 1e-9, 5.0] {
            assert_eq!(p.shape(t), 0.0, "t = {t}");
            let (f, m) = p.force_moment(t);
            assert_eq!(f, Vector3::zeros());
            assert_eq!(m, Vector3::zeros());
        }
        assert_eq!(p.shape(f64::NAN), 0.0);
        let degenerate = ForcePulse {
            duration_s: 0.0,
            ..p
        };
        assert_eq!(degenerate.shape(p.start_s), 0.0);
        assert!(p.shape(p.start_s + 1e-4) > 0.0);
        assert!(p.shape(p.end_s() - 1e-4) > 0.0);
    }

    #[test]
    fn pulse_peaks_at_one_mid_window_and_is_symmetric() {
        let p = pulse();
        let mid = p.start_s + 0.5 * p.duration_s;
        assert!((p.shape(mid) - 1.0).abs() < 1e-15);
        let (f, m) = p.force_moment(mid);
        assert!((f - p.force_body_n).norm() < 1e-14);
        assert!((m - p.moment_body_nm).norm() < 1e-14);
        let mut max: f64 = 0.0;
        for i in 0..=1000 {
            let t = p.start_s + p.duration_s * i as f64 / 1000.0;
            let h = p.shape(t);
            assert!((0.0..=1.0).contains(&h));
            max = max.max(h);
            let mirror = p.start_s + p.end_s() - t;
            assert!((h - p.shape(mirror)).abs() < 1e-9);
        }
        assert!((max - 1.0).abs() < 1e-12);
        // Quarter points: Δ = 1/2 of the smooth step, h = 1/2.
        assert!((p.shape(p.start_s + 0.25 * p.duration_s) - 0.5).abs() < 1e-12);
        assert!((p.shape(p.start_s + 0.75 * p.duration_s) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn pulse_is_c1_at_the_joins() {
        let p = pulse();
        let d = p.duration_s;
        let eps = 1e-7 * d;
        // Maximum slope of the half-wingbeat smooth step: 1.5 / (d/2) = 3/d.
        let max_slope = 3.0 / d;
        for join in [p.start_s, p.start_s + 0.5 * d, p.end_s()] {
            let left = (p.shape(join) - p.shape(join - eps)) / eps;
            let right = (p.shape(join + eps) - p.shape(join)) / eps;
            assert!(left.abs() < 1e-5 * max_slope, "left slope {left} at {join}");
            assert!(
                right.abs() < 1e-5 * max_slope,
                "right slope {right} at {join}"
            );
            // and the value is continuous
            assert!((p.shape(join + eps) - p.shape(join - eps)).abs() < 1e-10);
        }
        let q = p.start_s + 0.25 * d;
        let slope = (p.shape(q + eps) - p.shape(q - eps)) / (2.0 * eps);
        assert!((slope - max_slope).abs() < 1e-5 * max_slope, "{slope}");
        let q = p.start_s + 0.75 * d;
        let slope = (p.shape(q + eps) - p.shape(q - eps)) / (2.0 * eps);
        assert!((slope + max_slope).abs() < 1e-5 * max_slope, "{slope}");
    }

    #[test]
    fn pulse_integral_is_half_the_duration() {
        let p = pulse();
        // Simpson over each half (the shape is a cubic there, so Simpson is exact).
        let n = 200;
        let h = p.duration_s / n as f64;
        let mut sum = 0.0;
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            sum += w * p.shape(p.start_s + i as f64 * h);
        }
        let integral = sum * h / 3.0;
        assert!(
            (integral - 0.5 * p.duration_s).abs() < 1e-12 * p.duration_s,
            "{integral}"
        );
        let (fi, mi) = p.impulse();
        assert!((fi - p.force_body_n * integral).norm() < 1e-12);
        assert!((mi - p.moment_body_nm * integral).norm() < 1e-12);
    }

    #[test]
    fn study_sets_match_the_table() {
        let expected: [(&str, [f64; 3], [f64; 3]); 6] = [
            ("longitudinal_1", [2.0, 0.0, 0.0], [0.0, 0.1, 0.0]),
            ("longitudinal_2", [2.0, 0.0, 0.0], [0.0, -0.1, 0.0]),
            ("longitudinal_3", [0.0, 0.0, 2.0], [0.0, 0.0, 0.0]),
            ("lateral_1", [0.0, 2.0, 0.0], [0.1, 0.0, 0.0]),
            ("lateral_2", [0.0, 2.0, 0.0], [-0.1, 0.0, 0.0]),
            ("lateral_3", [0.0, 0.0, 0.0], [0.1, 0.0, -0.1]),
        ];
        let w = weight();
        for (d, (name, f, m)) in StudyDisturbance::ALL.iter().zip(expected) {
            assert_eq!(d.name(), name);
            assert_eq!(d.to_string(), name);
            assert_eq!(StudyDisturbance::from_name(name).unwrap(), *d);
            assert_eq!(name.to_uppercase().parse::<StudyDisturbance>().unwrap(), *d);
            assert_eq!(d.nondimensional(), (f, m));
            assert_eq!(d.is_longitudinal(), name.starts_with("longitudinal"));
            let json = serde_json::to_string(d).unwrap();
            assert_eq!(json, format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<StudyDisturbance>(&json).unwrap(), *d);

            let p = d.pulse(0.5, WINGBEAT_S, w, CBAR_M);
            assert_eq!(p.start_s, 0.5);
            assert_eq!(p.duration_s, WINGBEAT_S);
            for i in 0..3 {
                assert!((p.force_body_n[i] - f[i] * w).abs() < 1e-18);
                assert!((p.moment_body_nm[i] - m[i] * w * CBAR_M).abs() < 1e-20);
            }
            let (fm, mm) = p.force_moment(0.5 + 0.5 * WINGBEAT_S);
            assert!((fm - p.force_body_n).norm() < 1e-18);
            assert!((mm - p.moment_body_nm).norm() < 1e-20);
        }
        assert_eq!(
            StudyDisturbance::Longitudinal1.components(),
            vec![("Fx", 2.0), ("My", 0.1)]
        );
        assert_eq!(
            StudyDisturbance::Lateral3.components(),
            vec![("Mx", 0.1), ("Mz", -0.1)]
        );
        match StudyDisturbance::from_name("longitudinal_4") {
            Err(CoreError::Config { field, reason }) => {
                assert_eq!(field, "disturbance");
                assert!(reason.contains("longitudinal_4"));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn study_pulse_magnitudes_give_the_expected_velocity_kicks() {
        // MODEL.md §6: a translational pulse should leave the body with roughly 0.25 m/s
        // (free body: impulse / mass; damping reduces it in flight).
        let p = StudyDisturbance::Longitudinal3.pulse(0.0, WINGBEAT_S, weight(), CBAR_M);
        let (fi, _) = p.impulse();
        let dv = fi.z / TOTAL_MASS_KG;
        assert!((dv - G * WINGBEAT_S).abs() < 1e-12, "{dv}");
        assert!((0.2..0.4).contains(&dv), "{dv}");
        // rotational: angular impulse 0.1 W c̄ T / 2
        let p = StudyDisturbance::Lateral3.pulse(0.0, WINGBEAT_S, weight(), CBAR_M);
        let (_, mi) = p.impulse();
        assert!((mi.x - 0.05 * weight() * CBAR_M * WINGBEAT_S).abs() < 1e-15);
    }

    #[test]
    fn force_pulse_serde_and_validation() {
        let p: ForcePulse =
            toml::from_str("start_s = 0.1\nduration_s = 0.03\nforce_body_n = [1.0, 2.0, 3.0]\n")
                .unwrap();
        assert_eq!(p.force_body_n, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(p.moment_body_nm, Vector3::zeros());
        let json = serde_json::to_value(p).unwrap();
        assert_eq!(json["force_body_n"], serde_json::json!([1.0, 2.0, 3.0]));
        assert!(
            toml::from_str::<ForcePulse>("start_s = 0.1\nduration_s = 0.03\nforce = 1\n").is_err()
        );
        p.validate("pulse").unwrap();
        let bad = ForcePulse {
            duration_s: -1.0,
            ..p
        };
        assert_eq!(config_field(bad.validate("pulse")), "pulse.duration_s");
        let bad = ForcePulse {
            moment_body_nm: Vector3::new(0.0, f64::NAN, 0.0),
            ..p
        };
        assert_eq!(config_field(bad.validate("pulse")), "pulse.moment_body_nm");
    }

    // ------------------------------------------------------------------ gusts, steady

    #[test]
    fn gust_peaks_mid_window_and_vanishes_at_edges() {
        let cfg = WindConfig {
            steady_mps: [0.5, 0.0, -0.1],
            gusts: vec![
                GustConfig {
                    start_s: 2.0,
                    duration_s: 0.4,
                    peak_mps: [0.0, 1.0, 0.0],
                },
                GustConfig {
                    start_s: 1.0,
                    duration_s: 0.5,
                    peak_mps: [0.3, 0.0, -0.6],
                },
            ],
            turbulence: None,
        };
        let w = WindField::new(&cfg).unwrap();
        assert!(!w.is_calm());
        let steady = Vector3::new(0.5, 0.0, -0.1);
        for t in [0.0, 0.99, 1.0, 1.5, 1.7, 2.0, 2.4, 3.0] {
            assert!((w.velocity(t) - steady).norm() < 1e-15, "t = {t}");
        }
        let v = w.velocity(1.25) - steady;
        assert!((v - Vector3::new(0.3, 0.0, -0.6)).norm() < 1e-15);
        let v = w.velocity(2.2) - steady;
        assert!((v - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
        // 1 − cos: a quarter of the way in, half the peak.
        let v = w.velocity(2.1) - steady;
        assert!((v.y - 0.5).abs() < 1e-12);
        // C¹ at the edges: the slope vanishes there.
        let eps = 1e-6;
        for edge in [1.0, 1.5, 2.0, 2.4] {
            let left = (w.velocity(edge) - w.velocity(edge - eps)) / eps;
            let right = (w.velocity(edge + eps) - w.velocity(edge)) / eps;
            assert!(left.norm() < 1e-4 && right.norm() < 1e-4, "{edge}");
            assert!(w.acceleration(edge).norm() < 1e-12);
        }
        // acceleration is the derivative
        let t = 1.1;
        let fd = (w.velocity(t + eps) - w.velocity(t - eps)) / (2.0 * eps);
        assert!((fd - w.acceleration(t)).norm() < 1e-6);
    }

    #[test]
    fn calm_detection() {
        let c = WindField::calm();
        assert!(c.is_calm());
        assert_eq!(c.velocity(1.0), Vector3::zeros());
        assert_eq!(c.acceleration(1.0), Vector3::zeros());
        assert!(WindField::new(&WindConfig::default()).unwrap().is_calm());
        let zero_gust = WindConfig {
            gusts: vec![GustConfig {
                start_s: 0.0,
                duration_s: 1.0,
                peak_mps: [0.0; 3],
            }],
            turbulence: Some(DrydenConfig {
                intensity_mps: [0.0; 3],
                ..Default::default()
            }),
            ..Default::default()
        };
        assert!(WindField::new(&zero_gust).unwrap().is_calm());
        let steady = WindConfig {
            steady_mps: [0.0, 0.0, 1e-3],
            ..Default::default()
        };
        let w = WindField::new(&steady).unwrap();
        assert!(!w.is_calm());
        assert_eq!(w.velocity(123.0), Vector3::new(0.0, 0.0, 1e-3));
        assert!(!field(DrydenConfig::default()).is_calm());
    }

    // ------------------------------------------------------------------ Dryden

    fn anisotropic() -> DrydenConfig {
        DrydenConfig {
            intensity_mps: [0.3, 0.2, 0.1],
            length_scale_m: [2.0, 1.0, 0.5],
            airspeed_mps: 2.0,
            seed: 7,
            ..Default::default()
        }
    }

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
                max_grid_err = max_grid_err.max((turb.cells[j].c[0][axis] - e).abs());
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
            assert!((turb.cells[5].c[1][axis] / dt - fd).abs() < 1e-6 * (1.0 + fd.abs()));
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
        let tw = twiddles(n);
        let dw = TAU / cfg.period_s;
        for axis in 0..3 {
            // forward DFT = conj(inverse DFT of conj)
            let mut buf: Vec<Complex<f64>> = (0..n)
                .map(|i| Complex::new(w.velocity(i as f64 * dt)[axis], 0.0))
                .collect();
            inverse_fft(&mut buf, &tw);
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
    fn evaluation_is_a_pure_function_of_time() {
        let w = field(DrydenConfig::default());
        let times: Vec<f64> = (0..500)
            .map(|i| (i as f64 * 0.7548776662466927).fract() * 300.0)
            .collect();
        let forward: Vec<_> = times.iter().map(|t| w.velocity(*t)).collect();
        let backward: Vec<_> = times.iter().rev().map(|t| w.velocity(*t)).collect();
        let other = w.clone();
        let rebuilt = field(DrydenConfig::default());
        for (i, t) in times.iter().enumerate() {
            let bits = |v: Vector3<f64>| v.map(|x| x.to_bits());
            assert_eq!(bits(forward[i]), bits(backward[times.len() - 1 - i]));
            assert_eq!(bits(forward[i]), bits(other.velocity(*t)));
            assert_eq!(bits(forward[i]), bits(rebuilt.velocity(*t)));
        }
        // periodic with the realisation period (up to rounding of t)
        let p = DrydenConfig::default().period_s;
        for t in [0.0, 1.234, 77.7] {
            assert!((w.velocity(t) - w.velocity(t + p)).amax() < 1e-9);
            assert!((w.velocity(t) - w.velocity(t + 7.0 * p)).amax() < 1e-9);
        }
        assert!((w.velocity(-0.5) - w.velocity(p - 0.5)).amax() < 1e-9);
    }

    #[test]
    fn validation_names_the_field() {
        let with = |t: DrydenConfig| WindConfig {
            turbulence: Some(t),
            ..Default::default()
        };
        let cases: Vec<(WindConfig, &str)> = vec![
            (
                with(DrydenConfig {
                    length_scale_m: [1.0, -1.0, 1.0],
                    ..Default::default()
                }),
                "wind.turbulence.length_scale_m",
            ),
            (
                with(DrydenConfig {
                    intensity_mps: [f64::NAN, 0.1, 0.1],
                    ..Default::default()
                }),
                "wind.turbulence.intensity_mps",
            ),
            (
                with(DrydenConfig {
                    intensity_mps: [0.1, -0.1, 0.1],
                    ..Default::default()
                }),
                "wind.turbulence.intensity_mps",
            ),
            (
                with(DrydenConfig {
                    airspeed_mps: 0.0,
                    ..Default::default()
                }),
                "wind.turbulence.airspeed_mps",
            ),
            (
                with(DrydenConfig {
                    convection_heading_rad: f64::NAN,
                    ..Default::default()
                }),
                "wind.turbulence.convection_heading_rad",
            ),
            (
                with(DrydenConfig {
                    period_s: f64::INFINITY,
                    ..Default::default()
                }),
                "wind.turbulence.period_s",
            ),
            (
                with(DrydenConfig {
                    period_s: 1e6,
                    ..Default::default()
                }),
                "wind.turbulence.period_s",
            ),
            (
                with(DrydenConfig {
                    max_frequency_hz: 0.001,
                    ..Default::default()
                }),
                "wind.turbulence.max_frequency_hz",
            ),
            (
                WindConfig {
                    steady_mps: [0.0, f64::INFINITY, 0.0],
                    ..Default::default()
                },
                "wind.steady_mps",
            ),
            (
                WindConfig {
                    gusts: vec![
                        GustConfig {
                            start_s: 0.0,
                            duration_s: 1.0,
                            peak_mps: [1.0, 0.0, 0.0],
                        },
                        GustConfig {
                            start_s: 0.0,
                            duration_s: 0.0,
                            peak_mps: [1.0, 0.0, 0.0],
                        },
                    ],
                    ..Default::default()
                },
                "wind.gusts[1].duration_s",
            ),
        ];
        for (cfg, field) in cases {
            assert_eq!(config_field(cfg.validate("wind")), field);
            match WindField::new(&cfg) {
                Err(CoreError::Config { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
        let bad = DrydenConfig {
            length_scale_m: [0.0, 1.0, 1.0],
            ..Default::default()
        };
        assert_eq!(config_field(bad.validate("")), "length_scale_m");
        WindConfig::default().validate("wind").unwrap();
    }

    #[test]
    fn toml_parsing_defaults_and_unknown_keys() {
        let cfg: WindConfig = toml::from_str(
            r#"
            steady_mps = [1.0, 0.0, 0.0]
            [[gusts]]
            start_s = 0.5
            duration_s = 0.2
            peak_mps = [0.0, 0.5, 0.0]
            [turbulence]
            seed = 42
            intensity_mps = [0.1, 0.1, 0.05]
            "#,
        )
        .unwrap();
        assert_eq!(cfg.steady_mps, [1.0, 0.0, 0.0]);
        assert_eq!(cfg.gusts.len(), 1);
        let t = cfg.turbulence.as_ref().unwrap();
        assert_eq!(t.seed, 42);
        assert_eq!(t.length_scale_m, DEFAULT_TURBULENCE_LENGTH_SCALE_M);
        assert_eq!(t.period_s, DEFAULT_TURBULENCE_PERIOD_S);
        assert!(!WindField::new(&cfg).unwrap().is_calm());
        assert_eq!(
            toml::from_str::<WindConfig>("").unwrap(),
            WindConfig::default()
        );

        for (doc, key) in [
            ("steady = [1.0, 0.0, 0.0]", "steady"),
            ("[turbulence]\nlength_scale = [1.0, 1.0, 1.0]", "length_scale"),
            (
                "[[gusts]]\nstart_s = 0.0\nduration_s = 1.0\npeak_mps = [0.0, 0.0, 0.0]\nwidth = 2.0",
                "width",
            ),
        ] {
            let err = toml::from_str::<WindConfig>(doc).unwrap_err().to_string();
            assert!(err.contains(&format!("unknown field `{key}`")), "{err}");
        }
        // a gust must give all its fields
        assert!(toml::from_str::<WindConfig>("[[gusts]]\nstart_s = 0.0").is_err());
        // round trip
        let s = toml::to_string(&cfg).unwrap();
        assert_eq!(toml::from_str::<WindConfig>(&s).unwrap(), cfg);
    }

    #[test]
    fn fft_matches_direct_dft() {
        for n in [2usize, 4, 8, 16, 32, 64, 128, 512] {
            let input: Vec<Complex<f64>> = (0..n)
                .map(|i| Complex::new((i as f64 * 0.3).sin(), (i as f64 * 0.11).cos()))
                .collect();
            let mut out = input.clone();
            inverse_fft(&mut out, &twiddles(n));
            for (j, o) in out.iter().enumerate() {
                let mut s = Complex::new(0.0, 0.0);
                for (k, x) in input.iter().enumerate() {
                    s += x * Complex::from_polar(1.0, TAU * ((j * k) % n) as f64 / n as f64);
                }
                assert!((s - o).norm() < 1e-10 * n as f64, "n = {n}, j = {j}");
            }
        }
        let tw = twiddles(1024);
        for (j, w) in tw.iter().enumerate() {
            let exact = Complex::from_polar(1.0, TAU * j as f64 / 1024.0);
            assert!((w - exact).norm() < 1e-15, "{j}");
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
