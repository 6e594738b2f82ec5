"""``HawkmothFlowerTrack-v0``: the hover task with a moving flower (docs/tasks.md).

The same Rust task code as ``HawkmothHover-v0``: the environment configuration gains a
``flower`` section (the core's ``FlowerConfig``: ``signal`` ``sum_of_sines`` | ``chirp`` |
``sine`` | ``samples``, ``axis`` ``lateral`` | ``vertical`` | ``fore_aft``, frequencies,
amplitudes in R, phases, sampled times and positions), the reference position the reward
and termination measure against is the flower's displacement, and the observation ends
with ``flower_x, flower_y, flower_z``, the flower's position relative to the head in R
(with the env's latency and position noise).

These classes only add the default ``flower`` section when the configuration has none;
keywords reach it as for the hover env (``flower__signal="sine"``,
``flower__frequency_hz=2.0``). A trajectory file (CSV, ``.npy`` or ``.npz``) becomes a
``samples`` section with :func:`load_trajectory` (:mod:`hawkmoth_gym.trajectory`), or
directly with the keyword
``flower__trajectory_file=PATH`` (or a ``trajectory_file`` key of ``config["flower"]``).
"""

from __future__ import annotations

import copy
from typing import Any

from gymnasium.vector import VectorEnv

from .env import HawkmothHoverEnv
from .errors import config_type_error

# the trajectory files (hawkmoth_gym/trajectory.py), re-exported under their names here
from .trajectory import MAX_SAMPLES as MAX_SAMPLES
from .trajectory import TRAJECTORY_FIELD as TRAJECTORY_FIELD
from .trajectory import check_section as _check_section  # noqa: F401
from .trajectory import load_trajectory as load_trajectory
from .trajectory import resolve_trajectory_file as _resolve_trajectory_file
from .vector import HawkmothVectorEnv

FLOWER_ENV_ID = "HawkmothFlowerTrack-v0"


def with_flower(config: dict | None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """``config`` (a nested dict, not changed) with a default ``flower`` section if it has
    none; a ``flower`` that is not a table (in ``config`` or as the keyword ``flower``,
    where None is refused too: it would make a hover env) is a :class:`ConfigError`
    naming ``flower``.
    A ``trajectory_file`` in the section, or a ``flower__trajectory_file`` keyword popped
    from ``overrides`` (changed in place), becomes the file's ``samples``
    (:func:`load_trajectory`)."""
    tree: dict[str, Any] = copy.deepcopy(config) if config else {}
    flower = tree.setdefault("flower", {})
    if flower is None:
        flower = tree["flower"] = {}
    elif not isinstance(flower, dict):
        raise config_type_error("flower", f"must be a table, got {type(flower).__name__}")
    if overrides is not None and "flower" in overrides:
        # a keyword `flower` replaces the section: None would silently make a hover env
        given = overrides["flower"]
        if not isinstance(given, dict):
            raise config_type_error(
                "flower",
                f"the flower env needs a flower section (a dict; {{}} for the default), got "
                f"{given!r}; HawkmothHover-v0 is the env without a flower",
            )
    if overrides is not None and "flower__trajectory_file" in overrides:
        flower["trajectory_file"] = overrides.pop("flower__trajectory_file")
    _resolve_trajectory_file(flower)
    return tree


class HawkmothFlowerTrackEnv(HawkmothHoverEnv):
    """Flower tracking: the hover of :class:`HawkmothHoverEnv` in front of a moving flower.

    ## Description

    As a hawkmoth feeding from a robotic flower in the experiments (docs/tasks.md), the
    agent keeps the moth at the flower while the flower moves along one axis. The reward
    and termination measure the position error from the flower's displacement instead of
    the origin; everything else (physics, actions, gusts, sensors) is the hover task's.

    ## Action Space

    The hover env's: ``Box(-1, 1, (n,), float32)``, n = 7 for the default action set
    (``action_set`` as for the hover).

    ## Observation Space

    ``Box(-inf, inf, (19 + n,), float32)`` (``obs_names`` holds the names): indices 0 to
    15 + n are the hover env's, per the table of :class:`HawkmothHoverEnv` ("Observation
    Space"), except that ``error_x, _y, _z`` (11–13) is the position error from the
    flower rather than from the origin; three entries follow, the flower's position
    relative to the head:

    =========  =====================  ==========================================  =========
    index      name                   meaning                                     unit
    =========  =====================  ==========================================  =========
    16+n…18+n  flower_x, _y, _z       the flower relative to the head (inertial)  R
    =========  =====================  ==========================================  =========

    With the default action set: indices 23–25 are ``flower_x``, ``flower_y``,
    ``flower_z`` (26 entries in all). The flower entries carry the env's latency and
    position noise.

    ## Rewards

    The hover env's, with the position error measured from the flower.

    ## Starting State

    The hover env's; the flower starts at its signal's value at t = 0.

    ## Episode End

    The hover env's (tilt, distance from the flower, divergence; truncation after
    ``max_wingbeats``).

    ## Arguments

    ``gymnasium.make("HawkmothFlowerTrack-v0", **kwargs)``: the hover env's keywords, and
    the ``flower`` section (the core's ``FlowerConfig``) through ``config["flower"]`` or
    ``flower__*`` keywords: ``signal`` ``"sum_of_sines"`` (default) | ``"chirp"`` |
    ``"sine"`` | ``"samples"``, ``axis`` ``"lateral"`` (default) | ``"vertical"`` |
    ``"fore_aft"``, ``frequencies_hz`` / ``amplitudes_r`` / ``phases_rad``,
    ``amplitude_r``, ``frequency_hz``, sampled ``times_s`` / ``positions_r``, or
    ``flower__trajectory_file=PATH`` (:func:`load_trajectory`). The keyword ``flower``
    replaces the section and must be a dict (``{}``: the default flower); ``flower=None``
    is a :class:`~hawkmoth_gym.ConfigTypeError` (it would make a hover env).

    ## Version History

    - v0: the first version.
    """

    def __init__(
        self, render_mode: str | None = None, config: dict | None = None, **kwargs: Any
    ) -> None:
        super().__init__(render_mode, with_flower(config, kwargs), **kwargs)


class HawkmothFlowerTrackVectorEnv(HawkmothVectorEnv, VectorEnv):
    """N flower-tracking environments in one batch (as :class:`HawkmothVectorEnv`).

    ``VectorEnv`` is named as a direct base too (it is one through
    :class:`HawkmothVectorEnv` already): libraries that recognise Gymnasium vector envs by
    their direct bases (skrl's ``wrap_env``) then recognise this one."""

    def __init__(self, num_envs: int = 1, config: dict | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, with_flower(config, kwargs), **kwargs)


def make_flower_sb3_vec_env(num_envs: int, seed: int | None = None, **kwargs: Any) -> Any:
    """``num_envs`` flower-tracking environments as an SB3 ``VecEnv``
    (:class:`hawkmoth_gym.sb3.HawkmothSB3VecEnv`, keywords as for the env)."""
    from .sb3 import HawkmothSB3VecEnv

    config = with_flower(kwargs.pop("config", None), kwargs)
    return HawkmothSB3VecEnv(num_envs, config=config, seed=seed, **kwargs)
