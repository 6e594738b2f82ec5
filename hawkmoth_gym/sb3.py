"""A stable-baselines3 ``VecEnv`` over the same Rust batch as the Gymnasium vector env.

It behaves as SB3's own ``DummyVecEnv`` over ``num_envs`` :class:`HawkmothHoverEnv`\\ s
(tests/test_sb3.py compares the two step by step):

- same-step autoreset, with ``terminal_observation`` and ``TimeLimit.truncated`` in each
  info (so PPO bootstraps truncated episodes), the single env's info keys beside them;
- ``seed=None`` (the default) draws random seeds, ``seed=s`` seeds env ``i`` with ``s + i``
  at the next reset, as ``VecEnv.seed``; ``set_options`` takes the single env's reset
  options (:mod:`hawkmoth_gym.inputs`) for the next ``reset()``;
- ``get_attr`` / ``set_attr`` / ``env_method`` act on env ``i``'s own view
  (:class:`hawkmoth_gym.vector.SubEnv`: ``config``, ``spec``, ``render_mode``, the
  spaces, ``pose()``, ``render()``, ``reset()``, ``set_study_disturbance()``), honouring
  ``indices``;
- ``snapshot()`` / ``restore()`` by the core's snapshot of each env (all or nothing);
- ``config`` (env 0's normalised ``EnvConfig``) and ``info_mode``, as on the Gymnasium
  envs (:class:`hawkmoth_gym.adapter.AdapterOwner`, their shared base);
- ``render_mode="rgb_array"``: ``get_images()`` draws one frame per env, so
  ``VecVideoRecorder`` and ``VecEnv.render()`` work.

Works with ``VecNormalize``, ``VecMonitor``, ``VecFrameStack`` and ``VecVideoRecorder``.
stable-baselines3 is only needed for this module (``pip install hawkmoth-gym[train]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .adapter import AdapterOwner, CoreAdapter, build_configs, check_num_envs
from .errors import InvalidActionError, config_error, config_type_error
from .inputs import as_actions, parse_reset_options
from .render import Renderer
from .vector import SubEnv, default_threads, env_metadata

_RENDER_MODES = (None, "rgb_array")


class HawkmothSB3VecEnv(AdapterOwner, VecEnv):
    """``num_envs`` hover environments for stable-baselines3 (see ``HawkmothHoverEnv``).

    ``config`` / keyword overrides apply to every env, ``per_env`` (one dict per env) on top;
    ``seed``: the first reset seeds env ``i`` with ``seed + i`` (None: random);
    ``num_threads``: the rayon pool (default: the CPUs available; results do not depend on
    it); ``render_mode``: None or ``"rgb_array"``; ``info``: the info mode of the single
    env's keys (``"full"``, ``"flat"`` or ``"episode"``; ``terminal_observation`` and
    ``TimeLimit.truncated`` are always there).
    """

    def __init__(
        self,
        num_envs: int,
        config: dict | None = None,
        seed: int | None = None,
        num_threads: int | None = None,
        per_env: Sequence[dict[str, Any]] | None = None,
        render_mode: str | None = None,
        info: str = "full",
        **overrides: Any,
    ) -> None:
        owner = f"{type(self).__name__}.__init__()"
        n = check_num_envs(num_envs, per_env)
        if render_mode not in _RENDER_MODES:
            raise config_error("render_mode", f"expected None or 'rgb_array', got {render_mode!r}")
        configs = build_configs(owner, n, config, overrides, per_env)
        if seed is None:
            first = np.random.default_rng().integers(0, 2**63 - 1, n)
            seeds = [int(s) for s in first]
        else:
            seeds = [int(seed) + i for i in range(n)]
        self._adapter = CoreAdapter(
            configs,
            owner=owner,
            keywords=[*overrides, *(k for entry in per_env or () for k in entry)],
            threads=num_threads or default_threads(),
            autoreset="same_step",
            seeds=seeds,
            info=info,
        )
        adapter = self._adapter
        self.render_mode = render_mode
        #: the metadata of the single env with this render mode (an instance's: its frame
        #: rate and slow-motion factor depend on the configuration)
        self.env_metadata: dict[str, Any] = env_metadata(render_mode, adapter, None, None)[2]
        self.obs_names = adapter.obs_names
        self.action_names = adapter.action_names
        self.reward_term_names = adapter.reward_term_names
        obs_space = gym.spaces.Box(-np.inf, np.inf, (adapter.obs_dim,), np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, (adapter.action_dim,), np.float32)
        self.observation_space, self.action_space = obs_space, act_space
        # the single env's own view of the spaces (SubEnv reads these)
        self.single_observation_space, self.single_action_space = obs_space, act_space
        self.envs = [SubEnv(self, i) for i in range(n)]
        self._trails: list[list[np.ndarray]] = [[] for _ in range(n)]
        self._renderer = None
        super().__init__(n, obs_space, act_space)
        # the single env's frame rate (VecVideoRecorder reads it), SB3's render modes
        self.metadata = {**self.env_metadata, **self.metadata}
        if seed is not None:
            self._seeds = list(seeds)
        self._actions: np.ndarray | None = None
        self._all = np.ones(n, dtype=bool)

    # --- seeds and options -----------------------------------------------------------

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next ``reset()`` (one dict for all, or one per env);
        checked now (:class:`~hawkmoth_gym.ConfigError` naming the key)."""
        if isinstance(options, list) and len(options) != self.num_envs:
            raise config_error(
                "options",
                f"expected one dict per environment ({self.num_envs}), got {len(options)}",
            )
        super().set_options(options)
        for opts in self._options:
            parse_reset_options(opts or None)

    def reset(self):
        per_env = [parse_reset_options(o or None)[0] for o in self._options]
        seeds = [None if s is None else int(s) for s in self._seeds]
        obs = self._adapter.reset(self._all, seeds, per_env)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._trails = [[] for _ in range(self.num_envs)]
        return obs.copy()

    def _reset_one(self, index: int, seed: Any, options: dict | None) -> np.ndarray:
        """Resets env ``index`` alone (its :class:`SubEnv`'s ``reset``)."""
        obs = self._adapter.reset_one(index, seed, options)
        self._trails[index] = []
        return obs

    # --- stepping --------------------------------------------------------------------

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = as_actions(actions, (self.num_envs, self._adapter.action_dim), "actions")

    def step_wait(self):
        if self._actions is None:
            raise InvalidActionError("step_wait() called before step_async()")
        actions, self._actions = self._actions, None
        # the core makes SB3's list of per-env infos (terminal_observation and
        # TimeLimit.truncated included): no per-env conversion here
        obs, reward, dones, infos, reset = self._adapter.step_list(actions)
        if reset.any():
            for i in np.flatnonzero(reset):
                self.reset_infos[i] = {}
        self._record_trails(reset)
        return obs.copy(), reward, dones, infos

    # --- snapshot / restore ------------------------------------------------------------

    def snapshot(self) -> dict[str, Any]:
        """The batch's exact state, picklable: the core's snapshot of each env (its
        dynamic state and random streams), the last observations and the pending reset
        seeds. :meth:`restore` on a batch of the same configs continues bit for bit."""
        return {"batch": self._adapter.state(), "next_seeds": list(self._seeds)}

    def restore(self, snap: dict[str, Any]) -> np.ndarray:
        """Puts the batch into the state of a :meth:`snapshot` (same configs), all or
        nothing: a malformed snapshot, or one of other configurations, raises and leaves
        the batch as it was. Returns the current observations."""
        if not isinstance(snap, dict):
            raise config_type_error("snapshot", f"expected a dict, got {type(snap).__name__}")
        if "batch" not in snap:
            raise config_error(
                "snapshot", "not a snapshot of this version (an older one replayed actions)"
            )
        seeds = snap.get("next_seeds")
        if not isinstance(seeds, list) or len(seeds) != self.num_envs:
            raise config_error(
                "snapshot.next_seeds", f"expected a list of {self.num_envs} seeds or None"
            )
        for s in seeds:
            if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer))):
                raise config_type_error("snapshot.next_seeds", f"not a seed: {s!r}")
        obs = self._adapter.load_state(snap["batch"])  # all or nothing
        self._seeds = list(seeds)
        self._trails = [[] for _ in range(self.num_envs)]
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

    def _render_one(self, index: int) -> np.ndarray | None:
        """A frame of env ``index`` (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = Renderer()
        return self._renderer.draw(self._core.pose(index), self._trails[index])

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per env (``render_mode="rgb_array"``), as ``DummyVecEnv``."""
        if self.render_mode != "rgb_array":
            gym.logger.warn(
                f"The render mode is {self.render_mode}, but get_images() needs 'rgb_array'"
            )
            return [None] * self.num_envs
        return [self._render_one(i) for i in range(self.num_envs)]

    def close(self) -> None:
        self._close_adapter()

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
                raise config_type_error("indices", f"expected env indices, got {i!r}")
            if not -self.num_envs <= i < self.num_envs:
                raise config_error("indices", f"no environment {i} (num_envs = {self.num_envs})")
            targets.append(self.envs[i])
        return targets


def make_sb3_vec_env(num_envs: int, seed: int | None = None, **kwargs: Any) -> HawkmothSB3VecEnv:
    """``num_envs`` hover environments as an SB3 ``VecEnv`` (keywords as for the env)."""
    return HawkmothSB3VecEnv(num_envs, seed=seed, **kwargs)
