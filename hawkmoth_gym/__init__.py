"""hawkmoth-gym: fully coupled multibody flight dynamics of the hovering hawkmoth
*Manduca sexta*, with Gymnasium environments for learning flight control.

The physics core is the compiled extension :mod:`hawkmoth_gym._core` (Rust); this package
is the thin Python layer on it.

Exceptions: every one this package raises is a :class:`HawkmothError`, defined in (or
re-exported by) :mod:`hawkmoth_gym.errors`, which draws the whole tree. The core's
(``ConfigError``, ``InvalidActionError``, ``InvalidStateError``, ``InvalidIndexError``,
``SimulationDivergedError``, ``NotConvergedError``, ``EnvClosedError``, ``InternalError``)
come out of Rust and Python alike; each is also the matching built-in (``ValueError``,
``IndexError``, ``RuntimeError``), and ``ConfigTypeError`` / ``UnexpectedKeywordError``
are also ``TypeError``. Every error of a bad input names the input in ``field``; no Rust
panic reaches Python as ``PanicException`` (see docs/reliability.md).
"""

import gymnasium

from ._core import __version__ as __version__
from .errors import (
    ConfigError,
    ConfigTypeError,
    CorruptFileError,
    EnvClosedError,
    HawkmothError,
    InternalError,
    InvalidActionError,
    InvalidIndexError,
    InvalidStateError,
    NotConvergedError,
    OutputPathError,
    SimulationDivergedError,
    UnexpectedKeywordError,
)
from .vector import install_make_vec_vector_kwargs

ENV_ID = "HawkmothHover-v0"
FLOWER_ENV_ID = "HawkmothFlowerTrack-v0"
CRUISE_ENV_ID = "HawkmothCruise-v0"


def _register() -> None:
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="hawkmoth_gym.env:HawkmothHoverEnv",
            vector_entry_point="hawkmoth_gym.vector:HawkmothVectorEnv",
        )
    if FLOWER_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=FLOWER_ENV_ID,
            entry_point="hawkmoth_gym.flower:HawkmothFlowerTrackEnv",
            vector_entry_point="hawkmoth_gym.flower:HawkmothFlowerTrackVectorEnv",
        )
    if CRUISE_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=CRUISE_ENV_ID,
            entry_point="hawkmoth_gym.cruise:HawkmothCruiseEnv",
            vector_entry_point="hawkmoth_gym.cruise:HawkmothCruiseVectorEnv",
        )
    install_make_vec_vector_kwargs()


_register()

__all__ = [
    "CRUISE_ENV_ID",
    "ENV_ID",
    "FLOWER_ENV_ID",
    "ConfigError",
    "ConfigTypeError",
    "CorruptFileError",
    "EnvClosedError",
    "HawkmothError",
    "InternalError",
    "InvalidActionError",
    "InvalidIndexError",
    "InvalidStateError",
    "NotConvergedError",
    "OutputPathError",
    "SimulationDivergedError",
    "UnexpectedKeywordError",
    "__version__",
]
