"""Names shared by the environments, controllers and analyses, taken from the core where it
defines them (rust/env.rs), so there is one list of each."""

from __future__ import annotations

from collections.abc import Sequence

from ._core import BatchEnv

#: The full body state of the linear models and analyses, in order: velocities u v w (U),
#: angular velocities p q r (U/c̄), 3-2-1 Euler angles roll pitch yaw (rad), position
#: X Y Z (R, NED).
STATE_NAMES: tuple[str, ...] = (
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
    "roll",
    "pitch",
    "yaw",
    "X",
    "Y",
    "Z",
)
#: The six disturbance sets of MODEL.md §6, in the study's order (the CLI's keys).
MODE_NAMES: tuple[str, ...] = (
    "longitudinal_1",
    "longitudinal_2",
    "longitudinal_3",
    "lateral_1",
    "lateral_2",
    "lateral_3",
)
#: Observation entries before the previous action (rust/env.rs ``BASE_OBS_NAMES``).
BASE_OBS_NAMES: tuple[str, ...] = tuple(BatchEnv.base_obs_names())
#: Action names of each action set by its configuration name (rust/env.rs ``ActionSet``).
ACTION_NAMES: dict[str, tuple[str, ...]] = {
    name: tuple(actions) for name, actions in BatchEnv.action_sets()
}
#: The same, by action dimension (the sets have distinct sizes).
ACTION_NAMES_BY_DIM: dict[int, tuple[str, ...]] = {len(a): a for a in ACTION_NAMES.values()}


def obs_names_for(action_names: Sequence[str]) -> list[str]:
    """The observation names of an env with these actions."""
    return [*BASE_OBS_NAMES, *(f"previous_{a}" for a in action_names)]
