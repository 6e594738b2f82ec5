//! Prescribed abdomen motion: the pitch and yaw of the abdomen relative
//! to the thorax (joint frame and signs in [`crate::morphology::AbdomenGeometry`]) as
//! functions of time, blended between held targets with the same quintic smooth step as
//! the wing parameters (angle, rate and acceleration continuous).
//!
//! The action model holds a mean angle per control step; there is no oscillation at the
//! wingbeat frequency (our choice). The abdomen of *Manduca* moves as a steering reflex to
//! visual motion — Dyhr et al. (2013, J. Exp. Biol. 216:1523) measured it in tethered moths
//! as a 41 ms delay with a high-pass response from about 0.5 Hz — not as a motion locked to
//! the wingbeat, and a held angle blended in over part of the control period is what an
//! action of the env means for the wing parameters too.

use super::laws::smooth_step5;
use crate::error::{CoreError, CoreResult};
use crate::lanes::{F64x4, Lane, LaneMask};
use serde::{Deserialize, Serialize};

/// Largest abdomen pitch or yaw a target may ask for, degrees (the abdomen would fold onto
/// the thorax or the wings beyond it).
pub const MAX_ABDOMEN_ANGLE_DEG: f64 = 60.0;

/// Abdomen angles relative to the thorax at one instant: `[pitch, yaw]` in rad, their rates
/// in rad/s and accelerations in rad/s².
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AbdomenAngles<T = f64> {
    /// `[θ_a, ψ_a]`, rad.
    pub angle: [T; 2],
    /// `[θ̇_a, ψ̇_a]`, rad/s.
    pub rate: [T; 2],
    /// `[θ̈_a, ψ̈_a]`, rad/s².
    pub accel: [T; 2],
}

impl<T: Lane> AbdomenAngles<T> {
    /// The abdomen at rest in its table position (every angle, rate and acceleration 0).
    #[inline(always)]
    pub fn rest() -> Self {
        AbdomenAngles {
            angle: [T::zero(); 2],
            rate: [T::zero(); 2],
            accel: [T::zero(); 2],
        }
    }

    /// Per lane: at rest (every angle, rate and acceleration `== 0.0`).
    #[inline(always)]
    pub fn at_rest_lanes(&self) -> T::Mask {
        let z = T::zero();
        let mut m = T::Mask::splat(true);
        for i in 0..2 {
            m = m & self.angle[i].eq_lane(z) & self.rate[i].eq_lane(z) & self.accel[i].eq_lane(z);
        }
        m
    }
}

impl AbdomenAngles<F64x4> {
    /// Four angle sets side by side (lane `l` = `a[l]`).
    #[inline(always)]
    pub fn gather(a: &[AbdomenAngles; 4]) -> Self {
        let g = |f: &dyn Fn(&AbdomenAngles) -> [f64; 2]| {
            [0, 1].map(|i| F64x4(crate::lanes::lanes4(|l| f(&a[l])[i])))
        };
        AbdomenAngles {
            angle: g(&|x| x.angle),
            rate: g(&|x| x.rate),
            accel: g(&|x| x.accel),
        }
    }
}

/// A held abdomen attitude relative to the thorax.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AbdomenTarget {
    /// Pitch θ_a, rad (positive: tip ventral). Default 0.
    pub pitch_rad: f64,
    /// Yaw ψ_a, rad (positive: tip to the left). Default 0.
    pub yaw_rad: f64,
}

impl AbdomenTarget {
    /// Checks both angles are finite and within ±[`MAX_ABDOMEN_ANGLE_DEG`]; the error is an
    /// [`CoreError::InvalidAction`] naming `abdomen.pitch_rad` or `abdomen.yaw_rad`.
    pub fn validate(&self) -> CoreResult<()> {
        let max = MAX_ABDOMEN_ANGLE_DEG.to_radians();
        for (name, v) in [
            ("abdomen.pitch_rad", self.pitch_rad),
            ("abdomen.yaw_rad", self.yaw_rad),
        ] {
            if !(v.is_finite() && v.abs() <= max) {
                return Err(CoreError::InvalidAction {
                    field: name.into(),
                    reason: format!(
                        "must be finite and within ±{MAX_ABDOMEN_ANGLE_DEG}° ({max:.4} rad), \
                         got {v}"
                    ),
                });
            }
        }
        Ok(())
    }

    fn to_array(self) -> [f64; 2] {
        [self.pitch_rad, self.yaw_rad]
    }
}

/// The abdomen's schedule: a quintic blend from `from` to `to` over
/// `[start_s, start_s + duration_s]`, constant outside it. Plain data (cloning checkpoints).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AbdomenBlend {
    from: [f64; 2],
    to: [f64; 2],
    start_s: f64,
    duration_s: f64,
}

impl AbdomenBlend {
    /// Number of values of [`AbdomenBlend::values`].
    pub const VALUES: usize = 6;

    /// The latest target.
    pub fn target(&self) -> AbdomenTarget {
        AbdomenTarget {
            pitch_rad: self.to[0],
            yaw_rad: self.to[1],
        }
    }

    /// The blend as plain numbers: from (2), to (2), start and duration (s).
    pub fn values(&self) -> [f64; Self::VALUES] {
        [
            self.from[0],
            self.from[1],
            self.to[0],
            self.to[1],
            self.start_s,
            self.duration_s,
        ]
    }

    /// Restores [`AbdomenBlend::values`].
    pub fn set_values(&mut self, v: &[f64; Self::VALUES]) {
        self.from = [v[0], v[1]];
        self.to = [v[2], v[3]];
        self.start_s = v[4];
        self.duration_s = v[5];
    }

    /// Whether the abdomen is at rest at every time (never moved).
    pub fn is_rest(&self) -> bool {
        self.from == [0.0; 2] && self.to == [0.0; 2]
    }

    /// Starts blending from the angles in force at `t` to `target` over `duration_s`
    /// (finite, ≥ 0; 0 switches at once).
    pub fn blend_to(&mut self, target: AbdomenTarget, t: f64, duration_s: f64) -> CoreResult<()> {
        target.validate()?;
        if !(duration_s >= 0.0 && duration_s.is_finite()) {
            return Err(CoreError::InvalidAction {
                field: "blend_duration_s".into(),
                reason: format!("must be finite and >= 0, got {duration_s}"),
            });
        }
        self.from = self.evaluate(t).angle;
        self.to = target.to_array();
        self.start_s = t;
        self.duration_s = duration_s;
        Ok(())
    }

    /// Angles, rates and accelerations at `t`.
    #[inline]
    pub fn evaluate(&self, t: f64) -> AbdomenAngles {
        let dt = t - self.start_s;
        let tau = self.duration_s;
        if dt <= 0.0 || tau <= 0.0 || dt >= tau {
            let a = if dt <= 0.0 && tau > 0.0 {
                self.from
            } else {
                self.to
            };
            return AbdomenAngles {
                angle: a,
                rate: [0.0; 2],
                accel: [0.0; 2],
            };
        }
        let (h, h1, h2, _) = smooth_step5(dt / tau);
        let (k1, k2) = (h1 / tau, h2 / (tau * tau));
        let d = [self.to[0] - self.from[0], self.to[1] - self.from[1]];
        AbdomenAngles {
            angle: [self.from[0] + d[0] * h, self.from[1] + d[1] * h],
            rate: [d[0] * k1, d[1] * k1],
            accel: [d[0] * k2, d[1] * k2],
        }
    }
}
