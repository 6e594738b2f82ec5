//! The cruise (speed-holding) task component: the body must track a commanded forward
//! velocity that changes in steps or ramps during an episode.
//!
//! With a `cruise` section in [`super::EnvConfig`]:
//! - the environment's reference holds a **trim schedule**: the level forward-flight trim
//!   ([`crate::analysis::trim`], a0 of φ and the frequency solved with the pitch free, a0 of
//!   α held at the hover trim's) at each of `schedule_speeds_mps`, each solved from the
//!   hover trim;
//! - every episode draws a **command profile** (after the gusts, from the episode's random
//!   stream): it starts at one of the schedule speeds in `[min_speed_mps, max_speed_mps]`,
//!   on that trim's periodic orbit, and every `segment_wingbeats` the command changes to a
//!   new speed drawn uniformly in the range, by a step or by a linear ramp over
//!   `ramp_wingbeats` (`changes`);
//! - the zero action holds the schedule's kinematics at the current command (stroke mean
//!   and frequency interpolated linearly in speed between the trims), so the open loop is
//!   the trim schedule and the actions act around it;
//! - the reward's velocity term is the squared error of the inertial velocity from
//!   `(V_cmd, 0, 0)`, its attitude term the tilt from the schedule's mean attitude at the
//!   body's own forward speed (also what the tilt termination measures: a step of the
//!   command does not tilt the reference under the body), its position term the
//!   cross-track distance from the flight line (the start's inertial x axis: the
//!   along-track position is free); a forward speed error beyond `max_speed_error_mps`
//!   terminates (reason `speed`);
//! - the observation gains the command and the inertial velocity error.
//!
//! Without it the task is the hover (or flower) task, unchanged.

use super::HoverEnv;
use crate::analysis::trim::{TrimOptions, TrimResult, TrimVariable, MAX_SPEED_MPS};
use crate::config::ModelConfig;
use crate::error::{require_in_range, require_positive, CoreError, CoreResult};
use crate::kinematics::{KinematicsTarget, WingModifiers};
use crate::math::{euler_321_from_quat, quat_from_euler_321, quat_to_matrix};
use crate::sim::Simulator;
use crate::state::State;
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Most speeds a trim schedule may list (each is a trim solve at construction).
pub const MAX_SCHEDULE_SPEEDS: usize = 64;
/// Most command changes one episode draws (later segments hold the last command).
pub const MAX_COMMAND_CHANGES: usize = 4096;
/// Names of the cruise-task observation entries (after the previous action): the commanded forward speed, and the inertial
/// velocity less `(V_cmd, 0, 0)`, x (forward), y (right), z (down); all in U.
pub const CRUISE_OBS_NAMES: [&str; 4] = [
    "speed_command",
    "velocity_error_x",
    "velocity_error_y",
    "velocity_error_z",
];

/// How the command changes between segments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CommandChanges {
    /// Every change is a step.
    Steps,
    /// Every change is a linear ramp over `ramp_wingbeats`.
    Ramps,
    /// Each change is a step or a ramp with equal probability (drawn per change).
    #[default]
    Mixed,
}

/// The cruise task: the trim schedule and the command profile's distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CruiseConfig {
    /// Forward speeds of the trim schedule, m/s: strictly increasing, at least 2, at most
    /// [`MAX_SCHEDULE_SPEEDS`], within ±10 m/s. Default 0, 0.5, …, 3 (the forward trim
    /// converges to 5 m/s; above 3 m/s the frequency rises far beyond the animal's).
    pub schedule_speeds_mps: Vec<f64>,
    /// Lowest command, m/s, within the schedule. Default 0.
    pub min_speed_mps: f64,
    /// Highest command, m/s, within the schedule and ≥ `min_speed_mps`. Default 3.
    pub max_speed_mps: f64,
    /// The first command (and the trim orbit the episode starts on), m/s: one of the
    /// schedule speeds in the range. Default none: drawn uniformly among them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_speed_mps: Option<f64>,
    /// Hover wingbeats between command changes, ≥ 1. Default 30.
    pub segment_wingbeats: f64,
    /// Steps, ramps or both. Default `mixed`.
    pub changes: CommandChanges,
    /// Duration of a ramp, hover wingbeats, in [0, `segment_wingbeats`]. Default 15.
    pub ramp_wingbeats: f64,
    /// Terminate when the inertial forward velocity differs from the command by more than
    /// this, m/s (> 0). Default 3.5: beyond the default command range, so no change of the
    /// command alone ends an episode (a guard against flying away).
    pub max_speed_error_mps: f64,
}

impl Default for CruiseConfig {
    fn default() -> Self {
        CruiseConfig {
            schedule_speeds_mps: (0..=6).map(|i| 0.5 * i as f64).collect(),
            min_speed_mps: 0.0,
            max_speed_mps: 3.0,
            start_speed_mps: None,
            segment_wingbeats: 30.0,
            changes: CommandChanges::Mixed,
            ramp_wingbeats: 15.0,
            max_speed_error_mps: 3.5,
        }
    }
}

impl CruiseConfig {
    /// Checks every field; errors name it as `cruise.<field>`.
    pub fn validate(&self) -> CoreResult<()> {
        let s = &self.schedule_speeds_mps;
        if s.len() < 2 || s.len() > MAX_SCHEDULE_SPEEDS {
            return Err(CoreError::config(
                "cruise.schedule_speeds_mps",
                format!(
                    "must list 2 to {MAX_SCHEDULE_SPEEDS} speeds, got {}",
                    s.len()
                ),
            ));
        }
        for (i, v) in s.iter().enumerate() {
            let field = format!("cruise.schedule_speeds_mps[{i}]");
            require_in_range(&field, *v, -MAX_SPEED_MPS, MAX_SPEED_MPS)?;
            if i > 0 && *v <= s[i - 1] {
                return Err(CoreError::config(
                    field,
                    format!("must be strictly increasing: {v} after {}", s[i - 1]),
                ));
            }
        }
        let (lo, hi) = (s[0], s[s.len() - 1]);
        require_in_range("cruise.min_speed_mps", self.min_speed_mps, lo, hi)?;
        require_in_range(
            "cruise.max_speed_mps",
            self.max_speed_mps,
            self.min_speed_mps,
            hi,
        )?;
        if let Some(v) = self.start_speed_mps {
            if !(s.contains(&v) && v >= self.min_speed_mps && v <= self.max_speed_mps) {
                return Err(CoreError::config(
                    "cruise.start_speed_mps",
                    format!(
                        "must be one of the schedule speeds within [{}, {}], got {v}",
                        self.min_speed_mps, self.max_speed_mps
                    ),
                ));
            }
        } else if self.start_candidates().is_empty() {
            return Err(CoreError::config(
                "cruise.min_speed_mps",
                "no schedule speed lies in [min_speed_mps, max_speed_mps] to start from",
            ));
        }
        require_in_range(
            "cruise.segment_wingbeats",
            self.segment_wingbeats,
            1.0,
            1.0e6,
        )?;
        require_in_range(
            "cruise.ramp_wingbeats",
            self.ramp_wingbeats,
            0.0,
            self.segment_wingbeats,
        )?;
        require_positive("cruise.max_speed_error_mps", self.max_speed_error_mps)?;
        require_in_range(
            "cruise.max_speed_error_mps",
            self.max_speed_error_mps,
            0.0,
            2.0 * MAX_SPEED_MPS,
        )
    }

    /// The schedule speeds an episode may start at (within the command range).
    fn start_candidates(&self) -> Vec<f64> {
        self.schedule_speeds_mps
            .iter()
            .copied()
            .filter(|v| *v >= self.min_speed_mps && *v <= self.max_speed_mps)
            .collect()
    }

    /// The trim options of the schedule's trim at `speed_mps` (from the hover trim's
    /// kinematics, at `steps_per_wingbeat`).
    pub fn trim_options(speed_mps: f64, steps_per_wingbeat: u32) -> TrimOptions {
        TrimOptions {
            variables: vec![TrimVariable::PhiA0, TrimVariable::FrequencyHz],
            free_pitch: true,
            steps_per_wingbeat,
            speed_mps,
            ..TrimOptions::default()
        }
    }

    /// Draws an episode's command profile (`period_s` the hover wingbeat, `horizon_s` the
    /// episode's length): the start speed, then per change its speed and (`mixed`) kind.
    pub fn draw_profile(
        &self,
        rng: &mut ChaCha8Rng,
        period_s: f64,
        horizon_s: f64,
    ) -> CommandProfile {
        let start = match self.start_speed_mps {
            Some(v) => v,
            None => {
                let c = self.start_candidates();
                c[rng.random_range(0..c.len())]
            }
        };
        let segment_s = self.segment_wingbeats * period_s;
        let n = ((horizon_s / segment_s).floor() as usize).min(MAX_COMMAND_CHANGES);
        let mut changes = Vec::with_capacity(n);
        let mut from = start;
        for i in 0..n {
            let to = self.min_speed_mps
                + (self.max_speed_mps - self.min_speed_mps) * rng.random::<f64>();
            let ramp = match self.changes {
                CommandChanges::Steps => false,
                CommandChanges::Ramps => true,
                CommandChanges::Mixed => rng.random::<bool>(),
            };
            changes.push(CommandChange {
                time_s: (i + 1) as f64 * segment_s,
                from_mps: from,
                to_mps: to,
                ramp_s: if ramp {
                    self.ramp_wingbeats * period_s
                } else {
                    0.0
                },
            });
            from = to;
        }
        CommandProfile {
            start_mps: start,
            changes,
        }
    }
}

/// One change of the command: from `from_mps` to `to_mps` starting at `time_s`, over
/// `ramp_s` (0: a step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandChange {
    /// When the change starts, s since the reset.
    pub time_s: f64,
    /// The command before, m/s.
    pub from_mps: f64,
    /// The command after, m/s.
    pub to_mps: f64,
    /// Ramp duration, s (0: a step).
    pub ramp_s: f64,
}

/// An episode's commanded forward speed as a function of time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CommandProfile {
    /// The first command, m/s.
    pub start_mps: f64,
    /// The changes, in time order.
    pub changes: Vec<CommandChange>,
}

impl CommandProfile {
    /// The commanded forward speed at `t_s` since the reset, m/s.
    pub fn speed_at(&self, t_s: f64) -> f64 {
        let mut v = self.start_mps;
        for c in &self.changes {
            if t_s < c.time_s {
                break;
            }
            v = if c.ramp_s > 0.0 && t_s < c.time_s + c.ramp_s {
                c.from_mps + (c.to_mps - c.from_mps) * (t_s - c.time_s) / c.ramp_s
            } else {
                c.to_mps
            };
        }
        v
    }
}

/// The forward trim at one schedule speed.
#[derive(Debug, Clone, PartialEq)]
pub struct CruiseTrim {
    /// The trim's speed, m/s.
    pub speed_mps: f64,
    /// Its mean stroke angle less the hover trim's, rad.
    pub stroke_offset_rad: f64,
    /// Its wingbeat frequency, Hz.
    pub frequency_hz: f64,
    /// The state at the start of a downstroke on its periodic orbit, SI.
    pub start_state: State,
    /// The wingbeat mean of the 3-2-1 pitch angle on its orbit, rad.
    pub mean_pitch_rad: f64,
}

/// The trim schedule across forward speed ([`CruiseConfig::schedule_speeds_mps`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CruiseSchedule {
    /// One trim per schedule speed, in speed order.
    pub trims: Vec<CruiseTrim>,
}

/// The right wing's stroke angle φ at phase 0 (t = 0) of `cfg`'s kinematics, rad.
fn stroke_at_phase_zero(cfg: &ModelConfig) -> CoreResult<f64> {
    Ok(Simulator::new(cfg)?.kinematics().evaluate(0.0)[0].angle[0])
}

impl CruiseSchedule {
    /// The schedule of `cruise` around the hover trim `hover` (the trimmed model; its
    /// orbit `hover_orbit` starting at `hover_start`), each speed's trim computed by
    /// `trim` from it (V = 0: the hover orbit itself). An error names the speed whose trim did not converge.
    pub fn build(
        cruise: &CruiseConfig,
        hover: &ModelConfig,
        hover_start: &State,
        hover_orbit: &[State],
        steps_per_wingbeat: u32,
        mut trim: impl FnMut(&ModelConfig, &TrimOptions) -> CoreResult<TrimResult>,
    ) -> CoreResult<Self> {
        let hover_stroke = stroke_at_phase_zero(hover)?;
        let mut trims = Vec::with_capacity(cruise.schedule_speeds_mps.len());
        for (i, &v) in cruise.schedule_speeds_mps.iter().enumerate() {
            if v == 0.0 {
                trims.push(CruiseTrim {
                    speed_mps: 0.0,
                    stroke_offset_rad: 0.0,
                    frequency_hz: hover.kinematics.frequency_hz,
                    start_state: *hover_start,
                    mean_pitch_rad: mean_pitch(hover_orbit),
                });
                continue;
            }
            let options = CruiseConfig::trim_options(v, steps_per_wingbeat);
            let r = trim(hover, &options)?;
            if !r.converged {
                return Err(CoreError::NotConverged {
                    analysis: format!("forward trim of cruise.schedule_speeds_mps[{i}] = {v} m/s"),
                    reason: format!(
                        "residual {:.3e} (narrow the schedule to the trimmable speeds)",
                        r.residual
                    ),
                });
            }
            trims.push(CruiseTrim {
                speed_mps: v,
                // the trim changes a0 of φ only (in the set's own sign convention): the
                // stroke angles differ by the change of the mean at every phase
                stroke_offset_rad: stroke_at_phase_zero(&r.config)? - hover_stroke,
                frequency_hz: r.config.kinematics.frequency_hz,
                start_state: r.initial_state,
                mean_pitch_rad: mean_pitch(&r.orbit_states),
            });
        }
        Ok(CruiseSchedule { trims })
    }

    /// The trim at exactly `speed_mps`, if it is a schedule speed.
    pub fn trim_at(&self, speed_mps: f64) -> Option<&CruiseTrim> {
        self.trims.iter().find(|t| t.speed_mps == speed_mps)
    }

    /// `(stroke offset rad, frequency Hz, mean pitch rad)` at `speed_mps`: linear between
    /// the neighbouring trims, held beyond the ends.
    pub fn interpolate(&self, speed_mps: f64) -> (f64, f64, f64) {
        let t = &self.trims;
        let at = |k: &CruiseTrim| (k.stroke_offset_rad, k.frequency_hz, k.mean_pitch_rad);
        if speed_mps <= t[0].speed_mps {
            return at(&t[0]);
        }
        let last = &t[t.len() - 1];
        if speed_mps >= last.speed_mps {
            return at(last);
        }
        let j = t.partition_point(|k| k.speed_mps <= speed_mps);
        let (a, b) = (&t[j - 1], &t[j]);
        let w = (speed_mps - a.speed_mps) / (b.speed_mps - a.speed_mps);
        let lerp = |x: f64, y: f64| x + w * (y - x);
        (
            lerp(a.stroke_offset_rad, b.stroke_offset_rad),
            lerp(a.frequency_hz, b.frequency_hz),
            lerp(a.mean_pitch_rad, b.mean_pitch_rad),
        )
    }

    /// The zero action's kinematics at `speed_mps`, with the episode's randomisation
    /// (`frequency_factor` on the frequency, `trim` added to both wings' modifiers).
    pub fn nominal(
        &self,
        speed_mps: f64,
        frequency_factor: f64,
        trim: WingModifiers,
    ) -> KinematicsTarget {
        let (stroke, f, _) = self.interpolate(speed_mps);
        let wing = WingModifiers {
            stroke_offset_rad: trim.stroke_offset_rad + stroke,
            ..trim
        };
        KinematicsTarget {
            frequency_hz: f * frequency_factor,
            right: wing,
            left: wing,
        }
    }
}

/// The mean 3-2-1 pitch angle over the orbit nodes `orbit` (the last node, a repeat of the
/// first, left out), rad.
fn mean_pitch(orbit: &[State]) -> f64 {
    let n = orbit.len().saturating_sub(1).max(1);
    orbit
        .iter()
        .take(n)
        .map(|y| euler_321_from_quat(&y.attitude).1)
        .sum::<f64>()
        / n as f64
}

/// What the cruise task measures of a state ([`HoverEnv::cruise_measures`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CruiseMeasures {
    /// The command, m/s.
    pub command_mps: f64,
    /// Inertial forward velocity less the command, m/s.
    pub speed_error_mps: f64,
    /// Inertial velocity less `(V_cmd, 0, 0)`, in U.
    pub velocity_error_u: Vector3<f64>,
    /// Angle between the body z axis and the schedule's mean attitude at the body's
    /// inertial forward speed (pitch only, heading along inertial x), rad.
    pub tilt_rad: f64,
    /// Distance from the flight line (the inertial x axis through the start), in R.
    pub cross_track_r: f64,
}

impl HoverEnv {
    /// The episode's command profile (empty without a `cruise` section).
    pub fn command_profile(&self) -> &CommandProfile {
        &self.profile
    }

    /// The trim schedule (with a `cruise` section).
    pub fn cruise_schedule(&self) -> Option<&CruiseSchedule> {
        self.cruise.as_ref()
    }

    /// The time the command is read at after `control_steps` control steps, s: the
    /// control-step clock (a whole number of control periods, not the integrator's sum).
    pub(super) fn command_time(&self, control_steps: u64) -> f64 {
        control_steps as f64 * f64::from(self.steps_per_control) * self.sim.dt()
    }

    /// The commanded forward speed after `control_steps` control steps, m/s.
    pub fn speed_command_at_step(&self, control_steps: u64) -> f64 {
        self.profile.speed_at(self.command_time(control_steps))
    }

    /// The zero action's kinematics after `control_steps` control steps (the schedule at
    /// the command then, with the episode's randomisation); the nominal of a non-cruise
    /// environment otherwise.
    pub(super) fn cruise_nominal(&self, control_steps: u64) -> KinematicsTarget {
        match &self.cruise {
            Some(schedule) => {
                let (factor, trim) = self.episode_trim;
                schedule.nominal(self.speed_command_at_step(control_steps), factor, trim)
            }
            None => self.nominal,
        }
    }

    /// The cruise task's measures of `y` at the current command; `None` without a
    /// `cruise` section.
    pub(super) fn cruise_measures(&self, y: &State) -> Option<CruiseMeasures> {
        let schedule = self.cruise.as_ref()?;
        let command = self.speed_command_at_step(self.control_steps);
        let u = &self.units;
        let rot = y.rotation();
        let earth = rot * y.velocity;
        let error = earth - Vector3::new(command, 0.0, 0.0);
        // the attitude of the trim at the body's own forward speed (held beyond the
        // schedule): no jump when the command steps
        let (_, _, pitch) = schedule.interpolate(earth[0]);
        let reference = quat_to_matrix(&quat_from_euler_321(0.0, pitch, 0.0));
        let cos_tilt = rot.column(2).dot(&reference.column(2));
        Some(CruiseMeasures {
            command_mps: command,
            speed_error_mps: error[0],
            velocity_error_u: error / u.velocity_mps,
            tilt_rad: cos_tilt.clamp(-1.0, 1.0).acos(),
            cross_track_r: y.position.yz().norm() / u.length_m,
        })
    }
}

#[cfg(test)]
#[path = "cruise_tests.rs"]
mod cruise_tests;
