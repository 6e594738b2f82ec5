"""A stable-baselines3 ``VecEnv`` over the same Rust batch as the Gymnasium vector env.

It behaves as SB3's own ``DummyVecEnv`` over ``num_envs`` :class:`HawkmothHoverEnv`\\ s
(tests/test_sb3.py compares the two step by step):

- same-step autoreset, with ``terminal_observation`` and ``TimeLimit.truncated`` in each
  info (so PPO bootstraps truncated episodes), the single env's info keys beside them;
- ``seed=None`` (the default) draws random seeds, ``seed=s`` seeds env ``i`` with ``s + i``
  at the next reset, as ``VecEnv.seed``; ``set_options`` takes the single env's reset
  options (:mod:`hawkmoth_gym.inputs`) for the next ``reset()``;
- ``get_attr`` / ``set_attr`` / ``env_method`` act on env ``i``'s own view
  (:class:`SubEnv`: ``config``, ``spec``, ``render_mode``, the spaces, ``pose()``,
  ``render()``, ``reset()``, ``set_study_disturbance()``), honouring ``indices``;
- ``render_mode="rgb_array"``: ``get_images()`` draws one frame per env, so
  ``VecVideoRecorder`` and ``VecEnv.render()`` work.

Works with ``VecNormalize``, ``VecMonitor``, ``VecFrameStack`` and ``VecVideoRecorder``.
stable-baselines3 is only needed for this module (``pip install hawkmoth-gym[train]``).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from . import ENV_ID, FLOWER_ENV_ID
from ._core import BatchEnv
from .config import _config_error, build_config
from .env import HawkmothHoverEnv
from .inputs import EnvResetOptions, as_actions, parse_reset_options
from .vector import check_num_envs, default_threads

_RENDER_MODES = (None, "rgb_array")


class SubEnv:
    """Environment ``index`` of a :class:`HawkmothSB3VecEnv`, as ``get_attr``,
    ``set_attr`` and ``env_method`` see it (the role of ``DummyVecEnv``'s envs)."""

    def __init__(self, vec: HawkmothSB3VecEnv, index: int, config_json: str) -> None:
        self._vec = vec
        self.index = index
        #: the single env's metadata (its render modes and frame rate)
        self.metadata = vec.env_metadata
        #: this env's configuration (the normalised ``EnvConfig``)
        self.config: dict[str, Any] = json.loads(config_json)
        #: the registered spec with this env's configuration: ``gym.make(spec)`` builds it
        env_id = FLOWER_ENV_ID if "flower" in self.config else ENV_ID
        self.spec = dataclasses.replace(gym.spec(env_id), kwargs={"config": self.config})
        self.render_mode = vec.render_mode
        self.observation_space = vec.observation_space
        self.action_space = vec.action_space
        self.obs_names = vec.obs_names
        self.action_names = vec.action_names
        self.reward_term_names = vec.reward_term_names

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Resets this env alone (the others go on); ``(obs, info)``."""
        opts = parse_reset_options(options)[0]
        obs = self._vec._core.reset_one(self.index, None if seed is None else int(seed))
        obs = opts.apply(self._vec._core, self.index, obs)
        self._vec._trails[self.index] = []
        return obs, {}

    def pose(self) -> dict[str, Any]:
        """Body state, wing angles and geometry (for rendering and analysis)."""
        return self._vec._core.pose(self.index)

    def render(self) -> np.ndarray | None:
        """A frame (``render_mode="rgb_array"``), else None."""
        return self._vec._frame(self.index)

    def set_study_disturbance(self, name: str, start_wingbeat: float = 0.0) -> None:
        """Replaces this env's disturbances with one of the study's six pulses."""
        self._vec._core.set_study_disturbance(self.index, name, start_wingbeat)

    def close(self) -> None:
        pass


class HawkmothSB3VecEnv(VecEnv):
    """``num_envs`` hover environments for stable-baselines3 (see ``HawkmothHoverEnv``).

    ``config`` / keyword overrides apply to every env, ``per_env`` (one dict per env) on top;
    ``seed``: the first reset seeds env ``i`` with ``seed + i`` (None: random);
    ``num_threads``: the rayon pool (default: the CPUs available; results do not depend on
    it); ``render_mode``: None or ``"rgb_array"``.
    """

    def __init__(
        self,
        num_envs: int,
        config: dict | None = None,
        seed: int | None = None,
        num_threads: int | None = None,
        per_env: Sequence[dict[str, Any]] | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        check_num_envs(num_envs, per_env)
        if render_mode not in _RENDER_MODES:
            raise _config_error("render_mode", f"expected None or 'rgb_array', got {render_mode!r}")
        configs = [
            build_config(config, **{**overrides, **(per_env[i] if per_env else {})})
            for i in range(num_envs)
        ]
        if seed is None:
            first = np.random.default_rng().integers(0, 2**63 - 1, num_envs)
            seeds = [int(s) for s in first]
        else:
            seeds = [int(seed) + i for i in range(num_envs)]
        self._core = BatchEnv(
            configs, seeds, threads=num_threads or default_threads(), autoreset="same_step"
        )
        self.render_mode = render_mode
        #: the metadata of the single env with this render mode (an instance's: its frame
        #: rate and slow-motion factor depend on the configuration)
        single = HawkmothHoverEnv(render_mode=render_mode, config=json.loads(configs[0]))
        self.env_metadata: dict[str, Any] = dict(single.metadata)
        single.close()
        self.obs_names = self._core.obs_names()
        self.action_names = self._core.action_names()
        self.reward_term_names = BatchEnv.reward_term_names()
        obs_space = gym.spaces.Box(-np.inf, np.inf, (self._core.obs_dim,), np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, (self._core.action_dim,), np.float32)
        self.observation_space, self.action_space = obs_space, act_space
        self.envs = [SubEnv(self, i, c) for i, c in enumerate(configs)]
        self._trails: list[list[np.ndarray]] = [[] for _ in range(num_envs)]
        self._renderer: Any = None
        super().__init__(num_envs, obs_space, act_space)
        # the single env's frame rate (VecVideoRecorder reads it), SB3's render modes
        self.metadata = {**self.env_metadata, **self.metadata}
        if seed is not None:
            self._seeds = list(seeds)
        self._actions: np.ndarray | None = None
        # the actions of each env's current episode and the reset options it started with:
        # with the core's episode random streams they replay the batch bit for bit
        # (snapshot / restore)
        self._history: list[list[np.ndarray]] = [[] for _ in range(num_envs)]
        self._episode_options = [EnvResetOptions()] * num_envs

    # --- seeds and options -----------------------------------------------------------

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next ``reset()`` (one dict for all, or one per env);
        checked now (:class:`~hawkmoth_gym.ConfigError` naming the key)."""
        if isinstance(options, list) and len(options) != self.num_envs:
            raise _config_error(
                "options",
                f"expected one dict per environment ({self.num_envs}), got {len(options)}",
            )
        super().set_options(options)
        for opts in self._options:
            parse_reset_options(opts or None)

    def reset(self):
        per_env = [parse_reset_options(o or None)[0] for o in self._options]
        seeds = self._seeds
        if all(s is None for s in seeds):
            obs = self._core.reset(None)
        elif all(s is not None for s in seeds):
            obs = self._core.reset([int(s) for s in seeds if s is not None])
        else:
            n, d = self.num_envs, self._core.obs_dim
            obs = np.empty((n, d), np.float32)
            for i, s in enumerate(seeds):
                obs[i] = self._core.reset_one(i, None if s is None else int(s))
        for i, opts in enumerate(per_env):
            if not opts.empty:
                obs[i] = opts.apply(self._core, i, obs[i])
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._trails = [[] for _ in range(self.num_envs)]
        self._history = [[] for _ in range(self.num_envs)]
        self._episode_options = per_env
        return obs

    # --- stepping --------------------------------------------------------------------

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = as_actions(actions, (self.num_envs, self._core.action_dim), "actions")

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called before step_async()")
        actions, self._actions = self._actions, None
        obs, reward, terminated, truncated, info = self._core.step(actions)
        for i, h in enumerate(self._history):
            if info["reset"][i]:
                h.clear()  # the episode ended: the new one has no action yet
                self._episode_options[i] = EnvResetOptions()  # autoresets are plain
            else:
                h.append(actions[i].astype(np.float32))
        names = self.reward_term_names
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            d: dict[str, Any] = {
                "reward_terms": {
                    n: float(v) for n, v in zip(names, info["reward_terms"][i], strict=True)
                },
                "tilt_deg": float(info["tilt_deg"][i]),
                "position_error_r": float(info["position_error_r"][i]),
                "wingbeats": float(info["wingbeats"][i]),
                "diverged": bool(info["diverged"][i]),
                "termination_reason": info["termination_reason"][i],
                "state": info["state"][i],
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
            }
            if info["reset"][i]:
                d["terminal_observation"] = info["final_obs"][i]
                self.reset_infos[i] = {}
            infos.append(d)
        self._record_trails(info["reset"])
        dones = np.logical_or(terminated, truncated)
        return obs, reward.astype(np.float32), dones, infos

    # --- snapshot / restore ------------------------------------------------------------

    def snapshot(self) -> dict[str, Any]:
        """The batch's exact state, picklable: each env's episode random streams (from
        the core) and the actions of its current episode, and the pending reset seeds.
        :meth:`restore` on a batch of the same configs continues bit for bit."""
        adim = self._core.action_dim
        return {
            "episode_states": [self._core.episode_start_state(i) for i in range(self.num_envs)],
            "actions": [
                np.stack(h) if h else np.zeros((0, adim), np.float32) for h in self._history
            ],
            "next_seeds": list(self._seeds),
            "reset_options": list(self._episode_options),
        }

    def restore(self, snap: dict[str, Any]) -> np.ndarray:
        """Puts the batch into the state of a :meth:`snapshot` (same configs) by replaying
        each env's episode from its random streams; returns the current observations."""
        states, actions = snap["episode_states"], snap["actions"]
        if len(states) != self.num_envs or len(actions) != self.num_envs:
            raise _config_error(
                "snapshot", f"snapshot of {len(states)} envs for a batch of {self.num_envs}"
            )
        options = snap.get("reset_options") or [EnvResetOptions()] * self.num_envs
        lengths = [len(a) for a in actions]
        longest = max(lengths, default=0)
        # the envs step together: env i joins (is reset into its episode) when exactly
        # its number of actions is left; before that it steps throw-away zero actions
        batch = np.zeros((self.num_envs, self._core.action_dim), np.float32)
        last: np.ndarray = np.zeros((self.num_envs, self._core.obs_dim), np.float32)
        for t in range(longest):
            for i, n in enumerate(lengths):
                if longest - n == t:
                    first = self._core.reset_from_state(i, states[i])
                    options[i].apply(self._core, i, first)
            for i, n in enumerate(lengths):
                k = t - (longest - n)
                batch[i] = actions[i][k] if k >= 0 else 0.0
            last = self._core.step(batch)[0]
        obs = np.empty((self.num_envs, self._core.obs_dim), np.float32)
        for i, n in enumerate(lengths):
            # every replayed env took its last action in the last step
            if n == 0:
                first = self._core.reset_from_state(i, states[i])
                obs[i] = options[i].apply(self._core, i, first)
            else:
                obs[i] = last[i]
        self._history = [list(np.asarray(a, np.float32)) for a in actions]
        self._seeds = list(snap["next_seeds"])
        self._episode_options = list(options)
        return obs

    # --- rendering -------------------------------------------------------------------

    def _record_trails(self, reset: np.ndarray) -> None:
        """The centre of mass after a step, as the single env's trail (an episode's trail
        starts empty, so an env that was just reset has none)."""
        if self.render_mode is None:
            return
        for i, trail in enumerate(self._trails):
            if reset[i]:
                trail.clear()
            else:
                trail.append(self._core.pose(i)["state"][:3].copy())

    def _frame(self, index: int) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from .render import Renderer

            self._renderer = Renderer()
        return self._renderer.draw(self._core.pose(index), self._trails[index])

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per env (``render_mode="rgb_array"``), as ``DummyVecEnv``."""
        if self.render_mode != "rgb_array":
            gym.logger.warn(
                f"The render mode is {self.render_mode}, but get_images() needs 'rgb_array'"
            )
            return [None] * self.num_envs
        return [self._frame(i) for i in range(self.num_envs)]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        core = getattr(self, "_core", None)  # None if __init__ raised before building it
        if core is not None:
            core.close()

    # --- per-env attributes and methods ----------------------------------------------

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [env.get_wrapper_attr(attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return [
            env.get_wrapper_attr(method_name)(*method_args, **method_kwargs)
            for env in self._targets(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def _targets(self, indices) -> list[SubEnv]:
        targets = []
        for i in self._get_indices(indices):
            if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
                raise _config_error("indices", f"expected env indices, got {i!r}")
            if not -self.num_envs <= i < self.num_envs:
                raise _config_error("indices", f"no environment {i} (num_envs = {self.num_envs})")
            targets.append(self.envs[i])
        return targets


def make_sb3_vec_env(num_envs: int, seed: int | None = None, **kwargs: Any) -> HawkmothSB3VecEnv:
    """``num_envs`` hover environments as an SB3 ``VecEnv`` (keywords as for the env)."""
    return HawkmothSB3VecEnv(num_envs, seed=seed, **kwargs)
