"""Names shared by the environments, controllers and analyses, taken from the core where it
defines them (rust/state.rs, rust/env/), so there is one list of each."""

from __future__ import annotations

from collections.abc import Sequence

from ._core import STATE_NAMES as _CORE_STATE_NAMES
from ._core import BatchEnv

#: The simulator's state vector ``Simulator.state``, in order (rust/state.rs
#: ``STATE_NAMES``): position X Y Z (m, NED), attitude quaternion qw qx qy qz (scalar
#: first, body → inertial), body velocity u v w (m/s), body angular velocity p q r (rad/s).
SIMULATOR_STATE_NAMES: tuple[str, ...] = tuple(_CORE_STATE_NAMES)
_POSITION = SIMULATOR_STATE_NAMES[0:3]
_RATES = SIMULATOR_STATE_NAMES[7:13]
#: The full body state of the linear models and analyses, in order: velocities u v w (U),
#: angular velocities p q r (U/c̄), 3-2-1 Euler angles roll pitch yaw (rad), position
#: X Y Z (R, NED) — the simulator's names, with Euler angles for the quaternion.
STATE_NAMES: tuple[str, ...] = (*_RATES, "roll", "pitch", "yaw", *_POSITION)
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
