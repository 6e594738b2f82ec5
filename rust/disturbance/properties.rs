//! Property tests (proptest, fixed seed and case budget) of the wind and of the random
//! disturbances: any wind configuration validates or names its field, never panics, and a
//! valid one gives finite wind at any finite time; any random-disturbance parameters within
//! the validated bounds, at any horizon, draw without panicking, hold bounded memory and
//! give finite forces and wind.

use nalgebra::Vector3;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::test_support::{weight, CBAR_M, WINGBEAT_S};
use super::{
    DrydenConfig, GustConfig, GustParameters, RandomDisturbances, WindConfig, WindField,
    MAX_EVENT_RATE_HZ, MAX_GUST_DURATION_S,
};
use crate::error::CoreError;
use crate::properties::{any_float, config};

fn dryden() -> impl Strategy<Value = DrydenConfig> {
    (
        prop::array::uniform3(any_float()),
        prop::array::uniform3(any_float()),
        (any_float(), any::<u64>(), any_float()),
        (any_float(), any_float()),
    )
        .prop_map(
            |(intensity, length, (airspeed, seed, period), (fmax, heading))| DrydenConfig {
                intensity_mps: intensity,
                length_scale_m: length,
                airspeed_mps: airspeed,
                seed,
                period_s: period,
                max_frequency_hz: fmax,
                convection_heading_rad: heading,
            },
        )
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn any_wind_config_validates_or_names_its_field(
        steady in prop::array::uniform3(any_float()),
        gust in (any_float(), any_float(), prop::array::uniform3(any_float())),
        turbulence in prop::option::of(dryden()),
        times in prop::collection::vec(any_float(), 4),
    ) {
        let cfg = WindConfig {
            steady_mps: steady,
            gusts: vec![GustConfig { start_s: gust.0, duration_s: gust.1, peak_mps: gust.2 }],
            turbulence,
        };
        match WindField::new(&cfg) {
            Err(CoreError::Config { field, .. }) => prop_assert!(field.starts_with("wind.")),
            Err(other) => prop_assert!(false, "not a config error: {other:?}"),
            Ok(w) => {
                let finite_inputs = steady.iter().chain(gust.2.iter()).all(|v| v.abs() < 1e100)
                    && cfg.turbulence.as_ref().is_none_or(|t| t.intensity_mps.iter().all(|s| *s < 1e100));
                for t in times {
                    let (v, a) = (w.velocity(t), w.acceleration(t));
                    if t.is_finite() && t.abs() < 1e9 && finite_inputs {
                        prop_assert!(v.iter().all(|x| x.is_finite()), "{t}: {v:?}");
                    }
                    let _ = a;
                }
            }
        }
    }

    #[test]
    fn any_bounded_random_disturbances_draw_and_stay_bounded(
        rates in (0.0..=MAX_EVENT_RATE_HZ, 0.0..=MAX_EVENT_RATE_HZ),
        scales in (0.0..10.0f64, 0.0..5.0f64, 0.0..5.0f64, 0.0..1.0f64),
        durations in (1e-4..MAX_GUST_DURATION_S, 0.0..1.0f64),
        horizon_wingbeats in prop_oneof![0.0..300.0f64, 0.0..1e12f64, Just(1e300)],
        quiet in 0.0..20.0f64,
        seed in any::<u64>(),
        times in prop::collection::vec(-10.0..1e4f64, 6),
    ) {
        let d_lo = durations.0;
        let d_hi = d_lo + (MAX_GUST_DURATION_S - d_lo) * durations.1;
        let gusts = GustParameters {
            pulse_rate_hz: rates.0,
            pulse_scale: scales.0,
            steady_wind_max_mps: scales.1,
            gust_rate_hz: rates.1,
            gust_peak_max_mps: scales.2,
            gust_duration_s: [d_lo, d_hi],
            turbulence_intensity_mps: scales.3,
            turbulence_length_m: 1.0,
            quiet_start_wingbeats: quiet,
        };
        gusts.validate("g").unwrap();
        let p = RandomDisturbances {
            gusts,
            horizon_s: horizon_wingbeats * WINGBEAT_S,
            wingbeat_s: WINGBEAT_S,
            weight_n: weight(),
            mean_chord_m: CBAR_M,
        };
        let mut d = p.draw(&mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        // at most three blocks of each kind at the largest rate, and one turbulence period
        let bound = 3 * 4000 * (48 + 56) + 8192 * 96 + 4096;
        for t in times {
            d.wind.prepare(t, t + 1e-4);
            d.pulses.prepare(t, t + 1e-4);
            let (mut f, mut m) = (Vector3::zeros(), Vector3::zeros());
            d.pulses.add_force_moment(t, &mut f, &mut m);
            let v = d.wind.velocity(t);
            prop_assert!(v.iter().chain(f.iter()).chain(m.iter()).all(|x| x.is_finite()));
            prop_assert!(d.wind.heap_bytes() + d.pulses.heap_bytes() < bound);
        }
    }
}
