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

from .config import _config_error
from .env import HawkmothHoverEnv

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
    none; a ``flower`` that is not a table is a :class:`ConfigError` naming ``flower``.
    A ``trajectory_file`` in the section, or a ``flower__trajectory_file`` keyword popped
    from ``overrides`` (changed in place), becomes the file's ``samples``
    (:func:`load_trajectory`)."""
    tree: dict[str, Any] = copy.deepcopy(config) if config else {}
    flower = tree.setdefault("flower", {})
    if flower is None:
        flower = tree["flower"] = {}
    elif not isinstance(flower, dict):
        raise _config_error("flower", f"must be a table, got {type(flower).__name__}")
    if overrides is not None and "flower__trajectory_file" in overrides:
        flower["trajectory_file"] = overrides.pop("flower__trajectory_file")
    _resolve_trajectory_file(flower)
    return tree


class HawkmothFlowerTrackEnv(HawkmothHoverEnv):
    """One flower-tracking environment: :class:`HawkmothHoverEnv` with a ``flower``."""

    def __init__(
        self, render_mode: str | None = None, config: dict | None = None, **kwargs: Any
    ) -> None:
        super().__init__(render_mode, with_flower(config, kwargs), **kwargs)


class HawkmothFlowerTrackVectorEnv(HawkmothVectorEnv):
    """N flower-tracking environments in one batch (as :class:`HawkmothVectorEnv`)."""

    def __init__(self, num_envs: int = 1, config: dict | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, with_flower(config, kwargs), **kwargs)


def make_flower_sb3_vec_env(num_envs: int, seed: int | None = None, **kwargs: Any) -> Any:
    """``num_envs`` flower-tracking environments as an SB3 ``VecEnv``
    (:class:`hawkmoth_gym.sb3.HawkmothSB3VecEnv`, keywords as for the env)."""
    from .sb3 import HawkmothSB3VecEnv

    config = with_flower(kwargs.pop("config", None), kwargs)
    return HawkmothSB3VecEnv(num_envs, config=config, seed=seed, **kwargs)
