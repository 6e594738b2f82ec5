use super::*;
use crate::env::GustLevel;

fn configs(n: usize) -> Vec<EnvConfig> {
    let mut c = EnvConfig {
        gust: GustLevel::Severe,
        ..Default::default()
    };
    c.termination.max_wingbeats = 8.0;
    vec![c; n]
}

/// Single environments seeded as a batch of `configs(seeds.len())`.
fn singles(seeds: &[u64]) -> Vec<HoverEnv> {
    configs(seeds.len())
        .into_iter()
        .zip(seeds)
        .map(|(c, s)| HoverEnv::new(c, *s).unwrap())
        .collect()
}

/// Observation, final-observation and record buffers for `batch.step`.
fn buffers(batch: &BatchEnv) -> (Vec<f32>, Vec<f32>, Vec<StepRecord>) {
    let (n, od) = (batch.len(), batch.obs_dim());
    (
        vec![0.0f32; n * od],
        vec![0.0f32; n * od],
        vec![StepRecord::default(); n],
    )
}

fn actions(n: usize, k: usize, step: usize) -> Vec<f64> {
    (0..n * k)
        .map(|i| (((i * 7 + step * 13) % 11) as f64 / 5.0 - 1.0) * 0.6)
        .collect()
}

/// The batch equals N single environments step by step, across autoresets, and does
/// not depend on the thread count.
#[test]
fn batch_equals_single_envs_across_autoresets_and_threads() {
    let n = 5;
    let seeds: Vec<u64> = (0..n as u64).map(|i| 100 + i).collect();
    let mut reference: Vec<Vec<f32>> = vec![];
    let mut resets = 0;
    for threads in [1, 2, 3] {
        let mut batch = BatchEnv::new(configs(n), &seeds, threads, Autoreset::SameStep).unwrap();
        let mut singles = singles(&seeds);
        let (od, ad) = (batch.obs_dim(), batch.action_dim());
        let (mut obs, mut fin, mut rec) = buffers(&batch);
        batch.reset(Some(&seeds), &mut obs).unwrap();
        let mut trace = vec![];
        for step in 0..40 {
            let a = actions(n, ad, step);
            batch.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
            for i in 0..n {
                let out = singles[i].step(&a[i * ad..(i + 1) * ad]).unwrap();
                assert_eq!(out, rec[i].outcome, "env {i} step {step}");
                let mut o = vec![0.0f32; od];
                if out.terminated || out.truncated {
                    singles[i].observe(&mut o);
                    assert_eq!(&o[..], &fin[i * od..(i + 1) * od]);
                    singles[i].reset(None).unwrap();
                    resets += 1;
                }
                singles[i].observe(&mut o);
                assert_eq!(&o[..], &obs[i * od..(i + 1) * od]);
            }
            trace.extend_from_slice(&obs);
        }
        reference.push(trace);
    }
    assert!(
        resets > 0,
        "no episode ended: the test did not exercise autoreset"
    );
    assert_eq!(reference[0], reference[1]);
    assert_eq!(reference[0], reference[2]);
}

/// The batch trims once per distinct model, into the memo it is given.
#[test]
fn hover_references_are_computed_once_per_model() {
    let memo = TrimMemo::new();
    let mut cfgs = configs(4);
    cfgs[3].model.wing.mass_mg *= 1.05;
    let batch =
        BatchEnv::with_memo(cfgs.clone(), &[1, 2, 3, 4], 1, Autoreset::SameStep, &memo).unwrap();
    assert_eq!(memo.len(), 2);
    assert_eq!(batch.env(0).start_state(), batch.env(2).start_state());
    assert_ne!(batch.env(0).start_state(), batch.env(3).start_state());
    // the references are those each env would trim on its own
    let single = HoverEnv::new(cfgs[3].clone(), 4).unwrap();
    assert_eq!(single.start_state(), batch.env(3).start_state());
    assert_eq!(single.hover_model(), batch.env(3).hover_model());
}

#[test]
fn a_bad_action_changes_nothing_and_names_its_row() {
    let seeds = [1, 2, 3];
    let mut batch = BatchEnv::new(configs(3), &seeds, 2, Autoreset::SameStep).unwrap();
    let (od, ad) = (batch.obs_dim(), batch.action_dim());
    let mut obs = vec![0.0f32; 3 * od];
    let mut fin = vec![0.0f32; 3 * od];
    let mut rec = vec![StepRecord::default(); 3];
    batch.reset(None, &mut obs).unwrap();
    let before: Vec<_> = (0..3).map(|i| *batch.env(i).simulator().state()).collect();
    let mut a = vec![0.0; 3 * ad];
    a[ad + 2] = f64::INFINITY;
    match batch.step(&a, &mut obs, &mut fin, &mut rec) {
        Err(CoreError::InvalidAction { field, .. }) => assert!(field.starts_with("env 1")),
        other => panic!("{other:?}"),
    }
    for (i, b) in before.iter().enumerate() {
        assert_eq!(b, batch.env(i).simulator().state());
    }
    assert!(batch.step(&a[..5], &mut obs, &mut fin, &mut rec).is_err());
    a[ad + 2] = 0.0;
    batch.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
}

/// Next-step autoreset: the step after an episode's end resets that environment (its
/// action ignored, reward 0, no flags) and equals a single env reset there; the others
/// carry on. With a step limit, episodes are truncated at it as `TimeLimit` does.
#[test]
fn next_step_autoreset_and_the_step_limit_equal_single_envs() {
    let n = 4;
    let seeds: Vec<u64> = (0..n as u64).map(|i| 7 + i).collect();
    let limit = 5;
    let mut batch = BatchEnv::new(configs(n), &seeds, 2, Autoreset::NextStep).unwrap();
    batch.set_max_episode_steps(Some(limit)).unwrap();
    let mut singles = singles(&seeds);
    let (od, ad) = (batch.obs_dim(), batch.action_dim());
    let (mut obs, mut fin, mut rec) = buffers(&batch);
    batch.reset(Some(&seeds), &mut obs).unwrap();
    let mut pending = vec![false; n];
    let (mut skipped, mut limited) = (0, 0);
    for step in 0..30 {
        let mut a = actions(n, ad, step);
        for (i, p) in pending.iter().enumerate() {
            if *p {
                a[i * ad] = f64::NAN; // ignored: this env is reset, not stepped
            }
        }
        batch.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
        for i in 0..n {
            let mut o = vec![0.0f32; od];
            if pending[i] {
                singles[i].reset(None).unwrap();
                assert!(rec[i].autoreset_step && !rec[i].reset);
                // nothing but the new episode's true state
                assert_eq!(
                    rec[i].outcome,
                    StepOutcome {
                        state: *singles[i].simulator().state(),
                        linear_state: singles[i].linear_state(),
                        ..StepOutcome::default()
                    }
                );
                assert_eq!(rec[i].outcome.state, *singles[i].start_state());
                pending[i] = false;
                skipped += 1;
            } else {
                let mut out = singles[i].step(&a[i * ad..(i + 1) * ad]).unwrap();
                if singles[i].control_steps() >= limit {
                    // the step limit truncates; the reason stays the task's own
                    out.truncated = true;
                    limited += 1;
                }
                assert_eq!(out, rec[i].outcome, "env {i} step {step}");
                assert!(!rec[i].autoreset_step && !rec[i].reset);
                pending[i] = out.terminated || out.truncated;
            }
            singles[i].observe(&mut o);
            assert_eq!(&o[..], &obs[i * od..(i + 1) * od], "env {i} step {step}");
        }
        assert_eq!(batch.ended(), &pending[..]);
    }
    assert!(skipped > 0 && limited > 0);
    assert!(batch.set_max_episode_steps(Some(0)).is_err());
}

/// Disabled autoreset: an ended environment refuses to step (nothing changes) until it
/// is reset; the others are untouched by that reset.
#[test]
fn disabled_autoreset_refuses_ended_envs_until_reset() {
    let n = 2;
    let mut batch = BatchEnv::new(configs(n), &[3, 4], 1, Autoreset::Disabled).unwrap();
    batch.set_max_episode_steps(Some(2)).unwrap();
    let (od, ad) = (batch.obs_dim(), batch.action_dim());
    let (mut obs, mut fin, mut rec) = buffers(&batch);
    batch.reset(None, &mut obs).unwrap();
    let a = vec![0.0; n * ad];
    for _ in 0..2 {
        batch.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
    }
    assert!(rec.iter().all(|r| r.outcome.truncated && !r.reset));
    let before: Vec<_> = (0..n).map(|i| *batch.env(i).simulator().state()).collect();
    match batch.step(&a, &mut obs, &mut fin, &mut rec) {
        Err(CoreError::InvalidAction { field, reason }) => {
            assert_eq!(field, "env 0");
            assert!(reason.contains("reset_mask"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let mut first = vec![0.0f32; od];
    batch.reset_one(0, None, &mut first).unwrap();
    assert!(matches!(
        batch.step(&a, &mut obs, &mut fin, &mut rec),
        Err(CoreError::InvalidAction { field, .. }) if field == "env 1"
    ));
    assert_eq!(&before[1], batch.env(1).simulator().state());
    batch.reset_one(1, None, &mut first).unwrap();
    batch.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
    assert_eq!(batch.env(0).control_steps(), 1);
}

#[test]
fn autoreset_names_round_trip() {
    for m in Autoreset::ALL {
        assert_eq!(Autoreset::from_name(m.name()).unwrap(), m);
    }
    assert!(matches!(
        Autoreset::from_name("sometimes"),
        Err(CoreError::Config { field, .. }) if field == "autoreset"
    ));
}
