//! The observation: what the sensors show (with noise and latency), and its names.

use super::{EnvConfig, HoverEnv};
use crate::state::State;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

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

/// Names of the flower-task observation entries (after the previous action): the flower's
/// position relative to the head, inertial X, Y, Z, in R.
pub const FLOWER_OBS_NAMES: [&str; 3] = ["flower_x", "flower_y", "flower_z"];

/// Names of the airspeed observation entries ([`SensorConfig::airspeed`], last): the body's
/// velocity relative to the air in body axes, in U.
pub const AIRSPEED_OBS_NAMES: [&str; 3] = ["airspeed_u", "airspeed_v", "airspeed_w"];

/// Whether a flag is off (serde: a default `airspeed` is not serialised).
fn is_false(v: &bool) -> bool {
    !*v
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
    /// Noise on the position error (and the flower's relative position), in R. Default 0.
    pub position_noise: f64,
    /// Sensing latency, wingbeats (rounded to whole RK4 steps): the observation shows the
    /// body (and the flower) as it was this long ago (the moth's antennal loop ~0.5, visual 1–3). Default 0.
    pub latency_wingbeats: f64,
    /// An airflow sensor (the moth's antennae): the observation ends with the body's
    /// velocity relative to the air, body axes u, v, w, in U ([`AIRSPEED_OBS_NAMES`]; body
    /// velocity less the wind, seen with the latency and the velocity noise). It shows the
    /// gust the ground-relative velocity only reveals once it has moved the moth. Default
    /// false (left out of the serialised configuration then).
    #[serde(skip_serializing_if = "is_false")]
    pub airspeed: bool,
}

impl HoverEnv {
    pub(super) fn push_history(&mut self) {
        if self.latency_steps == 0 {
            return;
        }
        self.history_head = (self.history_head + 1) % self.history.len();
        self.history[self.history_head] = *self.sim.state();
    }

    /// The time the sensors see, s: now less the latency, not before the reset.
    fn sensed_time(&self) -> f64 {
        (self.sim.time() - self.latency_steps as f64 * self.sim.dt()).max(0.0)
    }

    /// The state the sensors see (delayed by the latency).
    fn sensed_state(&self) -> State {
        if self.latency_steps == 0 {
            return *self.sim.state();
        }
        let n = self.history.len();
        self.history[(self.history_head + 1) % n]
    }

    /// Writes the observation into `out` (length [`HoverEnv::obs_dim`]):
    /// `[u, v, w]/U, [p, q, r]/(U/c̄), gravity direction in body axes (3), sin ψ, cos ψ,
    /// position error (inertial X, Y, Z)/R, sin ϕ, cos ϕ (wingbeat phase), previous action`,
    /// with a flower `(flower − head)` (inertial X, Y, Z)/R, with a cruise section the
    /// command and the inertial velocity error (U; seen with the latency and the velocity
    /// noise, the command as it is now; error_x is 0). The position error and the
    /// flower term are both seen with the latency (body and flower as they were) and the
    /// position noise.
    pub fn observe(&mut self, out: &mut [f32]) {
        let y = self.sensed_state();
        let sensed_flower = self
            .flower_position(self.sensed_time())
            .map(|f| (f, self.target_at(self.sensed_time())));
        let target = match sensed_flower {
            Some((_, t)) => t,
            None => self.target_position,
        };
        let u = self.units;
        let rot = y.rotation();
        let heading = rot[(1, 0)].atan2(rot[(0, 0)]);
        let phase = self.sim.kinematics().phase(self.sim.time());
        let cruise = self.cruise_measures(&y);
        // the velocity relative to the air (body axes, m/s) and where it goes
        let airspeed = self.config.sensors.airspeed.then(|| {
            let wind = self.sim.wind().velocity(self.sensed_time());
            (
                y.velocity - rot.transpose() * wind,
                self.obs_dim() - AIRSPEED_OBS_NAMES.len(),
            )
        });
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
            o[i] = y.velocity[i] / u.velocity_mps + noise(s.velocity_noise);
            o[3 + i] =
                y.angular_velocity[i] / u.angular_velocity_radps + noise(s.angular_velocity_noise);
            o[6 + i] = rot[(2, i)] + noise(s.attitude_noise);
            o[11 + i] = (y.position[i] - target[i]) / u.length_m + noise(s.position_noise);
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
        if let Some(c) = cruise {
            // the along-track position is not part of the cruise task
            out[11] = 0.0;
            let base = BASE_OBS_DIM + self.action_dim;
            out[base] = (c.command_mps / u.velocity_mps) as f32;
            for i in 0..3 {
                let e = c.velocity_error_u[i] + noise(s.velocity_noise);
                out[base + 1 + i] = e as f32;
            }
        }
        if let Some((flower, _)) = sensed_flower {
            let head = y.position + rot * self.sim.model().morphology().segments[0].center_body_m;
            let base = BASE_OBS_DIM + self.action_dim;
            for i in 0..3 {
                let rel = (flower[i] - head[i]) / u.length_m + noise(s.position_noise);
                out[base + i] = rel as f32;
            }
        }
        if let Some((air, base)) = airspeed {
            for i in 0..3 {
                let a = air[i] / u.velocity_mps + noise(s.velocity_noise);
                out[base + i] = a as f32;
            }
        }
    }

    /// Names of the observation components ([`EnvConfig::obs_names`]).
    pub fn obs_names(&self) -> Vec<String> {
        self.config.obs_names()
    }
}

impl EnvConfig {
    /// Names of the observation components of an environment of this configuration:
    /// [`BASE_OBS_NAMES`], `previous_<action>` per action, with a flower
    /// [`FLOWER_OBS_NAMES`], with a cruise section [`super::CRUISE_OBS_NAMES`], with the
    /// airspeed sensor [`AIRSPEED_OBS_NAMES`].
    pub fn obs_names(&self) -> Vec<String> {
        let mut names: Vec<String> = BASE_OBS_NAMES.iter().map(|s| s.to_string()).collect();
        for n in self.action_set.names() {
            names.push(format!("previous_{n}"));
        }
        if self.flower.is_some() {
            names.extend(FLOWER_OBS_NAMES.iter().map(|s| s.to_string()));
        }
        if self.cruise.is_some() {
            names.extend(super::CRUISE_OBS_NAMES.iter().map(|s| s.to_string()));
        }
        if self.sensors.airspeed {
            names.extend(AIRSPEED_OBS_NAMES.iter().map(|s| s.to_string()));
        }
        names
    }
}
