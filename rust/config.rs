//! The one model configuration: every physical parameter of the simulator, with the
//! study's values as the default, loadable from TOML (unknown keys are errors) and
//! validated with errors that name the bad field by its dotted path.

use crate::aero::AeroConfig;
use crate::disturbance::WindConfig;
use crate::error::{require_positive, CoreError, CoreResult};
use crate::kinematics::KinematicsConfig;
use crate::morphology::{AbdomenConfig, BodyConfig, WingConfig};
use serde::{Deserialize, Serialize};

/// Gravity and which force models are on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Gravitational acceleration g, m/s². Default 9.80665.
    pub gravity_mps2: f64,
    /// Apply gravity. Default true.
    pub gravity: bool,
    /// Apply aerodynamic forces. Default true.
    pub aerodynamics: bool,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            gravity_mps2: 9.80665,
            gravity: true,
            aerodynamics: true,
        }
    }
}

/// Where the fixed RK4 steps of a wingbeat fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StepGrid {
    /// Equal steps T/n (the analyses' grid, and the environments' before the reversal
    /// grid; default steps per wingbeat 40).
    #[default]
    Uniform,
    /// Steps clustered at the two stroke reversals of each wingbeat: at the nominal
    /// frequency t(s) = T (s − a sin(4π(s − s_r)) / (4π)) at uniform s, a =
    /// [`REVERSAL_CLUSTERING`], s_r the phase where the right wing's stroke rate turns from
    /// negative to positive. Steps are (1 − a) of the mean T/n at the reversals and (1 + a)
    /// of it mid-stroke; every half-stroke holds n/2 steps and lasts exactly T/2 (of the
    /// nominal period). The grid is laid out in the wingbeat's phase, so when the actions
    /// change the frequency the steps cluster at every reversal the wings reach
    /// ([`crate::integrate::ReversalGrid`]). Default 36 steps per wingbeat (the
    /// work-precision study in BENCHMARKS.md).
    Reversal,
}

/// The environments' step grid when their configuration names none: `reversal` (36 steps).
/// It needs 0.9× the derivative evaluations of the uniform 40-step grid (`uniform`, the
/// analyses' grid and the environments' before), with a smaller error after four wingbeats
/// in each of the 40 robustness cases it was chosen on (BENCHMARKS.md, "Work-precision").
pub const ENVIRONMENT_GRID: StepGrid = StepGrid::Reversal;

/// Amplitude a of the reversal grid's warp ([`StepGrid::Reversal`]): the shortest step is
/// (1 − a) of the mean, the longest (1 + a). 0.57: the best of 0.45–0.8 at 36 steps in the
/// robustness study (BENCHMARKS.md).
pub const REVERSAL_CLUSTERING: f64 = 0.57;

impl StepGrid {
    /// The configuration name (`uniform`, `reversal`).
    pub fn name(self) -> &'static str {
        match self {
            StepGrid::Uniform => "uniform",
            StepGrid::Reversal => "reversal",
        }
    }

    /// Steps per wingbeat when the configuration does not give them: 40 on the uniform grid
    /// (the convergence study), 36 on the reversal grid (the cheapest count of the
    /// robustness study whose error after four wingbeats is within the uniform 40-step
    /// grid's in each of its 40 cases, BENCHMARKS.md).
    pub fn default_steps_per_wingbeat(self) -> u32 {
        match self {
            StepGrid::Uniform => 40,
            StepGrid::Reversal => 36,
        }
    }
}

/// Time integration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "IntegrationDocument")]
pub struct IntegrationConfig {
    /// Where the steps fall. Default `uniform` (the analyses' integrator; the
    /// environments' default is [`ENVIRONMENT_GRID`]).
    pub grid: StepGrid,
    /// Fixed RK4 steps per wingbeat at the configured frequency (even, so a half-stroke
    /// holds whole steps). Default: the grid's ([`StepGrid::default_steps_per_wingbeat`]:
    /// 40 uniform, from the convergence study in BENCHMARKS.md; 36 reversal).
    pub steps_per_wingbeat: u32,
}

/// [`IntegrationConfig`] as written: the steps per wingbeat default to the grid's.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct IntegrationDocument {
    #[serde(default)]
    grid: StepGrid,
    #[serde(default)]
    steps_per_wingbeat: Option<u32>,
}

impl From<IntegrationDocument> for IntegrationConfig {
    fn from(d: IntegrationDocument) -> Self {
        IntegrationConfig {
            grid: d.grid,
            steps_per_wingbeat: d
                .steps_per_wingbeat
                .unwrap_or_else(|| d.grid.default_steps_per_wingbeat()),
        }
    }
}

impl Default for IntegrationConfig {
    fn default() -> Self {
        IntegrationConfig::on(StepGrid::Uniform)
    }
}

impl IntegrationConfig {
    /// `grid` at its default steps per wingbeat.
    pub fn on(grid: StepGrid) -> Self {
        IntegrationConfig {
            grid,
            steps_per_wingbeat: grid.default_steps_per_wingbeat(),
        }
    }

    /// The environments' integrator when their document names no grid:
    /// [`ENVIRONMENT_GRID`] at its default steps per wingbeat.
    pub fn environment_default() -> Self {
        IntegrationConfig::on(ENVIRONMENT_GRID)
    }
}

/// Reference values of the nondimensional units (table N).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UnitsConfig {
    /// Peak-to-peak stroke amplitude Φ that defines U = 2Φ f r2, degrees. Default 110.8.
    pub stroke_amplitude_deg: f64,
    /// Wingbeat frequency f that defines U = 2Φ f r2 (and so U/c̄), Hz. Default: none, the
    /// kinematics' frequency. The hover trim sets it to the untrimmed frequency, so a
    /// trimmed model keeps the units of table N. (The time unit T is always the actual
    /// wingbeat period.)
    pub frequency_hz: Option<f64>,
}

impl Default for UnitsConfig {
    fn default() -> Self {
        UnitsConfig {
            stroke_amplitude_deg: 110.8,
            frequency_hz: None,
        }
    }
}

/// Every parameter of the model. `ModelConfig::default()` is the study's hawkmoth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Body segments, body and stroke-plane angles, hinge position.
    pub body: BodyConfig,
    /// Wing planform, mass and blade-element strips.
    pub wing: WingConfig,
    /// Wing kinematics.
    pub kinematics: KinematicsConfig,
    /// Aerodynamic model.
    pub aero: AeroConfig,
    /// Gravity and force-model switches.
    pub physics: PhysicsConfig,
    /// Integrator settings.
    pub integration: IntegrationConfig,
    /// Wind (steady, gusts, turbulence) entering the strip inflow.
    pub wind: WindConfig,
    /// Reference values of the nondimensional units.
    pub units: UnitsConfig,
    /// The thorax–abdomen joint (the abdomen moves only when an action
    /// or [`crate::sim::Simulator::blend_abdomen`] moves it). Omitted from the TOML when
    /// default.
    #[serde(skip_serializing_if = "AbdomenConfig::is_default")]
    pub abdomen: AbdomenConfig,
}

impl ModelConfig {
    /// Parses a TOML document (missing keys take their defaults; unknown keys are errors)
    /// and validates it.
    pub fn from_toml_str(text: &str) -> CoreResult<Self> {
        let de = toml::Deserializer::parse(text).map_err(|e| CoreError::Parse(e.to_string()))?;
        let cfg: ModelConfig =
            serde_path_to_error::deserialize(de).map_err(CoreError::from_path_error)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration as a TOML document.
    pub fn to_toml_string(&self) -> CoreResult<String> {
        toml::to_string(self).map_err(|e| CoreError::Parse(e.to_string()))
    }

    /// Checks every field; the error names the first bad one by its dotted path.
    pub fn validate(&self) -> CoreResult<()> {
        self.body.validate("body")?;
        self.wing.validate("wing")?;
        self.kinematics.validate("kinematics")?;
        if let Some(f) = self.units.frequency_hz {
            require_positive("units.frequency_hz", f)?;
        }
        self.aero.validate("aero")?;
        require_positive("physics.gravity_mps2", self.physics.gravity_mps2)?;
        let n = self.integration.steps_per_wingbeat;
        if n < 4 || !n.is_multiple_of(2) || n > 100_000 {
            return Err(CoreError::config(
                "integration.steps_per_wingbeat",
                format!("must be an even number in [4, 100000], got {n}"),
            ));
        }
        self.wind.validate("wind")?;
        self.abdomen.validate("abdomen")?;
        require_positive(
            "units.stroke_amplitude_deg",
            self.units.stroke_amplitude_deg,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_toml() {
        let cfg = ModelConfig::default();
        cfg.validate().unwrap();
        let text = cfg.to_toml_string().unwrap();
        let back = ModelConfig::from_toml_str(&text).unwrap();
        assert_eq!(cfg, back);
    }

    #[test]
    fn partial_toml_takes_defaults() {
        let cfg = ModelConfig::from_toml_str("[kinematics]\nfrequency_hz = 26.0\n").unwrap();
        assert_eq!(cfg.kinematics.frequency_hz, 26.0);
        assert_eq!(cfg.body, BodyConfig::default());
    }

    fn field_of(err: CoreError) -> String {
        match err {
            CoreError::Config { field, .. } => field,
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn validation_names_the_bad_field() {
        let e = ModelConfig::from_toml_str("[body.head]\nmass_mg = -3.0\n").unwrap_err();
        assert_eq!(field_of(e), "body.head.mass_mg");
        let e = ModelConfig::from_toml_str("[kinematics]\nfrequency_hz = 0.0\n").unwrap_err();
        assert_eq!(field_of(e), "kinematics.frequency_hz");
        let e = ModelConfig::from_toml_str("[integration]\nsteps_per_wingbeat = 33\n").unwrap_err();
        assert_eq!(field_of(e), "integration.steps_per_wingbeat");
        let e = ModelConfig::from_toml_str("[aero]\nair_density_kgm3 = nan\n").unwrap_err();
        assert_eq!(field_of(e), "aero.air_density_kgm3");
        let e = ModelConfig::from_toml_str("[wing]\nspan_mm = -inf\n").unwrap_err();
        assert_eq!(field_of(e), "wing.span_mm");
    }

    /// The study's conventions ([`crate::conventions`]) are named options: they parse from their
    /// snake-case words, round-trip, default to the project's reading, and a bad word or
    /// value names its field.
    #[test]
    fn convention_options_parse_and_name_their_field() {
        use crate::conventions::{
            DeviationSign, HingePlacement, RotationalRate, WingMassDistribution,
        };
        let d = ModelConfig::default();
        assert_eq!(d.kinematics.deviation_sign, DeviationSign::DorsalPositive);
        assert_eq!(d.aero.rotational_rate, RotationalRate::WingSpin);
        assert_eq!(d.body.hinge_placement, HingePlacement::LongAxis);
        assert_eq!(d.wing.mass_distribution, WingMassDistribution::UniformPlate);
        let text = "[kinematics]\ndeviation_sign = \"ventral_positive\"\n\
                    [aero]\nrotational_rate = \"effective_angle\"\n\
                    [body]\nhinge_placement = \"dorsal_pivot\"\nhinge_dorsal_offset_mm = 5.46\n\
                    [wing]\nmass_distribution = \"root_tapered\"\nmass_taper_exponent = 0.5\n";
        let cfg = ModelConfig::from_toml_str(text).unwrap();
        assert_eq!(
            cfg.kinematics.deviation_sign,
            DeviationSign::VentralPositive
        );
        assert_eq!(cfg.aero.rotational_rate, RotationalRate::EffectiveAngle);
        assert_eq!(cfg.body.hinge_placement, HingePlacement::DorsalPivot);
        assert_eq!(
            cfg.wing.mass_distribution,
            WingMassDistribution::RootTapered
        );
        let back = ModelConfig::from_toml_str(&cfg.to_toml_string().unwrap()).unwrap();
        assert_eq!(cfg, back);
        for (doc, field) in [
            (
                "[kinematics]\ndeviation_sign = \"up\"\n",
                "kinematics.deviation_sign",
            ),
            (
                "[aero]\nrotational_rate = \"alpha_dot\"\n",
                "aero.rotational_rate",
            ),
            (
                "[body]\nhinge_placement = \"thorax\"\n",
                "body.hinge_placement",
            ),
            (
                "[wing]\nmass_distribution = \"veins\"\n",
                "wing.mass_distribution",
            ),
            (
                "[wing]\nmass_taper_exponent = -1.0\n",
                "wing.mass_taper_exponent",
            ),
            (
                "[body]\nhinge_placement = \"dorsal_pivot\"\nhinge_dorsal_offset_mm = 12.0\n",
                "body.hinge_dorsal_offset_mm",
            ),
        ] {
            assert_eq!(
                field_of(ModelConfig::from_toml_str(doc).unwrap_err()),
                field,
                "{doc}"
            );
        }
    }

    #[test]
    fn unknown_keys_are_rejected_with_their_name() {
        let e = ModelConfig::from_toml_str("[wing]\nspan_cm = 4.8\n").unwrap_err();
        match e {
            CoreError::Config { field, reason } => {
                assert_eq!(field, "wing.span_cm");
                assert!(reason.contains("unknown field"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        let e = ModelConfig::from_toml_str("colour = 3\n").unwrap_err();
        assert_eq!(field_of(e), "colour");
    }

    #[test]
    fn wrong_types_name_the_field() {
        let e = ModelConfig::from_toml_str("[wing]\nmass_mg = \"heavy\"\n").unwrap_err();
        assert_eq!(field_of(e), "wing.mass_mg");
        let e = ModelConfig::from_toml_str("[kinematics.law]\nkind = \"square\"\n").unwrap_err();
        assert_eq!(field_of(e), "kinematics.law.kind");
        // a document that is not TOML at all has no field
        assert!(matches!(
            ModelConfig::from_toml_str("[wing\n").unwrap_err(),
            CoreError::Parse(_)
        ));
    }
}
