//! The configuration of the hover task and its validation.

use super::{
    ActionRanges, ActionSet, ControlPeriod, CruiseConfig, FlowerConfig, GustLevel, GustParameters,
    RewardWeights, SensorConfig, TerminationConfig,
};
use crate::analysis::trim::{TrimOptions, TrimVariable};
use crate::config::{IntegrationConfig, ModelConfig, ENVIRONMENT_GRID};
use crate::error::{require_in_range, require_positive, CoreError, CoreResult};
use serde::{Deserialize, Serialize};

/// Domain randomisation, drawn per episode (uniform in ± the given fractions / angles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RandomisationConfig {
    /// Relative change of every segment and wing mass (one factor per episode). Default 0.
    pub mass_fraction: f64,
    /// Relative change of the wingbeat frequency. Default 0.
    pub frequency_fraction: f64,
    /// Change of the hover mean stroke angle, degrees. Default 0.
    pub trim_stroke_mean_deg: f64,
    /// Change of the hover mean feathering angle, degrees. Default 0.
    pub trim_feathering_mean_deg: f64,
}

/// Everything that defines the hover task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The physical model. Its `kinematics` are the hover kinematics the actions act around
    /// (the trim cached by `hawkmoth trim` when the Python layer builds the default). Its
    /// `integration` defaults to the environments' integrator
    /// ([`IntegrationConfig::environment_default`], [`crate::config::ENVIRONMENT_GRID`])
    /// where the document does not name `model.integration.grid`.
    pub model: ModelConfig,
    /// Which parameters the actions drive.
    pub action_set: ActionSet,
    /// Physical action ranges.
    pub action_ranges: ActionRanges,
    /// How long each action is held.
    pub control_period: ControlPeriod,
    /// Fraction of the control period over which a new action is blended in, (0, 1].
    /// Default 0.5.
    pub blend_fraction: f64,
    /// Reward weights.
    pub reward: RewardWeights,
    /// Termination and truncation.
    pub termination: TerminationConfig,
    /// Sensor noise and latency.
    pub sensors: SensorConfig,
    /// Named gust level; `custom` uses `gust_parameters`.
    pub gust: GustLevel,
    /// Gust parameters for `gust = "custom"`.
    pub gust_parameters: GustParameters,
    /// Domain randomisation.
    pub randomisation: RandomisationConfig,
    /// The hover reference the zero action holds.
    pub hover: HoverConfig,
    /// The flower-tracking task (`HawkmothFlowerTrack-v0`): the target moves along the
    /// flower's signal and the observation gains the flower's position relative to the
    /// head. Absent (the default): the hover task, and absent from the JSON.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flower: Option<FlowerConfig>,
    /// The cruise task (`HawkmothCruise-v0`, [`super::cruise`]): track a commanded forward
    /// velocity that changes in steps and ramps, around a trim schedule across speed.
    /// Absent (the default): no cruise, and absent from the JSON.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cruise: Option<CruiseConfig>,
}

/// How the environment obtains its hover reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoverConfig {
    /// Trim `model` with the hover trim solver ([`crate::analysis::trim`], at the env's own
    /// steps per wingbeat; see [`super::HoverReference`]) and start every episode on that
    /// periodic orbit; the actions act around the trimmed kinematics. False:
    /// `model.kinematics` as given, start at rest. Default true.
    pub trim: bool,
    /// Trim variables. Default `["phi_a0", "alpha_a0", "frequency_hz"]`.
    pub variables: Vec<TrimVariable>,
}

impl Default for HoverConfig {
    fn default() -> Self {
        HoverConfig {
            trim: true,
            variables: TrimOptions::default().variables,
        }
    }
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            model: ModelConfig {
                integration: IntegrationConfig::environment_default(),
                ..ModelConfig::default()
            },
            action_set: ActionSet::default(),
            action_ranges: ActionRanges::default(),
            control_period: ControlPeriod::default(),
            blend_fraction: 0.5,
            reward: RewardWeights::default(),
            termination: TerminationConfig::default(),
            sensors: SensorConfig::default(),
            gust: GustLevel::default(),
            gust_parameters: GustParameters::default(),
            randomisation: RandomisationConfig::default(),
            hover: HoverConfig::default(),
            flower: None,
            cruise: None,
        }
    }
}

/// Longest control period of `control_period = {steps = n}`, wingbeats (~3 s: far beyond
/// any control loop, and a bound on the work of one `step` call).
pub const MAX_CONTROL_PERIOD_WINGBEATS: u32 = 100;
/// Largest reward weight (and `reward.alive`). With every term bounded by the termination
/// and the step's plausibility limits (< 1e6 each), the bounded reward `alive / (1 + c)`
/// then stays inside (0, alive] (the cost stays below 1e13).
pub const MAX_REWARD_WEIGHT: f64 = 1.0e6;
/// Largest sensor noise standard deviation, observation units (the observations are of
/// order 1: a hundred times that drowns them, and keeps them finite in float32).
pub const MAX_SENSOR_NOISE: f64 = 100.0;

/// Refuses an array in the document `given` where the parsed configuration has a table
/// (`parsed`, the configuration serialised back), naming the key.
fn reject_arrays_for_tables(
    given: &serde_json::Value,
    parsed: &serde_json::Value,
    path: &str,
) -> CoreResult<()> {
    use serde_json::Value;
    match (given, parsed) {
        (Value::Array(_), Value::Object(_)) => Err(if path.is_empty() {
            CoreError::Parse("an EnvConfig must be a JSON object, got an array".into())
        } else {
            CoreError::config(path, "must be a table (JSON object), got an array")
        }),
        (Value::Object(g), Value::Object(p)) => {
            for (key, value) in g {
                if let Some(q) = p.get(key) {
                    let child = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    reject_arrays_for_tables(value, q, &child)?;
                }
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

impl EnvConfig {
    /// Parses a JSON object (unknown keys are errors; floats exact, serde_json's
    /// `float_roundtrip`) and validates. A JSON array where a table belongs (`[]`, or
    /// `{"reward": [1, 2]}`), which serde would read field by field, is refused.
    pub fn from_json(text: &str) -> CoreResult<Self> {
        let cfg: EnvConfig =
            serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(text))
                .map_err(CoreError::from_path_error)?;
        let given: serde_json::Value =
            serde_json::from_str(text).map_err(|e| CoreError::Parse(e.to_string()))?;
        let parsed = serde_json::to_value(&cfg).map_err(|e| CoreError::Parse(e.to_string()))?;
        reject_arrays_for_tables(&given, &parsed, "")?;
        let mut cfg = cfg;
        // the environments' integrator where the document leaves the grid unsaid
        let integration = given.get("model").and_then(|m| m.get("integration"));
        if integration.and_then(|i| i.get("grid")).is_none() {
            cfg.model.integration.grid = ENVIRONMENT_GRID;
            if integration
                .and_then(|i| i.get("steps_per_wingbeat"))
                .is_none()
            {
                cfg.model.integration.steps_per_wingbeat =
                    ENVIRONMENT_GRID.default_steps_per_wingbeat();
            }
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// The gust parameters in force (the named level's, or the custom ones).
    pub fn gusts(&self) -> GustParameters {
        self.gust
            .parameters()
            .unwrap_or_else(|| self.gust_parameters.clone())
    }

    /// Checks every field; errors name it by dotted path.
    pub fn validate(&self) -> CoreResult<()> {
        self.model.validate().map_err(|e| match e {
            CoreError::Config { field, reason } => CoreError::Config {
                field: format!("model.{field}"),
                reason,
            },
            other => other,
        })?;
        let r = &self.action_ranges;
        require_in_range(
            "action_ranges.frequency_fraction",
            r.frequency_fraction,
            0.0,
            0.5,
        )?;
        require_in_range(
            "action_ranges.stroke_amplitude_fraction",
            r.stroke_amplitude_fraction,
            0.0,
            0.9,
        )?;
        require_in_range(
            "action_ranges.stroke_mean_deg",
            r.stroke_mean_deg,
            0.0,
            60.0,
        )?;
        require_in_range(
            "action_ranges.feathering_mean_deg",
            r.feathering_mean_deg,
            0.0,
            60.0,
        )?;
        require_in_range(
            "action_ranges.deviation_mean_deg",
            r.deviation_mean_deg,
            0.0,
            45.0,
        )?;
        require_in_range(
            "action_ranges.abdomen_pitch_deg",
            r.abdomen_pitch_deg,
            0.0,
            crate::kinematics::MAX_ABDOMEN_ANGLE_DEG,
        )?;
        require_in_range(
            "action_ranges.abdomen_yaw_deg",
            r.abdomen_yaw_deg,
            0.0,
            crate::kinematics::MAX_ABDOMEN_ANGLE_DEG,
        )?;
        if let ControlPeriod::Steps(n) = self.control_period {
            // on the reversal grid a count of other than whole half-strokes spans the grid's
            // next n steps: its duration varies with the phase (docs/conventions.md)
            let max = MAX_CONTROL_PERIOD_WINGBEATS * self.model.integration.steps_per_wingbeat;
            if n == 0 || n > max {
                return Err(CoreError::config(
                    "control_period",
                    format!(
                        "steps must lie in [1, {max}] ({MAX_CONTROL_PERIOD_WINGBEATS} \
                         wingbeats), got {n}"
                    ),
                ));
            }
        }
        if !(self.blend_fraction > 0.0 && self.blend_fraction <= 1.0) {
            return Err(CoreError::config(
                "blend_fraction",
                format!("must lie in (0, 1], got {}", self.blend_fraction),
            ));
        }
        // the weights come from the one reward table; `alive` first
        require_positive("reward.alive", self.reward.alive)?;
        for (name, v) in self.reward.named() {
            require_in_range(&format!("reward.{name}"), v, 0.0, MAX_REWARD_WEIGHT)?;
        }
        require_in_range(
            "reward.survival",
            self.reward.survival,
            0.0,
            MAX_REWARD_WEIGHT,
        )?;
        for (name, v) in [
            ("reward.lateral_position", self.reward.lateral_position),
            ("reward.lateral_velocity", self.reward.lateral_velocity),
        ] {
            require_in_range(name, v, 0.0, MAX_REWARD_WEIGHT)?;
            if v != 0.0 && self.cruise.is_some() {
                return Err(CoreError::config(
                    name,
                    "a hover and flower-task weight: the cruise task's position term is its \
                     cross-track error",
                ));
            }
        }
        let t = &self.termination;
        require_in_range("termination.max_tilt_deg", t.max_tilt_deg, 1.0, 180.0)?;
        require_positive("termination.max_position_error_r", t.max_position_error_r)?;
        require_positive("termination.max_wingbeats", t.max_wingbeats)?;
        let s = &self.sensors;
        for (name, v) in [
            ("sensors.velocity_noise", s.velocity_noise),
            ("sensors.angular_velocity_noise", s.angular_velocity_noise),
            ("sensors.attitude_noise", s.attitude_noise),
            ("sensors.position_noise", s.position_noise),
        ] {
            require_in_range(name, v, 0.0, MAX_SENSOR_NOISE)?;
        }
        require_in_range("sensors.latency_wingbeats", s.latency_wingbeats, 0.0, 20.0)?;
        self.gusts().validate("gust_parameters")?;
        let d = &self.randomisation;
        require_in_range("randomisation.mass_fraction", d.mass_fraction, 0.0, 0.5)?;
        require_in_range(
            "randomisation.frequency_fraction",
            d.frequency_fraction,
            0.0,
            0.3,
        )?;
        require_in_range(
            "randomisation.trim_stroke_mean_deg",
            d.trim_stroke_mean_deg,
            0.0,
            30.0,
        )?;
        require_in_range(
            "randomisation.trim_feathering_mean_deg",
            d.trim_feathering_mean_deg,
            0.0,
            30.0,
        )?;
        if let Some(flower) = &self.flower {
            flower.validate()?;
        }
        if let Some(cruise) = &self.cruise {
            cruise.validate()?;
            if !self.hover.trim {
                return Err(CoreError::config(
                    "hover.trim",
                    "the cruise task needs the trimmed hover reference (its schedule is \
                     trimmed from it)",
                ));
            }
            if self.flower.is_some() {
                return Err(CoreError::config(
                    "cruise",
                    "a cruise task has no flower: give one of `flower` and `cruise`",
                ));
            }
        }
        Ok(())
    }

    /// Control steps of a full (truncated) episode: `max_wingbeats` of RK4 steps, rounded
    /// to whole steps, in control steps rounded up (at least 1).
    pub fn max_control_steps(&self) -> u64 {
        let wingbeat_steps = self.model.integration.steps_per_wingbeat as f64;
        let max_steps = (self.termination.max_wingbeats * wingbeat_steps).round();
        (max_steps / self.steps_per_control() as f64)
            .ceil()
            .max(1.0) as u64
    }

    /// The control period in wingbeats of the (nominal) wingbeat: RK4 steps per control
    /// step over RK4 steps per wingbeat.
    pub fn control_period_wingbeats(&self) -> f64 {
        self.steps_per_control() as f64 / self.model.integration.steps_per_wingbeat as f64
    }

    /// RK4 steps per control step.
    pub fn steps_per_control(&self) -> u32 {
        let n = self.model.integration.steps_per_wingbeat;
        match self.control_period {
            ControlPeriod::HalfStroke => n / 2,
            ControlPeriod::Wingbeat => n,
            ControlPeriod::Steps(k) => k,
        }
    }
}
