//! Property tests (proptest, fixed seed and case budget) of the env's config validation and
//! of the action mapping: any value of any numeric field, finite or not, gives `Ok` or a
//! [`CoreError::Config`] naming that field — never a panic — and a config that validates
//! builds an environment that steps; the action mapping is clipped, bounded by the action
//! ranges and monotone in each action.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

use crate::env::{ActionSet, EnvConfig, GustLevel, HoverEnv};
use crate::error::CoreError;
use crate::kinematics::KinematicsTarget;

/// Fixed seed and budget: the same cases on every run, a few seconds in all.
pub(crate) fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x4a77_6d07),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Floats a user or a fuzzer might send: non-finite, signed zeros, extremes, subnormals,
/// ordinary magnitudes and anything at all.
pub(crate) fn any_float() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(1e17),
        Just(1e20),
        -10.0..10.0f64,
        0.0..1e3f64,
        any::<f64>(),
    ]
}

/// Each numeric field of [`EnvConfig`] (with `gust = custom`, so the gust parameters are
/// used) and how to set it.
type Setter = fn(&mut EnvConfig, f64);

fn fields() -> Vec<(&'static str, Setter)> {
    vec![
        ("blend_fraction", |c, v| c.blend_fraction = v),
        ("action_ranges.frequency_fraction", |c, v| {
            c.action_ranges.frequency_fraction = v
        }),
        ("action_ranges.stroke_amplitude_fraction", |c, v| {
            c.action_ranges.stroke_amplitude_fraction = v
        }),
        ("action_ranges.stroke_mean_deg", |c, v| {
            c.action_ranges.stroke_mean_deg = v
        }),
        ("action_ranges.feathering_mean_deg", |c, v| {
            c.action_ranges.feathering_mean_deg = v
        }),
        ("action_ranges.deviation_mean_deg", |c, v| {
            c.action_ranges.deviation_mean_deg = v
        }),
        ("reward.alive", |c, v| c.reward.alive = v),
        ("reward.position", |c, v| c.reward.position = v),
        ("reward.action_change", |c, v| c.reward.action_change = v),
        ("termination.max_tilt_deg", |c, v| {
            c.termination.max_tilt_deg = v
        }),
        ("termination.max_position_error_r", |c, v| {
            c.termination.max_position_error_r = v
        }),
        ("termination.max_wingbeats", |c, v| {
            c.termination.max_wingbeats = v
        }),
        ("sensors.velocity_noise", |c, v| {
            c.sensors.velocity_noise = v
        }),
        ("sensors.latency_wingbeats", |c, v| {
            c.sensors.latency_wingbeats = v
        }),
        ("gust_parameters.pulse_rate_hz", |c, v| {
            c.gust_parameters.pulse_rate_hz = v
        }),
        ("gust_parameters.pulse_scale", |c, v| {
            c.gust_parameters.pulse_scale = v
        }),
        ("gust_parameters.steady_wind_max_mps", |c, v| {
            c.gust_parameters.steady_wind_max_mps = v
        }),
        ("gust_parameters.gust_rate_hz", |c, v| {
            c.gust_parameters.gust_rate_hz = v
        }),
        ("gust_parameters.gust_peak_max_mps", |c, v| {
            c.gust_parameters.gust_peak_max_mps = v
        }),
        ("gust_parameters.gust_duration_s", |c, v| {
            c.gust_parameters.gust_duration_s[1] = v
        }),
        ("gust_parameters.turbulence_intensity_mps", |c, v| {
            c.gust_parameters.turbulence_intensity_mps = v
        }),
        ("gust_parameters.turbulence_length_m", |c, v| {
            c.gust_parameters.turbulence_length_m = v
        }),
        ("gust_parameters.quiet_start_wingbeats", |c, v| {
            c.gust_parameters.quiet_start_wingbeats = v
        }),
        ("randomisation.mass_fraction", |c, v| {
            c.randomisation.mass_fraction = v
        }),
        ("randomisation.frequency_fraction", |c, v| {
            c.randomisation.frequency_fraction = v
        }),
    ]
}

/// A horizon that keeps a stepping case cheap whatever `max_wingbeats` the case set.
fn steppable(mut cfg: EnvConfig) -> EnvConfig {
    cfg.termination.max_tilt_deg = 180.0;
    cfg.termination.max_position_error_r = 1e9;
    cfg
}

proptest! {
    #![proptest_config(config(160))]

    /// One field set to anything: `Ok`, or a config error naming exactly that field; when
    /// `Ok`, the environment builds, resets and steps (typed errors only, no panic).
    #[test]
    fn any_value_of_any_field_is_accepted_or_named(
        which in 0usize..25,
        value in any_float(),
        seed in any::<u64>(),
        action in proptest::collection::vec(-2.0..2.0f64, 7),
    ) {
        let fields = fields();
        let (name, set) = fields[which % fields.len()];
        let mut cfg = EnvConfig { gust: GustLevel::Custom, ..EnvConfig::default() };
        set(&mut cfg, value);
        match cfg.validate() {
            Err(CoreError::Config { field, .. }) => prop_assert_eq!(field, name),
            Err(other) => prop_assert!(false, "{name} = {value}: not a config error: {other:?}"),
            Ok(()) => {
                let mut env = HoverEnv::new(steppable(cfg), seed)
                    .map_err(|e| TestCaseError::fail(format!("{name} = {value}: {e}")))?;
                for _ in 0..2 {
                    let out = env.step(&action)
                        .map_err(|e| TestCaseError::fail(format!("{name} = {value}: {e}")))?;
                    if out.terminated || out.truncated {
                        env.reset(None).map_err(|e| TestCaseError::fail(e.to_string()))?;
                    }
                }
            }
        }
    }

    /// Any action: the target lies within the action ranges around the hover kinematics,
    /// ±1 saturates, and each parameter is non-decreasing in its action.
    #[test]
    fn the_action_mapping_is_clipped_bounded_and_monotone(
        set in 0usize..3,
        action in proptest::collection::vec(-3.0..3.0f64, 9),
        which in 0usize..9,
        step in 0.0..2.0f64,
    ) {
        let set = ActionSet::ALL[set];
        let env = action_env(set);
        let n = set.dim();
        let a = &action[..n];
        let t = env.action_to_target(a);
        let nominal = env.nominal_kinematics();
        let r = &env.config().action_ranges;
        let f0 = nominal.frequency_hz;
        prop_assert!(t.frequency_hz >= f0 * (1.0 - r.frequency_fraction) * (1.0 - 1e-15));
        prop_assert!(t.frequency_hz <= f0 * (1.0 + r.frequency_fraction) * (1.0 + 1e-15));
        for (w, w0) in [(&t.right, &nominal.right), (&t.left, &nominal.left)] {
            let s = w.stroke_scale / w0.stroke_scale;
            prop_assert!((1.0 - r.stroke_amplitude_fraction - 1e-12..=1.0 + r.stroke_amplitude_fraction + 1e-12).contains(&s));
            for (d, range) in [
                (w.stroke_offset_rad - w0.stroke_offset_rad, r.stroke_mean_deg),
                (w.feathering_offset_rad - w0.feathering_offset_rad, r.feathering_mean_deg),
                (w.deviation_offset_rad - w0.deviation_offset_rad, r.deviation_mean_deg),
            ] {
                prop_assert!(d.abs() <= range.to_radians() * (1.0 + 1e-12));
            }
        }
        // clipping: beyond ±1 nothing changes
        let clipped: Vec<f64> = a.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
        prop_assert_eq!(env.action_to_target(&clipped), t);
        // monotone in one action
        let i = which % n;
        let mut b = a.to_vec();
        b[i] += step;
        let u = env.action_to_target(&b);
        for (p, q) in params(&t).iter().zip(params(&u)) {
            prop_assert!(q >= *p - 1e-15 * p.abs().max(1.0), "action {i}: {p} -> {q}");
        }
        // a non-finite entry is a typed error naming it, the wrong length too
        b[i] = f64::NAN;
        let named = matches!(env.check_action(&b), Err(CoreError::InvalidAction { field, .. })
            if field.starts_with(&format!("action[{i}]")));
        prop_assert!(named);
        prop_assert!(env.check_action(&action[..n - 1]).is_err());
    }
}

/// The parameters an action drives, each increasing with its action.
fn params(t: &KinematicsTarget) -> [f64; 9] {
    [
        t.frequency_hz,
        t.right.stroke_scale,
        t.right.stroke_offset_rad,
        t.right.feathering_offset_rad,
        t.left.stroke_scale,
        t.left.stroke_offset_rad,
        t.left.feathering_offset_rad,
        t.right.deviation_offset_rad,
        t.left.deviation_offset_rad,
    ]
}

/// One calm environment per action set (the trim is memoised, so building is cheap).
fn action_env(set: ActionSet) -> HoverEnv {
    HoverEnv::new(
        EnvConfig {
            action_set: set,
            gust: GustLevel::None,
            ..EnvConfig::default()
        },
        0,
    )
    .expect("default env")
}
