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
``samples`` section with :func:`load_trajectory`, or directly with the keyword
``flower__trajectory_file=PATH`` (or a ``trajectory_file`` key of ``config["flower"]``).
"""

from __future__ import annotations

import copy
import json
import math
import os
from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv

from ._core import BatchEnv
from .env import HawkmothHoverEnv
from .errors import config_error, config_type_error
from .vector import HawkmothVectorEnv

FLOWER_ENV_ID = "HawkmothFlowerTrack-v0"


#: The field a bad trajectory file is reported under.
TRAJECTORY_FIELD = "flower.trajectory_file"

#: Most samples a trajectory may hold (the core's ``MAX_FLOWER_SAMPLES``).
MAX_SAMPLES = 1_000_000


def _read_csv(path: str) -> np.ndarray:
    """Rows of ``time, position`` (comma- or whitespace-separated); blank lines and
    ``#`` comments skipped; the first row may be a header (not numbers)."""
    rows: list[tuple[float, float]] = []
    first = True
    with open(path, encoding="utf-8") as handle:
        for number, line in enumerate(handle, start=1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            cells = [c.strip() for c in text.split(",")] if "," in text else text.split()
            try:
                values = [float(c) for c in cells]
            except ValueError:
                if first:
                    first = False
                    continue  # the header
                raise config_error(
                    TRAJECTORY_FIELD, f"{path}:{number}: not two numbers: {line.strip()!r}"
                ) from None
            first = False
            if len(values) != 2:
                raise config_error(
                    TRAJECTORY_FIELD,
                    f"{path}:{number}: expected 2 columns (time s, position R), got {len(values)}",
                )
            rows.append((values[0], values[1]))
            if len(rows) > MAX_SAMPLES:
                raise config_error(TRAJECTORY_FIELD, f"{path}: more than {MAX_SAMPLES} samples")
    if not rows:
        raise config_error(TRAJECTORY_FIELD, f"{path}: no samples")
    return np.asarray(rows, dtype=np.float64)


def _read_numpy(path: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise config_error(TRAJECTORY_FIELD, f"{path}: not a numpy file ({err})") from None
    if isinstance(data, np.lib.npyio.NpzFile):
        with data:
            missing = [k for k in ("times_s", "positions_r") if k not in data.files]
            if missing:
                raise config_error(
                    TRAJECTORY_FIELD,
                    f"{path}: an .npz needs arrays `times_s` and `positions_r`, "
                    f"missing {missing} (has {data.files})",
                )
            return np.asarray(data["times_s"]), np.asarray(data["positions_r"])
    array = np.asarray(data)
    if array.ndim != 2 or array.shape[1] != 2:
        raise config_error(
            TRAJECTORY_FIELD,
            f"{path}: an .npy needs shape (n, 2) (time s, position R), got {array.shape}",
        )
    return array[:, 0], array[:, 1]


def load_trajectory(
    path: str | os.PathLike[str], *, axis: str | None = None, repeat: bool = False
) -> dict[str, Any]:
    """The ``flower`` section of a sampled flower trajectory read from ``path``.

    ``path`` is a CSV (two columns, time in s and the displacement along the flower's
    axis in R; a header line, blank lines and ``#`` comments allowed), an ``.npy`` of shape
    ``(n, 2)`` (the same columns) or an ``.npz`` with 1-D arrays ``times_s`` and
    ``positions_r``. The result, ``{"signal": "samples", "times_s": [...],
    "positions_r": [...]}`` (with ``axis`` and ``repeat`` if given), goes to the env as
    ``config={"flower": section}``. Between samples the flower moves linearly; after the
    last it stays there, or with ``repeat=True`` the trajectory loops (period: the last
    time). Times must start at 0 and increase strictly, positions lie in [−10, 10] R, at
    most 1,000,000 samples; a bad file is a :class:`hawkmoth_gym.ConfigError` naming
    ``flower.trajectory_file`` (unreadable, wrong shape) or ``flower.times_s[i]`` /
    ``flower.positions_r[i]`` (a bad value).
    """
    name = os.fspath(path)
    if not os.path.isfile(name):
        raise config_error(TRAJECTORY_FIELD, f"no such file: {name}")
    suffix = os.path.splitext(name)[1].lower()
    try:
        if suffix in (".npy", ".npz"):
            times, positions = _read_numpy(name)
        else:
            table = _read_csv(name)
            times, positions = table[:, 0], table[:, 1]
    except (OSError, UnicodeDecodeError) as err:
        raise config_error(TRAJECTORY_FIELD, f"{name}: cannot read ({err})") from None
    for field, values in (("flower.times_s", times), ("flower.positions_r", positions)):
        if values.ndim != 1 or not np.issubdtype(values.dtype, np.number):
            raise config_error(
                field, f"{name}: must be a 1-D array of numbers, got {values.dtype} {values.shape}"
            )
    section: dict[str, Any] = {
        "signal": "samples",
        "times_s": [float(t) for t in times],
        "positions_r": [float(x) for x in positions],
    }
    if axis is not None:
        section["axis"] = axis
    if repeat:
        section["repeat"] = True
    _check_section(section)
    return section


def _check_section(section: dict[str, Any]) -> None:
    """The core's checks of a ``samples`` section (field names ``flower.times_s[i]`` …)."""
    for field in ("times_s", "positions_r"):
        for i, value in enumerate(section[field]):
            if not math.isfinite(value):
                raise config_error(f"flower.{field}[{i}]", f"must be finite, got {value}")
    BatchEnv.normalise_config(json.dumps({"flower": section}))


def _resolve_trajectory_file(flower: dict[str, Any]) -> None:
    """Replace a ``trajectory_file`` key of ``flower`` (in place) by the file's samples."""
    path = flower.pop("trajectory_file", None)
    if path is None:
        return
    if not isinstance(path, (str, os.PathLike)):
        raise config_error(TRAJECTORY_FIELD, f"must be a path, got {path!r}")
    section = load_trajectory(path)
    for key in ("signal", "times_s", "positions_r"):
        flower[key] = section[key]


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

    ``Box(-inf, inf, (19 + n,), float32)``: the hover env's 16 + n entries, then the
    flower's position relative to the head (``obs_names``):

    ========  =====================  ==========================================  =========
    index     name                   meaning                                     unit
    ========  =====================  ==========================================  =========
    0–2       u, v, w                body velocity (body axes)                   U
    3–5       p, q, r                angular velocity (body axes)                U/c̄
    6–8       gravity_x, _y, _z      gravity direction in body axes              1
    9–10      sin_heading,           heading (yaw)                               1
              cos_heading
    11–13     error_x, _y, _z        position error from the flower (inertial)   R
    14–15     sin_phase, cos_phase   wingbeat phase                              1
    16…15+n   previous_<action>      the previous action                         [−1, 1]
    16+n…18+n flower_x, _y, _z       the flower relative to the head (inertial)  R
    ========  =====================  ==========================================  =========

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
