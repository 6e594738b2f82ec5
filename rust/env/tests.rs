use super::*;
use crate::disturbance::StudyDisturbance;

fn calm() -> EnvConfig {
    EnvConfig {
        gust: GustLevel::None,
        ..Default::default()
    }
}

/// [`calm`] on the uniform 40-step grid (tests that count steps of that grid).
fn calm_uniform() -> EnvConfig {
    let mut cfg = calm();
    cfg.model.integration = crate::config::IntegrationConfig::default();
    cfg
}

#[test]
fn dimensions_and_zero_action_is_hover_kinematics() {
    let mut reversal = calm();
    reversal.model.integration =
        crate::config::IntegrationConfig::on(crate::config::StepGrid::Reversal);
    assert_eq!(HoverEnv::new(reversal, 1).unwrap().steps_per_control(), 18);
    let mut env = HoverEnv::new(calm_uniform(), 1).unwrap();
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
    let uniform = r#""model": {"integration": {"grid": "uniform"}}"#;
    let cfg = EnvConfig::from_json(&format!(
        r#"{{"gust": "severe", "control_period": {{"steps": 10}}, {uniform}}}"#
    ))
    .unwrap();
    assert_eq!(cfg.steps_per_control(), 10);
    // the reversal grid takes any count: the grid's next n steps
    let cfg = EnvConfig::from_json(
        r#"{"control_period": {"steps": 10}, "model": {"integration": {"grid": "reversal"}}}"#,
    )
    .unwrap();
    assert_eq!(cfg.steps_per_control(), 10);
    assert_eq!(cfg.model.integration.steps_per_wingbeat, 36);
    let e =
        EnvConfig::from_json(r#"{"model": {"integration": {"grid": "staggered"}}}"#).unwrap_err();
    assert!(matches!(e, CoreError::Config { field, .. } if field == "model.integration.grid"));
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
            for i in [0, 2] {
                assert!(
                    ((y.velocity[i] - start.velocity[i]) / u).abs() < 1e-6,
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
    let mut env = HoverEnv::new(calm_uniform(), 3).unwrap();
    let mut plain = HoverEnv::new(calm_uniform(), 3).unwrap();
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
    // the stroke angle φ moves through a half-stroke
    let phi: Vec<f64> = frames.iter().map(|f| f.wing_angles_rad[0][0]).collect();
    let spread =
        phi.iter().cloned().fold(f64::MIN, f64::max) - phi.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.5, "stroke angles {phi:?}");
    env.reset(None).unwrap();
    assert!(env.frames().is_empty());
    env.set_frames_per_step(0).unwrap();
    env.step(&a).unwrap();
    assert!(env.frames().is_empty());
}

/// With a latency of one wingbeat (two control steps) the sensed part of the observation
/// (velocities, rates, attitude, heading, position error: entries 0..14) is exactly what
/// an env without latency observed two control steps earlier (the start state before
/// that); the phase and the previous action are not delayed.
#[test]
fn latency_delays_the_observation() {
    let mut cfg = calm();
    cfg.sensors.latency_wingbeats = 1.0;
    let mut late = HoverEnv::new(cfg, 0).unwrap();
    let mut now = HoverEnv::new(calm(), 0).unwrap();
    let d = late.obs_dim();
    let (mut a, mut b) = (vec![0.0f32; d], vec![0.0f32; d]);
    now.observe(&mut b);
    let mut past = vec![b.clone()];
    for k in 1..=6usize {
        let action = [0.3 * (k as f64).sin(), 0.5, -0.2, 0.1, -0.4, 0.2, 0.0];
        late.step(&action).unwrap();
        now.step(&action).unwrap();
        late.observe(&mut a);
        now.observe(&mut b);
        past.push(b.clone());
        let expected = &past[k.saturating_sub(2)];
        assert_eq!(&a[..14], &expected[..14], "control step {k}");
        assert_eq!(
            &a[14..],
            &b[14..],
            "phase and previous action are not delayed"
        );
        if k >= 3 {
            assert_ne!(&a[..14], &b[..14], "control step {k}: no delay seen");
        }
    }
}

/// The environment built around a precomputed reference is the one `new` builds, and a
/// reference of another model is refused.
#[test]
fn a_precomputed_hover_reference_gives_the_same_env() {
    let cfg = EnvConfig::default();
    let reference = HoverReference::new(&cfg).unwrap();
    assert!(reference.belongs_to(&cfg));
    let mut a = HoverEnv::new(cfg.clone(), 5).unwrap();
    let mut b = HoverEnv::with_reference(cfg.clone(), reference.clone(), 5).unwrap();
    assert_eq!(a.start_state(), &reference.start_state);
    for k in 0..4 {
        let act = [0.1 * k as f64; 7];
        assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
    }
    let mut heavier = cfg.clone();
    heavier.model.wing.mass_mg *= 1.1;
    let e = HoverEnv::with_reference(heavier, reference.clone(), 5).unwrap_err();
    assert!(matches!(e, CoreError::Config { ref field, .. } if field == "hover"));
    let mut untrimmed = cfg;
    untrimmed.hover.trim = false;
    assert!(HoverEnv::with_reference(untrimmed, reference, 5).is_err());
}

#[test]
fn start_perturbation_moves_the_start_in_table_n_units_and_only_before_a_step() {
    use crate::math::euler_321_from_quat;
    let mut env = HoverEnv::new(calm(), 5).unwrap();
    let start = *env.start_state();
    let u = *env.simulator().model().units();
    let mut d = [0.0; 12];
    d[0] = 0.1; // u
    d[4] = -0.05; // q
    d[7] = 0.2; // pitch
    d[11] = 0.5; // Z
    env.perturb_start(&d).unwrap();
    let y = *env.simulator().state();
    assert!((y.velocity.x - start.velocity.x - 0.1 * u.velocity_mps).abs() < 1e-12);
    let dq = y.angular_velocity.y - start.angular_velocity.y;
    assert!((dq + 0.05 * u.angular_velocity_radps).abs() < 1e-12);
    assert!((y.position.z - start.position.z - 0.5 * u.length_m).abs() < 1e-12);
    let (y0, p0, r0) = euler_321_from_quat(&start.attitude);
    let (y1, p1, r1) = euler_321_from_quat(&y.attitude);
    assert!((p1 - p0 - 0.2).abs() < 1e-12 && (y1 - y0).abs() < 1e-12 && (r1 - r0).abs() < 1e-12);
    // the observation reports the displaced start
    let mut obs = vec![0.0f32; env.obs_dim()];
    env.observe(&mut obs);
    let mut plain = HoverEnv::new(calm(), 5).unwrap();
    let mut obs0 = vec![0.0f32; plain.obs_dim()];
    plain.observe(&mut obs0);
    assert!(
        ((obs[13] - obs0[13]) as f64 - 0.5).abs() < 1e-6,
        "Z error {}",
        obs[13]
    );
    assert!(
        ((obs[0] - obs0[0]) as f64 - 0.1).abs() < 1e-6,
        "u {}",
        obs[0]
    );
    // a zero perturbation leaves the start bit for bit
    let mut env2 = HoverEnv::new(calm(), 5).unwrap();
    env2.perturb_start(&[0.0; 12]).unwrap();
    assert_eq!(env2.simulator().state(), &start);
    d[3] = f64::NAN;
    assert!(matches!(
        env2.perturb_start(&d),
        Err(CoreError::InvalidState { field, .. }) if field == "initial_perturbation[3]"
    ));
    env2.step(&[0.0; 7]).unwrap();
    assert!(env2.perturb_start(&[0.0; 12]).is_err());
    // the next reset starts on the orbit again
    env.reset(None).unwrap();
    assert_eq!(env.simulator().state(), &start);
}

#[test]
fn study_disturbance_starts_at_the_hover_wingbeat() {
    let env = HoverEnv::new(calm(), 0).unwrap();
    let f_trim = env.hover_model().kinematics.frequency_hz;
    assert!((env.wingbeat_period_s() * f_trim - 1.0).abs() < 1e-15);
    let mut a = env.clone();
    a.set_study_disturbance_at_wingbeat(StudyDisturbance::ALL[0], 10.0)
        .unwrap();
    let p = &a.simulator().pulses()[0];
    assert!((p.start_s - 10.0 / f_trim).abs() < 1e-15);
    assert!((p.duration_s - 1.0 / f_trim).abs() < 1e-15);
    let phase = a.simulator().kinematics().phase(p.start_s);
    assert!(
        phase
            .rem_euclid(std::f64::consts::TAU)
            .min(std::f64::consts::TAU - phase.rem_euclid(std::f64::consts::TAU))
            < 1e-9
    );
    for bad in [-1e300, -1.0, f64::NAN, f64::INFINITY] {
        let mut b = env.clone();
        let e = b
            .set_study_disturbance_at_wingbeat(StudyDisturbance::ALL[0], bad)
            .unwrap_err();
        assert!(matches!(e, CoreError::Config { ref field, .. } if field == "start_wingbeat"));
        assert!(b.simulator().pulses().is_empty());
    }
}

fn field_of(e: CoreError) -> String {
    match e {
        CoreError::Config { field, .. } => field,
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn nonsense_configs_are_refused() {
    for (json, field) in [
        (r#"{"reward": {"alive": -1}}"#, "reward.alive"),
        (
            r#"{"reward": {"action_change": 1.8e308}}"#,
            "reward.action_change",
        ),
        (r#"{"reward": {"position": -0.5}}"#, "reward.position"),
        (r#"{"reward": {"survival": -1}}"#, "reward.survival"),
        (
            r#"{"reward": {"lateral_position": -1}}"#,
            "reward.lateral_position",
        ),
        (
            r#"{"reward": {"lateral_velocity": 1}, "cruise": {}}"#,
            "reward.lateral_velocity",
        ),
        (
            r#"{"sensors": {"velocity_noise": 4.9e162}}"#,
            "sensors.velocity_noise",
        ),
        (
            r#"{"control_period": {"steps": 2147483648}}"#,
            "control_period",
        ),
        (r#"{"control_period": {"steps": 4001}}"#, "control_period"),
        (r#"{"reward": []}"#, "reward"),
        (r#"{"model": {"wing": [1, 2]}}"#, "model.wing"),
    ] {
        assert_eq!(
            field_of(EnvConfig::from_json(json).unwrap_err()),
            field,
            "{json}"
        );
    }
    assert!(matches!(
        EnvConfig::from_json("[]").unwrap_err(),
        CoreError::Parse(_)
    ));
    EnvConfig::from_json(r#"{"control_period": {"steps": 3600}}"#).unwrap();
    EnvConfig::from_json(r#"{"gust_parameters": {"gust_duration_s": [0.1, 0.2]}}"#).unwrap();
    // a real array stays fine
}

#[test]
fn floats_round_trip_exactly_through_json() {
    // seeded sweep of bit patterns over the whole positive range
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..3000 {
        let bits = (rng.random::<u64>() >> 2) | 0x0010_0000_0000_0000;
        let v = f64::from_bits(bits & 0x7fef_ffff_ffff_ffff);
        let mut cfg = EnvConfig::default();
        cfg.termination.max_position_error_r = v;
        let back = EnvConfig::from_json(&cfg.to_json()).unwrap();
        assert_eq!(back.termination.max_position_error_r.to_bits(), v.to_bits());
    }
}

/// Steps `env` with `action(k)` until the episode ends (at most `max_steps`), checking every
/// outcome's reason against the thresholds and its true state against the simulator's;
/// returns the last outcome.
fn run_until_done(
    env: &mut HoverEnv,
    max_steps: usize,
    action: impl Fn(usize) -> Vec<f64>,
) -> StepOutcome {
    let mut last = StepOutcome::default();
    for k in 0..max_steps {
        last = env.step(&action(k)).unwrap();
        let t = &env.config().termination;
        let expect =
            TerminationReason::classify(t, last.diverged, last.tilt_deg, last.position_error_r);
        if last.truncated {
            assert_eq!(last.reason, TerminationReason::TimeLimit);
            assert_eq!(expect, TerminationReason::None);
        } else {
            assert_eq!(last.reason, expect, "step {k}");
        }
        assert_eq!(last.terminated, last.reason.is_terminal());
        assert_eq!(last.state, *env.simulator().state());
        assert_eq!(last.linear_state, env.linear_state());
        if last.terminated || last.truncated {
            break;
        }
    }
    last
}

#[test]
fn every_termination_reason_is_reported_with_the_true_state() {
    let term = |max_tilt_deg, max_position_error_r, max_wingbeats| TerminationConfig {
        max_tilt_deg,
        max_position_error_r,
        max_wingbeats,
    };
    // the time limit: 1 wingbeat = 2 control steps of hover
    let mut env = HoverEnv::new(
        EnvConfig {
            termination: term(60.0, 4.0, 1.0),
            ..calm()
        },
        1,
    )
    .unwrap();
    let first = env.step(&[0.0; 7]).unwrap();
    assert_eq!(first.reason, TerminationReason::None);
    let last = run_until_done(&mut env, 5, |_| vec![0.0; 7]);
    assert!(last.truncated && last.reason == TerminationReason::TimeLimit);
    // the tilt: a roll command against a 2° limit (the box is far)
    let mut env = HoverEnv::new(
        EnvConfig {
            termination: term(2.0, 100.0, 150.0),
            ..calm()
        },
        1,
    )
    .unwrap();
    let roll = |_| vec![0.0, 0.5, 0.0, 0.0, -0.5, 0.0, 0.0];
    let last = run_until_done(&mut env, 300, roll);
    assert_eq!(last.reason, TerminationReason::Tilt);
    // the position: full thrust against a 0.05 R box (the tilt limit is far)
    let mut env = HoverEnv::new(
        EnvConfig {
            termination: term(179.0, 0.05, 150.0),
            ..calm()
        },
        1,
    )
    .unwrap();
    let last = run_until_done(&mut env, 300, |_| vec![1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    assert_eq!(last.reason, TerminationReason::Position);
    // a divergence: a body of almost no mass at 4 RK4 steps per wingbeat
    let mut cfg = calm();
    cfg.model.integration.steps_per_wingbeat = 4;
    cfg.hover.trim = false;
    for seg in [
        &mut cfg.model.body.head,
        &mut cfg.model.body.thorax,
        &mut cfg.model.body.abdomen,
    ] {
        seg.mass_mg = 0.001;
    }
    cfg.termination = term(180.0, 1e9, 500.0);
    let mut env = HoverEnv::new(cfg, 1).unwrap();
    let last = run_until_done(&mut env, 1000, |_| vec![0.0; 7]);
    assert_eq!(last.reason, TerminationReason::Diverged);
    assert!(last.state.is_finite(), "the last finite state is reported");
}

#[test]
fn the_linear_state_is_the_true_state_in_table_n_units() {
    let mut env = HoverEnv::new(calm(), 3).unwrap();
    let out = env.step(&[0.3, -0.2, 0.1, 0.0, 0.2, -0.1, 0.0]).unwrap();
    let u = *env.simulator().model().units();
    let y = out.state;
    let (yaw, pitch, roll) = euler_321_from_quat(&y.attitude);
    let x = out.linear_state;
    for i in 0..3 {
        assert_eq!(x[i], y.velocity[i] / u.velocity_mps);
        assert_eq!(x[3 + i], y.angular_velocity[i] / u.angular_velocity_radps);
        assert_eq!(
            x[9 + i],
            (y.position[i] - env.target_position()[i]) / u.length_m
        );
    }
    assert_eq!([x[6], x[7], x[8]], [roll, pitch, yaw]);
    // the distance the termination measures is the norm of the position part
    let err = (x[9] * x[9] + x[10] * x[10] + x[11] * x[11]).sqrt();
    assert!((err - out.position_error_r).abs() <= 1e-12 * err.max(1.0));
}

#[test]
fn the_lateral_weights_price_the_sideways_error_and_change_nothing_else() {
    let run = |lateral_position: f64, lateral_velocity: f64, d: &[f64; 12]| {
        let mut cfg = calm();
        cfg.reward.lateral_position = lateral_position;
        cfg.reward.lateral_velocity = lateral_velocity;
        let mut env = HoverEnv::new(cfg, 3).unwrap();
        env.perturb_start(d).unwrap();
        let u = *env.simulator().model().units();
        let out = env.step(&[0.0; 7]).unwrap();
        (out, u)
    };
    // 0.3 R to the side (inertial Y, the start heading is 0) and 0.2 U sideways
    let mut d = [0.0; 12];
    d[1] = 0.2;
    d[10] = 0.3;
    let (plain, u) = run(0.0, 0.0, &d);
    let (weighted, _) = run(5.0, 2.0, &d);
    // the flight is the same bit for bit; only the reward differs
    assert_eq!(plain.state, weighted.state);
    assert_eq!(plain.terms, weighted.terms);
    let weights = RewardWeights {
        lateral_position: 5.0,
        lateral_velocity: 2.0,
        ..Default::default()
    };
    let y = weighted.state;
    let rot = y.rotation();
    let heading = rot[(1, 0)].atan2(rot[(0, 0)]);
    let axis = Vector3::new(-heading.sin(), heading.cos(), 0.0);
    let lateral = LateralTerms {
        position_r: y.position.dot(&axis) / u.length_m,
        velocity_u: (rot * y.velocity).dot(&axis) / u.velocity_mps,
    };
    // one control step (half a wingbeat) later the moth is further out on the same side,
    // still moving outwards (0.2 U for half a wingbeat is about 0.2 R)
    assert!(
        lateral.position_r > 0.3 && lateral.position_r < 0.7,
        "{}",
        lateral.position_r
    );
    assert!(lateral.velocity_u > 0.05, "{}", lateral.velocity_u);
    assert_eq!(
        weighted.reward,
        weights.reward_lateral(&weighted.terms, &lateral)
    );
    assert!(weighted.reward < plain.reward);
    assert_eq!(plain.reward, RewardWeights::default().reward(&plain.terms));
    // a fore-aft displacement alone costs (almost) nothing sideways
    let mut d = [0.0; 12];
    d[9] = 0.3;
    let (plain, _) = run(0.0, 0.0, &d);
    let (weighted, _) = run(5.0, 0.0, &d);
    let rel = (plain.reward - weighted.reward) / plain.reward;
    assert!((0.0..0.02).contains(&rel), "{rel}");
}

#[test]
fn the_airspeed_sensor_shows_the_body_velocity_less_the_wind() {
    // calm air: the airspeed is the body velocity, entry for entry
    let mut cfg = calm();
    cfg.sensors.airspeed = true;
    let mut env = HoverEnv::new(cfg, 2).unwrap();
    let mut plain = HoverEnv::new(calm(), 2).unwrap();
    assert_eq!(env.obs_dim(), plain.obs_dim() + 3);
    let names = env.obs_names();
    assert_eq!(&names[names.len() - 3..], &AIRSPEED_OBS_NAMES);
    let json = serde_json::to_value(plain.config()).unwrap();
    assert!(json["sensors"].get("airspeed").is_none(), "{json}");
    let a = [0.1, -0.2, 0.0, 0.3, 0.0, -0.1, 0.05];
    for _ in 0..3 {
        let o1 = env.step(&a).unwrap();
        let o2 = plain.step(&a).unwrap();
        assert_eq!(o1.state, o2.state); // the sensor changes nothing in the flight
        assert_eq!(o1.reward, o2.reward);
    }
    let mut obs = vec![0.0f32; env.obs_dim()];
    let mut obs0 = vec![0.0f32; plain.obs_dim()];
    env.observe(&mut obs);
    plain.observe(&mut obs0);
    assert_eq!(&obs[..obs0.len()], &obs0[..]);
    let n = obs0.len();
    assert_eq!(&obs[n..], &obs0[..3]);
    // in gusts the airspeed is the body velocity less the wind (body axes, U)
    let mut gusty = EnvConfig {
        gust: GustLevel::Severe,
        ..Default::default()
    };
    gusty.sensors.airspeed = true;
    let mut env = HoverEnv::new(gusty, 4).unwrap();
    for _ in 0..6 {
        env.step(&[0.0; 7]).unwrap();
    }
    let mut obs = vec![0.0f32; env.obs_dim()];
    env.observe(&mut obs);
    let y = *env.simulator().state();
    let u = *env.simulator().model().units();
    let wind = env.simulator().wind().velocity(env.simulator().time());
    assert!(wind.norm() > 1e-3 * u.velocity_mps, "no wind: {wind}");
    let air = (y.velocity - y.rotation().transpose() * wind) / u.velocity_mps;
    let n = obs.len() - 3;
    for i in 0..3 {
        // f32 observations: to 1e-6 of entries of order 0.1
        assert!((obs[n + i] as f64 - air[i]).abs() < 1e-6, "{i}");
    }
    let ground: Vec<f64> = (0..3).map(|i| obs[i] as f64).collect();
    let diff: f64 = (0..3).map(|i| (ground[i] - air[i]).powi(2)).sum::<f64>();
    assert!(diff.sqrt() > 1e-3, "the gust does not show");
}
