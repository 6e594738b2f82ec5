"""Type stub of the compiled extension module ``hawkmoth_gym._core`` (rust/python.rs).

Hand-written: keep it in step with rust/python.rs.
"""

__version__: str

class HawkmothError(Exception):
    """Root of every exception raised by hawkmoth_gym."""

class ConfigError(HawkmothError, ValueError):
    """A configuration value or document is invalid; ``field`` names the offending key."""

    field: str | None
    reason: str | None

class InvalidActionError(HawkmothError, ValueError):
    """An action or control input is invalid (non-finite, wrong length, out of range)."""

    field: str | None
    reason: str | None

class InvalidStateError(HawkmothError, ValueError):
    """A state vector given to the simulator is invalid (wrong length, non-finite, ...)."""

    field: str | None
    reason: str | None

class SimulationDivergedError(HawkmothError, RuntimeError):
    """The simulation produced a non-finite state and was stopped; ``time_s`` is when, in s."""

    time_s: float | None
    reason: str | None

class NotConvergedError(HawkmothError, RuntimeError):
    """An iterative analysis (trim, Floquet, ...) did not converge; ``analysis`` names it."""

    analysis: str | None
    reason: str | None

def _raise_core_error(variant: str, a: str = "", b: str = "", time_s: float = 0.0) -> None:
    """Test hook: raise the exception that the core error ``variant`` maps to."""
