"""Every exception hawkmoth_gym raises, in one leaf module (it imports only the core).

The core's classes (raised from Rust and from Python alike) are re-exported here; the
Python-side ones are defined here. Each is a :class:`HawkmothError` and, where Python has
a built-in for the same failure, also that built-in, so ``except ValueError`` or
``except TypeError`` written for any Python library still works::

    HawkmothError(Exception)
    ├── ConfigError(HawkmothError, ValueError)          a configuration value or a call
    │   │                                               argument; ``field`` names it
    │   ├── ConfigTypeError(ConfigError, TypeError)     a value of the wrong type
    │   ├── UnexpectedKeywordError(ConfigError, TypeError)
    │   │                                               a keyword no env takes
    │   └── VectorKwargsError(ConfigError, gymnasium.error.Error)
    │                                                   make_vec's vector_kwargs
    ├── InvalidActionError(HawkmothError, ValueError)
    ├── InvalidStateError(HawkmothError, ValueError)
    ├── InvalidIndexError(HawkmothError, IndexError)
    ├── SimulationDivergedError(HawkmothError, RuntimeError)
    ├── NotConvergedError(HawkmothError, RuntimeError)
    │   └── RiccatiError                                no stabilising Riccati solution
    ├── EnvClosedError(HawkmothError, RuntimeError)
    ├── InternalError(HawkmothError, RuntimeError)
    ├── CorruptFileError(HawkmothError, ValueError)     a saved file unreadable (``path``)
    ├── OutputPathError(HawkmothError, ValueError)      an output path not writable
    ├── PolicyNotFoundError(HawkmothError, FileNotFoundError)
    ├── PolicyMismatchError(HawkmothError, ValueError)
    └── TrainingConfigError(HawkmothError, ValueError)
"""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium.error

from ._core import (
    ConfigError,
    EnvClosedError,
    HawkmothError,
    InternalError,
    InvalidActionError,
    InvalidIndexError,
    InvalidStateError,
    NotConvergedError,
    SimulationDivergedError,
)

_FIELD = re.compile(r"invalid configuration `([^`]*)`: ")
_KEYWORD = re.compile(r"unexpected keyword argument '([^']*)'")


class ConfigTypeError(ConfigError, TypeError):
    """A configuration value or argument of the wrong type (a string where a number
    belongs, ...): a :class:`ConfigError` that is also the ``TypeError`` Python raises
    for it. ``field`` names the value."""

    def __init__(self, message: str = "", *args: object) -> None:
        super().__init__(message, *args)
        # re-created from its message alone (gymnasium.make re-raises TypeErrors so)
        found = _FIELD.search(str(message))
        self.field = found.group(1) if found else None
        self.reason = str(message)[found.end() :] if found else str(message)


class UnexpectedKeywordError(ConfigError, TypeError):
    """A keyword that no environment takes (``HawkmothHoverEnv(frameskip=1)``): worded as
    Python words it ("... got an unexpected keyword argument 'frameskip'"), so code that
    falls back on that ``TypeError`` (TorchRL's ``GymEnv``) works. ``field`` is the
    keyword."""

    def __init__(self, message: str = "", *args: object) -> None:
        super().__init__(message, *args)
        found = _KEYWORD.search(str(message))
        self.field = found.group(1) if found else None
        self.reason = str(message)


class VectorKwargsError(ConfigError, gymnasium.error.Error):
    """``gymnasium.make_vec(..., vector_kwargs=...)`` with keys the native vector env does
    not take (also Gymnasium's own ``gymnasium.error.Error``, which it raises for
    ``vector_kwargs`` it cannot pass)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"invalid configuration `{field}`: {reason}")
        self.field, self.reason = field, reason


class CorruptFileError(HawkmothError, ValueError):
    """A saved file (policy, normaliser, checkpoint, JSON) is truncated, unreadable or not
    the one its manifest names. ``path`` is the file."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = Path(path)
        super().__init__(f"{self.path}: {reason}")


class OutputPathError(HawkmothError, ValueError):
    """An output path cannot be written (checked before any work). ``path`` is the path,
    ``option`` the option that gave it (e.g. ``--json``)."""

    def __init__(self, option: str, path: str | Path, reason: str) -> None:
        self.option, self.path = option, Path(path)
        super().__init__(f"{option} {self.path}: {reason}")


class RiccatiError(NotConvergedError):
    """The discrete algebraic Riccati equation has no stabilising solution we could find."""


class PolicyNotFoundError(HawkmothError, FileNotFoundError):
    """A tracking policy that does not exist (``field``: ``controller``)."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.field = "controller"
        self.reason = message


class PolicyMismatchError(HawkmothError, ValueError):
    """A policy whose observation or action space is not the flower env's
    (``field``: ``controller``)."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.field = "controller"
        self.reason = message


class TrainingConfigError(HawkmothError, ValueError):
    """An invalid training configuration; the message names the key."""


def config_error(field: str, reason: str) -> ConfigError:
    """A :class:`ConfigError` "invalid configuration `field`: reason" with its ``field``
    and ``reason`` attributes set (the form of the core's own)."""
    err = ConfigError(f"invalid configuration `{field}`: {reason}")
    err.field, err.reason = field, reason
    return err


def config_type_error(field: str, reason: str) -> ConfigTypeError:
    """:func:`config_error` for a value of the wrong type (also a ``TypeError``)."""
    err = ConfigTypeError(f"invalid configuration `{field}`: {reason}")
    err.field, err.reason = field, reason
    return err


def unexpected_keyword(owner: str, keyword: str) -> UnexpectedKeywordError:
    """The error for keyword ``keyword`` that ``owner`` (``"HawkmothHoverEnv.__init__()"``)
    does not take."""
    err = UnexpectedKeywordError(f"{owner} got an unexpected keyword argument {keyword!r}")
    err.field = keyword
    return err


def invalid_action(field: str, reason: str) -> InvalidActionError:
    """An :class:`InvalidActionError` "invalid action `field`: reason" (``field`` and
    ``reason`` set)."""
    err = InvalidActionError(f"invalid action `{field}`: {reason}")
    err.field, err.reason = field, reason
    return err


def invalid_state(field: str, reason: str) -> InvalidStateError:
    """An :class:`InvalidStateError` "invalid state `field`: reason", worded as the core
    words it (``field`` and ``reason`` set)."""
    err = InvalidStateError(f"invalid state `{field}`: {reason}")
    err.field, err.reason = field, reason
    return err


__all__ = [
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
    "PolicyMismatchError",
    "PolicyNotFoundError",
    "RiccatiError",
    "SimulationDivergedError",
    "TrainingConfigError",
    "UnexpectedKeywordError",
    "VectorKwargsError",
    "config_error",
    "config_type_error",
    "invalid_action",
    "invalid_state",
    "unexpected_keyword",
]
