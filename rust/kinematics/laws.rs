//! Angle laws of one wing as functions of the wingbeat phase: Fourier series and
//! sinusoids ([`AngleLaw`]), with their analytic phase derivatives; and the quintic smooth
//! step with which the wing and abdomen schedules blend from one law to the next.

use crate::error::{require_finite, CoreResult};
use crate::lanes::Lane;
use serde::{Deserialize, Serialize};

/// Value, first and second derivative of one angle with respect to the wingbeat phase.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseSample<T = f64> {
    /// Angle, rad.
    pub value: T,
    /// d(angle)/d(phase), rad/rad.
    pub d1: T,
    /// d²(angle)/d(phase)², rad/rad².
    pub d2: T,
}

/// One wing angle as a periodic function of the wingbeat phase ϕ (rad; ϕ = 0 at t = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AngleLaw {
    /// Third-order Fourier series `a0/2 + Σ_k a_k cos kϕ + b_k sin kϕ` (rad).
    Fourier { a0: f64, a: [f64; 3], b: [f64; 3] },
    /// `mean + amplitude · sin(ϕ + phase)` (rad).
    Sine {
        mean: f64,
        amplitude: f64,
        phase: f64,
    },
    /// `mean + amplitude/tanh(C) · tanh(C sin(ϕ + phase))`: a sine squared off by the
    /// sharpness C (rad), the study's feathering law.
    SmoothedSquare {
        mean: f64,
        amplitude: f64,
        sharpness: f64,
        phase: f64,
    },
    /// A constant angle (rad).
    Constant(f64),
}

impl AngleLaw {
    /// Cycle-mean of the law (rad) — the point about which amplitude scaling acts.
    pub fn mean(&self) -> f64 {
        match *self {
            AngleLaw::Fourier { a0, .. } => 0.5 * a0,
            AngleLaw::Sine { mean, .. } | AngleLaw::SmoothedSquare { mean, .. } => mean,
            AngleLaw::Constant(v) => v,
        }
    }

    /// Evaluates the law given the harmonics `sc[k] = (sin (k+1)ϕ, cos (k+1)ϕ)`, k = 0..2
    /// (lane by lane for a [`Lane`] type).
    #[inline(always)]
    pub fn sample<T: Lane>(&self, sc: &[(T, T); 3]) -> PhaseSample<T> {
        let c = T::splat;
        match *self {
            AngleLaw::Fourier { a0, a, b } => {
                let mut s = PhaseSample {
                    value: c(0.5 * a0),
                    d1: T::zero(),
                    d2: T::zero(),
                };
                for k in 0..3 {
                    let n = (k + 1) as f64;
                    let (sn, cn) = sc[k];
                    let h = c(a[k]) * cn + c(b[k]) * sn;
                    s.value += h;
                    s.d1 += c(n) * (c(b[k]) * cn - c(a[k]) * sn);
                    s.d2 -= c(n * n) * h;
                }
                s
            }
            // (these two call libm; kept out of line so the Fourier path stays small)
            AngleLaw::Sine { .. } | AngleLaw::SmoothedSquare { .. } => self.sample_sine(sc[0]),
            AngleLaw::Constant(v) => PhaseSample {
                value: c(v),
                d1: T::zero(),
                d2: T::zero(),
            },
        }
    }
}

impl AngleLaw {
    /// [`AngleLaw::sample`] of the `Sine` and `SmoothedSquare` laws, given `(sin ϕ, cos ϕ)`.
    #[inline(never)]
    fn sample_sine<T: Lane>(&self, (s1, c1): (T, T)) -> PhaseSample<T> {
        let c = T::splat;
        match *self {
            AngleLaw::Sine {
                mean,
                amplitude,
                phase,
            } => {
                let (sp, cp) = phase.sin_cos();
                let sv = s1 * c(cp) + c1 * c(sp);
                let cv = c1 * c(cp) - s1 * c(sp);
                PhaseSample {
                    value: c(mean) + c(amplitude) * sv,
                    d1: c(amplitude) * cv,
                    d2: c(-amplitude) * sv,
                }
            }
            AngleLaw::SmoothedSquare {
                mean,
                amplitude,
                sharpness,
                phase,
            } => {
                let (sp, cp) = phase.sin_cos();
                let sv = s1 * c(cp) + c1 * c(sp);
                let cv = c1 * c(cp) - s1 * c(sp);
                let th = (c(sharpness) * sv).map(f64::tanh);
                let k = amplitude / sharpness.tanh();
                let sech2 = T::one() - th * th;
                PhaseSample {
                    value: c(mean) + c(k) * th,
                    d1: c(k * sharpness) * sech2 * cv,
                    d2: c(k * sharpness) * sech2 * (c(-2.0 * sharpness) * th * cv * cv - sv),
                }
            }
            _ => unreachable!("only the sine laws"),
        }
    }
}

/// The three angle laws of one wing, in the code's sign convention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingLaw {
    /// Stroke position φ.
    pub stroke: AngleLaw,
    /// Deviation θ.
    pub deviation: AngleLaw,
    /// Feathering α.
    pub feathering: AngleLaw,
}

/// Seven coefficients `[a0, a1, b1, a2, b2, a3, b3]` (rad) of a third-order Fourier series
/// `a0/2 + Σ a_k cos(2πkft) + b_k sin(2πkft)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FourierCoefficients {
    pub a0: f64,
    pub a1: f64,
    pub b1: f64,
    pub a2: f64,
    pub b2: f64,
    pub a3: f64,
    pub b3: f64,
}

impl FourierCoefficients {
    /// From the table order `[a0, a1, b1, a2, b2, a3, b3]`.
    pub const fn from_array(c: [f64; 7]) -> Self {
        FourierCoefficients {
            a0: c[0],
            a1: c[1],
            b1: c[2],
            a2: c[3],
            b2: c[4],
            a3: c[5],
            b3: c[6],
        }
    }

    pub(super) fn law(&self, sign: f64) -> AngleLaw {
        AngleLaw::Fourier {
            a0: sign * self.a0,
            a: [sign * self.a1, sign * self.a2, sign * self.a3],
            b: [sign * self.b1, sign * self.b2, sign * self.b3],
        }
    }

    pub(super) fn validate(&self, prefix: &str) -> CoreResult<()> {
        for (name, v) in [
            ("a0", self.a0),
            ("a1", self.a1),
            ("b1", self.b1),
            ("a2", self.a2),
            ("b2", self.b2),
            ("a3", self.a3),
            ("b3", self.b3),
        ] {
            require_finite(&format!("{prefix}.{name}"), v)?;
        }
        Ok(())
    }
}

/// Quintic smooth step (C²): value, and derivatives with respect to Δ, and its integral
/// from 0 (for the phase of a blended frequency).
#[inline]
pub(super) fn smooth_step5(d: f64) -> (f64, f64, f64, f64) {
    let d2 = d * d;
    let d3 = d2 * d;
    let h = d3 * (10.0 - 15.0 * d + 6.0 * d2);
    let h1 = 30.0 * d2 * (1.0 - d) * (1.0 - d);
    let h2 = 60.0 * d * (1.0 - d) * (1.0 - 2.0 * d);
    let g = d2 * d2 * (2.5 - 3.0 * d + d2);
    (h, h1, h2, g)
}
