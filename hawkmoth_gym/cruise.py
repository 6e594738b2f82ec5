"""``HawkmothCruise-v0``: track a commanded forward velocity (docs/forward.md).

The same Rust task code as ``HawkmothHover-v0``: the environment configuration gains a
``cruise`` section (the core's ``CruiseConfig``: ``schedule_speeds_mps``, the command range
``min_speed_mps`` / ``max_speed_mps``, ``start_speed_mps``, ``segment_wingbeats``,
``changes`` ``steps`` | ``ramps`` | ``mixed``, ``ramp_wingbeats``, ``max_speed_error_mps``).
The core trims level forward flight at each schedule speed (from the hover trim: a0 of φ
and the frequency solved with the pitch free), draws each episode's command profile from
its seed, and holds the schedule's kinematics at the current command under the zero
action, so the zero action is the open-loop trim schedule and actions act around it.

These classes only add the default ``cruise`` section when the configuration has none;
keywords reach it as for the hover env (``cruise__changes="steps"``,
``cruise__max_speed_mps=2.0``).
"""

from __future__ import annotations

import copy
from typing import Any

from gymnasium.vector import VectorEnv

from .env import HawkmothHoverEnv
from .errors import config_type_error
from .vector import HawkmothVectorEnv

CRUISE_ENV_ID = "HawkmothCruise-v0"
#: Reward weights the cruise env sets unless the configuration or a ``reward__*`` keyword
#: gives them: the velocity error is the task (U ≈ 2.8 m/s, so with weight 10 an error of
#: 1 m/s costs 1.27 and halves the bounded reward; with the hover's 1 it cost 0.13).
CRUISE_REWARD_DEFAULTS: dict[str, float] = {"velocity": 10.0}
#: Names of the cruise observation entries (after the previous action), in U.
CRUISE_OBS_NAMES: tuple[str, ...] = (
    "speed_command",
    "velocity_error_x",
    "velocity_error_y",
    "velocity_error_z",
)


def with_cruise(config: dict | None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """``config`` (a nested dict, not changed) with a default ``cruise`` section if it has
    none, and :data:`CRUISE_REWARD_DEFAULTS` where the reward weights are not given; a
    ``cruise`` that is not a table (in ``config`` or as the keyword ``cruise``, where
    None is refused too: it would make a hover env) is a :class:`ConfigTypeError` naming
    ``cruise``."""
    tree: dict[str, Any] = copy.deepcopy(config) if config else {}
    cruise = tree.setdefault("cruise", {})
    if cruise is None:
        tree["cruise"] = {}
    elif not isinstance(cruise, dict):
        raise config_type_error("cruise", f"must be a table, got {type(cruise).__name__}")
    reward = tree.setdefault("reward", {})
    if isinstance(reward, dict):
        for key, value in CRUISE_REWARD_DEFAULTS.items():
            if key not in reward and f"reward__{key}" not in (overrides or {}):
                reward[key] = value
    if overrides is not None and "cruise" in overrides:
        given = overrides["cruise"]
        if not isinstance(given, dict):
            raise config_type_error(
                "cruise",
                f"the cruise env needs a cruise section (a dict; {{}} for the default), got "
                f"{given!r}; HawkmothHover-v0 is the env without one",
            )
    return tree


class HawkmothCruiseEnv(HawkmothHoverEnv):
    """Cruise: hold a commanded forward velocity that changes in steps and ramps.

    ## Description

    A hawkmoth flies between flowers at 1–5 m/s. The agent tracks a commanded forward
    (inertial x) velocity in gusts; every ``segment_wingbeats`` (default 30) the command
    changes to a new speed drawn uniformly in ``[min_speed_mps, max_speed_mps]`` (default
    0–3 m/s), by a step or by a linear ramp over ``ramp_wingbeats`` (default 15), as the
    seed draws it. The zero action holds the trim schedule at the command (stroke mean and
    frequency of the level forward trims, interpolated linearly in speed): the open loop.

    ## Action Space

    The hover env's: ``Box(-1, 1, (n,), float32)``, n = 7 for the default action set, about
    the schedule's kinematics at the command.

    ## Observation Space

    ``Box(-inf, inf, (20 + n,), float32)``: the hover env's 16 + n entries (``error_x`` is 0:
    the along-track position is not part of the task; ``error_y``, ``error_z`` the offset
    from the flight line), then ``speed_command`` (U), ``velocity_error_x``, ``_y``, ``_z``
    (inertial velocity less ``(V_cmd, 0, 0)``, U; with the env's latency and velocity noise).

    ## Rewards

    The hover env's table with the cruise measures: ``velocity`` the squared inertial
    velocity error from ``(V_cmd, 0, 0)`` in U (weight 10 by default,
    :data:`CRUISE_REWARD_DEFAULTS`), ``attitude`` the squared tilt from the schedule's mean
    attitude at the body's forward speed, ``position`` the squared distance from the flight
    line in R; ``angular_velocity``, ``action``, ``action_change`` as for the hover.

    ## Starting State

    On the trim orbit of the first command (a schedule speed in the range, drawn by the seed
    unless ``start_speed_mps`` is given), start of a downstroke.

    ## Episode End

    Tilt beyond ``max_tilt_deg`` from the schedule's attitude at the body's forward speed,
    distance from the flight line beyond ``max_position_error_r``, a forward speed error
    beyond ``max_speed_error_mps`` (default 3.5, reason ``speed``), divergence; truncation
    after ``max_wingbeats``.

    ## Arguments

    ``gymnasium.make("HawkmothCruise-v0", **kwargs)``: the hover env's keywords, and the
    ``cruise`` section through ``config["cruise"]`` or ``cruise__*`` keywords.

    ## Version History

    - v0: the first version.
    """

    def __init__(
        self, render_mode: str | None = None, config: dict | None = None, **kwargs: Any
    ) -> None:
        super().__init__(render_mode, with_cruise(config, kwargs), **kwargs)


class HawkmothCruiseVectorEnv(HawkmothVectorEnv, VectorEnv):
    """N cruise environments in one batch (as :class:`HawkmothVectorEnv`)."""

    def __init__(self, num_envs: int = 1, config: dict | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, with_cruise(config, kwargs), **kwargs)


def make_cruise_sb3_vec_env(num_envs: int, seed: int | None = None, **kwargs: Any) -> Any:
    """``num_envs`` cruise environments as an SB3 ``VecEnv``
    (:class:`hawkmoth_gym.sb3.HawkmothSB3VecEnv`, keywords as for the env)."""
    from .sb3 import HawkmothSB3VecEnv

    config = with_cruise(kwargs.pop("config", None), kwargs)
    return HawkmothSB3VecEnv(num_envs, config=config, seed=seed, **kwargs)
