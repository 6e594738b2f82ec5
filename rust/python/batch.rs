//! The `BatchEnv` class: N hover environments stepped in parallel, and the packing of a
//! step's results into numpy arrays.

use super::args::{
    f64_arg, float_array, index_arg, optional_seeds_arg, repr, seeds_arg, type_name, u32_arg,
    u64_arg,
};
use super::errors::argument_error;
use super::guard::{guard, Guard, CLOSED};
use super::pose::{pose_dict, pose_sample_dict};
use super::TRIM_MEMO;
use crate::batch::{Autoreset, BatchEnv, StepRecord, N_TERMS, TERM_NAMES};
use crate::disturbance::StudyDisturbance;
use crate::env::{EnvConfig, HoverEnv, TerminationReason, LINEAR_STATE_NAMES};
use crate::error::{CoreError, CoreResult};
use crate::state::STATE_LEN;
use numpy::npyffi;
use numpy::{PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyList, PyString};
use std::sync::{Mutex, MutexGuard, TryLockError};

/// N hover environments stepped in parallel in one call (GIL released), with one of
/// Gymnasium's autoreset modes. The engine of `HawkmothHoverEnv` (a batch of one, `off`),
/// `HawkmothVectorEnv` and the SB3 adapter (`same_step`).
///
/// One batch is used by one thread at a time: a call while another thread's call runs
/// (a `step` releases the GIL) is an InvalidStateError naming `env`, never pyo3's
/// "Already mutably borrowed"; `close` and `closed` never wait and never raise.
#[pyclass(name = "BatchEnv", module = "hawkmoth_gym._core", frozen)]
pub struct PyBatchEnv {
    batch: Mutex<BatchEnv>,
    guard: Guard,
    /// The arrays of the last ready-made vector steps (taken after `batch`, by the one
    /// call that holds it).
    arrays: Mutex<StepCache>,
}

/// The autoreset mode of a Python value: a mode name, or a bool (`True`: `same_step`,
/// `False`: `off`, the meanings before the modes existed).
pub(super) fn parse_autoreset(value: &Bound<'_, PyAny>) -> PyResult<Autoreset> {
    if let Ok(flag) = value.extract::<bool>() {
        return Ok(if flag {
            Autoreset::SameStep
        } else {
            Autoreset::Off
        });
    }
    let name: String = value.extract().map_err(|_| {
        PyErr::from(CoreError::config(
            "autoreset",
            format!("expected a mode name or a bool, got {}", type_name(value)),
        ))
    })?;
    Ok(Autoreset::from_name(&name)?)
}

impl PyBatchEnv {
    /// A batch around `batch`.
    fn wrap(batch: BatchEnv, guard: Guard) -> Self {
        PyBatchEnv {
            batch: Mutex::new(batch),
            guard,
            arrays: Mutex::new(StepCache::default()),
        }
    }

    /// The batch, for this call only: InvalidStateError naming `env` while another
    /// thread's call holds it (a panic inside a call poisons the object, not the lock).
    fn lock(&self) -> PyResult<MutexGuard<'_, BatchEnv>> {
        match self.batch.try_lock() {
            Ok(b) => Ok(b),
            Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(TryLockError::WouldBlock) => Err(CoreError::InvalidState {
                field: "env".into(),
                reason: "in use by another thread's call (an environment is used by one \
                         thread at a time)"
                    .into(),
            }
            .into()),
        }
    }

    /// `f` of environment `index`, as Python bytes.
    fn env_bytes<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
        f: impl Fn(&HoverEnv) -> Vec<u8>,
    ) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        let b = self.lock()?;
        let index = index_arg(index, b.len(), "index")?;
        Ok(pyo3::types::PyBytes::new(py, &f(b.env(index))))
    }
}

#[pymethods]
impl PyBatchEnv {
    /// `configs`: one JSON `EnvConfig` per environment; `seeds`: one per environment
    /// (integers in [0, 2**64)); `threads`: pool size (>= 1; 1: no pool; at most the CPUs
    /// and the environments); `autoreset`: `"next_step"`, `"same_step"` (default),
    /// `"disabled"` or `"off"` (or a bool: `True` same-step, `False` off);
    /// `max_episode_steps`: truncate each episode after this many control steps. The hover
    /// trims run with the GIL released.
    #[new]
    #[pyo3(signature = (configs, seeds, threads = None, autoreset = None, max_episode_steps = None))]
    fn new(
        py: Python<'_>,
        configs: Vec<String>,
        seeds: &Bound<'_, PyAny>,
        threads: Option<&Bound<'_, PyAny>>,
        autoreset: Option<&Bound<'_, PyAny>>,
        max_episode_steps: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            if configs.len() > crate::batch::MAX_NUM_ENVS {
                return Err(CoreError::config(
                    "num_envs",
                    format!(
                        "must be <= {}, got {}",
                        crate::batch::MAX_NUM_ENVS,
                        configs.len()
                    ),
                )
                .into());
            }
            let seeds = seeds_arg(seeds, "seeds")?;
            let threads = match threads {
                Some(obj) => u64_arg(obj, "threads")?,
                None => 1,
            };
            if threads == 0 {
                return Err(argument_error("threads", "must be >= 1, got 0".into()));
            }
            let threads = usize::try_from(threads).unwrap_or(usize::MAX);
            let mode = match autoreset {
                Some(v) => parse_autoreset(v)?,
                None => Autoreset::SameStep,
            };
            let max_steps = match max_episode_steps {
                Some(obj) => Some(u64_arg(obj, "max_episode_steps")?),
                None => None,
            };
            let mut batch = py.detach(|| -> CoreResult<BatchEnv> {
                // a document shared by consecutive envs (the usual case: one config for
                // all, a long flower trajectory in it) is parsed and validated once
                let mut parsed: Vec<EnvConfig> = Vec::with_capacity(configs.len());
                for (i, c) in configs.iter().enumerate() {
                    let config = match parsed.last() {
                        Some(prev) if configs[i - 1] == *c => prev.clone(),
                        _ => EnvConfig::from_json(c)?,
                    };
                    parsed.push(config);
                }
                BatchEnv::with_memo(parsed, &seeds, threads, mode, &TRIM_MEMO)
            })?;
            batch.set_max_episode_steps(max_steps)?;
            Ok(PyBatchEnv::wrap(batch, Guard::default()))
        })
    }

    /// The autoreset mode's name.
    #[getter]
    fn autoreset_mode(&self) -> PyResult<&'static str> {
        self.guard.run(|| Ok(self.lock()?.autoreset().name()))
    }

    /// The lane path this batch steps groups of four environments on (`"scalar"`,
    /// `"portable"` or `"v3"`).
    #[getter]
    fn lane_path(&self) -> PyResult<&'static str> {
        self.guard.run(|| Ok(self.lock()?.lane_path().name()))
    }

    /// The lane path a new batch uses on this machine unless `HAWKMOTH_LANES` says
    /// otherwise: `"v3"` (AVX2 + FMA kernels) where the CPU has them, else `"scalar"`.
    #[staticmethod]
    fn detected_lane_path() -> PyResult<&'static str> {
        guard(|| Ok(crate::lanes::LanePath::detected().name()))
    }

    /// The step limit per episode (`None`: only `termination.max_wingbeats`).
    #[getter]
    fn max_episode_steps(&self) -> PyResult<Option<u64>> {
        self.guard.run(|| Ok(self.lock()?.max_episode_steps()))
    }

    /// Per environment: its episode ended and it was not reset since (bool array).
    #[getter]
    fn ended<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        self.guard
            .run(|| Ok(PyArray1::from_slice(py, self.lock()?.ended())))
    }

    /// The default `EnvConfig` as JSON.
    #[staticmethod]
    fn default_config() -> PyResult<String> {
        guard(|| Ok(EnvConfig::default().to_json()))
    }

    /// Validates a JSON `EnvConfig` and returns it normalised (all defaults filled in).
    #[staticmethod]
    fn normalise_config(config: &str) -> PyResult<String> {
        guard(|| Ok(EnvConfig::from_json(config)?.to_json()))
    }

    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        self.guard.run(|| Ok(self.lock()?.len()))
    }

    #[getter]
    fn obs_dim(&self) -> PyResult<usize> {
        self.guard.run(|| Ok(self.lock()?.obs_dim()))
    }

    #[getter]
    fn action_dim(&self) -> PyResult<usize> {
        self.guard.run(|| Ok(self.lock()?.action_dim()))
    }

    /// Size of the thread pool (the requested size bounded by the CPUs and environments).
    #[getter]
    fn threads(&self) -> PyResult<usize> {
        self.guard.run(|| Ok(self.lock()?.threads()))
    }

    /// Whether `close()` was called.
    #[getter]
    fn closed(&self) -> PyResult<bool> {
        self.guard.run(|| Ok(self.guard.state() == CLOSED))
    }

    /// Closes the batch: `reset`, `reset_one`, `step`, `set_study_disturbance` and
    /// `reset_from_state` raise EnvClosedError from now on (idempotent; also succeeds on an
    /// object poisoned by an internal error, so cleanup code never raises).
    fn close(&self) -> PyResult<()> {
        guard(|| {
            self.guard.close();
            Ok(())
        })
    }

    /// Names of the observation components.
    fn obs_names(&self) -> PyResult<Vec<String>> {
        self.guard.run(|| Ok(self.lock()?.env(0).obs_names()))
    }

    /// Names of the action components.
    fn action_names(&self) -> PyResult<Vec<&'static str>> {
        self.guard
            .run(|| Ok(self.lock()?.env(0).config().action_set.names().to_vec()))
    }

    /// Names of the observation components before the previous action (every action set).
    #[staticmethod]
    fn base_obs_names() -> PyResult<Vec<&'static str>> {
        guard(|| Ok(crate::env::BASE_OBS_NAMES.to_vec()))
    }

    /// `{action set name: action names}` for every action set.
    #[staticmethod]
    fn action_sets() -> PyResult<Vec<(&'static str, Vec<&'static str>)>> {
        guard(|| {
            Ok(crate::env::ActionSet::ALL
                .iter()
                .map(|s| (s.config_name(), s.names().to_vec()))
                .collect())
        })
    }

    /// The info entries after the reward terms, in the infos' order (each also an array
    /// of `step`'s raw info of the same name).
    #[staticmethod]
    fn step_info_keys() -> PyResult<Vec<&'static str>> {
        guard(|| Ok(VALUE_KEYS.to_vec()))
    }

    /// Names of the reward terms, in the order of `info["reward_terms"]` columns.
    #[staticmethod]
    fn reward_term_names() -> PyResult<Vec<&'static str>> {
        guard(|| Ok(TERM_NAMES.to_vec()))
    }

    /// RK4 steps per control step, control steps per episode, and the hover wingbeat period
    /// (s) of environment 0's current episode: the trimmed one (with the episode's
    /// frequency randomisation), the period the study disturbances are timed in.
    fn timing(&self) -> PyResult<(u32, u64, f64)> {
        self.guard.run(|| {
            let b = &mut *self.lock()?;
            let e = b.env(0);
            Ok((
                e.steps_per_control(),
                e.max_control_steps(),
                e.wingbeat_period_s(),
            ))
        })
    }

    /// Resets all environments (`seeds`: list, one each, or None to continue each stream)
    /// and returns the observations `(num_envs, obs_dim)` float32.
    #[pyo3(signature = (seeds = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let seeds = match seeds {
                Some(obj) if !obj.is_none() => Some(seeds_arg(obj, "seeds")?),
                _ => None,
            };
            let (n, d) = (b.len(), b.obs_dim());
            let mut obs = vec![0.0f32; n * d];
            let batch = &mut *b;
            py.detach(|| batch.reset(seeds.as_deref(), &mut obs))?;
            PyArray1::from_vec(py, obs).reshape([n, d])
        })
    }

    /// Resets the environments where `mask` is true (on the pool; `seeds`: one per
    /// environment, an int or None to continue its stream) and returns the observations
    /// `(num_envs, obs_dim)`, rows of the other environments zero.
    fn reset_masked<'py>(
        &self,
        py: Python<'py>,
        mask: Vec<bool>,
        seeds: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let seeds = optional_seeds_arg(seeds, "seeds")?;
            let (n, d) = (b.len(), b.obs_dim());
            let mut obs = vec![0.0f32; n * d];
            let batch = &mut *b;
            py.detach(|| batch.reset_masked(&mask, &seeds, &mut obs))?;
            PyArray1::from_vec(py, obs).reshape([n, d])
        })
    }

    /// Resets environment `index` only; returns its observation `(obs_dim,)`.
    #[pyo3(signature = (index, seed = None))]
    fn reset_one<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            let seed = match seed {
                Some(obj) if !obj.is_none() => Some(u64_arg(obj, "seed")?),
                _ => None,
            };
            let mut obs = vec![0.0f32; b.obs_dim()];
            b.reset_one(index, seed, &mut obs)?;
            Ok(PyArray1::from_vec(py, obs))
        })
    }

    /// Replaces environment `index`'s disturbances with one of the study's six pulses
    /// starting `start_wingbeat` (finite, >= 0) hover wingbeats after the episode's start
    /// (evaluation scenarios): the trimmed period, so at the stroke phase of the start.
    fn set_study_disturbance(
        &self,
        index: &Bound<'_, PyAny>,
        name: &str,
        start_wingbeat: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            let start = f64_arg(start_wingbeat, "start_wingbeat")?;
            let mode = StudyDisturbance::from_name(name)?;
            Ok(b.env_mut(index)
                .set_study_disturbance_at_wingbeat(mode, start)?)
        })
    }

    /// Displaces environment `index`'s start, right after its reset, by `delta` (u v w in
    /// U, p q r in U/c̄, roll pitch yaw in rad, X Y Z in R); returns its new observation.
    fn perturb_start<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
        delta: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            let delta: [f64; 12] = delta.extract().map_err(|_| {
                argument_error(
                    "initial_perturbation",
                    format!(
                        "must be 12 numbers, got {} ({})",
                        repr(delta),
                        type_name(delta)
                    ),
                )
            })?;
            let env = b.env_mut(index);
            env.perturb_start(&delta)?;
            let mut obs = vec![0.0f32; env.obs_dim()];
            env.observe(&mut obs);
            Ok(PyArray1::from_vec(py, obs))
        })
    }

    /// Steps every environment with `actions` `(num_envs, action_dim)` float32/float64,
    /// C-contiguous. Returns `(obs, reward, terminated, truncated, info)` where `info` holds
    /// arrays: `final_obs` (rows valid where `reset`), `reset` (reset within the step),
    /// `autoreset_step` (reset instead of stepped), `diverged`, `reward_terms`
    /// `(num_envs, 6)`, `tilt_deg`, `position_error_r`, `wingbeats`, `termination_reason`
    /// (uint8 indices into `TERMINATION_REASONS`: none, tilt, position, diverged,
    /// time_limit, speed), `state` `(num_envs, 13)` (the true body state, SI, `STATE_NAMES`: no
    /// noise, no latency) and `linear_state` `(num_envs, 12)` (the same as u v w in U,
    /// p q r in U/c̄, roll pitch yaw in rad, X Y Z relative to the target in R). Rows
    /// describe the step before any autoreset; an `autoreset_step` row holds zeros, reason
    /// none, and the new episode's first state.
    fn step<'py>(&self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<StepResult<'py>> {
        self.guard.open(|| {
            let mut b = self.lock()?;
            step_batch(py, &mut b, actions)
        })
    }

    /// Steps like `step` and returns the env wrappers' infos ready-made in info mode
    /// `info` (`"full"`, `"flat"` or `"episode"`): `(obs, reward, terminated, truncated,
    /// info, raw, own_obs)`, `own_obs` a second copy of the observations for the caller
    /// to keep (None with `single`). `single=True` (a batch of one only): reward and flags as Python
    /// scalars, `info` the single env's dict (Python floats and bools, the termination
    /// reason a `numpy.uint8`, `state` a new `(13,)` float64 array; `{}` in `"episode"`
    /// mode unless the step ended the episode) and `raw` None. Else arrays as `step`
    /// returns them and `info` what `SyncVectorEnv` batches from the envs' infos (every
    /// entry an array with one row per env and its mask `_key`, each an array of its own)
    /// when every env contributes one this step and none reset within it (`{}` when none
    /// contributes); otherwise `info` is None and `raw` holds the arrays of `step` to
    /// assemble it from. Reward, flags and the info's arrays are views of one buffer per
    /// step ([`StepArrays`]). An env contributes unless its step is an autoreset step
    /// (`next_step`) or it reset within the step (`same_step`); in `"episode"` mode only
    /// if its episode ended.
    #[pyo3(signature = (actions, info, single = false))]
    fn step_infos<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        info: &str,
        single: bool,
    ) -> PyResult<ReadyStep<'py>> {
        self.guard.open(|| {
            let mode = InfoMode::parse(info)?;
            let mut b = self.lock()?;
            if single && b.len() != 1 {
                return Err(argument_error(
                    "single",
                    format!("needs a batch of one, this one has {}", b.len()),
                ));
            }
            let mut arrays = self.arrays.lock().unwrap_or_else(|e| e.into_inner());
            step_ready(py, &mut b, &mut arrays, actions, mode, single)
        })
    }

    /// Steps like `step` and returns what a stable-baselines3 `VecEnv.step_wait` returns,
    /// infos made in info mode `info`: `(obs, reward, dones, infos, reset)` with `reward`
    /// float32, `dones` terminated or truncated, `infos` a list of one dict per env (the
    /// single env's info in that mode, then `TimeLimit.truncated`: truncated and not
    /// terminated, a bool; then, for an env reset within the step, `terminal_observation`:
    /// its final observation, a new `(obs_dim,)` float32 array) and `reset` which envs
    /// reset within the step (`same_step`; never otherwise).
    fn step_list<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        info: &str,
    ) -> PyResult<ListStep<'py>> {
        self.guard.open(|| {
            let mode = InfoMode::parse(info)?;
            let mut b = self.lock()?;
            step_list(py, &mut b, actions, mode)
        })
    }

    /// The true body states now `(num_envs, 13)` (SI, `STATE_NAMES`; what
    /// `info["state"]` reports after a step).
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.guard.run(|| {
            let b = self.lock()?;
            let n = b.len();
            let v: Vec<f64> = (0..n)
                .flat_map(|i| b.env(i).simulator().state().to_array())
                .collect();
            PyArray1::from_vec(py, v).reshape([n, STATE_LEN])
        })
    }

    /// The true body states now as the analyses' 12 states `(num_envs, 12)` (what
    /// `info["linear_state"]` reports after a step).
    fn linear_states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.guard.run(|| {
            let b = self.lock()?;
            let n = b.len();
            let v: Vec<f64> = (0..n).flat_map(|i| b.env(i).linear_state()).collect();
            PyArray1::from_vec(py, v).reshape([n, LINEAR_STATE_NAMES.len()])
        })
    }

    /// Names of the columns of `info["linear_state"]` (the analyses' 12 states).
    #[staticmethod]
    fn linear_state_names() -> PyResult<Vec<&'static str>> {
        guard(|| Ok(LINEAR_STATE_NAMES.to_vec()))
    }

    /// What this batch's task is ([`task_spec`](super::task::task_spec) of environment 0's
    /// configuration): action mapping, control period, limits, termination.
    fn task_spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.guard.run(|| {
            let json = self.lock()?.env(0).config().to_json();
            super::task::task_spec(py, &json)
        })
    }

    /// Length of a control step in simulated time, s (RK4 steps per control step × step).
    #[getter]
    fn control_period_s(&self) -> PyResult<f64> {
        self.guard.run(|| {
            let b = &mut *self.lock()?;
            let e = b.env(0);
            Ok(e.steps_per_control() as f64 * e.simulator().dt())
        })
    }

    /// Records `per_step` evenly spaced poses in every control step of every environment
    /// (`frames`); 0 stops. ConfigError if it does not divide the RK4 steps of a step.
    fn set_render_substeps(&self, per_step: &Bound<'_, PyAny>) -> PyResult<()> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let per_step = u32_arg(Some(per_step), "per_step", 0)?;
            for i in 0..b.len() {
                b.env_mut(i).set_frames_per_step(per_step)?;
            }
            Ok(())
        })
    }

    /// The poses recorded during environment `index`'s last control step: a list of dicts
    /// `time_s`, `state` (13), `wing_angles_rad` `[right, left]` × (φ, θ, α).
    fn frames<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.guard.run(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            b.env(index)
                .frames()
                .iter()
                .map(|f| pose_sample_dict(py, f))
                .collect()
        })
    }

    /// Environment `index`'s pose now, as one of `frames`.
    fn pose_sample<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.guard.run(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            pose_sample_dict(py, &b.env(index).pose_sample())
        })
    }

    /// Render data of environment `index`: state (13), wing angles `[right, left]` × (φ, θ, α)
    /// in rad, and the geometry (body segments, hinge, wing planform) in metres.
    fn pose<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.guard.run(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            pose_dict(py, b.env(index).simulator())
        })
    }

    /// Environment `index`'s positions now, inertial, m: `(centre of mass (3,), target
    /// (3,), flower (3,) or None)` — the target is what the reward measures against (the
    /// origin for the hover, the flower's displacement for the flower task).
    #[allow(clippy::type_complexity)]
    fn positions<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Option<Bound<'py, PyArray1<f64>>>,
    )> {
        self.guard.run(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            let env = b.env(index);
            let arr = |v: nalgebra::Vector3<f64>| PyArray1::from_slice(py, v.as_slice());
            Ok((
                arr(env.simulator().state().position),
                arr(env.target_position()),
                env.flower_position(env.simulator().time()).map(arr),
            ))
        })
    }

    /// The random streams at the start of environment `index`'s current episode (bytes).
    fn episode_start_state<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        self.guard
            .run(|| self.env_bytes(py, index, HoverEnv::episode_start_state))
    }

    /// Resets environment `index` into the episode of an `episode_start_state`; returns
    /// its first observation.
    fn reset_from_state<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
        state: &[u8],
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            b.set_ended(index, false)?;
            let env = b.env_mut(index);
            env.reset_from_state(state)?;
            let mut obs = vec![0.0f32; env.obs_dim()];
            env.observe(&mut obs);
            Ok(PyArray1::from_vec(py, obs))
        })
    }

    /// Panics inside this object (test hook of the panic guard): raises InternalError, and
    /// every later call on this object raises InternalError too.
    fn _debug_panic(&self) -> PyResult<()> {
        self.guard.debug_panic("BatchEnv")
    }

    /// Everything that changes in environment `index` during its episode, as bytes:
    /// `restore` on a batch of the same configurations continues it bit for bit.
    fn snapshot<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        self.guard
            .run(|| self.env_bytes(py, index, HoverEnv::snapshot))
    }

    /// Puts environment `index` into the state of a `snapshot`; `ended`: its episode had
    /// ended (and it was not reset since). InvalidStateError if the snapshot is malformed
    /// or of another configuration.
    fn restore(&self, index: &Bound<'_, PyAny>, snapshot: &[u8], ended: bool) -> PyResult<()> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let index = index_arg(index, b.len(), "index")?;
            b.env_mut(index).restore(snapshot)?;
            Ok(b.set_ended(index, ended)?)
        })
    }

    /// Puts every environment into the state of its snapshot, all or nothing: `snapshots`
    /// (bytes) and `ended` (bools), one per environment. A count that is not `num_envs`
    /// or any snapshot `restore` would refuse is an InvalidStateError and changes nothing.
    fn restore_all(&self, snapshots: &Bound<'_, PyAny>, ended: &Bound<'_, PyAny>) -> PyResult<()> {
        self.guard.open(|| {
            let b = &mut *self.lock()?;
            let n = b.len();
            let snapshots = bytes_list(snapshots, "snapshots", n)?;
            let ended = bool_list(ended, "ended", n)?;
            Ok(b.restore_all(&snapshots, &ended)?)
        })
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.guard.run(|| {
            let b = self.lock()?;
            let state = self.guard.state();
            Ok(PyBatchEnv::wrap(b.try_clone()?, Guard::with_state(state)))
        })
    }
}

/// The length of the sequence `obj` (named `field`), which must be `n`: else an
/// InvalidStateError naming `field` (before any element is read).
fn sequence_of(obj: &Bound<'_, PyAny>, field: &str, n: usize) -> PyResult<usize> {
    let len = obj.len().map_err(|_| {
        PyErr::from(CoreError::InvalidState {
            field: field.into(),
            reason: format!("must be a sequence, got {}", type_name(obj)),
        })
    })?;
    if len != n {
        return Err(CoreError::InvalidState {
            field: field.into(),
            reason: format!("expected one per environment ({n}), got {len}"),
        }
        .into());
    }
    Ok(len)
}

/// `n` bytes objects (snapshots), each checked ([`sequence_of`]).
fn bytes_list(obj: &Bound<'_, PyAny>, field: &str, n: usize) -> PyResult<Vec<Vec<u8>>> {
    (0..sequence_of(obj, field, n)?)
        .map(|i| {
            let item = obj.get_item(i)?;
            item.cast::<pyo3::types::PyBytes>()
                .map(|b| b.as_bytes().to_vec())
                .map_err(|_| {
                    CoreError::InvalidState {
                        field: format!("{field}[{i}]"),
                        reason: format!("must be bytes, got {}", type_name(&item)),
                    }
                    .into()
                })
        })
        .collect()
}

/// `n` bools (numpy bools included), each checked ([`sequence_of`]).
fn bool_list(obj: &Bound<'_, PyAny>, field: &str, n: usize) -> PyResult<Vec<bool>> {
    (0..sequence_of(obj, field, n)?)
        .map(|i| {
            let item = obj.get_item(i)?;
            item.extract::<bool>().map_err(|_| {
                CoreError::InvalidState {
                    field: format!("{field}[{i}]"),
                    reason: format!("must be a bool, got {}", repr(&item)),
                }
                .into()
            })
        })
        .collect()
}

/// What `BatchEnv.step` returns: observations, rewards, terminated, truncated, info.
pub(super) type StepResult<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

/// Checks the actions and steps the batch with the GIL released: the observations, the
/// final observations and the step records.
fn run_step<'py>(
    py: Python<'py>,
    batch: &mut BatchEnv,
    actions: &Bound<'py, PyAny>,
) -> PyResult<(Vec<f32>, Vec<f32>, Vec<StepRecord>)> {
    let (n, d, k) = (batch.len(), batch.obs_dim(), batch.action_dim());
    let (a, shape) = float_array(actions, "actions", true)?;
    if shape != [n, k] {
        return Err(CoreError::InvalidAction {
            field: "actions".into(),
            reason: format!("expected shape ({n}, {k}), got {shape:?}"),
        }
        .into());
    }
    let mut obs = vec![0.0f32; n * d];
    let mut fin = vec![0.0f32; n * d];
    let mut rec = vec![StepRecord::default(); n];
    py.detach(|| batch.step(&a, &mut obs, &mut fin, &mut rec))?;
    Ok((obs, fin, rec))
}

/// [`PyBatchEnv::step`]: checks the actions, steps the batch with the GIL released and
/// packs the results.
pub(super) fn step_batch<'py>(
    py: Python<'py>,
    batch: &mut BatchEnv,
    actions: &Bound<'py, PyAny>,
) -> PyResult<StepResult<'py>> {
    let (n, d) = (batch.len(), batch.obs_dim());
    let (obs, fin, rec) = run_step(py, batch, actions)?;
    let reward: Vec<f64> = rec.iter().map(|r| r.outcome.reward).collect();
    let terminated: Vec<bool> = rec.iter().map(|r| r.outcome.terminated).collect();
    let truncated: Vec<bool> = rec.iter().map(|r| r.outcome.truncated).collect();
    Ok((
        PyArray1::from_vec(py, obs).reshape([n, d])?,
        PyArray1::from_vec(py, reward),
        PyArray1::from_vec(py, terminated),
        PyArray1::from_vec(py, truncated),
        raw_info(py, d, fin, &rec)?,
    ))
}

/// The info arrays of [`PyBatchEnv::step`] (see there) of a step's records; `fin` the
/// final observations, `d` floats per env.
fn raw_info<'py>(
    py: Python<'py>,
    d: usize,
    fin: Vec<f32>,
    rec: &[StepRecord],
) -> PyResult<Bound<'py, PyDict>> {
    let n = rec.len();
    let info = PyDict::new(py);
    info.set_item("final_obs", PyArray1::from_vec(py, fin).reshape([n, d])?)?;
    info.set_item(
        "reset",
        PyArray1::from_vec(py, rec.iter().map(|r| r.reset).collect()),
    )?;
    info.set_item(
        "autoreset_step",
        PyArray1::from_vec(py, rec.iter().map(|r| r.autoreset_step).collect()),
    )?;
    info.set_item(
        "diverged",
        PyArray1::from_vec(py, rec.iter().map(|r| r.outcome.diverged).collect()),
    )?;
    let terms: Vec<f64> = rec.iter().flat_map(|r| r.terms()).collect();
    info.set_item(
        "reward_terms",
        PyArray1::from_vec(py, terms).reshape([n, N_TERMS])?,
    )?;
    info.set_item(
        "tilt_deg",
        PyArray1::from_vec(py, rec.iter().map(|r| r.outcome.tilt_deg).collect()),
    )?;
    info.set_item(
        "position_error_r",
        PyArray1::from_vec(py, rec.iter().map(|r| r.outcome.position_error_r).collect()),
    )?;
    info.set_item(
        "wingbeats",
        PyArray1::from_vec(py, rec.iter().map(|r| r.outcome.wingbeats).collect()),
    )?;
    info.set_item(
        "termination_reason",
        PyArray1::from_vec(py, rec.iter().map(|r| r.outcome.reason.code()).collect()),
    )?;
    let states: Vec<f64> = rec
        .iter()
        .flat_map(|r| r.outcome.state.to_array())
        .collect();
    info.set_item(
        "state",
        PyArray1::from_vec(py, states).reshape([n, STATE_LEN])?,
    )?;
    let linear: Vec<f64> = rec.iter().flat_map(|r| r.outcome.linear_state).collect();
    info.set_item(
        "linear_state",
        PyArray1::from_vec(py, linear).reshape([n, LINEAR_STATE_NAMES.len()])?,
    )?;
    Ok(info)
}

/// The info mode of [`PyBatchEnv::step_infos`]: the Python adapter's `"full"` (nested
/// `reward_terms`), `"flat"` (`reward_terms/NAME` keys) and `"episode"` (the flat entries
/// on the step that ends an episode only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum InfoMode {
    Full,
    Flat,
    Episode,
}

impl InfoMode {
    fn parse(value: &str) -> PyResult<Self> {
        match value {
            "full" => Ok(Self::Full),
            "flat" => Ok(Self::Flat),
            "episode" => Ok(Self::Episode),
            other => Err(argument_error(
                "info",
                format!("expected one of ('full', 'flat', 'episode'), got {other:?}"),
            )),
        }
    }
}

/// The Python objects every ready-made info reuses: the reward terms' keys (nested and
/// flat) and their masks' keys, and one `numpy.uint8` scalar per termination reason.
struct InfoObjects {
    names: Vec<Py<PyString>>,
    flat: Vec<Py<PyString>>,
    name_masks: Vec<Py<PyString>>,
    flat_masks: Vec<Py<PyString>>,
    reasons: Vec<Py<PyAny>>,
    /// The value entries' keys ([`VALUE_KEYS`]) and their masks' keys.
    values: Vec<(Py<PyString>, Py<PyString>)>,
    /// The batched info's key templates (every value None), copied by each step: `"full"`
    /// (the outer dict, the nested reward terms') and the flat modes'.
    templates: PyOnceLock<(Py<PyDict>, Py<PyDict>, Py<PyDict>)>,
}

impl InfoObjects {
    /// The template of the batched info in `mode` and, in `"full"`, of its nested
    /// `reward_terms` (never handed out: copied).
    fn batched_template<'py>(
        &self,
        py: Python<'py>,
        mode: InfoMode,
    ) -> PyResult<(Bound<'py, PyDict>, Option<Bound<'py, PyDict>>)> {
        let (full, terms, flat) = self.templates.get_or_try_init(py, || {
            let none = |_: usize| py.None().into_bound(py);
            let (full, terms, flat) = (PyDict::new(py), PyDict::new(py), PyDict::new(py));
            lay_out_batched(py, self, InfoMode::Full, &full, Some(&terms), &none)?;
            lay_out_batched(py, self, InfoMode::Flat, &flat, None, &none)?;
            full.set_item(intern!(py, "reward_terms"), py.None())?;
            PyResult::Ok((full.unbind(), terms.unbind(), flat.unbind()))
        })?;
        Ok(if mode == InfoMode::Full {
            (full.bind(py).clone(), Some(terms.bind(py).clone()))
        } else {
            (flat.bind(py).clone(), None)
        })
    }
}

static INFO_OBJECTS: PyOnceLock<InfoObjects> = PyOnceLock::new();

/// The info entries after the reward terms, in the infos' order (the adapter's
/// `STEP_INFO_KEYS`; their [`StepArrays`] views from [`StepArrays::TILT`] on).
const VALUE_KEYS: [&str; 6] = [
    "tilt_deg",
    "position_error_r",
    "wingbeats",
    "diverged",
    "termination_reason",
    "state",
];

fn info_objects(py: Python<'_>) -> PyResult<&InfoObjects> {
    INFO_OBJECTS.get_or_try_init(py, || {
        let keys = |f: &dyn Fn(&str) -> String| -> Vec<Py<PyString>> {
            TERM_NAMES
                .iter()
                .map(|n| PyString::intern(py, &f(n)).unbind())
                .collect()
        };
        let codes: Vec<u8> = TerminationReason::ALL.iter().map(|r| r.code()).collect();
        let codes = PyArray1::from_vec(py, codes);
        let reasons = (0..TerminationReason::ALL.len())
            .map(|i| codes.get_item(i).map(Bound::unbind))
            .collect::<PyResult<_>>()?;
        Ok(InfoObjects {
            names: keys(&|n| n.to_string()),
            flat: keys(&|n| format!("reward_terms/{n}")),
            name_masks: keys(&|n| format!("_{n}")),
            flat_masks: keys(&|n| format!("_reward_terms/{n}")),
            reasons,
            values: VALUE_KEYS
                .iter()
                .map(|k| {
                    let mask = PyString::intern(py, &format!("_{k}")).unbind();
                    (PyString::intern(py, k).unbind(), mask)
                })
                .collect(),
            templates: PyOnceLock::new(),
        })
    })
}

/// What [`PyBatchEnv::step_infos`] returns: observations, rewards, terminated, truncated,
/// the ready-made info (None where it must be assembled from the raw arrays), the raw
/// info arrays of [`PyBatchEnv::step`] (None when the info is ready-made) and, on a
/// vector step, a copy of the observations of the caller's own (None on a single step).
pub(super) type ReadyStep<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Option<Bound<'py, PyDict>>,
    Option<Bound<'py, PyDict>>,
    Option<Bound<'py, PyAny>>,
);

/// Env `i`'s info as the single env returns it: Python floats and bools, the termination
/// reason as a `numpy.uint8`, the state a new `(13,)` float64 array.
fn one_info<'py>(
    py: Python<'py>,
    objs: &InfoObjects,
    mode: InfoMode,
    r: &StepRecord,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let o = &r.outcome;
    if mode == InfoMode::Episode && !(o.terminated || o.truncated) {
        return Ok(out);
    }
    let terms = r.terms();
    if mode == InfoMode::Full {
        let nested = PyDict::new(py);
        for (k, v) in objs.names.iter().zip(terms) {
            nested.set_item(k.bind(py), v)?;
        }
        out.set_item(intern!(py, "reward_terms"), nested)?;
    } else {
        for (k, v) in objs.flat.iter().zip(terms) {
            out.set_item(k.bind(py), v)?;
        }
    }
    set_values_one(py, objs, &out, r)?;
    Ok(out)
}

fn set_values_one<'py>(
    py: Python<'py>,
    objs: &InfoObjects,
    out: &Bound<'py, PyDict>,
    r: &StepRecord,
) -> PyResult<()> {
    let o = &r.outcome;
    out.set_item(intern!(py, "tilt_deg"), o.tilt_deg)?;
    out.set_item(intern!(py, "position_error_r"), o.position_error_r)?;
    out.set_item(intern!(py, "wingbeats"), o.wingbeats)?;
    out.set_item(intern!(py, "diverged"), o.diverged)?;
    out.set_item(
        intern!(py, "termination_reason"),
        objs.reasons[usize::from(o.reason.code())].bind(py),
    )?;
    out.set_item(
        intern!(py, "state"),
        PyArray1::from_slice(py, &o.state.to_array()),
    )?;
    Ok(())
}

/// The arrays of a vector step whose info is ready-made (reward, the two flags, and in
/// the batched info each entry and each mask): views of regions of one numpy byte buffer,
/// made in one pass. No two views overlap, so writing into one changes no other (as with
/// the separate arrays `SyncVectorEnv` makes).
///
/// Layout, `n` envs: float64 rows `reward`, the reward terms (one row per term),
/// `tilt_deg`, `position_error_r`, `wingbeats`, then the `(n, 13)` states; the float32
/// `(n, obs_dim)` observations; then the byte rows `terminated`, `truncated`, `diverged`, `termination_reason` and `masks` rows of
/// all-True masks. `views` in that order ([`StepArrays::REWARD`] … then one per mask).
///
/// A set no one but the batch references any more (every view and the buffer held only
/// here, none changed in shape, dtype, strides, data or flags, none weakly referenced) is
/// filled again on a later step instead of being made anew: no one can see it change.
/// The batch keeps the sets of its last two steps ([`StepCache`]): a loop's variables hold
/// the previous step's arrays while the next step runs, so the set of the step before that
/// is the one a plain loop has let go.
struct StepArrays {
    base: Py<PyArray1<u8>>,
    views: Vec<Py<PyAny>>,
    /// Each view as made (what reuse checks).
    made: Vec<ViewMark>,
    n: usize,
    /// Observations per env.
    d: usize,
    masks: usize,
}

/// What a view of [`StepArrays`] was made with: data, dtype, rank, shape and strides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ViewMark {
    data: *mut std::os::raw::c_char,
    descr: *mut npyffi::PyArray_Descr,
    nd: std::os::raw::c_int,
    dims: [npyffi::npy_intp; 2],
    strides: [npyffi::npy_intp; 2],
}

impl ViewMark {
    /// The mark of the numpy array `ptr` (its rank at most 2).
    ///
    /// # Safety
    /// `ptr` must be a live numpy array of rank 1 or 2; the GIL must be held.
    unsafe fn of(ptr: *mut pyo3::ffi::PyObject) -> Self {
        // SAFETY: the caller's contract.
        let f = unsafe { &(*ptr.cast::<npyffi::PyArrayObject>()).fields };
        let nd = f.nd.clamp(0, 2) as usize;
        let (mut dims, mut strides) = ([0; 2], [0; 2]);
        // SAFETY: a numpy array has `nd` dimensions and strides.
        unsafe {
            dims[..nd].copy_from_slice(std::slice::from_raw_parts(f.dimensions, nd));
            strides[..nd].copy_from_slice(std::slice::from_raw_parts(f.strides, nd));
        }
        Self {
            data: f.data,
            descr: f.descr,
            nd: f.nd,
            dims,
            strides,
        }
    }
}

// SAFETY: the raw pointers are only compared (never dereferenced) and only with the GIL
// held; the Python objects are `Py` handles, which may move between threads.
unsafe impl Send for StepArrays {}

/// The dtype of a [`StepArrays`] view.
#[derive(Debug, Clone, Copy)]
enum Dtype {
    F64,
    F32,
    Bool,
    U8,
}

/// Where a [`StepArrays`] view lies: from byte `at`, `nd` dimensions of `dims`.
#[derive(Debug, Clone, Copy)]
struct Region {
    at: usize,
    dims: [usize; 2],
    nd: usize,
    dtype: Dtype,
}

impl Region {
    /// `n` elements from byte `at`.
    fn row(at: usize, n: usize, dtype: Dtype) -> Self {
        Self {
            at,
            dims: [n, 0],
            nd: 1,
            dtype,
        }
    }
}

/// Float64 rows of [`StepArrays`] before the states.
const F64_ROWS: usize = 1 + N_TERMS + 3;
/// Byte rows of [`StepArrays`] before the masks.
const BYTE_ROWS: usize = 4;

impl StepArrays {
    const REWARD: usize = 0;
    const TERMINATED: usize = 1;
    const TRUNCATED: usize = 2;
    /// The first reward term's view; the others follow, then the values.
    const TERMS: usize = 3;
    /// The first value entry's view ([`VALUE_KEYS`]: tilt, position error, wingbeats,
    /// diverged, termination reason, state).
    const TILT: usize = Self::TERMS + N_TERMS;
    const STATE: usize = Self::TILT + VALUE_KEYS.len() - 1;
    /// The observations `(n, obs_dim)` float32.
    const OBS: usize = Self::STATE + 1;
    /// The first mask's view.
    const MASKS: usize = Self::OBS + 1;

    /// A new buffer for `n` envs of `d` observations and `masks` mask rows and its views
    /// (values unset).
    fn new(py: Python<'_>, n: usize, d: usize, masks: usize) -> PyResult<Self> {
        let obs_at = n * (F64_ROWS + STATE_LEN) * 8;
        let bytes_at = obs_at + n * d * 4;
        let len = bytes_at + n * (BYTE_ROWS + masks);
        // SAFETY: the array is new; every byte is written by `fill` before Python sees it.
        let base = unsafe { PyArray1::<u8>::new(py, [len], false) };
        let f64_row = |row: usize| Region::row(row * n * 8, n, Dtype::F64);
        let byte_row = |row: usize, dtype| Region::row(bytes_at + row * n, n, dtype);
        let mut regions = vec![
            f64_row(0),
            byte_row(0, Dtype::Bool),
            byte_row(1, Dtype::Bool),
        ];
        regions.extend((0..N_TERMS).map(|j| f64_row(1 + j)));
        regions.extend([
            f64_row(1 + N_TERMS),
            f64_row(2 + N_TERMS),
            f64_row(3 + N_TERMS),
            byte_row(2, Dtype::Bool),
            byte_row(3, Dtype::U8),
            Region {
                at: F64_ROWS * n * 8,
                dims: [n, STATE_LEN],
                nd: 2,
                dtype: Dtype::F64,
            },
            Region {
                at: obs_at,
                dims: [n, d],
                nd: 2,
                dtype: Dtype::F32,
            },
        ]);
        regions.extend((0..masks).map(|k| byte_row(BYTE_ROWS + k, Dtype::Bool)));
        let mut views = Vec::with_capacity(regions.len());
        let mut made = Vec::with_capacity(regions.len());
        for r in regions {
            let descr = match r.dtype {
                Dtype::F64 => numpy::dtype::<f64>(py),
                Dtype::F32 => numpy::dtype::<f32>(py),
                Dtype::Bool => numpy::dtype::<bool>(py),
                Dtype::U8 => numpy::dtype::<u8>(py),
            };
            let view = view_of(&base, r.at, &r.dims[..r.nd], descr)?;
            // SAFETY: `view` is a numpy array of rank 1 or 2 (just made).
            made.push(unsafe { ViewMark::of(view.as_ptr()) });
            views.push(view.unbind());
        }
        Ok(Self {
            base: base.unbind(),
            views,
            made,
            n,
            d,
            masks,
        })
    }

    /// Writes `rec`'s values, the observations `obs` and all-True masks into the buffer.
    fn fill(&self, py: Python<'_>, rec: &[StepRecord], obs: &[f32]) -> PyResult<()> {
        let n = self.n;
        let base = self.base.bind(py);
        // SAFETY: no view is referenced outside this set (new, or checked by `reusable`)
        // and the GIL is held: nothing reads the buffer while it is written.
        let raw = unsafe { base.as_slice_mut() }?;
        let (f, rest) = raw.split_at_mut(n * (F64_ROWS + STATE_LEN) * 8);
        let (o, b) = rest.split_at_mut(n * self.d * 4);
        for (chunk, v) in o.chunks_exact_mut(4).zip(obs) {
            chunk.copy_from_slice(&v.to_ne_bytes());
        }
        let mut put = |row: usize, i: usize, v: f64| {
            let at = (row * n + i) * 8;
            f[at..at + 8].copy_from_slice(&v.to_ne_bytes());
        };
        for (i, r) in rec.iter().enumerate() {
            let o = &r.outcome;
            put(0, i, o.reward);
            for (j, t) in r.terms().into_iter().enumerate() {
                put(1 + j, i, t);
            }
            put(1 + N_TERMS, i, o.tilt_deg);
            put(2 + N_TERMS, i, o.position_error_r);
            put(3 + N_TERMS, i, o.wingbeats);
            for (k, v) in o.state.to_array().into_iter().enumerate() {
                put(F64_ROWS, i * STATE_LEN + k, v);
            }
            b[i] = u8::from(o.terminated);
            b[n + i] = u8::from(o.truncated);
            b[2 * n + i] = u8::from(o.diverged);
            b[3 * n + i] = o.reason.code();
        }
        b[BYTE_ROWS * n..].fill(1);
        Ok(())
    }

    /// No one but this set references the buffer or any view, and every view is as it was
    /// made (see the type's doc): filling it again is invisible.
    fn reusable(&self, _py: Python<'_>) -> bool {
        // SAFETY: live objects, the GIL held (`_py`).
        let refs = |p: *mut pyo3::ffi::PyObject| unsafe { pyo3::ffi::Py_REFCNT(p) };
        if refs(self.base.as_ptr()) != 1 + self.views.len() as isize {
            return false;
        }
        let base = self.base.as_ptr();
        self.views.iter().zip(&self.made).all(|(v, made)| {
            if refs(v.as_ptr()) != 1 {
                return false;
            }
            // SAFETY: every view is a numpy array of rank 1 or 2 made by `new` (its rank
            // cannot change in place); its fields are read with the GIL held.
            let f = unsafe { &(*v.as_ptr().cast::<npyffi::PyArrayObject>()).fields };
            let wanted = npyffi::NPY_ARRAY_WRITEABLE | npyffi::NPY_ARRAY_C_CONTIGUOUS;
            f.base == base
                && f.weakreflist.is_null()
                && f.flags & wanted == wanted
                && unsafe { ViewMark::of(v.as_ptr()) } == *made
        })
    }

    /// View `k`, a new reference.
    fn get<'py>(&self, py: Python<'py>, k: usize) -> Bound<'py, PyAny> {
        self.views[k].bind(py).clone()
    }
}

/// A writable C-contiguous view of `dims` elements of `descr` from byte `at` of `base`.
fn view_of<'py>(
    base: &Bound<'py, PyArray1<u8>>,
    at: usize,
    dims: &[usize],
    descr: Bound<'py, numpy::PyArrayDescr>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = base.py();
    let mut shape = [0 as npyffi::npy_intp; 2];
    for (s, &d) in shape.iter_mut().zip(dims) {
        *s = d as npyffi::npy_intp;
    }
    // SAFETY: the region lies inside the buffer and is aligned for the dtype (the callers'
    // layout: numpy aligns its allocations for float64, every float64 row precedes the
    // bytes); the view holds a reference to the buffer (its base), so the memory lives as
    // long as the view; a null result is numpy's error, fetched.
    unsafe {
        let ptr = npyffi::PY_ARRAY_API.PyArray_NewFromDescr(
            py,
            npyffi::get_type_object(py, npyffi::NpyTypes::PyArray_Type),
            descr.into_dtype_ptr(),
            dims.len() as std::os::raw::c_int,
            shape.as_mut_ptr(),
            std::ptr::null_mut(),
            base.data().cast::<u8>().add(at).cast(),
            npyffi::NPY_ARRAY_WRITEABLE,
            std::ptr::null_mut(),
        );
        if ptr.is_null() {
            return Err(PyErr::fetch(py));
        }
        let out = Bound::from_owned_ptr(py, ptr);
        let owner = base.clone().into_any().into_ptr();
        if npyffi::PY_ARRAY_API.PyArray_SetBaseObject(py, ptr.cast(), owner) < 0 {
            return Err(PyErr::fetch(py));
        }
        Ok(out)
    }
}

/// The [`StepArrays`] of a batch's last few ready-made vector steps, one of which a step
/// fills again when it can.
#[derive(Default)]
struct StepCache {
    sets: [Option<StepArrays>; STEP_SETS],
    /// The slot a new set takes next.
    next: usize,
}

/// Sets a [`StepCache`] keeps: a plain loop holds one step's arrays while the next step
/// runs, and a step's layout changes when envs stop contributing infos (an autoreset step,
/// the `"episode"` mode), so two per layout.
const STEP_SETS: usize = 4;

impl StepCache {
    /// The arrays of this step (`rec`'s values, the observations `obs`, `masks` mask
    /// rows): a kept set of this
    /// layout that no one else holds, filled again, else a new set.
    fn arrays<'a>(
        &'a mut self,
        py: Python<'_>,
        rec: &[StepRecord],
        obs: &[f32],
        masks: usize,
    ) -> PyResult<&'a StepArrays> {
        let (n, d) = (rec.len(), obs.len() / rec.len().max(1));
        let found = self.sets.iter().position(
            |s| matches!(s, Some(s) if s.n == n && s.d == d && s.masks == masks && s.reusable(py)),
        );
        let slot = match found {
            Some(slot) => slot,
            None => {
                let slot = self.next;
                self.next = (slot + 1) % STEP_SETS;
                self.sets[slot] = Some(StepArrays::new(py, n, d, masks)?);
                slot
            }
        };
        let set = self.sets[slot].as_ref().expect("set above");
        set.fill(py, rec, obs)?;
        Ok(set)
    }
}

/// The batched info `SyncVectorEnv` makes of the single envs' infos when every env
/// contributes one: each entry an array with one row per env and its mask `_key`, every
/// array of its own (views of `set`, see [`StepArrays`]). Made from a copy of the mode's
/// template (its keys in order), so no dict grows.
fn batched_info<'py>(
    py: Python<'py>,
    objs: &InfoObjects,
    mode: InfoMode,
    set: &StepArrays,
) -> PyResult<Bound<'py, PyDict>> {
    let (out, terms) = objs.batched_template(py, mode)?;
    let out = out.copy()?;
    let terms = terms.map(|t| t.copy()).transpose()?;
    lay_out_batched(py, objs, mode, &out, terms.as_ref(), &|k| set.get(py, k))?;
    Ok(out)
}

/// Sets every entry of the batched info in `mode` into `out` (and the reward terms into
/// `terms` in `"full"`), in `SyncVectorEnv`'s key order: `value(k)` the value of
/// [`StepArrays`] view `k`.
fn lay_out_batched<'py>(
    py: Python<'py>,
    objs: &InfoObjects,
    mode: InfoMode,
    out: &Bound<'py, PyDict>,
    terms: Option<&Bound<'py, PyDict>>,
    value: &dyn Fn(usize) -> Bound<'py, PyAny>,
) -> PyResult<()> {
    let (keys, masks) = if mode == InfoMode::Full {
        (&objs.names, &objs.name_masks)
    } else {
        (&objs.flat, &objs.flat_masks)
    };
    let mut mask = StepArrays::MASKS..;
    let mut next_mask = || value(mask.next().expect("unbounded"));
    let target = terms.unwrap_or(out);
    for (j, k) in keys.iter().enumerate() {
        target.set_item(k.bind(py), value(StepArrays::TERMS + j))?;
    }
    for k in masks {
        target.set_item(k.bind(py), next_mask())?;
    }
    if let Some(terms) = terms {
        out.set_item(intern!(py, "reward_terms"), terms)?;
        out.set_item(intern!(py, "_reward_terms"), next_mask())?;
    }
    // the value entries follow the reward terms in the views, in VALUE_KEYS order
    let values = objs.values.iter().zip(StepArrays::TILT..);
    for ((key, mask_key), k) in values {
        out.set_item(key.bind(py), value(k))?;
        out.set_item(mask_key.bind(py), next_mask())?;
    }
    debug_assert_eq!(mask.next(), Some(StepArrays::MASKS + mask_count(mode)));
    Ok(())
}

/// Masks of the batched info in `mode`: one per reward term and per value entry, and the
/// nested `_reward_terms` in `"full"`.
fn mask_count(mode: InfoMode) -> usize {
    N_TERMS + 6 + usize::from(mode == InfoMode::Full)
}

/// [`PyBatchEnv::step_infos`]: one step, its info ready-made where it can be.
fn step_ready<'py>(
    py: Python<'py>,
    batch: &mut BatchEnv,
    cache: &mut StepCache,
    actions: &Bound<'py, PyAny>,
    mode: InfoMode,
    single: bool,
) -> PyResult<ReadyStep<'py>> {
    let (n, d, autoreset) = (batch.len(), batch.obs_dim(), batch.autoreset());
    let (obs, fin, rec) = run_step(py, batch, actions)?;
    let objs = info_objects(py)?;
    let own = array2(py, &obs, [n, d])?.into_any();
    if single {
        let (r, o) = (&rec[0], &rec[0].outcome);
        return Ok((
            own,
            o.reward.into_pyobject(py)?.into_any(),
            PyBool::new(py, o.terminated).to_owned().into_any(),
            PyBool::new(py, o.truncated).to_owned().into_any(),
            Some(one_info(py, objs, mode, r)?),
            None,
            None,
        ));
    }
    let contributes = |r: &StepRecord| {
        let base = match autoreset {
            Autoreset::NextStep => !r.autoreset_step,
            Autoreset::SameStep => !r.reset,
            Autoreset::Disabled | Autoreset::Off => true,
        };
        let ended = match autoreset {
            Autoreset::SameStep => r.reset,
            _ => r.outcome.terminated || r.outcome.truncated,
        };
        base && (mode != InfoMode::Episode || ended)
    };
    let count = rec.iter().filter(|r| contributes(r)).count();
    let any_reset = autoreset == Autoreset::SameStep && rec.iter().any(|r| r.reset);
    // every env contributes: the info's arrays too are views of the step's buffer
    let full = !any_reset && count == n;
    let set = cache.arrays(py, &rec, &obs, if full { mask_count(mode) } else { 0 })?;
    let (info, raw) = if full {
        (Some(batched_info(py, objs, mode, set)?), None)
    } else if !any_reset && count == 0 {
        (Some(PyDict::new(py)), None)
    } else {
        (None, Some(raw_info(py, d, fin, &rec)?))
    };
    Ok((
        set.get(py, StepArrays::OBS),
        set.get(py, StepArrays::REWARD),
        set.get(py, StepArrays::TERMINATED),
        set.get(py, StepArrays::TRUNCATED),
        info,
        raw,
        Some(own),
    ))
}

/// What [`PyBatchEnv::step_list`] returns: observations, rewards (float32), dones, the
/// per-env infos and the envs reset within the step.
pub(super) type ListStep<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyList>,
    Bound<'py, PyArray1<bool>>,
);

/// [`PyBatchEnv::step_list`]: one step, its infos as a list of per-env dicts.
fn step_list<'py>(
    py: Python<'py>,
    batch: &mut BatchEnv,
    actions: &Bound<'py, PyAny>,
    mode: InfoMode,
) -> PyResult<ListStep<'py>> {
    let (n, d) = (batch.len(), batch.obs_dim());
    let (obs, fin, rec) = run_step(py, batch, actions)?;
    let objs = info_objects(py)?;
    let infos = PyList::empty(py);
    for (r, last) in rec.iter().zip(fin.chunks_exact(d)) {
        let o = &r.outcome;
        let info = one_info(py, objs, mode, r)?;
        info.set_item(
            intern!(py, "TimeLimit.truncated"),
            o.truncated && !o.terminated,
        )?;
        if r.reset {
            info.set_item(
                intern!(py, "terminal_observation"),
                PyArray1::from_slice(py, last),
            )?;
        }
        infos.append(info)?;
    }
    let reward: Vec<f32> = rec.iter().map(|r| r.outcome.reward as f32).collect();
    let dones: Vec<bool> = rec
        .iter()
        .map(|r| r.outcome.terminated || r.outcome.truncated)
        .collect();
    let reset: Vec<bool> = rec.iter().map(|r| r.reset).collect();
    Ok((
        array2(py, &obs, [n, d])?,
        PyArray1::from_slice(py, &reward),
        PyArray1::from_slice(py, &dones),
        infos,
        PyArray1::from_slice(py, &reset),
    ))
}

/// A new C-contiguous `shape` array holding `data`, in numpy's own memory (one Python
/// object: cheaper for the small arrays of a step than wrapping a `Vec`).
fn array2<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    data: &[T],
    shape: [usize; 2],
) -> PyResult<Bound<'py, PyArray2<T>>> {
    // SAFETY: the array is new (no other reference), C-contiguous, and every element is
    // written below before Python can see it.
    let out = unsafe { PyArray2::<T>::new(py, shape, false) };
    unsafe { out.as_slice_mut() }?.copy_from_slice(data);
    Ok(out)
}
