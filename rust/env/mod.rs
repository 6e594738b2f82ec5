//! The hover task: action mapping, observation, reward, termination, truncation and the
//! per-episode gusts. It lives in Rust so the single environment and the batched one run
//! exactly the same code, and the batch never calls back into Python.
//!
//! One control step holds the last action's wing kinematics for a control period (default
//! one half-stroke of RK4 steps at the nominal frequency); each new action is blended in
//! over the first `blend_fraction` of the period with the simulator's C² smooth step, so no
//! wing angle, rate or acceleration jumps.

mod actions;
mod config;
mod cruise;
mod flower;
#[cfg(test)]
mod flower_tests;
mod gusts;
mod hover;
mod observation;
mod reward;
mod snapshot;
mod termination;
#[cfg(test)]
mod tests;

pub use actions::{
    action_columns, ActionComponent, ActionRanges, ActionSet, ControlPeriod, MAX_ACTION_DIM,
};
pub use config::{EnvConfig, HoverConfig, RandomisationConfig};
pub use cruise::{
    CommandChange, CommandChanges, CommandProfile, CruiseConfig, CruiseSchedule, CruiseTrim,
    CRUISE_OBS_NAMES, MAX_COMMAND_CHANGES, MAX_SCHEDULE_SPEEDS,
};
pub use flower::{
    schroeder_phases, FlowerAxis, FlowerConfig, FlowerSignal, DEFAULT_FREQUENCIES_HZ,
    DEFAULT_LOWEST_AMPLITUDE_R, MAX_FLOWER_AMPLITUDE_R, MAX_FLOWER_FREQUENCY_HZ,
    MAX_FLOWER_SAMPLES,
};
pub use gusts::{GustLevel, GustParameters};
pub use hover::HoverReference;
pub use observation::{
    SensorConfig, AIRSPEED_OBS_NAMES, BASE_OBS_DIM, BASE_OBS_NAMES, FLOWER_OBS_NAMES,
};
pub use reward::{LateralTerms, RewardTerms, RewardWeights, N_TERMS, TERM_NAMES};
pub use termination::{TerminationConfig, TerminationReason};

use crate::config::ModelConfig;
use crate::error::{CoreError, CoreResult};
use crate::kinematics::{KinematicsTarget, WingModifiers};
use crate::math::{euler_321_from_quat, quat_from_euler_321};
use crate::sim::Simulator;
use crate::state::State;
use crate::units::Units;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What one control step produced.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOutcome {
    /// Weighted reward.
    pub reward: f64,
    /// The episode ended (tilt, box, or divergence: [`StepOutcome::reason`] says which).
    pub terminated: bool,
    /// The time limit was reached (and the episode did not terminate).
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
    /// The cruise task's commanded forward speed at the end of the step, m/s (0 without
    /// a `cruise` section).
    pub speed_command_mps: f64,
    /// The cruise task's inertial forward velocity less the command at the end of the
    /// step, m/s (0 without a `cruise` section).
    pub speed_error_mps: f64,
    /// Why the episode ended on this step ([`TerminationReason::None`] if it goes on):
    /// `terminated` exactly when the reason [`TerminationReason::is_terminal`], `truncated`
    /// (and not terminated) when it is [`TerminationReason::TimeLimit`].
    pub reason: TerminationReason,
    /// The true body state at the end of the step (SI; no sensor noise, no latency; the
    /// last finite one after a divergence).
    pub state: State,
    /// The same state as the analyses' 12 states ([`LINEAR_STATE_NAMES`]): u v w (U),
    /// p q r (U/c̄), 3-2-1 Euler angles roll pitch yaw (rad), and the position relative to
    /// the target X Y Z (R, inertial, z down).
    pub linear_state: [f64; 12],
}

/// Names of [`StepOutcome::linear_state`], in order (the analyses' 12 states).
pub const LINEAR_STATE_NAMES: [&str; 12] = [
    "u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw", "X", "Y", "Z",
];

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
    /// Where the flower rests (the head's position on the hover reference), inertial, m.
    flower_rest_m: Vector3<f64>,
    /// With a `cruise` section: the trim schedule across speed.
    cruise: Option<CruiseSchedule>,
    /// The episode's command profile (empty without a `cruise` section).
    profile: CommandProfile,
    /// The episode's randomisation of the zero action: the frequency factor and the
    /// stroke/feathering mean changes.
    episode_trim: (f64, WingModifiers),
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
    /// The body state.
    pub state: State,
    /// `[right, left]` wing angles `[φ, θ, α]`, rad.
    pub wing_angles_rad: [[f64; 3]; 2],
}

impl HoverEnv {
    /// A new environment, reset with `seed`. Solves the hover trim of `config` (see
    /// [`HoverReference`]); to build many environments of one model, compute the reference
    /// once and use [`HoverEnv::with_reference`].
    pub fn new(config: EnvConfig, seed: u64) -> CoreResult<Self> {
        config.validate()?;
        let reference = HoverReference::new(&config)?;
        Self::with_reference(config, reference, seed)
    }

    /// A new environment around a hover reference computed for `config` (an error if it
    /// belongs to another model), reset with `seed`.
    pub fn with_reference(
        config: EnvConfig,
        reference: HoverReference,
        seed: u64,
    ) -> CoreResult<Self> {
        config.validate()?;
        if !reference.belongs_to(&config) {
            return Err(CoreError::config(
                "hover",
                "the hover reference was computed for another model or hover setting",
            ));
        }
        let HoverReference {
            model: hover_model,
            start_state,
            cruise,
        } = reference;
        let sim = Simulator::new(&hover_model)?;
        let units = *sim.model().units();
        let steps_per_control = config.steps_per_control();
        let wingbeat_steps = config.model.integration.steps_per_wingbeat as f64;
        let max_control_steps = config.max_control_steps();
        let latency_steps = (config.sensors.latency_wingbeats * wingbeat_steps).round() as usize;
        let f = hover_model.kinematics.frequency_hz;
        let flower_rest_m = start_state.position
            + start_state.rotation() * sim.model().morphology().segments[0].center_body_m;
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
            flower_rest_m,
            cruise,
            profile: CommandProfile::default(),
            episode_trim: (1.0, WingModifiers::default()),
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
        if !self.steps_per_control.is_multiple_of(per_step) {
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

    /// Observation dimension: [`BASE_OBS_DIM`], the previous action, with a flower its
    /// position relative to the head (3), with a cruise section [`CRUISE_OBS_NAMES`] (4),
    /// with the airspeed sensor [`AIRSPEED_OBS_NAMES`] (3).
    pub fn obs_dim(&self) -> usize {
        let cruise = if self.config.cruise.is_some() {
            CRUISE_OBS_NAMES.len()
        } else {
            0
        };
        let airspeed = if self.config.sensors.airspeed {
            AIRSPEED_OBS_NAMES.len()
        } else {
            0
        };
        BASE_OBS_DIM + self.action_dim + self.flower_obs_dim() + cruise + airspeed
    }

    /// Observation entries of the flower: 3 with a `flower` section, else 0.
    pub fn flower_obs_dim(&self) -> usize {
        if self.config.flower.is_some() {
            FLOWER_OBS_NAMES.len()
        } else {
            0
        }
    }

    /// The reference position the reward and the termination measure against, inertial, m:
    /// the origin for the hover task, the flower's displacement `d(t) ê` for the flower task.
    pub fn target_position(&self) -> Vector3<f64> {
        self.target_position
    }

    /// The flower's position at `t_s` since the reset (its rest position, the head's on the
    /// hover reference, plus its displacement), inertial, m; `None` without a flower.
    pub fn flower_position(&self, t_s: f64) -> Option<Vector3<f64>> {
        self.config
            .flower
            .as_ref()
            .map(|f| self.flower_rest_m + f.displacement_vector_r(t_s) * self.units.length_m)
    }

    /// The target at `t_s`: the flower's displacement, or the origin.
    fn target_at(&self, t_s: f64) -> Vector3<f64> {
        match &self.config.flower {
            Some(f) => f.displacement_vector_r(t_s) * self.units.length_m,
            None => Vector3::zeros(),
        }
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
        let disturbances = self.draw_wind()?;
        let start = match (&self.config.cruise, &self.cruise) {
            (Some(c), Some(schedule)) => {
                let period = 1.0 / f;
                let horizon = self.config.termination.max_wingbeats * period;
                self.profile = c.draw_profile(&mut self.rng, period, horizon);
                schedule
                    .trim_at(self.profile.start_mps)
                    .map(|t| t.start_state)
                    .unwrap_or(self.start_state)
            }
            _ => self.start_state,
        };
        // fresh simulator state
        self.sim.set_time(0.0)?;
        self.sim.set_state(&start)?;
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
        self.episode_trim = (freq_factor, trim);
        self.nominal = match &self.cruise {
            Some(schedule) => schedule.nominal(self.profile.start_mps, freq_factor, trim),
            None => KinematicsTarget {
                frequency_hz: f * freq_factor,
                right: trim,
                left: trim,
            },
        };
        self.sim.blend_kinematics(self.nominal, 0.0)?;
        self.sim.set_wind(disturbances.wind);
        self.sim.clear_pulses();
        self.sim.set_random_pulses(disturbances.pulses);
        self.control_steps = 0;
        self.prev_action = [0.0; MAX_ACTION_DIM];
        self.target_position = self.target_at(0.0);
        for h in self.history.iter_mut() {
            *h = start;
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

    /// Displaces the state the current episode starts from, before its first step, by
    /// `delta` in the analyses' 12 states: body-axis velocities u, v, w (in U), angular
    /// velocities p, q, r (in U/c̄), 3-2-1 Euler angles roll, pitch, yaw (rad, added to the
    /// start attitude's) and position X, Y, Z (in R, inertial, z down). The target stays
    /// where it is (the origin, or the flower's displacement at t = 0). Errors after the episode's first step or for a non-finite entry.
    pub fn perturb_start(&mut self, delta: &[f64; 12]) -> CoreResult<()> {
        if self.control_steps > 0 {
            return Err(CoreError::InvalidState {
                field: "initial_perturbation".into(),
                reason: "only right after a reset".into(),
            });
        }
        if let Some(i) = delta.iter().position(|v| !v.is_finite()) {
            return Err(CoreError::InvalidState {
                field: format!("initial_perturbation[{i}]"),
                reason: format!("must be finite, got {}", delta[i]),
            });
        }
        let u = self.units;
        let mut y = *self.sim.state();
        for i in 0..3 {
            y.velocity[i] += delta[i] * u.velocity_mps;
            y.angular_velocity[i] += delta[3 + i] * u.angular_velocity_radps;
            y.position[i] += delta[9 + i] * u.length_m;
        }
        if delta[6..9].iter().any(|v| *v != 0.0) {
            let (yaw, pitch, roll) = euler_321_from_quat(&y.attitude);
            y.attitude = quat_from_euler_321(yaw + delta[8], pitch + delta[7], roll + delta[6]);
        }
        self.sim.set_state(&y)?;
        let start = *self.sim.state();
        for h in self.history.iter_mut() {
            *h = start;
        }
        Ok(())
    }

    /// One control step with a checked action. A diverging simulation
    /// ([`CoreError::Diverged`]) ends the episode (`terminated` and `diverged`), keeping the
    /// last finite state; any other simulator error is returned.
    pub fn step(&mut self, action: &[f64]) -> CoreResult<StepOutcome> {
        self.begin_step(action)?;
        for k in 1..=self.steps_per_control {
            let r = self.sim.step();
            if !self.after_rk4_step(k, r)? {
                break;
            }
        }
        Ok(self.finish_step(action))
    }

    /// The start of [`HoverEnv::step`]: checks the action and blends its kinematics in.
    pub(crate) fn begin_step(&mut self, action: &[f64]) -> CoreResult<()> {
        self.check_action(action)?;
        let target = self.action_to_target(action);
        let blend = self.config.blend_fraction * self.steps_per_control as f64 * self.sim.dt();
        self.sim.blend_kinematics(target, blend)?;
        if let Some(abdomen) = self.action_to_abdomen(action) {
            self.sim.blend_abdomen(abdomen, blend)?;
        }
        self.frames.clear();
        Ok(())
    }

    /// After RK4 step `k` (1-based) of a control step with result `r`: records the history
    /// and frames; a divergence ends the episode (returns false: no more steps), any other
    /// error is the caller's.
    pub(crate) fn after_rk4_step(&mut self, k: u32, r: CoreResult<()>) -> CoreResult<bool> {
        match r {
            Ok(()) => self.push_history(),
            // a genuine divergence ends the episode; any other error is the caller's
            Err(CoreError::Diverged { .. }) => {
                self.diverged = true;
                return Ok(false);
            }
            Err(e) => return Err(e),
        }
        if self.frame_every > 0 && k.is_multiple_of(self.frame_every) {
            self.frames.push(self.pose_sample());
        }
        Ok(true)
    }

    /// The simulator, for a batch stepping several environments' RK4 steps together
    /// (between [`HoverEnv::begin_step`] and [`HoverEnv::finish_step`]).
    pub(crate) fn simulator_mut(&mut self) -> &mut Simulator {
        &mut self.sim
    }

    /// The end of [`HoverEnv::step`] after its RK4 steps: reward, termination, truncation.
    pub(crate) fn finish_step(&mut self, action: &[f64]) -> StepOutcome {
        self.control_steps += 1;
        if self.config.flower.is_some() {
            self.target_position = self.target_at(self.sim.time());
        }
        if self.cruise.is_some() {
            self.nominal = self.cruise_nominal(self.control_steps);
        }
        let mut out = self.evaluate(action);
        self.prev_action[..self.action_dim].copy_from_slice(action);
        for v in self.prev_action[..self.action_dim].iter_mut() {
            *v = v.clamp(-1.0, 1.0);
        }
        out.truncated = !out.terminated && self.control_steps >= self.max_control_steps;
        if out.truncated {
            out.reason = TerminationReason::TimeLimit;
        }
        out
    }

    /// The true state now as the analyses' 12 states ([`StepOutcome::linear_state`]): the
    /// position relative to the current target.
    pub fn linear_state(&self) -> [f64; 12] {
        let y = self.sim.state();
        let u = &self.units;
        let (yaw, pitch, roll) = euler_321_from_quat(&y.attitude);
        let mut out = [0.0; 12];
        for i in 0..3 {
            out[i] = y.velocity[i] / u.velocity_mps;
            out[3 + i] = y.angular_velocity[i] / u.angular_velocity_radps;
            out[9 + i] = (y.position[i] - self.target_position[i]) / u.length_m;
        }
        out[6] = roll;
        out[7] = pitch;
        out[8] = yaw;
        out
    }

    /// Reward, termination and diagnostics of the current state after `action`.
    fn evaluate(&self, action: &[f64]) -> StepOutcome {
        let y = self.sim.state();
        let u = &self.units;
        let (pos, v, w) = (y.position, y.velocity, y.angular_velocity);
        let rot = y.rotation();
        let cruise = self.cruise_measures(y);
        let (tilt, err, velocity) = match &cruise {
            Some(c) => (
                c.tilt_rad,
                c.cross_track_r,
                c.velocity_error_u.norm_squared(),
            ),
            None => (
                rot[(2, 2)].clamp(-1.0, 1.0).acos(),
                (pos - self.target_position).norm() / u.length_m,
                (v / u.velocity_mps).norm_squared(),
            ),
        };
        let n = self.action_dim as f64;
        let mut terms = RewardTerms {
            position: err * err,
            attitude: tilt * tilt,
            velocity,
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
        let weights = &self.config.reward;
        let reward = if weights.has_lateral() && cruise.is_none() {
            // the horizontal unit vector across the heading (to the right, z down)
            let heading = rot[(1, 0)].atan2(rot[(0, 0)]);
            let lateral_axis = Vector3::new(-heading.sin(), heading.cos(), 0.0);
            let lateral = LateralTerms {
                position_r: (pos - self.target_position).dot(&lateral_axis) / u.length_m,
                velocity_u: (rot * v).dot(&lateral_axis) / u.velocity_mps,
            };
            weights.reward_lateral(&terms, &lateral)
        } else {
            weights.reward(&terms)
        };
        let mut reason = TerminationReason::classify(
            &self.config.termination,
            self.diverged,
            tilt.to_degrees(),
            err,
        );
        let (speed_command_mps, speed_error_mps) = match (&cruise, &self.config.cruise) {
            (Some(m), Some(c)) => {
                if reason == TerminationReason::None
                    && m.speed_error_mps.abs() > c.max_speed_error_mps
                {
                    reason = TerminationReason::Speed;
                }
                (m.command_mps, m.speed_error_mps)
            }
            _ => (0.0, 0.0),
        };
        StepOutcome {
            reward,
            terminated: reason.is_terminal(),
            truncated: false,
            diverged: self.diverged,
            terms,
            tilt_deg: tilt.to_degrees(),
            position_error_r: err,
            wingbeats: self.sim.time() / u.time_s,
            speed_command_mps,
            speed_error_mps,
            reason,
            state: *y,
            linear_state: self.linear_state(),
        }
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
