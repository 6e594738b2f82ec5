"""``HawkmothHover-v0``: hold a hawkmoth in hover against gusts by changing its wing kinematics.

The task (observation, action mapping, reward, termination, gusts) runs in the Rust core,
shared with the vector environments; this class is a batch of one without autoreset.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from .adapter import AdapterOwner, CoreAdapter, build_configs, resolve_seeds
from .errors import InvalidActionError, config_error, config_type_error
from .inputs import as_actions, parse_reset_options, single_env_action_error
from .render import Renderer, render_timing


def check_render_mode(render_mode: Any, modes: Sequence[str]) -> None:
    """A ConfigError naming ``render_mode`` unless it is None or one of ``modes``."""
    if render_mode is None:
        return
    if not isinstance(render_mode, str):
        raise config_type_error(
            "render_mode", f"must be None or one of {list(modes)}, got {render_mode!r}"
        )
    if render_mode not in modes:
        raise config_error("render_mode", f"must be one of {list(modes)}, got {render_mode!r}")


class HawkmothHoverEnv(AdapterOwner, gym.Env):
    """Hover of *Manduca sexta* (fully coupled multibody flight dynamics).

    ## Description

    A hawkmoth hovers in gusty air; the agent holds it at the origin by changing its wing
    kinematics around the trimmed hover (docs/tasks.md). The physics (body, wings, abdomen,
    blade-element aerodynamics, RK4) and the task (observation, action mapping, reward,
    termination, gusts) run in the Rust core, shared with the vector envs.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``: offsets around the trimmed hover kinematics. Default set
    (``action_set="default"``, n = 7): wingbeat frequency (±10 %), and per wing (right,
    then left) stroke amplitude (±20 %), mean stroke angle (±15°) and mean feathering angle
    (±15°). ``"symmetric"`` (4: both wings alike), ``"extended"`` (9: plus each wing's mean
    deviation, ±10°) or ``"abdomen"`` (9: the default set plus the abdomen's pitch and yaw
    relative to the thorax, ±15°; docs/tasks.md "Abdomen flexion"). Ranges:
    ``action_ranges__*``. Each action is held for the control period (default one
    half-stroke; ``control_period="wingbeat"`` or a number of RK4 steps) and blended in
    smoothly over its first ``blend_fraction`` (default 0.5). Actions are what
    ``action_space.contains`` accepts (lists, any real dtype, any memory layout; see
    :mod:`hawkmoth_gym.inputs`).

    ## Observation Space

    ``Box(-inf, inf, (16 + n,), float32)`` (``obs_names`` holds the names); U = 2.81 m/s
    the flapping velocity scale, c̄ the mean chord, R the wing length:

    ========  =====================  ==========================================  =========
    index     name                   meaning                                     unit
    ========  =====================  ==========================================  =========
    0–2       u, v, w                body velocity (body axes)                   U
    3–5       p, q, r                angular velocity (body axes)                U/c̄
    6–8       gravity_x, _y, _z      gravity direction in body axes              1
    9–10      sin_heading,           heading (yaw)                               1
              cos_heading
    11–13     error_x, _y, _z        position error from the target (inertial)   R
    14–15     sin_phase, cos_phase   wingbeat phase                              1
    16…15+n   previous_<action>      the previous action, in the action's order  [−1, 1]
    ========  =====================  ==========================================  =========

    With the default set the previous action is ``previous_frequency``,
    ``previous_right_stroke_amplitude``, ``previous_right_stroke_mean``,
    ``previous_right_feathering_mean``, ``previous_left_stroke_amplitude``,
    ``previous_left_stroke_mean``, ``previous_left_feathering_mean`` (indices 16–22, 23
    entries in all). Options: ``sensor_noise`` (or ``sensors__*_noise``) and
    ``latency_wingbeats`` (the observation shows the body as it was that long ago).

    ## Rewards

    Per control step ``alive / (1 + cost)``, in (0, 1], with ``alive`` = 1 and
    ``cost = |e|²/R² + tilt² + |v|²/U² + |ω|²/(U/c̄)² + 0.01 mean(a²) + 0.05 mean(Δa²)``
    (position error in wing lengths, tilt in rad; weights ``reward__*``);
    ``reward__bounded=False`` gives ``alive − cost``. The unweighted terms are in
    ``info["reward_terms"]``.

    ## Starting State

    On the trimmed hover's periodic orbit at the origin (``hover__trim=False``: the given
    kinematics, starting at rest); ``randomisation__*`` randomises masses, frequency and
    trim per episode, and the reset option ``initial_perturbation`` displaces the start.

    ## Episode End

    **Termination**: tilt beyond ``max_tilt_deg`` (60°), farther than
    ``max_position_error_r`` (4 R) from the target, or a diverging simulation
    (``info["diverged"]``). **Truncation**: after ``max_wingbeats`` (150).

    ## Gusts

    ``gust="none" | "light" | "moderate" | "severe" | "custom"`` (default moderate): per
    episode, seeded, the study's force/moment pulses at random times and directions, a
    steady wind, "1 − cosine" gusts and Dryden turbulence, all entering the aerodynamics.

    ## Information

    ``info="full"`` (default): ``reward_terms`` (a dict of the six unweighted terms),
    ``tilt_deg``, ``position_error_r``, ``wingbeats``, ``diverged``. ``info="flat"``: the
    same with ``reward_terms/NAME`` keys (no nested dict); ``info="episode"``: the flat
    entries only on the step that ends an episode, ``{}`` otherwise.

    ## Arguments

    ``gymnasium.make("HawkmothHover-v0", render_mode=None, config=None, info="full",
    **overrides)``: any field of the core ``EnvConfig`` is a keyword (nested with ``__``,
    e.g. ``reward__position=2.0``; see :func:`hawkmoth_gym.config.build_config`); an
    unknown keyword is an :class:`~hawkmoth_gym.UnexpectedKeywordError` (a ``TypeError``).
    ``render_mode``: ``"rgb_array"``, ``"rgb_array_list"`` or ``"human"``
    (:mod:`hawkmoth_gym.render`; ``render_substeps``, ``render_slow_motion``).

    **Reset options**: ``reset(options={...})``: ``"disturbance"`` (one of the study's six
    disturbance sets instead of the drawn gusts), ``"disturbance_start_wingbeat"`` and
    ``"initial_perturbation"`` (a displacement of the start, ``{"q": 0.1, "Z": 0.5}``);
    see :mod:`hawkmoth_gym.inputs`. Unknown keys raise :class:`hawkmoth_gym.ConfigError`;
    a reset the core refuses changes nothing.

    ## Version History

    - v0: the first version.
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
        info: str = "full",
        **overrides: Any,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        owner = f"{type(self).__name__}.__init__()"
        configs = build_configs(owner, 1, config, overrides)
        self._adapter = CoreAdapter(configs, owner=owner, keywords=list(overrides), info=info)
        adapter = self._adapter
        dim_obs, dim_act = adapter.obs_dim, adapter.action_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (dim_act,), np.float32)
        self.obs_names = adapter.obs_names
        self.action_names = adapter.action_names
        self.reward_term_names = adapter.reward_term_names
        self._trail: list[np.ndarray] = []
        k, slow, fps = render_timing(
            render_mode, adapter.core.control_period_s, adapter.core.timing()[0],
            render_substeps, render_slow_motion,
        )  # fmt: skip
        self.render_substeps, self.render_slow_motion = k, slow
        self.metadata = {**type(self).metadata, "render_fps": fps, "render_slow_motion": slow}
        self._pending: list[dict] = []  # sub-step poses not yet rendered (rgb_array_list)
        if render_mode == "rgb_array_list":
            adapter.set_render_substeps(k)
        self._one = np.ones(1, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        reset_options = parse_reset_options(options)
        seeds = resolve_seeds(seed, 1)
        adapter = self._adapter
        # a refused reset puts the generator back as it was: the same object (a seed makes
        # a new one) in the same state (a draw below advances it); its state is a small
        # dict, far cheaper to keep than a deep copy of the generator
        rng, rng_seed = self._np_random, self._np_random_seed
        rng_state: Any = None if rng is None else rng.bit_generator.state
        super().reset(seed=seed)
        try:
            seeds = adapter.fill_unseeded(
                seeds, self._one, lambda: int(self.np_random.integers(0, 2**63 - 1))
            )
            obs = adapter.reset(self._one, seeds, reset_options)[0]
        except BaseException:
            if rng is not None:
                rng.bit_generator.state = rng_state
            self._np_random, self._np_random_seed = rng, rng_seed
            raise
        self._trail = []
        if self.render_mode == "rgb_array_list":
            self._pending = [{**adapter.core.pose_sample(0), "episode_start": True}]
        return obs, {}

    def step(self, action):
        adapter = self._adapter
        a = as_actions(action, (adapter.action_dim,), "action")
        try:
            # the core makes the info (Python scalars): no per-step conversion here
            obs, reward, term, trunc, info, _ = adapter.step_infos(a[None, :], True)
        except InvalidActionError as err:
            raise single_env_action_error(err) from None
        if self.render_mode is not None:
            self._record_render()
        return obs[0], reward, term, trunc, info

    def _record_render(self) -> None:
        core = self._adapter.core
        if self.render_mode == "rgb_array_list":
            self._pending.extend(core.frames(0))
            return
        self._trail.append(core.pose(0)["state"][:3].copy())
        if self.render_mode == "human":
            self.render()

    def pose(self) -> dict[str, Any]:
        """Body state, wing angles and geometry (for rendering and analysis)."""
        return self._adapter.core.pose(0)

    def set_study_disturbance(self, name: str, start_wingbeat: float = 0.0) -> None:
        """Replaces this episode's disturbances with one of the study's six pulses, starting
        ``start_wingbeat`` hover wingbeats after its start (the reset option
        ``"disturbance"`` does the same at a reset)."""
        self._adapter.core.set_study_disturbance(0, name, start_wingbeat)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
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
        self._close_adapter()
