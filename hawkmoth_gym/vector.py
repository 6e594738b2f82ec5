"""Native vectorised ``HawkmothHover-v0``: one Rust call steps all N environments in parallel.

``gymnasium.make_vec("HawkmothHover-v0", num_envs=N)`` returns :class:`HawkmothVectorEnv`.
It supports Gymnasium's three autoreset modes (``autoreset_mode``, declared in
``metadata["autoreset_mode"]``) and equals ``gymnasium.vector.SyncVectorEnv`` over N single
``HawkmothHover-v0`` envs in the same mode step by step, bit for bit: observations, rewards,
terminations, truncations and infos, across autoresets
(https://gymnasium.farama.org/api/vector/autoreset/):

- ``NEXT_STEP`` (default): the step after an episode ends resets that env (its action is
  ignored) and returns its first observation, reward 0, no flags and no info for it;
- ``SAME_STEP``: the ending step resets at once; ``infos["final_obs"][i]`` and
  ``infos["final_info"]`` hold the final observation and info (the SB3 adapter's mode);
- ``DISABLED``: never reset automatically; ``reset(options={"reset_mask": mask})`` resets
  the masked envs, and stepping an ended env without that raises InvalidActionError naming
  it (``SyncVectorEnv`` raises an AssertionError) and changes nothing.

``max_episode_steps`` truncates every episode after that many control steps, as the
``TimeLimit`` wrapper ``gymnasium.make(..., max_episode_steps=...)`` adds to a single env.
"""

from __future__ import annotations

import functools
import json
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._core import BatchEnv
from .config import _config_error, build_config, check_seed
from .inputs import as_actions, parse_reset_options

if TYPE_CHECKING:
    from .render import Renderer


#: Environment variables that cap the thread count, first set wins (Ray sets
#: ``OMP_NUM_THREADS`` to a worker's CPUs, but not ``RAYON_NUM_THREADS``).
THREAD_ENV_VARS = ("RAYON_NUM_THREADS", "OMP_NUM_THREADS")

#: The core batch's name of each Gymnasium autoreset mode.
CORE_AUTORESET: dict[AutoresetMode, str] = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}

#: ``make_vec(..., vector_kwargs=...)`` keys the native vector env takes.
VECTOR_KWARGS = ("num_threads", "autoreset_mode")


def default_threads() -> int:
    """Threads for the rayon pool: ``RAYON_NUM_THREADS`` or else ``OMP_NUM_THREADS`` when
    set to a positive integer (what a Ray worker is given), else the CPUs this process may
    use."""
    for name in THREAD_ENV_VARS:
        raw = os.environ.get(name, "").strip()
        if raw.isdigit() and int(raw) > 0:
            return int(raw)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def check_num_envs(num_envs: Any, per_env: Sequence[Any] | None) -> None:
    """A :class:`~hawkmoth_gym.ConfigError` unless ``num_envs`` is a positive integer and
    ``per_env`` (if given) has one entry per environment."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise _config_error("num_envs", f"expected an integer >= 1, got {num_envs!r}")
    if per_env is None:
        return
    if isinstance(per_env, (str, bytes, dict)) or not isinstance(per_env, Sequence):
        raise _config_error("per_env", f"expected a list of {num_envs} dicts, got {per_env!r}")
    if len(per_env) != num_envs:
        raise _config_error(
            "per_env", f"expected one dict per environment ({num_envs}), got {len(per_env)}"
        )
    for i, entry in enumerate(per_env):
        if not isinstance(entry, dict):
            raise _config_error(f"per_env[{i}]", f"expected a dict, got {entry!r}")


def as_autoreset_mode(value: AutoresetMode | str) -> AutoresetMode:
    """An ``AutoresetMode`` from itself or its value (``"NextStep"``, ``"SameStep"``,
    ``"Disabled"``), as ``SyncVectorEnv`` takes it."""
    if isinstance(value, AutoresetMode):
        return value
    try:
        return AutoresetMode(value)
    except ValueError:
        names = ", ".join(repr(m.value) for m in AutoresetMode)
        raise ValueError(
            f"autoreset_mode must be an AutoresetMode or one of {names}, got {value!r}"
        ) from None


def _batched_info(info: dict[str, Any], rows: np.ndarray, names: Sequence[str]) -> dict:
    """What ``SyncVectorEnv`` makes of the single env's step infos of the envs in ``rows``
    (its ``_add_info``): every key with a mask ``_key``, zeros elsewhere; ``{}`` if none."""
    if not rows.any():
        return {}
    every = bool(rows.all())

    def pick(values: np.ndarray) -> np.ndarray:
        return values if every else np.where(rows, values, np.zeros_like(values))

    terms: dict[str, Any] = {}
    for j, name in enumerate(names):
        terms[name] = pick(info["reward_terms"][:, j])
        terms["_" + name] = rows.copy()
    out: dict[str, Any] = {"reward_terms": terms, "_reward_terms": rows.copy()}
    for key in ("tilt_deg", "position_error_r", "wingbeats", "diverged"):
        out[key] = pick(info[key])
        out["_" + key] = rows.copy()
    return out


def _uses_native_vector_env(env_id: Any, vectorization_mode: Any) -> bool:
    """``make_vec(env_id, vectorization_mode=...)`` would build :class:`HawkmothVectorEnv`."""
    from gymnasium.envs import registration

    try:
        spec = env_id if isinstance(env_id, registration.EnvSpec) else registration.spec(env_id)
    except gym.error.Error:
        return False
    entry: Any = spec.vector_entry_point
    if isinstance(entry, str) and entry.startswith("hawkmoth_gym."):
        entry = registration.load_env_creator(entry)
    native = isinstance(entry, type) and issubclass(entry, HawkmothVectorEnv)
    mode = getattr(vectorization_mode, "value", vectorization_mode)
    return native and mode in (None, "vector_entry_point")


def install_make_vec_vector_kwargs() -> None:
    """Lets ``gymnasium.make_vec`` pass ``vector_kwargs`` (:data:`VECTOR_KWARGS`) to this env.

    Gymnasium refuses ``vector_kwargs`` for every env with its own vector entry point
    ("Custom vector environment can be passed arguments only through kwargs"), so
    ``make_vec("HawkmothHover-v0", vector_kwargs={"num_threads": 1})``, written as for
    ``SyncVectorEnv``, would fail. This wraps ``gymnasium.make_vec`` once: for a spec whose
    vector entry point is :class:`HawkmothVectorEnv` (and the default or
    ``"vector_entry_point"`` mode) the ``vector_kwargs`` become keywords of the env; any
    other call goes to Gymnasium's function unchanged. The keywords themselves
    (``make_vec(..., num_threads=1)``) work without it.
    """
    from gymnasium.envs import registration

    original = gym.make_vec
    if getattr(original, "_hawkmoth_vector_kwargs", False):
        return

    @functools.wraps(original)
    def make_vec(
        id: Any,
        num_envs: int = 1,
        vectorization_mode: Any = None,
        vector_kwargs: dict[str, Any] | None = None,
        wrappers: Any = None,
        **kwargs: Any,
    ) -> VectorEnv:
        if vector_kwargs and _uses_native_vector_env(id, vectorization_mode):
            unknown = sorted(set(vector_kwargs) - set(VECTOR_KWARGS))
            if unknown:
                raise gym.error.Error(
                    f"vector_kwargs {unknown} do not apply to HawkmothVectorEnv; it takes "
                    f"{list(VECTOR_KWARGS)} (or pass them as keywords)"
                )
            clash = sorted(set(vector_kwargs) & set(kwargs))
            if clash:
                raise gym.error.Error(f"{clash} given both as keywords and in vector_kwargs")
            kwargs = {**kwargs, **vector_kwargs}
            vector_kwargs = None
        return original(id, num_envs, vectorization_mode, vector_kwargs, wrappers, **kwargs)

    make_vec._hawkmoth_vector_kwargs = True  # type: ignore[attr-defined]
    gym.make_vec = make_vec
    registration.make_vec = make_vec


class HawkmothVectorEnv(VectorEnv):
    """N hover environments in one batch (see :class:`hawkmoth_gym.env.HawkmothHoverEnv`).

    ``config`` / keyword overrides apply to every environment; ``per_env`` optionally gives
    a list of N override dicts (e.g. different gust levels). ``num_threads`` sizes the pool
    (default: the CPUs available); results do not depend on it. ``autoreset_mode``: an
    ``AutoresetMode`` or its value (default ``NEXT_STEP``, as Gymnasium's vector envs).
    ``max_episode_steps``: truncate each episode after this many control steps
    (``TimeLimit``; default: only ``max_wingbeats``).
    """

    # an instance attribute of gymnasium's base class, hence no ClassVar
    metadata: dict[str, Any] = {  # noqa: RUF012
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array", "rgb_array_list"],
    }
    # set here too: close() (also from __del__) must work on an env whose __init__ raised
    _renderer: Any = None

    def __init__(
        self,
        num_envs: int = 1,
        config: dict | None = None,
        per_env: Sequence[dict[str, Any]] | None = None,
        num_threads: int | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        render_substeps: int | None = None,
        render_slow_motion: float | None = None,
        **overrides: Any,
    ) -> None:
        self._renderer: Renderer | None = None
        check_num_envs(num_envs, per_env)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool) or int(max_episode_steps) != max_episode_steps
        ):
            raise ValueError(f"max_episode_steps must be an int, got {max_episode_steps!r}")
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        mode = as_autoreset_mode(autoreset_mode)
        configs = [
            build_config(config, **{**overrides, **(per_env[i] if per_env else {})})
            for i in range(num_envs)
        ]
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.config = json.loads(configs[0])
        self._configs = configs
        self._threads = int(num_threads) if num_threads else default_threads()
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self._core = self._new_core()
        dim_obs, dim_act = self._core.obs_dim, self._core.action_dim
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (dim_obs,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (dim_act,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.reward_term_names = BatchEnv.reward_term_names()
        self.obs_names = self._core.obs_names()
        self.action_names = self._core.action_names()
        self._seeded = np.zeros(num_envs, dtype=bool)
        self._obs = np.zeros((num_envs, dim_obs), dtype=np.float32)
        self._set_up_rendering(render_substeps, render_slow_motion)

    def _set_up_rendering(self, substeps: int | None, slow_motion: float | None) -> None:
        """Render timing (see :mod:`hawkmoth_gym.render`) and, in list mode, the core's
        recording of the sub-step poses."""
        from .render import render_timing

        k, slow, fps = render_timing(
            self.render_mode,
            self._core.control_period_s,
            self._core.timing()[0],
            substeps,
            slow_motion,
        )
        self.render_substeps, self.render_slow_motion = k, slow
        self.metadata.update(render_fps=fps, render_slow_motion=slow)
        self._pending: list[list[dict]] = [[] for _ in range(self.num_envs)]
        self._trails: list[list[np.ndarray]] = [[] for _ in range(self.num_envs)]
        if self.render_mode == "rgb_array_list":
            self._core.set_render_substeps(k)

    @property
    def num_threads(self) -> int:
        """Threads of the pool that steps the batch."""
        return self._threads

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        """Resets every env, or with ``options={"reset_mask": mask}`` (bool array of shape
        ``(num_envs,)``, at least one True) only the masked ones: the others keep their
        state and their last observation. ``seed``: None (a random seed for envs never
        seeded, else each stream continues), an int (env i gets ``seed + i``) or a list
        of ints / None, one per env. The other ``options`` are the single env's (see
        :mod:`hawkmoth_gym.inputs`), each value either for all envs or a sequence with one
        per env; they apply to the envs reset now."""
        options = dict(options) if options else {}
        mask = self._reset_mask(options.pop("reset_mask", None))
        reset_options = parse_reset_options(options or None, self.num_envs)
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer, str, bytes)) or not hasattr(seed, "__iter__"):
            seeds = [check_seed(seed) + i for i in range(n)]
        else:
            seeds = [None if s is None else check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
            if len(seeds) != n:
                raise ValueError(f"expected {n} seeds, got {len(seeds)}")
        fresh = mask & ~self._seeded  # never seeded: a random seed, as a single env's
        if fresh.any():
            rng = np.random.default_rng()
            for i in np.flatnonzero(fresh):
                if seeds[i] is None:
                    seeds[i] = int(rng.integers(0, 2**63 - 1))
        obs = self._core.reset_masked(mask.tolist(), seeds)  # in parallel on the pool
        for i in np.flatnonzero(mask):
            if not reset_options[i].empty:
                obs[i] = reset_options[i].apply(self._core, int(i), obs[i])
        self._obs[mask] = obs[mask]
        self._seeded |= mask
        if self.render_mode == "rgb_array_list":
            for i in np.flatnonzero(mask):
                self._pending[i] = [{**self._core.pose_sample(int(i)), "episode_start": True}]
        return self._obs.copy(), {}

    def _reset_mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=bool)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
            raise TypeError("options['reset_mask'] must be a numpy bool array")
        if mask.shape != (self.num_envs,):
            raise ValueError(
                f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}"
            )
        if not mask.any():
            raise ValueError("options['reset_mask'] must have at least one True value")
        return mask

    def step(self, actions):
        actions = as_actions(actions, (self.num_envs, self._core.action_dim), "actions")
        obs, reward, terminated, truncated, info = self._core.step(actions)
        self._obs = obs
        if self.render_mode == "rgb_array_list":
            self._collect_frames(info)
        return obs.copy(), reward, terminated, truncated, self._infos(info)

    def _collect_frames(self, info: dict) -> None:
        reset = info["reset"] | info["autoreset_step"]
        for i in range(self.num_envs):
            self._pending[i].extend(self._core.frames(i))
            if reset[i]:  # a new episode: its first frame
                self._pending[i].append({**self._core.pose_sample(i), "episode_start": True})

    def _infos(self, info: dict) -> dict[str, Any]:
        """The infos ``SyncVectorEnv`` would return in this mode (see the module doc)."""
        names = self.reward_term_names
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP:
            return _batched_info(info, ~info["autoreset_step"], names)
        if mode == AutoresetMode.DISABLED:
            return _batched_info(info, np.ones(self.num_envs, dtype=bool), names)
        done = info["reset"]
        out = _batched_info(info, ~done, names)
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = info["final_obs"][i]
            out["final_obs"] = final_obs
            out["_final_obs"] = done.copy()
            out["final_info"] = _batched_info(info, done, names)
            out["_final_info"] = done.copy()
        return out

    def set_study_disturbance(self, index: int, name: str, start_wingbeat: float = 0.0) -> None:
        """Replaces env ``index``'s disturbances with one of the study's six pulses."""
        self._core.set_study_disturbance(index, name, start_wingbeat)

    def pose(self, index: int = 0) -> dict[str, Any]:
        return self._core.pose(index)

    def render(self) -> tuple | None:
        """One entry per env, as Gymnasium's vector envs: with ``render_mode="rgb_array"``
        a tuple of frames (H × W × 3 uint8) at the current instant; with
        ``"rgb_array_list"`` a tuple of lists of the frames since the last ``render()`` or
        reset, ``render_substeps`` per control step (see :mod:`hawkmoth_gym.render`)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self._renderer is None:
            from .render import Renderer

            self._renderer = Renderer()
        if self.render_mode == "rgb_array":
            return tuple(self._renderer.draw(self.pose(i), []) for i in range(self.num_envs))
        out = []
        for i in range(self.num_envs):
            base = self.pose(i)  # the geometry
            poses = [{**base, **sample} for sample in self._pending[i]]
            out.append(self._renderer.draw_all(poses, self._trails[i]))
            self._pending[i] = []
        return tuple(out)

    def _new_core(self) -> BatchEnv:
        return BatchEnv(
            self._configs,
            list(range(self.num_envs)),
            threads=self._threads,
            autoreset=CORE_AUTORESET[self.autoreset_mode],
            max_episode_steps=self.max_episode_steps,
        )

    def __getstate__(self) -> dict[str, Any]:
        # rebuilt on unpickling from the configurations plus a snapshot of each env's
        # dynamic state: it continues bit for bit, with no replay of the actions
        state = {k: v for k, v in self.__dict__.items() if k not in ("_core", "_renderer")}
        state["_snapshots"] = [self._core.snapshot(i) for i in range(self.num_envs)]
        state["_ended"] = self._core.ended
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        snapshots, ended = state.pop("_snapshots"), state.pop("_ended")
        self.__dict__.update(state)
        self._renderer = None
        self._core = self._new_core()
        self._core.restore_all(snapshots, ended)  # validated whole, all or nothing
        if self.render_mode == "rgb_array_list":
            self._core.set_render_substeps(self.render_substeps)

    def __deepcopy__(self, memo: dict) -> HawkmothVectorEnv:
        import copy

        new = self.__class__.__new__(self.__class__)
        for key, value in self.__dict__.items():
            new.__dict__[key] = None if key == "_renderer" else copy.deepcopy(value, memo)
        return new

    def close_extras(self, **kwargs):
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
            self._renderer = None
        # absent when the constructor raised: gymnasium < 1.2 still closes the object from
        # __del__, and an AttributeError there was printed as "Exception ignored"
        core = getattr(self, "_core", None)
        if core is not None:
            core.close()
