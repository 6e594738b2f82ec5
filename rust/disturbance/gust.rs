//! Discrete "1 − cosine" gusts, inertial frame (X, Y horizontal, Z down), m/s: the
//! configured [`GustConfig`] and the prepared [`Gust`] that the wind field sums.

use std::f64::consts::TAU;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{check_finite3, join};
use crate::error::{require_finite, require_positive, CoreResult};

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

impl GustConfig {
    /// Checks that the start and peak are finite and the duration positive; errors name
    /// `"{prefix}.start_s"`, `"{prefix}.duration_s"` or `"{prefix}.peak_mps"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        require_finite(&join(prefix, "start_s"), self.start_s)?;
        require_positive(&join(prefix, "duration_s"), self.duration_s)?;
        check_finite3(&join(prefix, "peak_mps"), &self.peak_mps)
    }

    /// Whether the gust has a non-zero peak (zero gusts are dropped by the wind field).
    pub fn is_nonzero(&self) -> bool {
        self.peak_mps.iter().any(|p| *p != 0.0)
    }
}

/// A gust prepared for evaluation (48 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gust {
    /// Start time, s.
    pub(crate) start: f64,
    /// End time, s.
    pub(crate) end: f64,
    /// 2π / duration, rad/s.
    pub(crate) omega: f64,
    /// peak / 2, m/s.
    pub(crate) half_peak: Vector3<f64>,
}

impl Gust {
    /// The prepared form of `g`.
    pub fn new(g: &GustConfig) -> Gust {
        Gust {
            start: g.start_s,
            end: g.start_s + g.duration_s,
            omega: TAU / g.duration_s,
            half_peak: Vector3::from(g.peak_mps) * 0.5,
        }
    }

    /// Start time, s.
    pub fn start_s(&self) -> f64 {
        self.start
    }

    /// End time, s.
    pub fn end_s(&self) -> f64 {
        self.end
    }

    /// Peak velocity, inertial frame, m/s.
    pub fn peak_mps(&self) -> Vector3<f64> {
        self.half_peak * 2.0
    }
}

/// Sorts gusts by start time (stable), as [`add_velocity`] expects.
pub(crate) fn sort_by_start(gusts: &mut [Gust]) {
    gusts.sort_by(|a, b| a.start.total_cmp(&b.start));
}

/// Adds the velocity (m/s) of the gusts acting at `t` (s) to `v`; `gusts` sorted by start.
#[inline]
pub(crate) fn add_velocity(gusts: &[Gust], t: f64, v: &mut Vector3<f64>) {
    for g in gusts {
        if t < g.start {
            break;
        }
        if t <= g.end {
            *v += g.half_peak * (1.0 - (g.omega * (t - g.start)).cos());
        }
    }
}

/// Adds the time derivative (m/s²) of [`add_velocity`]'s sum at `t` (s) to `a`.
#[inline]
pub(crate) fn add_acceleration(gusts: &[Gust], t: f64, a: &mut Vector3<f64>) {
    for g in gusts {
        if t < g.start {
            break;
        }
        if t <= g.end {
            *a += g.half_peak * (g.omega * (g.omega * (t - g.start)).sin());
        }
    }
}
