//! N hover environments stepped in parallel on a rayon pool of a chosen size, with one of
//! Gymnasium's autoreset modes ([`Autoreset`]) and an optional step limit per episode (what
//! `gymnasium.wrappers.TimeLimit` does to a single env).
//!
//! When an episode ends the environment is reset with its random stream continued (as a
//! single env's `reset()` without a seed), so a batch equals N single environments stepped
//! and reset the way Gymnasium's `SyncVectorEnv` does it, in every mode.

use crate::analysis::trim::TrimMemo;
use crate::env::{EnvConfig, HoverEnv, HoverReference, StepOutcome};
use crate::error::{CoreError, CoreResult};
use crate::lanes::LanePath;
use crate::pool::build_pool;
use crate::sim::lanes::{step_lanes, LaneCache};
use rayon::prelude::*;

pub use crate::env::{N_TERMS, TERM_NAMES};

/// When a batch resets an environment whose episode ended (terminated or truncated):
/// Gymnasium's `AutoresetMode`, plus `Off` for a single environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Autoreset {
    /// On the next step: that step ignores the environment's action, resets it and reports
    /// its first observation with reward 0, not terminated, not truncated
    /// ([`StepRecord::autoreset_step`]). Gymnasium's default.
    #[default]
    NextStep,
    /// Within the ending step: the final observation goes to the `final_obs` row and the
    /// observation returned is the first of the next episode ([`StepRecord::reset`]).
    SameStep,
    /// Never: stepping an environment whose episode ended is an error until it is reset
    /// ([`BatchEnv::reset_one`] or [`BatchEnv::reset`]).
    Disabled,
    /// Never, and unchecked: the environment keeps stepping from its final state (what a
    /// single `gymnasium.Env` does when stepped past its end).
    Off,
}

impl Autoreset {
    /// Every mode.
    pub const ALL: [Autoreset; 4] = [
        Autoreset::NextStep,
        Autoreset::SameStep,
        Autoreset::Disabled,
        Autoreset::Off,
    ];

    /// The name used across the FFI: `next_step`, `same_step`, `disabled`, `off`.
    pub fn name(self) -> &'static str {
        match self {
            Autoreset::NextStep => "next_step",
            Autoreset::SameStep => "same_step",
            Autoreset::Disabled => "disabled",
            Autoreset::Off => "off",
        }
    }

    /// The mode of a [`Autoreset::name`]; an error naming `autoreset` otherwise.
    pub fn from_name(name: &str) -> CoreResult<Self> {
        Autoreset::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                CoreError::config(
                    "autoreset",
                    format!(
                        "unknown autoreset mode {name:?}, expected one of {}",
                        Autoreset::ALL.map(|m| m.name()).join(", ")
                    ),
                )
            })
    }
}

/// What one batched step reports for one environment.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepRecord {
    /// The step's outcome (reward, flags, termination reason, diagnostics, true state)
    /// before any autoreset. On an [`StepRecord::autoreset_step`] everything is zero, false
    /// and [`crate::env::TerminationReason::None`] except the true state, which is the new episode's
    /// first.
    pub outcome: StepOutcome,
    /// The episode ended on this step and the environment was reset within it
    /// ([`Autoreset::SameStep`]); its `final_obs` row holds the final observation.
    pub reset: bool,
    /// The environment was not stepped but reset, its episode having ended on the
    /// previous step ([`Autoreset::NextStep`]); its action was ignored.
    pub autoreset_step: bool,
}

impl StepRecord {
    /// The reward terms as an array in [`TERM_NAMES`] order.
    pub fn terms(&self) -> [f64; N_TERMS] {
        self.outcome.terms.to_array()
    }
}

/// A group's share of a batched step (one environment, or four stepped in lanes): the
/// environments, their "episode ended" flags and action rows, then their observation,
/// final-observation and record slots.
type WorkItem<'a> = (
    ((&'a mut [HoverEnv], &'a mut [bool]), &'a [f64]),
    ((&'a mut [f32], &'a mut [f32]), &'a mut [StepRecord]),
);

/// Environments stepped together in lanes.
const LANES: usize = 4;

/// Most environments one batch holds (each holds its simulator, wind and buffers: about
/// 0.1 MB at the defaults, so this bound is a few GB). Checked before anything is built.
pub const MAX_NUM_ENVS: usize = 1 << 16;

/// The largest useful pool for `num_envs` environments: the CPUs available to the process
/// (`std::thread::available_parallelism`), and no more than the environments.
pub fn max_threads(num_envs: usize) -> usize {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    cpus.min(num_envs).max(1)
}

/// One environment's share of a masked reset: the environment and its "episode ended"
/// flag, its mask entry and seed, then its observation row.
type ResetItem<'a> = (
    (
        (&'a mut HoverEnv, &'a mut bool),
        (&'a bool, &'a Option<u64>),
    ),
    &'a mut [f32],
);

/// A batch of hover environments.
#[derive(Debug)]
pub struct BatchEnv {
    envs: Vec<HoverEnv>,
    /// Per environment: its episode ended and it has not been reset since.
    ended: Vec<bool>,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    autoreset: Autoreset,
    /// Truncate every episode after this many control steps (`TimeLimit`), if set.
    max_episode_steps: Option<u64>,
    obs_dim: usize,
    action_dim: usize,
    /// How groups of four environments are stepped ([`LanePath`]).
    lane_path: LanePath,
}

impl BatchEnv {
    /// `configs.len()` environments (all must share the action set and observation size),
    /// seeded with `seeds`, stepped on `threads` threads (1: no pool; bounded by
    /// [`max_threads`]), reset as `autoreset` says. The hover reference (trim) is computed
    /// once per distinct model.
    pub fn new(
        configs: Vec<EnvConfig>,
        seeds: &[u64],
        threads: usize,
        autoreset: Autoreset,
    ) -> CoreResult<Self> {
        Self::with_memo(configs, seeds, threads, autoreset, &TrimMemo::new())
    }

    /// [`BatchEnv::new`], the hover trims looked up in (and added to) `memo`.
    pub fn with_memo(
        configs: Vec<EnvConfig>,
        seeds: &[u64],
        threads: usize,
        autoreset: Autoreset,
        memo: &TrimMemo,
    ) -> CoreResult<Self> {
        if configs.is_empty() {
            return Err(CoreError::config("num_envs", "must be >= 1"));
        }
        if configs.len() > MAX_NUM_ENVS {
            return Err(CoreError::config(
                "num_envs",
                format!("must be <= {MAX_NUM_ENVS}, got {}", configs.len()),
            ));
        }
        if seeds.len() != configs.len() {
            return Err(CoreError::config(
                "seeds",
                format!("expected {} seeds, got {}", configs.len(), seeds.len()),
            ));
        }
        for c in &configs {
            c.validate()?;
        }
        let envs = configs
            .into_iter()
            .zip(seeds)
            .map(|(c, s)| {
                let reference = HoverReference::with_memo(&c, memo)?;
                HoverEnv::with_reference(c, reference, *s)
            })
            .collect::<CoreResult<Vec<_>>>()?;
        let (obs_dim, action_dim) = (envs[0].obs_dim(), envs[0].action_dim());
        if envs
            .iter()
            .any(|e| e.obs_dim() != obs_dim || e.action_dim() != action_dim)
        {
            return Err(CoreError::config(
                "action_set",
                "every environment of a batch must use the same action set",
            ));
        }
        // more threads than CPUs or environments only costs (10,000 took a minute to build)
        let threads = threads.clamp(1, max_threads(envs.len()));
        Ok(BatchEnv {
            ended: vec![false; envs.len()],
            envs,
            pool: build_pool(threads)?,
            threads,
            autoreset,
            max_episode_steps: None,
            obs_dim,
            action_dim,
            lane_path: LanePath::from_env()?,
        })
    }

    /// Truncates every episode after `steps` control steps (`None`: only the task's own
    /// `termination.max_wingbeats`), as `gymnasium.wrappers.TimeLimit`: the step that
    /// reaches the limit is truncated even if it also terminates.
    pub fn set_max_episode_steps(&mut self, steps: Option<u64>) -> CoreResult<()> {
        if steps == Some(0) {
            return Err(CoreError::config("max_episode_steps", "must be >= 1"));
        }
        self.max_episode_steps = steps;
        Ok(())
    }

    /// The step limit of [`BatchEnv::set_max_episode_steps`].
    pub fn max_episode_steps(&self) -> Option<u64> {
        self.max_episode_steps
    }

    /// How groups of four environments are stepped (default: [`LanePath::from_env`]).
    pub fn lane_path(&self) -> LanePath {
        self.lane_path
    }

    /// Steps groups of four environments on `path` from now on (results do not change: every
    /// path gives the same numbers); a path this CPU lacks is an error naming `lane_path`.
    pub fn set_lane_path(&mut self, path: LanePath) -> CoreResult<()> {
        if !path.available() {
            return Err(CoreError::config(
                "lane_path",
                format!("this CPU cannot run the {} lanes", path.name()),
            ));
        }
        self.lane_path = path;
        Ok(())
    }

    /// The autoreset mode.
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }

    /// A copy of the batch (environments in the same state, a new pool of the same size).
    pub fn try_clone(&self) -> CoreResult<Self> {
        Ok(BatchEnv {
            envs: self.envs.clone(),
            ended: self.ended.clone(),
            pool: build_pool(self.threads)?,
            threads: self.threads,
            autoreset: self.autoreset,
            max_episode_steps: self.max_episode_steps,
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            lane_path: self.lane_path,
        })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false (a batch has at least one environment).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Observation size of one environment.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action size of one environment.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Threads of the pool.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Environment `i`.
    pub fn env(&self, i: usize) -> &HoverEnv {
        &self.envs[i]
    }

    /// Environment `i`, mutable (for scenario set-up).
    pub fn env_mut(&mut self, i: usize) -> &mut HoverEnv {
        &mut self.envs[i]
    }

    /// Per environment: its episode ended and it has not been reset since.
    pub fn ended(&self) -> &[bool] {
        &self.ended
    }

    /// Marks environment `i`'s episode as ended or not (restoring a snapshot).
    pub fn set_ended(&mut self, i: usize, ended: bool) -> CoreResult<()> {
        self.check_index(i)?;
        self.ended[i] = ended;
        Ok(())
    }

    /// Puts every environment into the state of its [`HoverEnv::snapshot`] (`snapshots`
    /// and `ended`: one per environment) all or nothing: a count that is not the batch's,
    /// or any snapshot refused by [`HoverEnv::restore`], is an InvalidState error (naming
    /// `snapshots`, or `snapshot` with the environment's index) and changes nothing.
    pub fn restore_all<B: AsRef<[u8]>>(
        &mut self,
        snapshots: &[B],
        ended: &[bool],
    ) -> CoreResult<()> {
        let n = self.envs.len();
        if snapshots.len() != n || ended.len() != n {
            return Err(CoreError::InvalidState {
                field: "snapshots".into(),
                reason: format!(
                    "expected one snapshot and one ended flag per environment ({n}), got {} \
                     and {}",
                    snapshots.len(),
                    ended.len()
                ),
            });
        }
        let restored = self
            .envs
            .iter()
            .zip(snapshots)
            .enumerate()
            .map(|(i, (env, snap))| {
                env.restored(snap.as_ref()).map_err(|e| match e {
                    CoreError::InvalidState { field, reason } => CoreError::InvalidState {
                        field,
                        reason: format!("environment {i}: {reason}"),
                    },
                    other => other,
                })
            })
            .collect::<CoreResult<Vec<_>>>()?;
        self.envs = restored;
        self.ended.copy_from_slice(ended);
        Ok(())
    }

    fn check_index(&self, i: usize) -> CoreResult<()> {
        if i >= self.envs.len() {
            return Err(CoreError::config("index", format!("no environment {i}")));
        }
        Ok(())
    }

    /// Resets every environment (`seeds`: one per environment, or `None` to continue each
    /// random stream) and writes the observations into `obs` (`len × obs_dim`).
    pub fn reset(&mut self, seeds: Option<&[u64]>, obs: &mut [f32]) -> CoreResult<()> {
        if let Some(s) = seeds {
            self.check_len("seeds", s.len(), 1)?;
        }
        let seeds: Vec<Option<u64>> = (0..self.len()).map(|i| seeds.map(|s| s[i])).collect();
        self.reset_masked(&vec![true; self.len()], &seeds, obs)
    }

    /// Resets the environments where `mask` is true (`seeds`: one per environment, `None`
    /// to continue its stream; ignored where not masked), on the pool, and writes their
    /// observations into their rows of `obs` (`len × obs_dim`); other rows are untouched.
    pub fn reset_masked(
        &mut self,
        mask: &[bool],
        seeds: &[Option<u64>],
        obs: &mut [f32],
    ) -> CoreResult<()> {
        self.check_len("obs", obs.len(), self.obs_dim)?;
        self.check_len("reset_mask", mask.len(), 1)?;
        self.check_len("seeds", seeds.len(), 1)?;
        let work = |(((env, ended), (m, seed)), o): ResetItem<'_>| -> CoreResult<()> {
            if *m {
                env.reset(*seed)?;
                env.observe(o);
                *ended = false;
            }
            Ok(())
        };
        let od = self.obs_dim;
        let (envs, ended) = (&mut self.envs, &mut self.ended);
        match &self.pool {
            Some(pool) if envs.len() > 1 => pool.install(|| {
                envs.par_iter_mut()
                    .zip(ended.par_iter_mut())
                    .zip(mask.par_iter().zip(seeds.par_iter()))
                    .zip(obs.par_chunks_mut(od))
                    .try_for_each(work)
            }),
            _ => envs
                .iter_mut()
                .zip(ended.iter_mut())
                .zip(mask.iter().zip(seeds.iter()))
                .zip(obs.chunks_mut(od))
                .try_for_each(work),
        }
    }

    /// Resets environment `i` only and writes its observation into `obs` (`obs_dim`).
    pub fn reset_one(&mut self, i: usize, seed: Option<u64>, obs: &mut [f32]) -> CoreResult<()> {
        self.check_index(i)?;
        self.check_len("obs", obs.len() * self.envs.len(), self.obs_dim)?;
        self.envs[i].reset(seed)?;
        self.envs[i].observe(obs);
        self.ended[i] = false;
        Ok(())
    }

    fn check_len(&self, field: &str, got: usize, per_env: usize) -> CoreResult<()> {
        let want = self.envs.len() * per_env;
        if got != want {
            let err = format!(
                "expected {want} values ({} × {per_env}), got {got}",
                self.len()
            );
            return Err(if field == "actions" {
                CoreError::InvalidAction {
                    field: field.into(),
                    reason: err,
                }
            } else {
                CoreError::config(field, err)
            });
        }
        Ok(())
    }

    /// Steps every environment with its row of `actions` (`len × action_dim`), writing the
    /// observations into `obs`, the final observations of episodes reset within the step
    /// ([`Autoreset::SameStep`]) into the same rows of `final_obs`, and a record per
    /// environment. Every action that will be used is checked first (under
    /// [`Autoreset::NextStep`] the rows of environments being reset are ignored): a bad
    /// one changes nothing and names its row, and so does, under [`Autoreset::Disabled`],
    /// an environment whose episode ended and was not reset.
    pub fn step(
        &mut self,
        actions: &[f64],
        obs: &mut [f32],
        final_obs: &mut [f32],
        records: &mut [StepRecord],
    ) -> CoreResult<()> {
        self.check_len("actions", actions.len(), self.action_dim)?;
        self.check_len("obs", obs.len(), self.obs_dim)?;
        self.check_len("final_obs", final_obs.len(), self.obs_dim)?;
        self.check_len("records", records.len(), 1)?;
        let (od, ad) = (self.obs_dim, self.action_dim);
        let mode = self.autoreset;
        for (i, ((env, a), ended)) in self
            .envs
            .iter()
            .zip(actions.chunks(ad))
            .zip(&self.ended)
            .enumerate()
        {
            if *ended && mode == Autoreset::NextStep {
                continue; // reset, not stepped: its action is ignored
            }
            if *ended && mode == Autoreset::Disabled {
                return Err(CoreError::InvalidAction {
                    field: format!("env {i}"),
                    reason: "its episode has ended and autoreset is disabled: reset it \
                             first (reset(options={\"reset_mask\": mask}))"
                        .into(),
                });
            }
            env.check_action(a).map_err(|e| match e {
                CoreError::InvalidAction { field, reason } => CoreError::InvalidAction {
                    field: format!("env {i}: {field}"),
                    reason,
                },
                other => other,
            })?;
        }
        let limit = self.max_episode_steps;
        let path = self.lane_path;
        // what follows an environment's control step (or replaces it): limit, autoreset,
        // observation and record — the same for the scalar and the lane steps
        let complete = |env: &mut HoverEnv,
                        ended: &mut bool,
                        outcome: Option<StepOutcome>,
                        o: &mut [f32],
                        fo: &mut [f32],
                        rec: &mut StepRecord|
         -> CoreResult<()> {
            let Some(mut outcome) = outcome else {
                env.reset(None)?;
                env.observe(o);
                *ended = false;
                *rec = StepRecord {
                    outcome: StepOutcome {
                        state: *env.simulator().state(),
                        linear_state: env.linear_state(),
                        ..StepOutcome::default()
                    },
                    autoreset_step: true,
                    ..StepRecord::default()
                };
                return Ok(());
            };
            // (the reason stays the task's own: Gymnasium's `TimeLimit` wrapper, which
            // this limit stands for, leaves the env's info alone)
            if limit.is_some_and(|l| env.control_steps() >= l) {
                outcome.truncated = true;
            }
            let done = outcome.terminated || outcome.truncated;
            let same_step = done && mode == Autoreset::SameStep;
            *rec = StepRecord {
                outcome,
                reset: same_step,
                autoreset_step: false,
            };
            if same_step {
                env.observe(fo);
                env.reset(None)?;
            }
            *ended = done && !same_step;
            env.observe(o);
            Ok(())
        };
        let work = |(((envs, ended), a), ((o, fo), rec)): WorkItem<'_>| -> CoreResult<()> {
            let n = envs.len();
            // under NextStep an ended environment is reset, not stepped
            let resets = |i: usize| ended[i] && mode == Autoreset::NextStep;
            let outcomes: [Option<StepOutcome>; LANES] = if n == LANES
                && path != LanePath::Scalar
                && !(0..n).any(resets)
                && lanes_compatible(envs)
            {
                lane_control_step(path, envs, a, ad)?.map(Some)
            } else {
                let mut out = [None; LANES];
                for i in 0..n {
                    if !resets(i) {
                        out[i] = Some(envs[i].step(&a[i * ad..(i + 1) * ad])?);
                    }
                }
                out
            };
            for (i, env) in envs.iter_mut().enumerate() {
                let (row, obs_row) = (i..i + 1, i * od..(i + 1) * od);
                complete(
                    env,
                    &mut ended[row.clone()][0],
                    outcomes[i],
                    &mut o[obs_row.clone()],
                    &mut fo[obs_row],
                    &mut rec[row][0],
                )?;
            }
            Ok(())
        };
        // groups of four on a lane path (the last may be shorter: it steps env by env)
        let g = if path == LanePath::Scalar { 1 } else { LANES };
        let (envs, ended) = (&mut self.envs, &mut self.ended);
        match &self.pool {
            Some(pool) if envs.len() > g => pool.install(|| {
                envs.par_chunks_mut(g)
                    .zip(ended.par_chunks_mut(g))
                    .zip(actions.par_chunks(g * ad))
                    .zip(
                        obs.par_chunks_mut(g * od)
                            .zip(final_obs.par_chunks_mut(g * od))
                            .zip(records.par_chunks_mut(g)),
                    )
                    .try_for_each(work)
            }),
            _ => envs
                .chunks_mut(g)
                .zip(ended.chunks_mut(g))
                .zip(actions.chunks(g * ad))
                .zip(
                    obs.chunks_mut(g * od)
                        .zip(final_obs.chunks_mut(g * od))
                        .zip(records.chunks_mut(g)),
                )
                .try_for_each(work),
        }
    }
}

/// Whether four environments can share lane steps: the same RK4 steps per control step and
/// lane-compatible simulators ([`crate::sim::Simulator`]'s same model in free flight, same
/// kinematic laws).
fn lanes_compatible(envs: &[HoverEnv]) -> bool {
    let first = &envs[0];
    envs[1..].iter().all(|e| {
        e.steps_per_control() == first.steps_per_control()
            && e.simulator().lane_compatible(first.simulator())
    })
}

/// One control step of four environments, their RK4 steps side by side in lanes; the same
/// outcomes, bit for bit, as [`HoverEnv::step`] of each. A lane whose simulation diverges
/// keeps its last finite state, ends its episode and idles (masked) to the end of the
/// control step while the others go on.
fn lane_control_step(
    path: LanePath,
    envs: &mut [HoverEnv],
    actions: &[f64],
    ad: usize,
) -> CoreResult<[StepOutcome; LANES]> {
    let envs: &mut [HoverEnv; LANES] = envs.try_into().expect("a group of four");
    let action = |l: usize| &actions[l * ad..(l + 1) * ad];
    for (l, env) in envs.iter_mut().enumerate() {
        env.begin_step(action(l))?;
    }
    let mut active = [true; LANES];
    let mut cache = LaneCache::default();
    for k in 1..=envs[0].steps_per_control() {
        let results = step_lanes(
            path,
            envs.each_mut().map(|e| e.simulator_mut()),
            active,
            &mut cache,
        );
        for (l, r) in results.into_iter().enumerate() {
            if let Some(r) = r {
                active[l] = envs[l].after_rk4_step(k, r)?;
            }
        }
        if !active.iter().any(|a| *a) {
            break;
        }
    }
    let mut out = [StepOutcome::default(); LANES];
    for (l, env) in envs.iter_mut().enumerate() {
        out[l] = env.finish_step(action(l));
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
