//! Kinematics configuration: the measured Fourier set, sinusoidal sets and the per-wing
//! law selection ([`KinematicsConfig`]).

use super::laws::{AngleLaw, FourierCoefficients, WingLaw};
use crate::conventions::DeviationSign;
use crate::error::{require_finite, require_in_range, require_positive, CoreError, CoreResult};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// Lowest wingbeat frequency a model may have, Hz.
pub const MIN_FREQUENCY_HZ: f64 = 0.1;
/// Highest wingbeat frequency a model may have, Hz (midges beat ~1 kHz).
pub const MAX_FREQUENCY_HZ: f64 = 1e4;

/// Willmott & Ellington's measured hover kinematics of *Manduca*, φ coefficients (rad,
/// their sign convention).
pub const MEASURED_PHI: [f64; 7] = [0.2830, 0.9238, -0.1211, 0.0104, -0.0465, 0.0388, 0.0262];
/// Measured feathering α coefficients (rad).
pub const MEASURED_ALPHA: [f64; 7] = [3.4789, -0.2616, -1.0284, 0.0089, -0.0044, -0.0162, -0.1341];
/// Measured deviation θ coefficients (rad).
pub const MEASURED_THETA: [f64; 7] = [-0.0677, 0.0247, 0.0432, 0.1082, 0.0100, 0.0078, -0.0125];
/// The study's hover trim of the measured set (its model, not ours): a0 of φ (rad).
pub const STUDY_TRIM_PHI_A0: f64 = 0.05964;
/// The study's hover trim of the measured set: a0 of α (rad).
pub const STUDY_TRIM_ALPHA_A0: f64 = 3.8918;

/// A Fourier-series kinematic set (the measured one by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FourierSetConfig {
    /// Stroke position φ coefficients (rad, in the source's sign convention).
    pub phi: FourierCoefficients,
    /// Feathering α coefficients (rad).
    pub alpha: FourierCoefficients,
    /// Deviation θ coefficients (rad, positive dorsal).
    pub theta: FourierCoefficients,
    /// Sign that maps the source's φ onto the code's (positive forward): −1 for
    /// Willmott & Ellington, whose φ decreases during the downstroke. Default −1.
    pub stroke_sign: f64,
}

impl Default for FourierSetConfig {
    fn default() -> Self {
        FourierSetConfig {
            phi: FourierCoefficients::from_array(MEASURED_PHI),
            alpha: FourierCoefficients::from_array(MEASURED_ALPHA),
            theta: FourierCoefficients::from_array(MEASURED_THETA),
            stroke_sign: -1.0,
        }
    }
}

impl FourierSetConfig {
    /// The measured set with the study's own hover trim (a0 of φ and α changed).
    pub fn study_trim() -> Self {
        let mut c = Self::default();
        c.phi.a0 = STUDY_TRIM_PHI_A0;
        c.alpha.a0 = STUDY_TRIM_ALPHA_A0;
        c
    }
}

/// The study's simplified sinusoidal set (single-DOF damping analysis):
/// φ = φ_amp sin ϕ, α = α_amp/tanh(C) tanh(C sin(ϕ + ψ_α)) + α0, θ = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SinusoidalSetConfig {
    /// Stroke amplitude φ_amp (half of peak-to-peak), degrees. Default 55.4.
    pub stroke_amplitude_deg: f64,
    /// Mean stroke position, degrees. Default 0.
    pub stroke_mean_deg: f64,
    /// Feathering amplitude α_amp, degrees. Default 45.
    pub feathering_amplitude_deg: f64,
    /// Feathering sharpness C_α (dimensionless). Default 4.5.
    pub feathering_sharpness: f64,
    /// Feathering phase ψ_α, rad. Default −π/2.
    pub feathering_phase_rad: f64,
    /// Mean feathering α0, degrees. Default 90.
    pub feathering_mean_deg: f64,
}

impl Default for SinusoidalSetConfig {
    fn default() -> Self {
        SinusoidalSetConfig {
            stroke_amplitude_deg: 55.4,
            stroke_mean_deg: 0.0,
            feathering_amplitude_deg: 45.0,
            feathering_sharpness: 4.5,
            feathering_phase_rad: -FRAC_PI_2,
            feathering_mean_deg: 90.0,
        }
    }
}

/// Which kinematic law a wing follows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WingLawConfig {
    /// A third-order Fourier set (default: Willmott & Ellington's measured hover).
    Fourier(FourierSetConfig),
    /// The study's simplified sinusoidal set.
    Sinusoidal(SinusoidalSetConfig),
}

impl Default for WingLawConfig {
    fn default() -> Self {
        WingLawConfig::Fourier(FourierSetConfig::default())
    }
}

impl WingLawConfig {
    /// The law in the code's sign convention.
    pub fn law(&self) -> WingLaw {
        self.law_with(DeviationSign::DorsalPositive)
    }

    /// The law in the code's sign convention, the set's deviation read with `deviation`
    /// ([`DeviationSign`]; the sinusoidal set has none).
    pub fn law_with(&self, deviation: DeviationSign) -> WingLaw {
        match self {
            WingLawConfig::Fourier(c) => WingLaw {
                stroke: c.phi.law(c.stroke_sign),
                deviation: c.theta.law(deviation.factor()),
                feathering: c.alpha.law(1.0),
            },
            WingLawConfig::Sinusoidal(c) => WingLaw {
                stroke: AngleLaw::Sine {
                    mean: c.stroke_mean_deg.to_radians(),
                    amplitude: c.stroke_amplitude_deg.to_radians(),
                    phase: 0.0,
                },
                deviation: AngleLaw::Constant(0.0),
                feathering: AngleLaw::SmoothedSquare {
                    mean: c.feathering_mean_deg.to_radians(),
                    amplitude: c.feathering_amplitude_deg.to_radians(),
                    sharpness: c.feathering_sharpness,
                    phase: c.feathering_phase_rad,
                },
            },
        }
    }

    /// Validates, naming fields below `prefix`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        match self {
            WingLawConfig::Fourier(c) => {
                c.phi.validate(&format!("{prefix}.phi"))?;
                c.alpha.validate(&format!("{prefix}.alpha"))?;
                c.theta.validate(&format!("{prefix}.theta"))?;
                if c.stroke_sign != 1.0 && c.stroke_sign != -1.0 {
                    return Err(CoreError::config(
                        format!("{prefix}.stroke_sign"),
                        format!("must be +1 or -1, got {}", c.stroke_sign),
                    ));
                }
                Ok(())
            }
            WingLawConfig::Sinusoidal(c) => {
                require_in_range(
                    &format!("{prefix}.stroke_amplitude_deg"),
                    c.stroke_amplitude_deg,
                    0.0,
                    90.0,
                )?;
                require_in_range(
                    &format!("{prefix}.stroke_mean_deg"),
                    c.stroke_mean_deg,
                    -90.0,
                    90.0,
                )?;
                require_in_range(
                    &format!("{prefix}.feathering_amplitude_deg"),
                    c.feathering_amplitude_deg,
                    0.0,
                    90.0,
                )?;
                require_positive(
                    &format!("{prefix}.feathering_sharpness"),
                    c.feathering_sharpness,
                )?;
                require_finite(
                    &format!("{prefix}.feathering_phase_rad"),
                    c.feathering_phase_rad,
                )?;
                require_in_range(
                    &format!("{prefix}.feathering_mean_deg"),
                    c.feathering_mean_deg,
                    0.0,
                    180.0,
                )
            }
        }
    }
}

/// Kinematics configuration: wingbeat frequency and the law of each wing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinematicsConfig {
    /// Wingbeat frequency f, Hz. Default 29.46 (the study's value).
    pub frequency_hz: f64,
    /// Law of both wings (mirror-symmetric kinematics). Default: measured set.
    pub law: WingLawConfig,
    /// Optional law of the right wing only, overriding `law`.
    pub right: Option<WingLawConfig>,
    /// Optional law of the left wing only, overriding `law`.
    pub left: Option<WingLawConfig>,
    /// Which way the kinematic sets' deviation θ is positive: `dorsal_positive` (as
    /// Willmott & Ellington publish it, the code's convention) [default] or
    /// `ventral_positive` (what the study's eq 13, `V_vert = y θ̇ + w_sp + …`, implies:
    /// the published θ is negated). See [`DeviationSign`].
    pub deviation_sign: DeviationSign,
}

impl Default for KinematicsConfig {
    fn default() -> Self {
        KinematicsConfig {
            frequency_hz: 29.46,
            law: WingLawConfig::default(),
            right: None,
            left: None,
            deviation_sign: DeviationSign::DorsalPositive,
        }
    }
}

impl KinematicsConfig {
    /// The study's sinusoidal set at its frequency.
    pub fn sinusoidal() -> Self {
        KinematicsConfig {
            law: WingLawConfig::Sinusoidal(SinusoidalSetConfig::default()),
            ..Self::default()
        }
    }

    /// The measured set with the study's trim (a labelled preset; our own trim comes from
    /// the trim solver).
    pub fn measured_study_trim() -> Self {
        KinematicsConfig {
            law: WingLawConfig::Fourier(FourierSetConfig::study_trim()),
            ..Self::default()
        }
    }

    /// Validates, naming fields below `prefix`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        // 0.1 Hz to 10 kHz spans every flapping flier; beyond, the RK4 step of
        // 1/(f × steps) is no longer a time step (5e-324 Hz gave an infinite one)
        require_in_range(
            &format!("{prefix}.frequency_hz"),
            self.frequency_hz,
            MIN_FREQUENCY_HZ,
            MAX_FREQUENCY_HZ,
        )?;
        self.law.validate(&format!("{prefix}.law"))?;
        if let Some(r) = &self.right {
            r.validate(&format!("{prefix}.right"))?;
        }
        if let Some(l) = &self.left {
            l.validate(&format!("{prefix}.left"))?;
        }
        Ok(())
    }

    /// Laws of `[right, left]`.
    pub fn wing_laws(&self) -> [WingLaw; 2] {
        [
            self.right
                .as_ref()
                .unwrap_or(&self.law)
                .law_with(self.deviation_sign),
            self.left
                .as_ref()
                .unwrap_or(&self.law)
                .law_with(self.deviation_sign),
        ]
    }
}
