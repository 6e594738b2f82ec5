"""What users hand to the environments, checked and converted: actions and reset options.

**Actions.** Every env takes what ``action_space.contains`` accepts and a little more: a
list or tuple, an array of any real dtype (bool, integer, float16/32/64), strided,
Fortran-ordered or of the other byte order. float32 and float64 pass at their own
precision; every other dtype is cast to float32 (exact for the integers of the action
range). The array is copied into C order before the core reads it. A wrong shape or a
non-numeric dtype is an :class:`~hawkmoth_gym.InvalidActionError` naming ``action`` (single
env) or ``actions`` (vector envs) and the expected shape; a NaN or infinite entry names the
component (``action[2] (right_stroke_mean)``).

**Reset options** (``reset(options=...)`` of the single env, the vector env and the SB3
adapter's ``set_options``), each for the episode that reset starts (autoresets start plain
episodes, as in Gymnasium and SB3):

- ``"disturbance"``: one of the study's six disturbance sets
  (:data:`hawkmoth_gym.names.MODE_NAMES`, ``"longitudinal_1"`` … ``"lateral_3"``). The
  episode's drawn gusts, wind and pulses are replaced by that set's body-frame pulse,
  one wingbeat long, in calm air (as ``hawkmoth evaluate`` does).
- ``"disturbance_start_wingbeat"``: when that pulse starts, in wingbeats after the reset
  (≥ 0; default 0). Only together with ``"disturbance"``.
- ``"initial_perturbation"``: a displacement of the start from the hover orbit, as a
  mapping ``{state: value}`` over :data:`hawkmoth_gym.names.STATE_NAMES` (u v w in U,
  p q r in U/c̄, roll pitch yaw in rad, X Y Z in R; missing states are 0) or 12 values in
  that order. The target stays at the origin, so an X/Y/Z displacement is a position error.

On a vector env each value may instead be a sequence with one entry per environment
(``None``: nothing for that one); ``initial_perturbation`` then is a sequence of mappings /
``None`` or an array ``(num_envs, 12)``. An unknown key, a bad value or a sequence of the
wrong length is a :class:`~hawkmoth_gym.ConfigError` naming ``options.KEY``, raised before
anything is reset.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._core import InvalidActionError
from .errors import config_error, config_type_error
from .errors import invalid_action as _invalid_action
from .names import MODE_NAMES, STATE_NAMES

#: The keys ``reset(options=...)`` understands.
RESET_OPTIONS: tuple[str, ...] = (
    "disturbance",
    "disturbance_start_wingbeat",
    "initial_perturbation",
)


#: The dtypes an action passes at (native byte order; numpy's descriptors are singletons).
_PASSING_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def as_actions(action: Any, shape: tuple[int, ...], field: str) -> np.ndarray:
    """``action`` as a C-contiguous float32/float64 array of ``shape`` (see the module)."""
    if (
        type(action) is np.ndarray
        and action.dtype in _PASSING_DTYPES
        and action.shape == shape
        and action.flags.c_contiguous
    ):
        return action  # the common case, as the checks below would return it
    if isinstance(action, np.ndarray):
        a = action
    else:
        try:
            a = np.asarray(action)
        except (TypeError, ValueError) as e:
            raise _invalid_action(field, f"expected an array of shape {shape}: {e}") from None
    kind, size = a.dtype.kind, a.dtype.itemsize
    if kind == "f" and size in (4, 8):
        if not a.dtype.isnative:
            a = a.astype(a.dtype.newbyteorder("="))
    elif kind == "f" and size > 8:
        a = a.astype(np.float64)
    elif kind in "biuf":
        a = a.astype(np.float32)
    else:
        raise _invalid_action(field, f"expected real numbers, got dtype {a.dtype}")
    if a.shape != shape:
        raise _invalid_action(field, f"expected shape {shape}, got {a.shape}")
    return np.ascontiguousarray(a)


def single_env_action_error(err: InvalidActionError) -> InvalidActionError:
    """The core's error for a batch of one, without the batch's ``env 0: `` prefix."""
    field = getattr(err, "field", "")
    prefix = "env 0: "
    if not field.startswith(prefix):
        return err
    return _invalid_action(field[len(prefix) :], getattr(err, "reason", ""))


@dataclass(frozen=True)
class EnvResetOptions:
    """The reset options of one environment, checked."""

    disturbance: str | None = None
    disturbance_start_wingbeat: float = 0.0
    #: the 12 displacements of ``initial_perturbation`` (STATE_NAMES order), or None
    initial_perturbation: tuple[float, ...] | None = None

    def apply(self, core: Any, index: int, obs: np.ndarray) -> np.ndarray:
        """Applies the options to env ``index`` of ``core`` right after its reset; returns
        its observation (``obs``, or the new one after a start perturbation)."""
        if self.disturbance is not None:
            core.set_study_disturbance(index, self.disturbance, self.disturbance_start_wingbeat)
        if self.initial_perturbation is not None:
            return np.asarray(core.perturb_start(index, list(self.initial_perturbation)))
        return obs

    @property
    def empty(self) -> bool:
        return self.disturbance is None and self.initial_perturbation is None


def _per_env(value: Any, n: int | None, key: str, is_scalar) -> list[Any]:
    """``value`` for each of ``n`` envs (``n`` None: a single env, no sequence form)."""
    if n is None or is_scalar(value):
        return [value] * (1 if n is None else n)
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise config_error(f"options.{key}", f"unexpected value {value!r}")
    values = list(value)
    if len(values) != n:
        raise config_error(
            f"options.{key}", f"expected one entry per environment ({n}), got {len(values)}"
        )
    return values


def _disturbance(value: Any) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or value not in MODE_NAMES:
        raise config_error(
            "options.disturbance",
            f"unknown disturbance set {value!r}; expected one of {', '.join(MODE_NAMES)}",
        )
    return value


def _start(value: Any) -> float:
    key = "options.disturbance_start_wingbeat"
    if value is None:
        return 0.0
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise config_type_error(key, f"expected a number of wingbeats, got {value!r}")
    v = _number(value, key)
    if v < 0.0:
        raise config_error(key, f"must be finite and >= 0, got {v}")
    return v


def _perturbation(value: Any) -> tuple[float, ...] | None:
    key = "options.initial_perturbation"
    if value is None:
        return None
    out = np.zeros(len(STATE_NAMES))
    if isinstance(value, Mapping):
        for name, v in value.items():
            if name not in STATE_NAMES:
                raise config_error(
                    f"{key}.{name}", f"unknown state; expected one of {', '.join(STATE_NAMES)}"
                )
            out[STATE_NAMES.index(name)] = _number(v, f"{key}.{name}")
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise config_error(key, f"expected a mapping or 12 numbers, got {value!r}") from None
        if arr.shape != (len(STATE_NAMES),):
            raise config_error(
                key, f"expected 12 values ({', '.join(STATE_NAMES)}), got {arr.shape}"
            )
        for name, v in zip(STATE_NAMES, arr, strict=True):
            out[STATE_NAMES.index(name)] = _number(v, f"{key}.{name}")
    return tuple(float(v) for v in out)


def _number(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise config_type_error(field, f"expected a number, got {v!r:.40}")
    try:  # an int beyond the float range (10**400) overflows here, not in isfinite
        x = float(v)
    except OverflowError:
        raise config_error(
            field, f"must be finite, got an integer of {len(str(v))} digits"
        ) from None
    if not np.isfinite(x):
        raise config_error(field, f"must be finite, got {x}")
    return x


def parse_reset_options(
    options: Mapping[str, Any] | None, num_envs: int | None = None
) -> list[EnvResetOptions]:
    """Checks ``options`` and returns them per env (``num_envs`` None: the single env,
    one entry). See the module for the keys."""
    n = 1 if num_envs is None else num_envs
    if options is None:
        return [EnvResetOptions()] * n
    if not isinstance(options, Mapping):
        raise config_type_error("options", f"expected a dict, got {type(options).__name__}")
    for key in options:
        if key not in RESET_OPTIONS:
            raise config_error(
                f"options.{key}",
                f"unknown reset option; expected one of {', '.join(RESET_OPTIONS)}",
            )

    if "disturbance_start_wingbeat" in options and options.get("disturbance") is None:
        raise config_error("options.disturbance_start_wingbeat", "given without a `disturbance`")
    names = _per_env(options.get("disturbance"), num_envs, "disturbance", _is_name)
    starts = _per_env(
        options.get("disturbance_start_wingbeat"),
        num_envs,
        "disturbance_start_wingbeat",
        _is_number,
    )
    perts = _per_env(
        options.get("initial_perturbation"), num_envs, "initial_perturbation", _is_one_perturbation
    )
    return [
        EnvResetOptions(_disturbance(name), _start(start), _perturbation(pert))
        for name, start, pert in zip(names, starts, perts, strict=True)
    ]


def _is_name(v: Any) -> bool:
    return v is None or isinstance(v, str)


def _is_number(v: Any) -> bool:
    return v is None or np.ndim(v) == 0


def _is_one_perturbation(v: Any) -> bool:
    """One env's ``initial_perturbation`` (not a sequence of them)."""
    if isinstance(v, np.ndarray):
        return v.ndim != 2
    if isinstance(v, (list, tuple)):
        return all(isinstance(x, (int, float, np.number)) for x in v)
    return True
