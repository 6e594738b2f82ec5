//! The per-episode disturbances: named gust levels, their parameters, and the draw of
//! an episode's wind field and pulses from its random stream.

use super::HoverEnv;
use crate::disturbance::{ForcePulse, GustConfig, StudyDisturbance, WindConfig, WindField};
use crate::error::CoreResult;
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, UnitSphere};
use serde::{Deserialize, Serialize};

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

impl HoverEnv {
    /// Draws the episode's wind field and pulses.
    pub(super) fn draw_wind(&mut self) -> CoreResult<(WindField, Vec<ForcePulse>)> {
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
}

fn poisson(rng: &mut ChaCha8Rng, mean: f64) -> usize {
    if mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean)
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0)
}
