//! The hover task: action mapping, observation, reward, termination, truncation and the
//! per-episode gusts. It lives in Rust so the single environment and the batched one run
//! exactly the same code, and the batch never calls back into Python.
//!
//! One control step holds the last action's wing kinematics for a control period (default
//! one half-stroke of RK4 steps at the nominal frequency); each new action is blended in
//! over the first `blend_fraction` of the period with the simulator's C² smooth step, so no
//! wing angle, rate or acceleration jumps.

use crate::analysis::trim::{solve_cached, TrimOptions, TrimVariable};
use crate::config::ModelConfig;
use crate::disturbance::{ForcePulse, GustConfig, StudyDisturbance, WindConfig, WindField};
use crate::dynamics::{rest_state, State, IDX_OMEGA, IDX_POS, IDX_QUAT, IDX_VEL};
use crate::error::{
    require_in_range, require_non_negative, require_positive, CoreError, CoreResult,
};
use crate::kinematics::{KinematicsTarget, WingModifiers};
use crate::math::quat_to_matrix;
use crate::sim::Simulator;
use crate::units::Units;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson, UnitSphere};
use serde::{Deserialize, Serialize};

/// Largest action dimension of any action set.
pub const MAX_ACTION_DIM: usize = 9;
/// Observation entries besides the previous action.
pub const BASE_OBS_DIM: usize = 16;
/// Names of the observation components before the previous action.
pub const BASE_OBS_NAMES: [&str; BASE_OBS_DIM] = [
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
    "gravity_x",
    "gravity_y",
    "gravity_z",
    "sin_heading",
    "cos_heading",
    "error_x",
    "error_y",
    "error_z",
    "sin_phase",
    "cos_phase",
];

/// Which wing-kinematics parameters the actions drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ActionSet {
    /// 7: frequency; per wing (right, left) stroke amplitude, mean stroke, mean feathering.
    #[default]
    Default,
    /// 4: frequency, stroke amplitude, mean stroke, mean feathering, equal on both wings.
    Symmetric,
    /// 9: the default set plus each wing's mean deviation.
    Extended,
}

impl ActionSet {
    /// Every action set.
    pub const ALL: [ActionSet; 3] = [
        ActionSet::Default,
        ActionSet::Symmetric,
        ActionSet::Extended,
    ];

    /// The configuration name (`default`, `symmetric`, `extended`).
    pub fn config_name(self) -> &'static str {
        match self {
            ActionSet::Default => "default",
            ActionSet::Symmetric => "symmetric",
            ActionSet::Extended => "extended",
        }
    }

    /// Number of actions.
    pub fn dim(self) -> usize {
        match self {
            ActionSet::Default => 7,
            ActionSet::Symmetric => 4,
            ActionSet::Extended => 9,
        }
    }

    /// Name of each action component.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            ActionSet::Default => &[
                "frequency",
                "right_stroke_amplitude",
                "right_stroke_mean",
                "right_feathering_mean",
                "left_stroke_amplitude",
                "left_stroke_mean",
                "left_feathering_mean",
            ],
            ActionSet::Symmetric => &[
                "frequency",
                "stroke_amplitude",
                "stroke_mean",
                "feathering_mean",
            ],
            ActionSet::Extended => &[
                "frequency",
                "right_stroke_amplitude",
                "right_stroke_mean",
                "right_feathering_mean",
                "left_stroke_amplitude",
                "left_stroke_mean",
                "left_feathering_mean",
                "right_deviation_mean",
                "left_deviation_mean",
            ],
        }
    }
}

/// Physical range of each normalised action (an action of ±1 means ± this much around the
/// hover kinematics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionRanges {
    /// Wingbeat frequency change, fraction of the nominal frequency. Default 0.1 (±10 %).
    pub frequency_fraction: f64,
    /// Stroke amplitude change, fraction of the hover amplitude. Default 0.2 (±20 %).
    pub stroke_amplitude_fraction: f64,
    /// Mean stroke angle change, degrees. Default 15.
    pub stroke_mean_deg: f64,
    /// Mean feathering angle change, degrees. Default 15.
    pub feathering_mean_deg: f64,
    /// Mean deviation change (extended set), degrees. Default 10.
    pub deviation_mean_deg: f64,
}

impl Default for ActionRanges {
    fn default() -> Self {
        ActionRanges {
            frequency_fraction: 0.1,
            stroke_amplitude_fraction: 0.2,
            stroke_mean_deg: 15.0,
            feathering_mean_deg: 15.0,
            deviation_mean_deg: 10.0,
        }
    }
}

/// How long each action is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControlPeriod {
    /// One half-stroke (half the RK4 steps of a wingbeat) [default].
    #[default]
    HalfStroke,
    /// One wingbeat.
    Wingbeat,
    /// A number of RK4 steps.
    Steps(u32),
}

/// Weights of the reward terms. With the cost
/// `c = position·|e|²/R² + attitude·tilt² + velocity·|v|²/U² + angular_velocity·|ω|²/(U/c̄)²
///  + action·mean(a²) + action_change·mean((a − a_prev)²)`, the reward per control step is
/// `alive / (1 + c)` when `bounded` (default: in (0, alive], so staying alive always pays
/// and a drifting moth is never paid to crash), else `alive − c`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Reward for staying alive each control step. Default 1.
    pub alive: f64,
    /// Weight of the squared position error in R. Default 1.
    pub position: f64,
    /// Weight of the squared tilt in rad. Default 1.
    pub attitude: f64,
    /// Weight of the squared body velocity in U. Default 1.
    pub velocity: f64,
    /// Weight of the squared angular velocity in U/c̄. Default 1.
    pub angular_velocity: f64,
    /// Weight of the mean squared action. Default 0.01.
    pub action: f64,
    /// Weight of the mean squared action change. Default 0.05.
    pub action_change: f64,
    /// Bounded reward `alive / (1 + c)` instead of `alive − c`. Default true.
    pub bounded: bool,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            alive: 1.0,
            position: 1.0,
            attitude: 1.0,
            velocity: 1.0,
            angular_velocity: 1.0,
            action: 0.01,
            action_change: 0.05,
            bounded: true,
        }
    }
}

/// When an episode ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// Terminate when the body's z axis tilts more than this from the vertical, degrees.
    /// Default 60.
    pub max_tilt_deg: f64,
    /// Terminate when the centre of mass is farther than this from the target, in R.
    /// Default 4 (≈ 19 cm).
    pub max_position_error_r: f64,
    /// Truncate after this many wingbeats. Default 150.
    pub max_wingbeats: f64,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        TerminationConfig {
            max_tilt_deg: 60.0,
            max_position_error_r: 4.0,
            max_wingbeats: 150.0,
        }
    }
}

/// Sensor noise (Gaussian, standard deviations in observation units) and latency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Noise on u, v, w, in U. Default 0.
    pub velocity_noise: f64,
    /// Noise on p, q, r, in U/c̄. Default 0.
    pub angular_velocity_noise: f64,
    /// Noise on the gravity direction and heading components. Default 0.
    pub attitude_noise: f64,
    /// Noise on the position error, in R. Default 0.
    pub position_noise: f64,
    /// Sensing latency, wingbeats (rounded to whole RK4 steps): the observation shows the
    /// body as it was this long ago (the moth's antennal loop ~0.5, visual 1–3). Default 0.
    pub latency_wingbeats: f64,
}

/// Named gust intensity levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GustLevel {
    /// No disturbance.
    None,
    /// Weak pulses and breezes.
    Light,
    /// Study-sized pulses about once a second, 0.5 m/s gusts, 0.1 m/s turbulence [default].
    #[default]
    Moderate,
    /// Pulses 1.5× the study's, twice a second; 1 m/s gusts; 0.2 m/s turbulence.
    Severe,
    /// Use the `GustParameters` as given.
    Custom,
}

/// The random disturbances of an episode, drawn at each reset from the episode seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GustParameters {
    /// Mean number of force/moment pulses per second (Poisson). Each is one wingbeat
    /// long, shaped like the study's, in a random body-frame direction.
    pub pulse_rate_hz: f64,
    /// Pulse magnitude relative to the study's (2 W force, 0.1 W c̄ moment).
    pub pulse_scale: f64,
    /// Largest steady wind speed, m/s (uniform in [0, max], random horizontal heading).
    pub steady_wind_max_mps: f64,
    /// Mean number of "1 − cosine" gusts per second (Poisson).
    pub gust_rate_hz: f64,
    /// Largest gust peak speed, m/s (uniform in [0.3 max, max], random direction).
    pub gust_peak_max_mps: f64,
    /// Gust duration range, s.
    pub gust_duration_s: [f64; 2],
    /// Dryden turbulence intensity σ on each axis, m/s (0: none).
    pub turbulence_intensity_mps: f64,
    /// Dryden length scale, m.
    pub turbulence_length_m: f64,
    /// No disturbance during the first this many wingbeats.
    pub quiet_start_wingbeats: f64,
}

impl Default for GustParameters {
    /// The `moderate` level's parameters.
    fn default() -> Self {
        GustLevel::Moderate.named_parameters()
    }
}

impl GustLevel {
    /// The parameters of a named level (`None` for `Custom`).
    pub fn parameters(self) -> Option<GustParameters> {
        match self {
            GustLevel::Custom => None,
            level => Some(level.named_parameters()),
        }
    }

    /// The parameters of a named level (`Custom` gives the calm ones).
    fn named_parameters(self) -> GustParameters {
        let p =
            |pulse_rate_hz, pulse_scale, steady, gust_rate_hz, gust_peak, sigma| GustParameters {
                pulse_rate_hz,
                pulse_scale,
                steady_wind_max_mps: steady,
                gust_rate_hz,
                gust_peak_max_mps: gust_peak,
                gust_duration_s: [0.05, 0.3],
                turbulence_intensity_mps: sigma,
                turbulence_length_m: 1.0,
                quiet_start_wingbeats: 5.0,
            };
        match self {
            GustLevel::None | GustLevel::Custom => p(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            GustLevel::Light => p(0.5, 0.5, 0.2, 0.5, 0.25, 0.05),
            GustLevel::Moderate => p(1.0, 1.0, 0.5, 1.0, 0.5, 0.1),
            GustLevel::Severe => p(2.0, 1.5, 1.0, 2.0, 1.0, 0.2),
        }
    }
}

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
    /// (the trim cached by `hawkmoth trim` when the Python layer builds the default).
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
}

/// How the environment obtains its hover reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoverConfig {
    /// Trim `model` with the hover trim solver ([`crate::analysis::trim`], at the env's own
    /// steps per wingbeat, memoised per process) and start every episode on that periodic
    /// orbit; the actions act around the trimmed kinematics. False: `model.kinematics` as
    /// given, start at rest. Default true.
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
            model: ModelConfig::default(),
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
        }
    }
}

impl EnvConfig {
    /// Parses JSON (unknown keys are errors) and validates.
    pub fn from_json(text: &str) -> CoreResult<Self> {
        let cfg: EnvConfig =
            serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(text))
                .map_err(CoreError::from_path_error)?;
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
        if let ControlPeriod::Steps(n) = self.control_period {
            if n == 0 {
                return Err(CoreError::config("control_period", "steps must be >= 1"));
            }
        }
        if !(self.blend_fraction > 0.0 && self.blend_fraction <= 1.0) {
            return Err(CoreError::config(
                "blend_fraction",
                format!("must lie in (0, 1], got {}", self.blend_fraction),
            ));
        }
        let w = &self.reward;
        for (name, v) in [
            ("reward.alive", w.alive),
            ("reward.position", w.position),
            ("reward.attitude", w.attitude),
            ("reward.velocity", w.velocity),
            ("reward.angular_velocity", w.angular_velocity),
            ("reward.action", w.action),
            ("reward.action_change", w.action_change),
        ] {
            crate::error::require_finite(name, v)?;
        }
        let t = &self.termination;
        require_in_range("termination.max_tilt_deg", t.max_tilt_deg, 1.0, 180.0)?;
        require_positive("termination.max_position_error_r", t.max_position_error_r)?;
        require_positive("termination.max_wingbeats", t.max_wingbeats)?;
        let s = &self.sensors;
        require_non_negative("sensors.velocity_noise", s.velocity_noise)?;
        require_non_negative("sensors.angular_velocity_noise", s.angular_velocity_noise)?;
        require_non_negative("sensors.attitude_noise", s.attitude_noise)?;
        require_non_negative("sensors.position_noise", s.position_noise)?;
        require_in_range("sensors.latency_wingbeats", s.latency_wingbeats, 0.0, 20.0)?;
        let g = self.gusts();
        require_non_negative("gust_parameters.pulse_rate_hz", g.pulse_rate_hz)?;
        require_non_negative("gust_parameters.pulse_scale", g.pulse_scale)?;
        require_non_negative("gust_parameters.steady_wind_max_mps", g.steady_wind_max_mps)?;
        require_non_negative("gust_parameters.gust_rate_hz", g.gust_rate_hz)?;
        require_non_negative("gust_parameters.gust_peak_max_mps", g.gust_peak_max_mps)?;
        require_positive("gust_parameters.gust_duration_s", g.gust_duration_s[0])?;
        if g.gust_duration_s[1] < g.gust_duration_s[0] {
            return Err(CoreError::config(
                "gust_parameters.gust_duration_s",
                "must be [min, max] with max >= min",
            ));
        }
        require_non_negative(
            "gust_parameters.turbulence_intensity_mps",
            g.turbulence_intensity_mps,
        )?;
        require_positive("gust_parameters.turbulence_length_m", g.turbulence_length_m)?;
        require_non_negative(
            "gust_parameters.quiet_start_wingbeats",
            g.quiet_start_wingbeats,
        )?;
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
        Ok(())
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

/// The reward terms of one control step (before weighting, in table N units).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RewardTerms {
    /// |position error|² / R².
    pub position: f64,
    /// tilt², rad².
    pub attitude: f64,
    /// |v|² / U².
    pub velocity: f64,
    /// |ω|² / (U/c̄)².
    pub angular_velocity: f64,
    /// mean(a²).
    pub action: f64,
    /// mean((a − a_prev)²).
    pub action_change: f64,
}

/// What one control step produced.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOutcome {
    /// Weighted reward.
    pub reward: f64,
    /// The episode ended (tilt, box, or divergence).
    pub terminated: bool,
    /// The time limit was reached.
    pub truncated: bool,
    /// The simulation produced a non-finite state (the episode is terminated; the state
    /// shown is the last finite one).
    pub diverged: bool,
    /// Unweighted reward terms.
    pub terms: RewardTerms,
    /// Tilt of the body z axis from the vertical, degrees.
    pub tilt_deg: f64,
    /// Distance from the target, R.
    pub position_error_r: f64,
    /// Wingbeats since the reset.
    pub wingbeats: f64,
}

/// One hover environment: a simulator plus the task around it.
#[derive(Debug, Clone)]
pub struct HoverEnv {
    config: EnvConfig,
    sim: Simulator,
    units: Units,
    rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    /// Both random streams as they were when the current episode was reset: with the
    /// actions since, they reproduce the episode exactly (how the Python layer pickles).
    episode_start_rngs: (ChaCha8Rng, ChaCha8Rng),
    steps_per_control: u32,
    max_control_steps: u64,
    control_steps: u64,
    action_dim: usize,
    prev_action: [f64; MAX_ACTION_DIM],
    /// The episode's hover kinematics (zero action).
    nominal: KinematicsTarget,
    target_position: Vector3<f64>,
    /// Ring buffer of past states for the sensing latency.
    history: Vec<State>,
    history_head: usize,
    latency_steps: usize,
    diverged: bool,
    /// The episode's model configuration (after domain randomisation).
    episode_model: ModelConfig,
    /// The model with the hover kinematics (trimmed unless `hover.trim` is off).
    hover_model: ModelConfig,
    /// State at the start of every episode (on the hover orbit, start of a downstroke).
    start_state: State,
    /// Record a [`PoseSample`] every this many RK4 steps of a control step (0: never).
    frame_every: u32,
    /// The samples of the last control step (rendering between control steps).
    frames: Vec<PoseSample>,
}

/// The body state and wing angles at one instant: what a rendered frame shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSample {
    /// Time since the reset, s.
    pub time_s: f64,
    /// State vector (SI).
    pub state: State,
    /// `[right, left]` wing angles `[φ, θ, α]`, rad.
    pub wing_angles_rad: [[f64; 3]; 2],
}

/// The hover model and start state of `config`: trimmed by the solver, or as given at rest.
fn hover_reference(config: &EnvConfig) -> CoreResult<(ModelConfig, State)> {
    if !config.hover.trim {
        return Ok((config.model.clone(), rest_state()));
    }
    let options = TrimOptions {
        variables: config.hover.variables.clone(),
        steps_per_wingbeat: config.model.integration.steps_per_wingbeat,
        ..TrimOptions::default()
    };
    let r = solve_cached(&config.model, &options)?;
    if !r.converged {
        return Err(CoreError::NotConverged {
            analysis: "hover trim of the environment's model".into(),
            reason: format!(
                "residual {:.3e} with variables {:?} (set hover.trim = false to use the \
                 kinematics as given)",
                r.residual,
                options
                    .variables
                    .iter()
                    .map(|v| v.name())
                    .collect::<Vec<_>>()
            ),
        });
    }
    Ok((r.config, r.initial_state))
}

impl HoverEnv {
    /// A new environment, reset with `seed`.
    pub fn new(config: EnvConfig, seed: u64) -> CoreResult<Self> {
        config.validate()?;
        let (hover_model, start_state) = hover_reference(&config)?;
        let sim = Simulator::new(&hover_model)?;
        let units = *sim.model().units();
        let steps_per_control = config.steps_per_control();
        let wingbeat_steps = config.model.integration.steps_per_wingbeat as f64;
        let max_steps = (config.termination.max_wingbeats * wingbeat_steps).round();
        let max_control_steps = (max_steps / steps_per_control as f64).ceil().max(1.0) as u64;
        let latency_steps = (config.sensors.latency_wingbeats * wingbeat_steps).round() as usize;
        let f = hover_model.kinematics.frequency_hz;
        let mut env = HoverEnv {
            action_dim: config.action_set.dim(),
            episode_model: hover_model.clone(),
            hover_model,
            start_state,
            config,
            sim,
            units,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_0b5e),
            episode_start_rngs: (
                ChaCha8Rng::seed_from_u64(seed),
                ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_0b5e),
            ),
            steps_per_control,
            max_control_steps,
            control_steps: 0,
            prev_action: [0.0; MAX_ACTION_DIM],
            nominal: KinematicsTarget::nominal(f),
            target_position: Vector3::zeros(),
            history: vec![start_state; latency_steps + 1],
            history_head: 0,
            latency_steps,
            diverged: false,
            frame_every: 0,
            frames: Vec::new(),
        };
        env.reset(Some(seed))?;
        Ok(env)
    }

    /// The task configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Records `per_step` evenly spaced [`PoseSample`]s during every control step (the last
    /// at its end), for rendering between control steps; 0 stops. `per_step` must divide
    /// the RK4 steps of a control step.
    pub fn set_frames_per_step(&mut self, per_step: u32) -> CoreResult<()> {
        if per_step == 0 {
            self.frame_every = 0;
            self.frames.clear();
            return Ok(());
        }
        if self.steps_per_control % per_step != 0 {
            return Err(CoreError::config(
                "render_substeps",
                format!(
                    "must divide the {} RK4 steps of a control step, got {per_step}",
                    self.steps_per_control
                ),
            ));
        }
        self.frame_every = self.steps_per_control / per_step;
        Ok(())
    }

    /// The samples recorded during the last control step ([`HoverEnv::set_frames_per_step`]).
    pub fn frames(&self) -> &[PoseSample] {
        &self.frames
    }

    /// The pose now.
    pub fn pose_sample(&self) -> PoseSample {
        let angles = self.sim.kinematics().evaluate(self.sim.time());
        PoseSample {
            time_s: self.sim.time(),
            state: *self.sim.state(),
            wing_angles_rad: [angles[0].angle, angles[1].angle],
        }
    }

    /// The simulator (read-only).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Action dimension.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        BASE_OBS_DIM + self.action_dim
    }

    /// RK4 steps per control step.
    pub fn steps_per_control(&self) -> u32 {
        self.steps_per_control
    }

    /// Control steps since the reset.
    pub fn control_steps(&self) -> u64 {
        self.control_steps
    }

    /// Control steps of a full (truncated) episode.
    pub fn max_control_steps(&self) -> u64 {
        self.max_control_steps
    }

    /// The hover model (trimmed kinematics unless `hover.trim` is off).
    pub fn hover_model(&self) -> &ModelConfig {
        &self.hover_model
    }

    /// The state every episode starts from (SI), on the hover orbit.
    pub fn start_state(&self) -> &State {
        &self.start_state
    }

    /// The episode's hover kinematics (what a zero action holds).
    pub fn nominal_kinematics(&self) -> KinematicsTarget {
        self.nominal
    }

    /// Starts a new episode: a new seed restarts the random stream, `None` continues it.
    /// The moth starts at the hover reference (origin, on the trimmed periodic orbit, start of a
    /// downstroke) with the episode's gusts scheduled.
    pub fn reset(&mut self, seed: Option<u64>) -> CoreResult<()> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
            self.noise_rng = ChaCha8Rng::seed_from_u64(s ^ 0x5eed_0b5e);
        }
        self.episode_start_rngs = (self.rng.clone(), self.noise_rng.clone());
        // domain randomisation
        let d = self.config.randomisation.clone();
        let mut model_cfg = self.hover_model.clone();
        let mass_factor = 1.0 + uniform_sym(&mut self.rng, d.mass_fraction);
        let freq_factor = 1.0 + uniform_sym(&mut self.rng, d.frequency_fraction);
        let stroke_trim = uniform_sym(&mut self.rng, d.trim_stroke_mean_deg).to_radians();
        let feather_trim = uniform_sym(&mut self.rng, d.trim_feathering_mean_deg).to_radians();
        if d.mass_fraction > 0.0 {
            for seg in [
                &mut model_cfg.body.head,
                &mut model_cfg.body.thorax,
                &mut model_cfg.body.abdomen,
            ] {
                seg.mass_mg *= mass_factor;
            }
            model_cfg.wing.mass_mg *= mass_factor;
        }
        let f = model_cfg.kinematics.frequency_hz;
        if self.sim.model().config() != &model_cfg {
            self.sim = Simulator::new(&model_cfg)?;
            self.units = *self.sim.model().units();
            self.episode_model = model_cfg;
        }
        let (field, pulses) = self.draw_wind()?;
        // fresh simulator state
        self.sim.set_time(0.0)?;
        self.sim.set_state(&self.start_state)?;
        self.sim
            .set_kinematics(crate::kinematics::KinematicsSchedule::new(
                self.episode_model.kinematics.wing_laws(),
                KinematicsTarget::nominal(f),
            ));
        let trim = WingModifiers {
            stroke_offset_rad: stroke_trim,
            feathering_offset_rad: feather_trim,
            ..Default::default()
        };
        self.nominal = KinematicsTarget {
            frequency_hz: f * freq_factor,
            right: trim,
            left: trim,
        };
        self.sim.blend_kinematics(self.nominal, 0.0)?;
        self.sim.set_wind(field);
        self.sim.clear_pulses();
        for p in pulses {
            self.sim.add_pulse(p);
        }
        self.control_steps = 0;
        self.prev_action = [0.0; MAX_ACTION_DIM];
        self.target_position = Vector3::zeros();
        for h in self.history.iter_mut() {
            *h = self.start_state;
        }
        self.history_head = 0;
        self.diverged = false;
        self.frames.clear();
        Ok(())
    }

    /// The random streams at the start of the current episode, as bytes
    /// (per stream: 32-byte seed, 8-byte stream id, 16-byte word position; little endian).
    pub fn episode_start_state(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(112);
        for r in [&self.episode_start_rngs.0, &self.episode_start_rngs.1] {
            out.extend_from_slice(&r.get_seed());
            out.extend_from_slice(&r.get_stream().to_le_bytes());
            out.extend_from_slice(&r.get_word_pos().to_le_bytes());
        }
        out
    }

    /// Resets into the episode whose [`HoverEnv::episode_start_state`] is `state`.
    pub fn reset_from_state(&mut self, state: &[u8]) -> CoreResult<()> {
        let bad = || CoreError::InvalidState {
            field: "episode_state".into(),
            reason: format!("expected 112 bytes, got {}", state.len()),
        };
        if state.len() != 112 {
            return Err(bad());
        }
        let (rng, noise_rng) = match (rng_from_bytes(&state[..56]), rng_from_bytes(&state[56..])) {
            (Some(a), Some(b)) => (a, b),
            _ => return Err(bad()),
        };
        self.rng = rng;
        self.noise_rng = noise_rng;
        self.reset(None)
    }

    /// Draws the episode's wind field and pulses.
    fn draw_wind(&mut self) -> CoreResult<(WindField, Vec<ForcePulse>)> {
        let g = self.config.gusts();
        let model = self.sim.model();
        let f = model.config().kinematics.frequency_hz;
        let weight = model.weight();
        let chord = model.units().mean_chord_m;
        let period = 1.0 / f;
        let duration = self.config.termination.max_wingbeats * period;
        let quiet = g.quiet_start_wingbeats * period;
        let window = (duration - quiet).max(0.0);
        let rng = &mut self.rng;
        let mut wind = WindConfig::default();
        let heading = rng.random::<f64>() * std::f64::consts::TAU;
        let speed = rng.random::<f64>() * g.steady_wind_max_mps;
        wind.steady_mps = [speed * heading.cos(), speed * heading.sin(), 0.0];
        let n_gusts = poisson(rng, g.gust_rate_hz * window);
        for _ in 0..n_gusts {
            let dir: [f64; 3] = UnitSphere.sample(rng);
            let peak = g.gust_peak_max_mps * (0.3 + 0.7 * rng.random::<f64>());
            let dur = g.gust_duration_s[0]
                + (g.gust_duration_s[1] - g.gust_duration_s[0]) * rng.random::<f64>();
            wind.gusts.push(GustConfig {
                start_s: quiet + window * rng.random::<f64>(),
                duration_s: dur,
                peak_mps: [dir[0] * peak, dir[1] * peak, dir[2] * peak],
            });
        }
        let turbulence_seed: u64 = rng.random();
        if g.turbulence_intensity_mps > 0.0 {
            let mut t = crate::disturbance::DrydenConfig {
                intensity_mps: [g.turbulence_intensity_mps; 3],
                length_scale_m: [g.turbulence_length_m; 3],
                seed: turbulence_seed,
                ..Default::default()
            };
            t.convection_heading_rad = heading;
            t.airspeed_mps = speed.max(t.airspeed_mps);
            wind.turbulence = Some(t);
        }
        let field = if wind == WindConfig::default() {
            WindField::calm()
        } else {
            WindField::new(&wind)?
        };
        let n_pulses = poisson(rng, g.pulse_rate_hz * window);
        let mut pulses = Vec::with_capacity(n_pulses);
        for _ in 0..n_pulses {
            let fdir: [f64; 3] = UnitSphere.sample(rng);
            let mdir: [f64; 3] = UnitSphere.sample(rng);
            let scale = g.pulse_scale;
            pulses.push(ForcePulse {
                start_s: quiet + window * rng.random::<f64>(),
                duration_s: period,
                force_body_n: Vector3::from(fdir) * (2.0 * weight * scale),
                moment_body_nm: Vector3::from(mdir) * (0.1 * weight * chord * scale),
            });
        }
        Ok((field, pulses))
    }

    /// Replaces the episode's disturbances by one of the study's six pulses at `start_s`
    /// (for evaluation scenarios); the wind is calmed.
    pub fn set_study_disturbance(&mut self, mode: StudyDisturbance, start_s: f64) {
        let model = self.sim.model();
        let pulse = mode.pulse(
            start_s,
            1.0 / model.config().kinematics.frequency_hz,
            model.weight(),
            model.units().mean_chord_m,
        );
        self.sim.clear_pulses();
        self.sim.add_pulse(pulse);
        self.sim.set_wind(WindField::calm());
    }

    /// Maps a normalised action (clipped to [−1, 1]) onto the kinematic parameters.
    pub fn action_to_target(&self, action: &[f64]) -> KinematicsTarget {
        let r = &self.config.action_ranges;
        let a = |i: usize| action[i].clamp(-1.0, 1.0);
        let mut t = self.nominal;
        t.frequency_hz *= 1.0 + a(0) * r.frequency_fraction;
        let apply = |m: &mut WingModifiers, amp: f64, stroke: f64, feather: f64| {
            m.stroke_scale *= 1.0 + amp * r.stroke_amplitude_fraction;
            m.stroke_offset_rad += (stroke * r.stroke_mean_deg).to_radians();
            m.feathering_offset_rad += (feather * r.feathering_mean_deg).to_radians();
        };
        match self.config.action_set {
            ActionSet::Symmetric => {
                apply(&mut t.right, a(1), a(2), a(3));
                apply(&mut t.left, a(1), a(2), a(3));
            }
            ActionSet::Default | ActionSet::Extended => {
                apply(&mut t.right, a(1), a(2), a(3));
                apply(&mut t.left, a(4), a(5), a(6));
                if self.config.action_set == ActionSet::Extended {
                    t.right.deviation_offset_rad += (a(7) * r.deviation_mean_deg).to_radians();
                    t.left.deviation_offset_rad += (a(8) * r.deviation_mean_deg).to_radians();
                }
            }
        }
        t
    }

    /// Checks an action: right length, every entry finite. Names the bad component.
    pub fn check_action(&self, action: &[f64]) -> CoreResult<()> {
        if action.len() != self.action_dim {
            return Err(CoreError::InvalidAction {
                field: "action".into(),
                reason: format!(
                    "expected {} values ({}), got {}",
                    self.action_dim,
                    self.config.action_set.names().join(", "),
                    action.len()
                ),
            });
        }
        for (i, v) in action.iter().enumerate() {
            if !v.is_finite() {
                return Err(CoreError::InvalidAction {
                    field: format!("action[{i}] ({})", self.config.action_set.names()[i]),
                    reason: format!("must be finite, got {v}"),
                });
            }
        }
        Ok(())
    }

    /// One control step with a checked action. A diverging simulation ends the episode
    /// (`terminated` and `diverged`), keeping the last finite state.
    pub fn step(&mut self, action: &[f64]) -> CoreResult<StepOutcome> {
        self.check_action(action)?;
        let target = self.action_to_target(action);
        let blend = self.config.blend_fraction * self.steps_per_control as f64 * self.sim.dt();
        self.sim.blend_kinematics(target, blend)?;
        self.frames.clear();
        for k in 1..=self.steps_per_control {
            if self.sim.step().is_err() {
                self.diverged = true;
                break;
            }
            self.push_history();
            if self.frame_every > 0 && k % self.frame_every == 0 {
                self.frames.push(self.pose_sample());
            }
        }
        self.control_steps += 1;
        let mut out = self.evaluate(action);
        self.prev_action[..self.action_dim].copy_from_slice(action);
        for v in self.prev_action[..self.action_dim].iter_mut() {
            *v = v.clamp(-1.0, 1.0);
        }
        out.truncated = !out.terminated && self.control_steps >= self.max_control_steps;
        Ok(out)
    }

    fn push_history(&mut self) {
        if self.latency_steps == 0 {
            return;
        }
        self.history_head = (self.history_head + 1) % self.history.len();
        self.history[self.history_head] = *self.sim.state();
    }

    /// The state the sensors see (delayed by the latency).
    fn sensed_state(&self) -> State {
        if self.latency_steps == 0 {
            return *self.sim.state();
        }
        let n = self.history.len();
        self.history[(self.history_head + 1) % n]
    }

    /// Reward, termination and diagnostics of the current state after `action`.
    fn evaluate(&self, action: &[f64]) -> StepOutcome {
        let y = self.sim.state();
        let u = &self.units;
        let pos = Vector3::new(y[IDX_POS], y[IDX_POS + 1], y[IDX_POS + 2]);
        let v = Vector3::new(y[IDX_VEL], y[IDX_VEL + 1], y[IDX_VEL + 2]);
        let w = Vector3::new(y[IDX_OMEGA], y[IDX_OMEGA + 1], y[IDX_OMEGA + 2]);
        let rot = quat_to_matrix(&[
            y[IDX_QUAT],
            y[IDX_QUAT + 1],
            y[IDX_QUAT + 2],
            y[IDX_QUAT + 3],
        ]);
        let tilt = rot[(2, 2)].clamp(-1.0, 1.0).acos();
        let err = (pos - self.target_position).norm() / u.length_m;
        let n = self.action_dim as f64;
        let mut terms = RewardTerms {
            position: err * err,
            attitude: tilt * tilt,
            velocity: (v / u.velocity_mps).norm_squared(),
            angular_velocity: (w / u.angular_velocity_radps).norm_squared(),
            action: 0.0,
            action_change: 0.0,
        };
        for i in 0..self.action_dim {
            let a = action[i].clamp(-1.0, 1.0);
            terms.action += a * a / n;
            let d = a - self.prev_action[i];
            terms.action_change += d * d / n;
        }
        let wt = &self.config.reward;
        let cost = wt.position * terms.position
            + wt.attitude * terms.attitude
            + wt.velocity * terms.velocity
            + wt.angular_velocity * terms.angular_velocity
            + wt.action * terms.action
            + wt.action_change * terms.action_change;
        let reward = if wt.bounded {
            wt.alive / (1.0 + cost.max(0.0))
        } else {
            wt.alive - cost
        };
        let t = &self.config.termination;
        let terminated =
            self.diverged || tilt.to_degrees() > t.max_tilt_deg || err > t.max_position_error_r;
        StepOutcome {
            reward,
            terminated,
            truncated: false,
            diverged: self.diverged,
            terms,
            tilt_deg: tilt.to_degrees(),
            position_error_r: err,
            wingbeats: self.sim.time() / u.time_s,
        }
    }

    /// Writes the observation into `out` (length [`HoverEnv::obs_dim`]):
    /// `[u, v, w]/U, [p, q, r]/(U/c̄), gravity direction in body axes (3), sin ψ, cos ψ,
    /// position error (inertial X, Y, Z)/R, sin ϕ, cos ϕ (wingbeat phase), previous action`.
    pub fn observe(&mut self, out: &mut [f32]) {
        let y = self.sensed_state();
        let u = self.units;
        let rot = quat_to_matrix(&[
            y[IDX_QUAT],
            y[IDX_QUAT + 1],
            y[IDX_QUAT + 2],
            y[IDX_QUAT + 3],
        ]);
        let heading = rot[(1, 0)].atan2(rot[(0, 0)]);
        let phase = self.sim.kinematics().phase(self.sim.time());
        let s = &self.config.sensors;
        let mut noise = |sd: f64| -> f64 {
            if sd > 0.0 {
                Normal::new(0.0, sd)
                    .map(|n| n.sample(&mut self.noise_rng))
                    .unwrap_or(0.0)
            } else {
                0.0
            }
        };
        let mut o = [0.0f64; BASE_OBS_DIM];
        for i in 0..3 {
            o[i] = y[IDX_VEL + i] / u.velocity_mps + noise(s.velocity_noise);
            o[3 + i] =
                y[IDX_OMEGA + i] / u.angular_velocity_radps + noise(s.angular_velocity_noise);
            o[6 + i] = rot[(2, i)] + noise(s.attitude_noise);
            o[11 + i] =
                (y[IDX_POS + i] - self.target_position[i]) / u.length_m + noise(s.position_noise);
        }
        o[9] = heading.sin() + noise(s.attitude_noise);
        o[10] = heading.cos() + noise(s.attitude_noise);
        o[14] = phase.sin();
        o[15] = phase.cos();
        for (dst, src) in out.iter_mut().zip(o.iter()) {
            *dst = *src as f32;
        }
        for i in 0..self.action_dim {
            out[BASE_OBS_DIM + i] = self.prev_action[i] as f32;
        }
    }

    /// Names of the observation components.
    pub fn obs_names(&self) -> Vec<String> {
        let mut names: Vec<String> = BASE_OBS_NAMES.iter().map(|s| s.to_string()).collect();
        for n in self.config.action_set.names() {
            names.push(format!("previous_{n}"));
        }
        names
    }
}

/// A random stream from the 56 bytes [`HoverEnv::episode_start_state`] writes per stream
/// (32-byte seed, 8-byte stream id, 16-byte word position); `None` for another length.
fn rng_from_bytes(b: &[u8]) -> Option<ChaCha8Rng> {
    if b.len() != 56 {
        return None;
    }
    let mut r = ChaCha8Rng::from_seed(b[..32].try_into().ok()?);
    r.set_stream(u64::from_le_bytes(b[32..40].try_into().ok()?));
    r.set_word_pos(u128::from_le_bytes(b[40..56].try_into().ok()?));
    Some(r)
}

fn uniform_sym(rng: &mut ChaCha8Rng, half_width: f64) -> f64 {
    if half_width > 0.0 {
        half_width * (2.0 * rng.random::<f64>() - 1.0)
    } else {
        0.0
    }
}

fn poisson(rng: &mut ChaCha8Rng, mean: f64) -> usize {
    if mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean)
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0)
}

mod snapshot;

#[cfg(test)]
mod tests {
    use super::*;

    fn calm() -> EnvConfig {
        EnvConfig {
            gust: GustLevel::None,
            ..Default::default()
        }
    }

    #[test]
    fn dimensions_and_zero_action_is_hover_kinematics() {
        let mut env = HoverEnv::new(calm(), 1).unwrap();
        assert_eq!(env.obs_dim(), 23);
        assert_eq!(env.steps_per_control(), 20);
        assert_eq!(env.max_control_steps(), 300);
        let t = env.action_to_target(&[0.0; 7]);
        let f_trim = env.hover_model().kinematics.frequency_hz;
        assert_eq!(t, KinematicsTarget::nominal(f_trim));
        assert!(
            (f_trim - 29.46).abs() > 0.1,
            "the hover kinematics are the trimmed ones"
        );
        let mut obs = vec![0.0f32; env.obs_dim()];
        env.observe(&mut obs);
        assert_eq!(obs[8], 1.0); // gravity along body z at the level start
        let out = env.step(&[0.0; 7]).unwrap();
        assert!(!out.terminated && !out.truncated);
        assert!((out.wingbeats - 0.5).abs() < 1e-12);
    }

    #[test]
    fn same_seed_same_episode_and_gusts_differ_by_seed() {
        let cfg = EnvConfig::default();
        let run = |seed| {
            let mut env = HoverEnv::new(cfg.clone(), seed).unwrap();
            let mut rewards = vec![];
            for i in 0..40 {
                let a = [0.1 * ((i % 5) as f64 - 2.0); 7];
                let out = env.step(&a).unwrap();
                rewards.push(out.reward);
                if out.terminated {
                    break;
                }
            }
            (
                rewards,
                *env.simulator().state(),
                env.simulator().pulses().len(),
            )
        };
        let (r1, s1, _) = run(7);
        let (r2, s2, _) = run(7);
        assert_eq!(r1, r2);
        assert_eq!(s1, s2);
        let (_, s3, _) = run(8);
        assert_ne!(s1, s3);
    }

    #[test]
    fn bad_actions_are_rejected_and_change_nothing() {
        let mut env = HoverEnv::new(calm(), 3).unwrap();
        let before = *env.simulator().state();
        match env.step(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]) {
            Err(CoreError::InvalidAction { field, .. }) => assert!(field.starts_with("action[1]")),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            env.step(&[0.0; 3]),
            Err(CoreError::InvalidAction { .. })
        ));
        assert_eq!(&before, env.simulator().state());
        assert_eq!(env.control_steps(), 0);
        env.step(&[0.0; 7]).unwrap();
    }

    #[test]
    fn asymmetric_action_rolls_and_symmetric_does_not() {
        let mut env = HoverEnv::new(calm(), 3).unwrap();
        for _ in 0..6 {
            env.step(&[0.0, 0.5, 0.0, 0.0, -0.5, 0.0, 0.0]).unwrap();
        }
        let p = env.simulator().angular_velocity().x;
        assert!(p.abs() > 1e-2, "roll rate {p}");
        let mut env = HoverEnv::new(calm(), 3).unwrap();
        for _ in 0..6 {
            env.step(&[0.3, 0.5, 0.2, -0.1, 0.5, 0.2, -0.1]).unwrap();
        }
        assert!(env.simulator().angular_velocity().x.abs() < 1e-9);
    }

    #[test]
    fn episode_truncates_at_the_time_limit() {
        let mut cfg = calm();
        cfg.termination.max_wingbeats = 3.0;
        cfg.termination.max_tilt_deg = 180.0;
        cfg.termination.max_position_error_r = 1e9;
        let mut env = HoverEnv::new(cfg, 0).unwrap();
        let mut n = 0;
        loop {
            let out = env.step(&[0.0; 7]).unwrap();
            n += 1;
            if out.truncated || out.terminated {
                assert!(out.truncated && !out.terminated);
                break;
            }
        }
        assert_eq!(n, 6);
    }

    #[test]
    fn config_errors_name_the_field() {
        let e = EnvConfig::from_json(r#"{"blend_fraction": 0.0}"#).unwrap_err();
        assert!(matches!(e, CoreError::Config { field, .. } if field == "blend_fraction"));
        let e = EnvConfig::from_json(r#"{"model": {"wing": {"mass_mg": -1}}}"#).unwrap_err();
        assert!(matches!(e, CoreError::Config { field, .. } if field == "model.wing.mass_mg"));
        let e = EnvConfig::from_json(r#"{"colour": 1}"#).unwrap_err();
        assert!(matches!(e, CoreError::Config { field, .. } if field == "colour"));
        let e = EnvConfig::from_json(r#"{"reward": {"alive": "one"}}"#).unwrap_err();
        assert!(matches!(e, CoreError::Config { field, .. } if field == "reward.alive"));
        let cfg =
            EnvConfig::from_json(r#"{"gust": "severe", "control_period": {"steps": 10}}"#).unwrap();
        assert_eq!(cfg.steps_per_control(), 10);
    }

    #[test]
    fn episode_start_state_replays_the_episode() {
        let mut a = HoverEnv::new(EnvConfig::default(), 11).unwrap();
        a.step(&[0.2; 7]).unwrap();
        a.reset(None).unwrap();
        let state = a.episode_start_state();
        let actions = [[0.1; 7], [-0.3; 7], [0.5; 7]];
        for act in &actions {
            a.step(act).unwrap();
        }
        let mut b = HoverEnv::new(EnvConfig::default(), 999).unwrap();
        b.reset_from_state(&state).unwrap();
        for act in &actions {
            b.step(act).unwrap();
        }
        assert_eq!(a.simulator().state(), b.simulator().state());
        assert!(b.reset_from_state(&state[..10]).is_err());
    }

    #[test]
    fn zero_action_holds_the_trimmed_hover_orbit() {
        let mut env = HoverEnv::new(calm(), 3).unwrap();
        let start = *env.start_state();
        // 10 wingbeats = 20 control steps: back on the orbit after each wingbeat
        for k in 1..=20 {
            env.step(&[0.0; 7]).unwrap();
            if k % 2 == 0 {
                let y = env.simulator().state();
                let u = env.simulator().model().units().velocity_mps;
                for i in [IDX_VEL, IDX_VEL + 2] {
                    assert!(
                        ((y[i] - start[i]) / u).abs() < 1e-6,
                        "wingbeat {}: {i}",
                        k / 2
                    );
                }
            }
        }
        // and the untrimmed kinematics do not hover: they tip over
        let mut cfg = calm();
        cfg.hover.trim = false;
        let mut raw = HoverEnv::new(cfg, 3).unwrap();
        let mut tipped = false;
        for _ in 0..20 {
            if raw.step(&[0.0; 7]).unwrap().terminated {
                tipped = true;
                break;
            }
        }
        assert!(tipped);
    }

    /// The frames between control steps are evenly spaced, end at the step's end, show the
    /// wings moving through the stroke, and leave the dynamics untouched.
    #[test]
    fn frames_between_control_steps() {
        let mut env = HoverEnv::new(calm(), 3).unwrap();
        let mut plain = HoverEnv::new(calm(), 3).unwrap();
        assert!(env.set_frames_per_step(3).is_err());
        env.set_frames_per_step(4).unwrap();
        let a = [0.2, 0.1, 0.0, 0.0, -0.1, 0.0, 0.0];
        env.step(&a).unwrap();
        plain.step(&a).unwrap();
        assert_eq!(env.simulator().state(), plain.simulator().state());
        let frames = env.frames();
        assert_eq!(frames.len(), 4);
        let dt = env.simulator().dt() * 5.0;
        for (k, f) in frames.iter().enumerate() {
            assert!((f.time_s - dt * (k + 1) as f64).abs() < 1e-12);
        }
        assert_eq!(frames[3], env.pose_sample());
        // the stroke angle φ moves monotonically through a half-stroke
        let phi: Vec<f64> = frames.iter().map(|f| f.wing_angles_rad[0][0]).collect();
        let spread = phi.iter().cloned().fold(f64::MIN, f64::max)
            - phi.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread > 0.5, "stroke angles {phi:?}");
        env.reset(None).unwrap();
        assert!(env.frames().is_empty());
        env.set_frames_per_step(0).unwrap();
        env.step(&a).unwrap();
        assert!(env.frames().is_empty());
    }

    #[test]
    fn latency_delays_the_observation() {
        let mut cfg = calm();
        cfg.sensors.latency_wingbeats = 1.0;
        let mut env = HoverEnv::new(cfg, 0).unwrap();
        let mut obs = vec![0.0f32; env.obs_dim()];
        env.observe(&mut obs);
        let at_reset = obs[0];
        env.step(&[0.0; 7]).unwrap();
        env.observe(&mut obs);
        assert_eq!(obs[0], at_reset); // still the start state a wingbeat ago
        for _ in 0..3 {
            env.step(&[0.0; 7]).unwrap();
        }
        env.observe(&mut obs);
        assert!(obs[0] != 0.0);
    }
}
