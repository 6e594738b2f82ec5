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

import dataclasses
import functools
import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs import registration
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .adapter import AdapterOwner, CoreAdapter, build_configs, resolve_seeds
from .adapter import check_num_envs as _check_num_envs
from .env import HawkmothHoverEnv, check_render_mode
from .errors import VectorKwargsError, config_error, config_type_error
from .inputs import as_actions, parse_reset_options
from .render import Renderer, render_timing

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
    """A :class:`~hawkmoth_gym.ConfigError` unless ``num_envs`` is an integer in
    ``[1, MAX_NUM_ENVS]`` and ``per_env`` (if given) has one dict per environment
    (:func:`hawkmoth_gym.adapter.check_num_envs`)."""
    _check_num_envs(num_envs, per_env)


def as_autoreset_mode(value: AutoresetMode | str) -> AutoresetMode:
    """An ``AutoresetMode`` from itself or its value (``"NextStep"``, ``"SameStep"``,
    ``"Disabled"``), as ``SyncVectorEnv`` takes it."""
    if isinstance(value, AutoresetMode):
        return value
    try:
        return AutoresetMode(value)
    except ValueError:
        names = ", ".join(repr(m.value) for m in AutoresetMode)
        raise config_error(
            "autoreset_mode", f"must be an AutoresetMode or one of {names}, got {value!r}"
        ) from None


def _uses_native_vector_env(env_id: Any, vectorization_mode: Any) -> bool:
    """``make_vec(env_id, vectorization_mode=...)`` would build :class:`HawkmothVectorEnv`."""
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
                raise VectorKwargsError(
                    "vector_kwargs",
                    f"{unknown} do not apply to HawkmothVectorEnv; it takes "
                    f"{list(VECTOR_KWARGS)} (or pass them as keywords)",
                )
            clash = sorted(set(vector_kwargs) & set(kwargs))
            if clash:
                raise VectorKwargsError(
                    "vector_kwargs", f"{clash} given both as keywords and in vector_kwargs"
                )
            kwargs = {**kwargs, **vector_kwargs}
            vector_kwargs = None
        return original(id, num_envs, vectorization_mode, vector_kwargs, wrappers, **kwargs)

    make_vec._hawkmoth_vector_kwargs = True  # type: ignore[attr-defined]
    gym.make_vec = make_vec
    registration.make_vec = make_vec


class SubEnv:
    """Environment ``index`` of a batch, as ``call``, ``get_attr`` and ``set_attr`` (and
    SB3's ``env_method``) see it: the role of a single env inside ``SyncVectorEnv``. It
    has the single env's attributes (``config``, ``spec``, ``render_mode``, ``metadata``,
    the spaces, the names) and methods (``pose()``, ``render()``, ``reset()``,
    ``set_study_disturbance()``); ``set_attr`` sets attributes on it."""

    def __init__(self, owner: Any, index: int) -> None:
        self._owner = owner
        self.index = index

    @property
    def config(self) -> dict[str, Any]:
        """This env's normalised ``EnvConfig``."""
        return self._owner._adapter.env_config(self.index)

    @property
    def spec(self) -> Any:
        """The registered spec with this env's configuration: ``gym.make(spec)`` builds it."""
        config = self.config
        env_id = (
            "HawkmothFlowerTrack-v0"
            if "flower" in config
            else "HawkmothCruise-v0"
            if "cruise" in config
            else "HawkmothHover-v0"
        )
        return dataclasses.replace(gym.spec(env_id), kwargs={"config": config})

    @property
    def render_mode(self) -> str | None:
        return self._owner.render_mode

    @property
    def metadata(self) -> dict[str, Any]:
        """The single env's metadata (render modes, frame rate)."""
        return self._owner.env_metadata

    @property
    def observation_space(self) -> gym.spaces.Box:
        return self._owner.single_observation_space

    @property
    def action_space(self) -> gym.spaces.Box:
        return self._owner.single_action_space

    @property
    def obs_names(self) -> list[str]:
        return self._owner._adapter.obs_names

    @property
    def action_names(self) -> list[str]:
        return self._owner._adapter.action_names

    @property
    def reward_term_names(self) -> list[str]:
        return self._owner._adapter.reward_term_names

    @property
    def info_mode(self) -> str:
        return self._owner._adapter.info.mode

    @property
    def unwrapped(self) -> SubEnv:
        return self

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def set_wrapper_attr(self, name: str, value: Any, *, force: bool = True) -> bool:
        setattr(self, name, value)
        return True

    def has_wrapper_attr(self, name: str) -> bool:
        return hasattr(self, name)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Resets this env alone (the others go on); ``(obs, info)``."""
        return self._owner._reset_one(self.index, seed, options), {}

    def pose(self) -> dict[str, Any]:
        """Body state, wing angles and geometry (for rendering and analysis)."""
        return self._owner._adapter.core.pose(self.index)

    def render(self) -> Any:
        """What the single env's ``render()`` returns for this env."""
        return self._owner._render_one(self.index)

    def set_study_disturbance(self, name: str, start_wingbeat: float = 0.0) -> None:
        """Replaces this env's disturbances with one of the study's six pulses."""
        self._owner._adapter.core.set_study_disturbance(self.index, name, start_wingbeat)

    def close(self) -> None:
        pass


def check_max_episode_steps(value: Any) -> int | None:
    """``max_episode_steps`` as an int >= 1 or None, else a ConfigError naming it."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise config_type_error("max_episode_steps", f"must be an int, got {value!r}")
    if value < 1:
        raise config_error("max_episode_steps", f"must be >= 1, got {value}")
    return int(value)


def env_metadata(render_mode: str | None, adapter: CoreAdapter, substeps: Any, slow: Any):
    """``(render_substeps, slow_motion, the single env's metadata)`` for ``render_mode``."""
    core = adapter.core
    k, slow_motion, fps = render_timing(
        render_mode, core.control_period_s, core.timing()[0], substeps, slow
    )
    meta = {**HawkmothHoverEnv.metadata, "render_fps": fps, "render_slow_motion": slow_motion}
    return k, slow_motion, meta


class HawkmothVectorEnv(AdapterOwner, VectorEnv):
    """N hover environments in one batch (see :class:`hawkmoth_gym.env.HawkmothHoverEnv`).

    ``config`` / keyword overrides apply to every environment; ``per_env`` optionally gives
    a list of N override dicts (e.g. different gust levels). ``num_threads`` sizes the pool
    (default: the CPUs available); results do not depend on it. ``autoreset_mode``: an
    ``AutoresetMode`` or its value (default ``NEXT_STEP``, as Gymnasium's vector envs).
    ``max_episode_steps``: truncate each episode after this many control steps
    (``TimeLimit``; default: only ``max_wingbeats``). ``info``: ``"full"`` (default),
    ``"flat"`` or ``"episode"`` (:mod:`hawkmoth_gym.adapter`), batched as ``SyncVectorEnv``
    batches the single env's infos of that mode.

    ``call``, ``get_attr`` and ``set_attr`` work as ``SyncVectorEnv``'s, on per-env views
    (:class:`SubEnv`) that have the single env's attributes and methods.
    """

    # an instance attribute of gymnasium's base class, hence no ClassVar
    metadata: dict[str, Any] = {  # noqa: RUF012
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array", "rgb_array_list"],
    }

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
        info: str = "full",
        **overrides: Any,
    ) -> None:
        self._renderer: Renderer | None = None
        owner = f"{type(self).__name__}.__init__()"
        check_render_mode(render_mode, self.metadata["render_modes"])
        max_steps = check_max_episode_steps(max_episode_steps)
        mode = as_autoreset_mode(autoreset_mode)
        configs = build_configs(owner, num_envs, config, overrides, per_env)
        keywords = [*overrides, *(k for entry in per_env or () for k in entry)]
        threads = int(num_threads) if num_threads else default_threads()
        self._adapter = CoreAdapter(
            configs,
            owner=owner,
            keywords=keywords,
            threads=threads,
            autoreset=CORE_AUTORESET[mode],
            max_episode_steps=max_steps,
            info=info,
        )
        adapter = self._adapter
        self.num_envs = adapter.num_envs
        self.render_mode = render_mode
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.max_episode_steps = max_steps
        dim_obs, dim_act = adapter.obs_dim, adapter.action_dim
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (dim_obs,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (dim_act,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.reward_term_names = adapter.reward_term_names
        self.obs_names = adapter.obs_names
        self.action_names = adapter.action_names
        self._action_shape = (self.num_envs, dim_act)
        self._all = np.ones(self.num_envs, dtype=bool)
        self._views = [SubEnv(self, i) for i in range(self.num_envs)]
        self._set_up_rendering(render_substeps, render_slow_motion)

    def _set_up_rendering(self, substeps: int | None, slow_motion: float | None) -> None:
        """Render timing (see :mod:`hawkmoth_gym.render`) and, in list mode, the core's
        recording of the sub-step poses."""
        k, slow, meta = env_metadata(self.render_mode, self._adapter, substeps, slow_motion)
        self.render_substeps, self.render_slow_motion = k, slow
        self.env_metadata = meta
        self.metadata.update(render_fps=meta["render_fps"], render_slow_motion=slow)
        self._pending: list[list[dict]] = [[] for _ in range(self.num_envs)]
        if self.render_mode == "rgb_array_list":
            self._adapter.set_render_substeps(k)

    @property
    def num_threads(self) -> int:
        """Threads of the pool that steps the batch."""
        return self._adapter.threads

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
        per env; they apply to the envs reset now. A reset the core refuses (a bad
        ``initial_perturbation``) changes nothing."""
        options = dict(options) if options else {}
        mask = self._reset_mask(options.pop("reset_mask", None))
        reset_options = parse_reset_options(options or None, self.num_envs)
        seeds = resolve_seeds(seed, self.num_envs)
        rng = np.random.default_rng()
        seeds = self._adapter.fill_unseeded(seeds, mask, lambda: int(rng.integers(0, 2**63 - 1)))
        obs = self._adapter.reset(mask, seeds, reset_options)
        if self.render_mode == "rgb_array_list":
            for i in np.flatnonzero(mask):
                self._pending[i] = [{**self._core.pose_sample(int(i)), "episode_start": True}]
        return obs.copy(), {}

    def _reset_one(self, index: int, seed: Any, options: dict | None) -> np.ndarray:
        """Resets env ``index`` alone (its :class:`SubEnv`'s ``reset``)."""
        obs = self._adapter.reset_one(index, seed, options)
        if self.render_mode == "rgb_array_list":
            self._pending[index] = [{**self._core.pose_sample(index), "episode_start": True}]
        return obs

    def _reset_mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return self._all
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
            raise config_type_error("options.reset_mask", "must be a numpy bool array")
        if mask.shape != (self.num_envs,):
            raise config_error(
                "options.reset_mask", f"must have shape ({self.num_envs},), got {mask.shape}"
            )
        if not mask.any():
            raise config_error("options.reset_mask", "must have at least one True value")
        return mask

    def step(self, actions):
        actions = as_actions(actions, self._action_shape, "actions")
        if self.render_mode == "rgb_array_list":
            obs, reward, terminated, truncated, raw = self._adapter.step(actions)
            self._collect_frames(raw)
            info = self._infos(raw, terminated, truncated)
            return obs.copy(), reward, terminated, truncated, info
        # the core makes the infos of the common step (every env contributes, none reset
        # within it); the rest is assembled here from its arrays. `obs` is the caller's
        # (the adapter keeps its own copy)
        obs, reward, terminated, truncated, info, raw = self._adapter.step_infos(actions)
        if info is None:
            info = self._infos(raw, terminated, truncated)
        return obs, reward, terminated, truncated, info

    def _collect_frames(self, raw: dict) -> None:
        reset = raw["reset"] | raw["autoreset_step"]
        core = self._core
        for i in range(self.num_envs):
            self._pending[i].extend(core.frames(i))
            if reset[i]:  # a new episode: its first frame
                self._pending[i].append({**core.pose_sample(i), "episode_start": True})

    def _infos(self, raw: dict, terminated: np.ndarray, truncated: np.ndarray) -> dict:
        """The infos ``SyncVectorEnv`` would return in this mode (see the module doc)."""
        convert = self._adapter.info
        mode = self.autoreset_mode
        # which envs' episodes ended: only the "episode" info mode reads it
        ended = terminated | truncated if convert.mode == "episode" else terminated
        if mode == AutoresetMode.NEXT_STEP:
            return convert.batched(raw, ~raw["autoreset_step"], ended)
        if mode == AutoresetMode.DISABLED:
            return convert.batched(raw, np.ones(self.num_envs, dtype=bool), ended)
        done = raw["reset"]
        out = convert.batched(raw, ~done, done)
        if np.count_nonzero(done):
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = raw["final_obs"][i]
            out["final_obs"] = final_obs
            out["_final_obs"] = done.copy()
            out["final_info"] = convert.batched(raw, done, done)
            out["_final_info"] = done.copy()
        return out

    # --- per-env attributes and methods (SyncVectorEnv's semantics) -------------------

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Calls method ``name`` of every env (its :class:`SubEnv`) with the arguments, or
        gets the attribute ``name`` when it is not callable; a tuple, one per env."""
        results = []
        for env in self._views:
            value = env.get_wrapper_attr(name)
            results.append(value(*args, **kwargs) if callable(value) else value)
        return tuple(results)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of every env (:meth:`call` of it)."""
        return self.call(name)

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        """Sets attribute ``name`` of every env: ``values`` a list/tuple with one value per
        env, or one value for all."""
        if not isinstance(values, (list, tuple)):
            values = [values for _ in range(self.num_envs)]
        if len(values) != self.num_envs:
            raise config_error(
                "values",
                f"expected one value per environment ({self.num_envs}), got {len(values)}",
            )
        for env, value in zip(self._views, values, strict=True):
            env.set_wrapper_attr(name, value)

    def set_study_disturbance(self, index: int, name: str, start_wingbeat: float = 0.0) -> None:
        """Replaces env ``index``'s disturbances with one of the study's six pulses."""
        self._core.set_study_disturbance(index, name, start_wingbeat)

    def pose(self, index: int = 0) -> dict[str, Any]:
        return self._core.pose(index)

    def _renderer_now(self) -> Renderer:
        if self._renderer is None:
            self._renderer = Renderer()
        return self._renderer

    def _render_one(self, i: int) -> Any:
        """Env ``i``'s frame (``rgb_array``) or frames since the last render
        (``rgb_array_list``); None without a render mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        renderer = self._renderer_now()
        if self.render_mode == "rgb_array":
            return renderer.draw(self.pose(i), [])
        base = self.pose(i)  # the geometry
        poses = [{**base, **sample} for sample in self._pending[i]]
        self._pending[i] = []
        return renderer.draw_all(poses, [])

    def render(self) -> tuple | None:
        """One entry per env, as Gymnasium's vector envs: with ``render_mode="rgb_array"``
        a tuple of frames (H × W × 3 uint8) at the current instant; with
        ``"rgb_array_list"`` a tuple of lists of the frames since the last ``render()`` or
        reset, ``render_substeps`` per control step (see :mod:`hawkmoth_gym.render`)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        return tuple(self._render_one(i) for i in range(self.num_envs))

    # pickling: by the core's snapshot (AdapterOwner)

    def close_extras(self, **kwargs):
        # safe when the constructor raised: gymnasium < 1.2 still closes the object from
        # __del__, and an AttributeError there was printed as "Exception ignored"
        self._close_adapter()
