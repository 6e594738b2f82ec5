"""``HawkmothHover-v0``: hold a hawkmoth in hover against gusts by changing its wing kinematics.

The task (observation, action mapping, reward, termination, gusts) runs in the Rust core,
shared with the vector environments; this class is a batch of one without autoreset.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ._core import BatchEnv, InvalidActionError
from .config import build_config, check_seed
from .inputs import EnvResetOptions, as_actions, parse_reset_options, single_env_action_error

if TYPE_CHECKING:
    from .render import Renderer


class HawkmothHoverEnv(gym.Env):
    """Hover of *Manduca sexta* (fully coupled multibody flight dynamics).

    **Actions** — ``Box(-1, 1)``, offsets around the trimmed hover kinematics. Default set
    (7): wingbeat frequency (±10 %), and per wing (right, then left) stroke amplitude
    (±20 %), mean stroke angle (±15°) and mean feathering angle (±15°). ``action_set``
    ``"symmetric"`` (4: both wings alike), ``"extended"`` (9: plus each wing's mean
    deviation, ±10°) or ``"abdomen"`` (9: the default set plus the abdomen's pitch and yaw
    relative to the thorax, ±15°; docs/tasks.md "Abdomen flexion"). Ranges:
    ``action_ranges__*``. Each action is held for the control
    period (default one half-stroke; ``control_period="wingbeat"`` or a number of RK4
    steps) and blended in smoothly over its first ``blend_fraction`` (default 0.5).

    **Observations** — float32: body velocity u, v, w (in U = 2.81 m/s), angular velocity
    p, q, r (in U/c̄), gravity direction in body axes (3), sin/cos heading, position error
    from the target (inertial X, Y, Z, in wing lengths R), sin/cos wingbeat phase, previous
    action. Options: ``sensor_noise`` (or ``sensors__*_noise``) and ``latency_wingbeats``.

    **Reward** — per control step ``alive / (1 + cost)``, in (0, 1], with ``alive`` = 1
    and ``cost = |e|²/R² + tilt² + |v|²/U² + |ω|²/(U/c̄)² + 0.01 mean(a²) +
    0.05 mean(Δa²)`` (position error in wing lengths, tilt in rad; weights
    ``reward__*``); ``reward__bounded=False`` gives ``alive − cost``. The unweighted terms are
    in ``info["reward_terms"]``.

    **Termination** — tilt beyond ``max_tilt_deg`` (60°), farther than
    ``max_position_error_r`` (4 R) from the target, or a diverging simulation
    (``info["diverged"]``). **Truncation** — after ``max_wingbeats`` (150). The core
    reports which in ``info["termination_reason"]``, a ``numpy.uint8`` code (numeric, so
    array wrappers such as ``NumpyToTorch`` convert it) into
    ``hawkmoth_gym.names.TERMINATION_REASONS`` = ``("none", "tilt", "position",
    "diverged", "time_limit")``, and the true body state (no noise, no latency;
    ``_core.STATE_NAMES``, SI) in ``info["state"]``.

    **Gusts** — ``gust="none" | "light" | "moderate" | "severe" | "custom"`` (default
    moderate): per episode, seeded, the study's force/moment pulses at random times and
    directions, a steady wind, "1 − cosine" gusts and Dryden turbulence, all entering the
    aerodynamics. ``randomisation__*`` randomises masses, frequency and trim per episode.

    **Reset options** — ``reset(options={...})``: ``"disturbance"`` (one of the study's six
    disturbance sets instead of the drawn gusts), ``"disturbance_start_wingbeat"`` and
    ``"initial_perturbation"`` (a displacement of the start, ``{"q": 0.1, "Z": 0.5}``); see
    :mod:`hawkmoth_gym.inputs`. Unknown keys raise :class:`hawkmoth_gym.ConfigError`.

    **Actions** are what ``action_space.contains`` accepts (lists, any real dtype, any
    memory layout; see :mod:`hawkmoth_gym.inputs`).

    Any field of the core ``EnvConfig`` is a keyword (nested with ``__``); see
    :func:`hawkmoth_gym.config.build_config`.
    """

    # an instance attribute of gymnasium's base class, hence no ClassVar; render_fps is set
    # per instance: it follows the control period and the render mode (hawkmoth_gym.render)
    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "rgb_array_list", "human"]}  # noqa: RUF012

    def __init__(
        self,
        render_mode: str | None = None,
        config: dict | None = None,
        render_substeps: int | None = None,
        render_slow_motion: float | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._config_json = build_config(config, **overrides)
        self.config = json.loads(self._config_json)
        self._core = BatchEnv([self._config_json], [0], threads=1, autoreset=False)
        dim_obs, dim_act = self._core.obs_dim, self._core.action_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (dim_act,), np.float32)
        self.obs_names = self._core.obs_names()
        self.action_names = self._core.action_names()
        self.reward_term_names = BatchEnv.reward_term_names()
        self._seeded = False
        self._trail: list[np.ndarray] = []
        self._renderer: Renderer | None = None
        from .render import render_timing

        k, slow, fps = render_timing(
            render_mode, self._core.control_period_s, self._core.timing()[0],
            render_substeps, render_slow_motion,
        )  # fmt: skip
        self.render_substeps, self.render_slow_motion = k, slow
        self.metadata = {**type(self).metadata, "render_fps": fps, "render_slow_motion": slow}
        self._pending: list[dict] = []  # sub-step poses not yet rendered (rgb_array_list)
        if render_mode == "rgb_array_list":
            self._core.set_render_substeps(k)
        # actions since the last reset: with the episode's random-stream state they
        # reproduce the episode exactly (pickling)
        self._episode_actions: list[np.ndarray] = []
        # the reset options of the current episode (re-applied on unpickling)
        self._reset_options = EnvResetOptions()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        reset_options = parse_reset_options(options)[0]
        if seed is not None:
            seed = check_seed(seed)
        super().reset(seed=seed)
        if seed is not None:
            core_seed = int(seed)
        elif not self._seeded:
            core_seed = int(self.np_random.integers(0, 2**63 - 1))
        else:
            core_seed = None
        self._seeded = True
        obs = self._core.reset(None if core_seed is None else [core_seed])[0]
        obs = reset_options.apply(self._core, 0, obs)
        self._reset_options = reset_options
        self._trail = []
        if self.render_mode == "rgb_array_list":
            self._pending = [{**self._core.pose_sample(0), "episode_start": True}]
        self._episode_actions = []
        return obs, {}

    def step(self, action):
        a = as_actions(action, (self._core.action_dim,), "action")
        try:
            obs, reward, terminated, truncated, info = self._core.step(a[None, :])
        except InvalidActionError as err:
            raise single_env_action_error(err) from None
        self._episode_actions.append(np.array(a, dtype=np.float64))
        out = self._info(info, 0)
        if self.render_mode == "rgb_array_list":
            self._pending.extend(self._core.frames(0))
        elif self.render_mode is not None:
            self._trail.append(self._core.pose(0)["state"][:3].copy())
            if self.render_mode == "human":
                self.render()
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), out

    def _info(self, info: dict, i: int) -> dict[str, Any]:
        terms = info["reward_terms"][i]
        return {
            "reward_terms": {
                n: float(v) for n, v in zip(self.reward_term_names, terms, strict=True)
            },
            "tilt_deg": float(info["tilt_deg"][i]),
            "position_error_r": float(info["position_error_r"][i]),
            "wingbeats": float(info["wingbeats"][i]),
            "diverged": bool(info["diverged"][i]),
            "termination_reason": info["termination_reason"][i],
            "state": info["state"][i],
        }

    def pose(self) -> dict[str, Any]:
        """Body state, wing angles and geometry (for rendering and analysis)."""
        return self._core.pose(0)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        from .render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(human=self.render_mode == "human")
        if self.render_mode == "rgb_array_list":
            # the frames since the last render() or reset, render_substeps per step
            base = self.pose()
            poses = [{**base, **sample} for sample in self._pending]
            self._pending = []
            return self._renderer.draw_all(poses, self._trail)
        frame = self._renderer.draw(self.pose(), self._trail)
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        """Closes the renderer and the core: ``step``/``reset`` raise EnvClosedError after."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._core.close()

    def __getstate__(self) -> dict[str, Any]:
        # the core is rebuilt on unpickling: config, the episode's random streams, and the
        # actions since its reset replay it bit for bit
        state = {k: v for k, v in self.__dict__.items() if k not in ("_core", "_renderer")}
        state["_episode_state"] = self._core.episode_start_state(0)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        episode_state = state.pop("_episode_state")
        self.__dict__.update(state)
        self._renderer = None
        self._core = BatchEnv([self._config_json], [0], threads=1, autoreset=False)
        if self.render_mode == "rgb_array_list":
            self._core.set_render_substeps(self.render_substeps)
        obs = self._core.reset_from_state(0, episode_state)
        self.__dict__.setdefault("_reset_options", EnvResetOptions())
        self._reset_options.apply(self._core, 0, obs)
        for a in self._episode_actions:
            self._core.step(np.ascontiguousarray(a[None, :]))

    def __deepcopy__(self, memo):
        import copy

        new = self.__class__.__new__(self.__class__)
        for key, value in self.__dict__.items():
            if key == "_renderer":
                setattr(new, key, None)
            else:
                setattr(new, key, copy.deepcopy(value, memo))
        return new
