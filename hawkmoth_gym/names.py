"""Names shared by the environments, controllers and analyses, read from the core where it
defines them (rust/state.rs, rust/env/), so there is one list of each.

Action names are looked up **by action set** (:data:`ACTION_NAMES`, :func:`action_names`):
two sets (``extended`` and ``abdomen``) have 9 actions, so a dimension does not name a set.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

from ._core import STATE_NAMES as _CORE_STATE_NAMES
from ._core import TERMINATION_REASONS as _CORE_TERMINATION_REASONS
from ._core import BatchEnv, action_sets

#: The simulator's state vector ``Simulator.state``, in order (rust/state.rs
#: ``STATE_NAMES``): position X Y Z (m, NED), attitude quaternion qw qx qy qz (scalar
#: first, body → inertial), body velocity u v w (m/s), body angular velocity p q r (rad/s).
SIMULATOR_STATE_NAMES: tuple[str, ...] = tuple(_CORE_STATE_NAMES)
#: The full body state of the linear models and analyses, in order: velocities u v w (U),
#: angular velocities p q r (U/c̄), 3-2-1 Euler angles roll pitch yaw (rad), position
#: X Y Z (R, NED) — the columns of the step info's ``linear_state`` (rust/env/mod.rs
#: ``LINEAR_STATE_NAMES``).
STATE_NAMES: tuple[str, ...] = tuple(BatchEnv.linear_state_names())
#: The six disturbance sets of MODEL.md §6, in the study's order (the CLI's keys).
MODE_NAMES: tuple[str, ...] = (
    "longitudinal_1",
    "longitudinal_2",
    "longitudinal_3",
    "lateral_1",
    "lateral_2",
    "lateral_3",
)
#: Why an episode ended, by code (rust/env/termination.rs ``TerminationReason``): the
#: step info's ``termination_reason`` of the native batch is an index into this tuple.
TERMINATION_REASONS: tuple[str, ...] = tuple(_CORE_TERMINATION_REASONS)
#: Observation entries before the previous action (rust/env/observation.rs
#: ``BASE_OBS_NAMES``).
BASE_OBS_NAMES: tuple[str, ...] = tuple(BatchEnv.base_obs_names())
#: The action mapping of each action set with the default ranges, by configuration name
#: (rust/env/actions.rs ``ActionSet``): per action a dict ``name``, ``range_field`` (the
#: ``action_ranges`` key that scales it), ``range``, ``default_range``, ``unit``.
ACTION_MAPPING: dict[str, tuple[dict[str, Any], ...]] = {
    name: tuple(table) for name, table in action_sets().items()
}
#: Action names of each action set by its configuration name.
ACTION_NAMES: dict[str, tuple[str, ...]] = {
    name: tuple(a["name"] for a in table) for name, table in ACTION_MAPPING.items()
}


def action_names(action_set: str) -> tuple[str, ...]:
    """The action names of an action set (``default``, ``symmetric``, ``extended``,
    ``abdomen``); ``ValueError`` naming the sets for another name."""
    try:
        return ACTION_NAMES[action_set]
    except (KeyError, TypeError):
        raise ValueError(
            f"action_set must be one of {', '.join(ACTION_NAMES)}, got {action_set!r}"
        ) from None


def action_sets_of_dim(dim: int) -> list[str]:
    """The action sets with ``dim`` actions (two have 9)."""
    return [s for s, a in ACTION_NAMES.items() if len(a) == dim]


def obs_names_for(action_names: Sequence[str]) -> list[str]:
    """The observation names of a hover env with these actions."""
    return [*BASE_OBS_NAMES, *(f"previous_{a}" for a in action_names)]


def __getattr__(name: str) -> Any:
    if name == "ACTION_NAMES_BY_DIM":
        warnings.warn(
            "ACTION_NAMES_BY_DIM is deprecated: two action sets (extended, abdomen) have 9 "
            "actions; look names up by set with ACTION_NAMES[action_set] or action_names(). "
            "It now holds only the dimensions of a single set.",
            DeprecationWarning,
            stacklevel=2,
        )
        return {len(a): a for s, a in ACTION_NAMES.items() if len(action_sets_of_dim(len(a))) == 1}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
