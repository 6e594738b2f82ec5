//! Tests of the cruise task: the command profile, the schedule and the task's physics.

use super::*;
use crate::env::{EnvConfig, GustLevel, TerminationReason};

#[test]
fn profiles_step_and_ramp_as_drawn() {
    use rand::SeedableRng;
    let cfg = CruiseConfig {
        changes: CommandChanges::Ramps,
        ..CruiseConfig::default()
    };
    cfg.validate().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p = cfg.draw_profile(&mut rng, 0.04, 150.0 * 0.04);
    // 150 wingbeats of 30-wingbeat segments: a change at 30, 60, 90, 120 and 150
    assert_eq!(p.changes.len(), 5);
    assert!(cfg.schedule_speeds_mps.contains(&p.start_mps));
    let c = p.changes[0];
    assert_eq!(c.from_mps, p.start_mps);
    assert!((c.time_s - 1.2).abs() < 1e-12 && (c.ramp_s - 0.6).abs() < 1e-12);
    assert_eq!(p.speed_at(c.time_s - 1e-9), p.start_mps);
    // half way up the ramp: the mean of the ends
    let mid = p.speed_at(c.time_s + 0.3);
    assert!((mid - 0.5 * (c.from_mps + c.to_mps)).abs() < 1e-12);
    assert_eq!(p.speed_at(c.time_s + 0.6), c.to_mps);
    for c in &p.changes {
        assert!((0.0..=3.0).contains(&c.to_mps));
    }
    // steps jump at the change
    let steps = CruiseConfig {
        changes: CommandChanges::Steps,
        ..CruiseConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let q = steps.draw_profile(&mut rng, 0.04, 150.0 * 0.04);
    let c = q.changes[1];
    assert_eq!(q.speed_at(c.time_s), c.to_mps);
    assert_eq!(q.speed_at(c.time_s - 1e-9), c.from_mps);
}

#[test]
fn bad_cruise_settings_name_the_field() {
    let cases: Vec<(CruiseConfig, &str)> = vec![
        (
            CruiseConfig {
                schedule_speeds_mps: vec![1.0],
                ..Default::default()
            },
            "cruise.schedule_speeds_mps",
        ),
        (
            CruiseConfig {
                schedule_speeds_mps: vec![0.0, 1.0, 1.0],
                max_speed_mps: 1.0,
                ..Default::default()
            },
            "cruise.schedule_speeds_mps[2]",
        ),
        (
            CruiseConfig {
                max_speed_mps: 3.5,
                ..Default::default()
            },
            "cruise.max_speed_mps",
        ),
        (
            CruiseConfig {
                start_speed_mps: Some(0.7),
                ..Default::default()
            },
            "cruise.start_speed_mps",
        ),
        (
            CruiseConfig {
                ramp_wingbeats: 31.0,
                ..Default::default()
            },
            "cruise.ramp_wingbeats",
        ),
        (
            CruiseConfig {
                max_speed_error_mps: f64::NAN,
                ..Default::default()
            },
            "cruise.max_speed_error_mps",
        ),
        (
            CruiseConfig {
                min_speed_mps: 0.6,
                max_speed_mps: 0.9,
                ..Default::default()
            },
            "cruise.min_speed_mps",
        ),
    ];
    for (cfg, field) in cases {
        match cfg.validate() {
            Err(CoreError::Config { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
}

fn cruise_env_in(cruise: CruiseConfig, gust: GustLevel, seed: u64) -> HoverEnv {
    let cfg = EnvConfig {
        cruise: Some(cruise),
        gust,
        ..EnvConfig::default()
    };
    HoverEnv::new(cfg, seed).unwrap()
}

/// A cruise env in still air.
fn cruise_env(cruise: CruiseConfig, seed: u64) -> HoverEnv {
    cruise_env_in(cruise, GustLevel::None, seed)
}

/// Open loop (zero action) at a constant command from its trim orbit, in still air: the
/// mean forward speed over each 5-wingbeat window stays at the command. The orbit is
/// unstable (Floquet multipliers outside the unit circle at every speed, |μ| ≤ 2.2 up to
/// 5 m/s) and the env starts it from the trim's state up to the rounding of the
/// stroke-mean offset, so the departure grows from ~1e-12 by at most ~2× per wingbeat and
/// stays negligible for 10 wingbeats; the windows are whole control periods, not whole
/// wingbeats of the trim's frequency, so the orbit's within-wingbeat surge (≈ 1 mm of x)
/// enters the window mean by < 0.3 %. Tolerance: 1 % of the command.
#[test]
fn the_trimmed_open_loop_holds_its_speed() {
    for v in [1.0, 2.0, 3.0] {
        let mut env = cruise_env(
            CruiseConfig {
                start_speed_mps: Some(v),
                segment_wingbeats: 1000.0,
                ..CruiseConfig::default()
            },
            1,
        );
        let window = 10; // control steps: 5 hover wingbeats of half-stroke control
        let window_s = env.command_time(window);
        let mut last = env.simulator().state().position[0];
        for k in 1..=2 * window {
            let out = env.step(&[0.0; 7]).unwrap();
            assert_eq!(out.reason, TerminationReason::None, "{v} m/s step {k}");
            assert_eq!(out.speed_command_mps, v);
            if k % window == 0 {
                let x = env.simulator().state().position[0];
                let mean = (x - last) / window_s;
                assert!((mean - v).abs() < 0.01 * v, "{v} m/s: window mean {mean}");
                last = x;
            }
        }
        // level and on the line: the orbit's mean earth velocity is (V, 0, 0)
        let y = env.simulator().state();
        assert!(y.position.yz().norm() < 0.01 * v * env.command_time(2 * window));
    }
}

#[test]
fn the_zero_action_follows_the_schedule_and_the_observation_shows_the_command() {
    let mut env = cruise_env(
        CruiseConfig {
            changes: CommandChanges::Steps,
            segment_wingbeats: 5.0,
            ramp_wingbeats: 0.0,
            ..CruiseConfig::default()
        },
        7,
    );
    let schedule = env.cruise_schedule().unwrap().clone();
    // the schedule's frequency rises with speed beyond the minimum-power speed
    let f = |v: f64| schedule.interpolate(v).1;
    assert!(f(3.0) > f(1.5));
    assert_eq!(
        schedule.trims[0].frequency_hz,
        env.hover_model().kinematics.frequency_hz
    );
    let names = env.obs_names();
    let i = names.iter().position(|n| n == "speed_command").unwrap();
    assert_eq!(names.len(), env.obs_dim());
    let mut obs = vec![0.0f32; env.obs_dim()];
    let unit = env.simulator().model().units().velocity_mps;
    for k in 1..=30u64 {
        let out = env.step(&[0.0; 7]).unwrap();
        if out.terminated {
            break;
        }
        let command = env.speed_command_at_step(k);
        assert_eq!(out.speed_command_mps, command);
        assert_eq!(
            env.nominal_kinematics(),
            schedule.nominal(command, 1.0, Default::default())
        );
        env.observe(&mut obs);
        assert_eq!(obs[i], (command / unit) as f32);
        assert_eq!(obs[11], 0.0);
    }
}

#[test]
fn a_cruise_snapshot_continues_bit_for_bit() {
    let cruise = CruiseConfig {
        segment_wingbeats: 3.0,
        ramp_wingbeats: 2.0,
        ..CruiseConfig::default()
    };
    let mut a = cruise_env_in(cruise.clone(), GustLevel::Moderate, 11);
    for _ in 0..9 {
        a.step(&[0.1, -0.2, 0.0, 0.3, 0.0, 0.0, 0.1]).unwrap();
    }
    let snap = a.snapshot();
    let mut b = cruise_env_in(cruise, GustLevel::Moderate, 99);
    b.restore(&snap).unwrap();
    for _ in 0..6 {
        let act = [0.0, 0.1, 0.2, -0.1, 0.0, 0.05, 0.0];
        assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
    }
}

#[test]
fn a_speed_error_terminates_with_its_reason() {
    let mut env = cruise_env(
        CruiseConfig {
            start_speed_mps: Some(0.0),
            max_speed_error_mps: 0.05,
            segment_wingbeats: 1000.0,
            ..CruiseConfig::default()
        },
        2,
    );
    // full stroke-mean forward: the moth accelerates away from the hover command
    let mut reason = TerminationReason::None;
    for _ in 0..200 {
        let out = env.step(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        if out.terminated {
            reason = out.reason;
            assert!(out.speed_error_mps.abs() > 0.05 || out.reason != TerminationReason::Speed);
            break;
        }
    }
    assert!(reason.is_terminal(), "{reason:?}");
}
