//! Disturbances: body-frame force/moment pulses (MODEL.md §6) and inertial-frame wind
//! (steady wind, discrete "1 − cosine" gusts and continuous Dryden turbulence), and the
//! random disturbances of an episode, drawn lazily so that their memory does not grow with
//! the horizon.
//!
//! One concept per file:
//!
//! * [`pulse`]: the cubic smooth step and [`ForcePulse`], a force and moment fixed in the
//!   **body frame** (x forward, y towards the right wing tip, z down; origin at the body
//!   centre of mass), rising 0 → 1 over the first half of its duration and falling back over
//!   the second half;
//! * [`study`]: [`StudyDisturbance`], the six sets of the study (2 W and 0.1 W c̄, table N);
//! * [`wind`]: [`WindConfig`] and [`WindField`], the wind velocity in the **inertial frame**
//!   (X, Y horizontal, Z down; m/s) as a function of time only: steady wind + gusts +
//!   turbulence;
//! * [`gust`]: one discrete "1 − cosine" gust ([`GustConfig`]) and sums of them;
//! * [`dryden`]: the Dryden turbulence parameters and spectra ([`DrydenConfig`]);
//! * [`turbulence`]: the sampled random-phase realisation of a [`DrydenConfig`];
//! * [`fft`]: the inverse FFT it uses (radix-4, twiddles cached per thread);
//! * [`schedule`]: the random gusts and pulses of an episode ([`EpisodeDisturbances`]),
//!   drawn in fixed-length blocks on demand.
//!
//! The wind is **spatially uniform over the moth**: its span is about 0.1 m while the gust
//! and turbulence length scales are metres, so every blade element sees the same wind at a
//! given instant (components whose wavelength V/f is comparable to the span are represented
//! only in this uniform sense; their share of the variance is small at the defaults). The
//! aerodynamics subtract it from the velocity of each strip's aerodynamic point (MODEL.md
//! §4). Evaluation ([`WindField::velocity`], [`WindField::acceleration`]) is O(1),
//! allocation-free on the stepping path and a pure function of `(config, t)`, so a simulator
//! may be checkpointed and restarted at any time, and an RK4 integrator may sample it at any
//! sub-step.

pub mod dryden;
pub mod fft;
pub mod gust;
pub mod pulse;
pub mod schedule;
pub mod study;
pub mod turbulence;
pub mod wind;

#[cfg(test)]
mod properties;

pub use dryden::{
    DrydenConfig, DEFAULT_TURBULENCE_AIRSPEED_MPS, DEFAULT_TURBULENCE_INTENSITY_MPS,
    DEFAULT_TURBULENCE_LENGTH_SCALE_M, DEFAULT_TURBULENCE_MAX_FREQUENCY_HZ,
    DEFAULT_TURBULENCE_PERIOD_S, DEFAULT_TURBULENCE_SEED, TURBULENCE_MAX_GRID_POINTS,
    TURBULENCE_POINTS_PER_TOP_PERIOD,
};
pub use gust::GustConfig;
pub use pulse::{smooth_step, ForcePulse, PulseSchedule};
pub use schedule::{
    EpisodeDisturbances, GustParameters, PulseStream, RandomDisturbances, EVENT_BLOCK_S,
    MAX_EVENT_RATE_HZ, MAX_GUST_DURATION_S, SCENARIO_STREAM_VERSION,
};
pub use study::{StudyDisturbance, STUDY_FORCE_W, STUDY_MOMENT_W_CBAR};
pub use wind::{WindConfig, WindField};

use crate::error::{CoreError, CoreResult};

/// Axis labels of the error messages.
const AXES: [&str; 3] = ["x", "y", "z"];

/// `prefix.name`, or `name` when the prefix is empty.
fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

/// Checks that every component of `v` is finite; the error names `field` and the axis.
fn check_finite3(field: &str, v: &[f64; 3]) -> CoreResult<()> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(CoreError::config(
                field,
                format!("component {i} ({}) must be finite, got {x}", AXES[i]),
            ));
        }
    }
    Ok(())
}

/// Constants and helpers shared by the unit tests of the submodules.
#[cfg(test)]
pub(crate) mod test_support {
    use crate::error::{CoreError, CoreResult};

    /// Standard gravity, m/s².
    pub const G: f64 = 9.80665;
    /// Total mass of the default moth, kg.
    pub const TOTAL_MASS_KG: f64 = 1456.33e-6;
    /// Mean chord c̄ of the default wing, m.
    pub const CBAR_M: f64 = 18.09e-3;
    /// One wingbeat at the study's 29.46 Hz, s.
    pub const WINGBEAT_S: f64 = 1.0 / 29.46;

    /// Weight W of the default moth, N.
    pub fn weight() -> f64 {
        TOTAL_MASS_KG * G
    }

    /// The wind field of `cfg` alone.
    pub fn turbulent_field(cfg: super::DrydenConfig) -> super::WindField {
        super::WindField::new(&super::WindConfig {
            turbulence: Some(cfg),
            ..Default::default()
        })
        .unwrap()
    }

    /// The field of a [`CoreError::Config`]; panics on anything else.
    pub fn config_field(r: CoreResult<()>) -> String {
        match r {
            Err(CoreError::Config { field, .. }) => field,
            other => panic!("expected a Config error, got {other:?}"),
        }
    }
}
