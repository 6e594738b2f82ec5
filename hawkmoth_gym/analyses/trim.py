"""Hover trim (MODEL.md §7): the periodic hover orbit every other analysis starts from.

The solver is in the Rust core (``hawkmoth_gym._core.trim``, rust/analysis/trim.rs):
single shooting over one wingbeat, Newton with a central-difference Jacobian, unknowns
the trim variables and the initial longitudinal state (u₀, w₀, q₀, optionally Θ₀),
equations "the state returns after a wingbeat" and "the wingbeat means of u and w are 0".
Results are memoised per process in the core and here, so
:func:`hover_reference` is cheap after its first call (≈ 20 ms).

Default trim variables are a0 of φ, a0 of α **and the wingbeat frequency**: in our model
the measured kinematics lift at most ≈ 0.95 W whatever a0 of α is, so the study's two
variables cannot balance the weight (:func:`study_variables_attempt` shows it); the
frequency is the third, lift-setting, variable. docs/analyses.md discusses this.

``speed_mps`` (m/s, default 0) trims level forward flight in still air (:func:`solve_trim`):
the orbit's mean body velocities are those of the speed seen from the body. V = 0 is the
hover trim itself, bit for bit. At V ≠ 0 the trim starts from the hover trim and solves
:data:`FORWARD_VARIABLES` (a0 of φ, the frequency) **and the body's pitch**, a0 of α held
at its hover value: the body (and with it the stroke plane) tilts to turn the force
forward, as a hawkmoth does; docs/analyses.md "Trim and stability across forward speed"
says why, and where the family ends.

``climb_mps`` (m/s, positive up, default 0; combines with ``speed_mps``) adds a commanded
mean climb rate: the command is the earth velocity (V, 0, −W) north-east-down, trimmed the
same way (from the hover trim, :data:`FORWARD_VARIABLES` and the pitch); W = 0 is the
level trim, bit for bit. docs/forward.md "Climbing and descending trims" has the family.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..model import DEFAULT_MODEL, ModelSpec

#: Model TOML fragments of the two kinematic sets of MODEL.md §3.
KINEMATICS_TOML = {
    "measured": "",
    "sinusoidal": '[kinematics.law]\nkind = "sinusoidal"\n',
}
#: Default trim variables (see the module docstring).
DEFAULT_VARIABLES: tuple[str, ...] = ("phi_a0", "alpha_a0", "frequency_hz")
#: The trim variables of a forward-flight trim (with the pitch free, a0 of α held at the
#: hover trim's): see the module docstring.
FORWARD_VARIABLES: tuple[str, ...] = ("phi_a0", "frequency_hz")
#: The study's trim variables.
STUDY_VARIABLES: tuple[str, ...] = ("phi_a0", "alpha_a0")
#: The study's own trim of the measured set (its model, not ours), rad.
STUDY_TRIM = {"phi_a0": 0.05964, "alpha_a0": 3.8918}
#: RK4 steps per wingbeat of the analyses (BENCHMARKS.md convergence table: ≈ 4e-6).
ANALYSIS_STEPS_PER_WINGBEAT = 160


def steps_of(model: ModelSpec, steps_per_wingbeat: int) -> int:
    """The RK4 steps per wingbeat of ``model``: its ``integration.steps_per_wingbeat``
    override if it sets one, else ``steps_per_wingbeat`` (the analysis's own choice)."""
    return int(dict(model.overrides).get("integration.steps_per_wingbeat", steps_per_wingbeat))


def model_toml(
    kinematics: str = "measured",
    steps_per_wingbeat: int | None = None,
    model: ModelSpec = DEFAULT_MODEL,
) -> str:
    """The model TOML of a kinematic set (``measured`` or ``sinusoidal``) with the preset
    and overrides of ``model`` (:mod:`hawkmoth_gym.model`)."""
    if kinematics not in KINEMATICS_TOML:
        raise ValueError(f"kinematics must be one of {sorted(KINEMATICS_TOML)}, got {kinematics!r}")
    text = KINEMATICS_TOML[kinematics]
    if steps_per_wingbeat is not None:
        text += f"\n[integration]\nsteps_per_wingbeat = {int(steps_per_wingbeat)}\n"
    return model.apply(text)


@dataclass(frozen=True)
class HoverReference:
    """A trimmed hover orbit.

    ``config_toml`` is the trimmed model. Its velocity unit U (and U/c̄) is still that of
    table N at the untrimmed frequency; its time unit T is the trimmed wingbeat period.
    ``initial_state`` the SI state ``[X, Y, Z, qw, qx, qy, qz, u, v, w, p, q,
    r]`` at t = 0, the start of a downstroke, ``result`` the core's full answer (orbit
    samples included).
    """

    kinematics: str
    config_toml: str
    initial_state: np.ndarray
    frequency_hz: float
    steps_per_wingbeat: int
    result: dict[str, Any] = field(repr=False)

    def simulator(self) -> _core.Simulator:
        """A new simulator of the trimmed model at the orbit's start (t = 0)."""
        sim = _core.Simulator(self.config_toml)
        sim.state = self.initial_state
        return sim

    @property
    def units(self) -> dict[str, float]:
        """Table N units of the trimmed model (``velocity_mps``, ``time_s``, …)."""
        return _core.Simulator(self.config_toml).units()

    @property
    def period_s(self) -> float:
        """One wingbeat of the trimmed kinematics, s."""
        return 1.0 / self.frequency_hz


def solve_trim(
    kinematics: str,
    variables: tuple[str, ...],
    steps_per_wingbeat: int,
    free_pitch: bool,
    model: ModelSpec,
    speed_mps: float,
    climb_mps: float = 0.0,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The core's trim at ``speed_mps`` (m/s) and ``climb_mps`` (m/s, up) and the hover
    trim it started from (the common step of :func:`hover_reference` and :func:`run_trim`,
    which give the defaults). "At V" below means at the command (V, W) ≠ (0, 0).

    At V = W = 0: the trim of ``variables`` (``free_pitch``) itself, and ``None``. At V ≠ 0 with
    the default variables and pitch: the hover trim, then from its kinematics the trim of
    :data:`FORWARD_VARIABLES` with the pitch free at V; otherwise the trim of
    ``variables`` at V from the configured kinematics (what the caller asked for)."""
    toml = model_toml(kinematics, steps_per_wingbeat, model)

    def trim(
        config: str, names: tuple[str, ...], free: bool, speed: float = 0.0, climb: float = 0.0
    ) -> dict:
        return _core.trim(
            config,
            variables=list(names),
            free_pitch=free,
            steps_per_wingbeat=steps_per_wingbeat,
            speed_mps=float(speed),
            climb_mps=float(climb),
        )

    if speed_mps == 0.0 and climb_mps == 0.0:
        return trim(toml, variables, free_pitch), None
    if tuple(variables) == DEFAULT_VARIABLES and not free_pitch:
        hover = trim(toml, variables, free_pitch)
        forward = trim(hover["config"], FORWARD_VARIABLES, True, speed_mps, climb_mps)
        return forward, hover
    # other variables at V: from the configured kinematics (no hover trim needed first)
    return trim(toml, variables, free_pitch, speed_mps, climb_mps), None


@functools.lru_cache(maxsize=64)
def hover_reference(
    kinematics: str = "measured",
    variables: tuple[str, ...] = DEFAULT_VARIABLES,
    steps_per_wingbeat: int = ANALYSIS_STEPS_PER_WINGBEAT,
    free_pitch: bool = False,
    model: ModelSpec = DEFAULT_MODEL,
    speed_mps: float = 0.0,
    climb_mps: float = 0.0,
) -> HoverReference:
    """The trimmed orbit of a kinematic set and ``model`` (memoised): hover, or flight at
    the forward speed ``speed_mps`` (m/s) and climb rate ``climb_mps`` (m/s, positive up),
    still air.

    The model's ``--set integration.steps_per_wingbeat`` override, if any, takes the place
    of ``steps_per_wingbeat``.

    Raises :class:`hawkmoth_gym.NotConvergedError` if the trim does not converge.
    """
    steps_per_wingbeat = steps_of(model, steps_per_wingbeat)
    r, _ = solve_trim(
        kinematics, variables, steps_per_wingbeat, free_pitch, model, speed_mps, climb_mps
    )
    if not r["converged"]:
        what = "hover trim" if speed_mps == 0.0 else f"trim at {speed_mps:g} m/s"
        if climb_mps != 0.0:
            what = f"{'trim' if speed_mps == 0.0 else what} at a climb rate of {climb_mps:g} m/s"
        raise _core.NotConvergedError(
            f"{what} of the {kinematics} kinematics with {list(r['values'])} did not "
            f"converge: residual {r['residual']:.3e}"
        )
    return HoverReference(
        kinematics=kinematics,
        config_toml=r["config"],
        initial_state=np.asarray(r["initial_state"], dtype=np.float64),
        frequency_hz=float(r["frequency_hz"]),
        steps_per_wingbeat=steps_per_wingbeat,
        result=r,
    )


def study_variables_attempt(
    kinematics: str = "measured", model: ModelSpec = DEFAULT_MODEL
) -> dict[str, Any]:
    """The study's two-variable trim (a0 of φ and α, pitch free) in our model: the best
    point Newton reaches, with ``converged`` and the remaining residual."""
    r = _core.trim(
        model_toml(kinematics, ANALYSIS_STEPS_PER_WINGBEAT, model),
        variables=list(STUDY_VARIABLES),
        free_pitch=True,
    )
    return {
        "variables": list(STUDY_VARIABLES),
        "free_pitch": True,
        "converged": bool(r["converged"]),
        "residual": float(r["residual"]),
        "trim": dict(r["values"]),
        "mean_velocity": dict(r["mean_velocity"]),
        "orbit_lift_to_weight": float(r["orbit_lift_to_weight"]),
    }


def run_trim(
    kinematics: str = "measured",
    variables: tuple[str, ...] = DEFAULT_VARIABLES,
    free_pitch: bool = False,
    steps_per_wingbeat: int = ANALYSIS_STEPS_PER_WINGBEAT,
    model: ModelSpec = DEFAULT_MODEL,
    speed_mps: float = 0.0,
    climb_mps: float = 0.0,
) -> dict[str, Any]:
    """The ``hawkmoth trim`` result (CLI.md keys plus extras) of ``model`` at the forward
    speed ``speed_mps`` (m/s, default 0: hover) and climb rate ``climb_mps`` (m/s, positive
    up, default 0); never raises on non-convergence
    (``converged`` says it). As :func:`hover_reference`, a model that sets
    ``integration.steps_per_wingbeat`` is trimmed at that step."""
    steps_per_wingbeat = steps_of(model, steps_per_wingbeat)
    r, hover = solve_trim(
        kinematics, variables, steps_per_wingbeat, free_pitch, model, speed_mps, climb_mps
    )
    # lift_to_weight per the contract: the untrimmed *measured* kinematics
    if kinematics == "measured":
        l_w = float((r if hover is None else hover)["lift_to_weight"])
    else:
        l_w = float(_core.trim(model_toml("measured", steps_per_wingbeat, model))["lift_to_weight"])
    sim = _core.Simulator(r["config"])
    units = sim.units()
    y0 = np.asarray(r["initial_state"])
    out: dict[str, Any] = {
        "kinematics": kinematics,
        "frequency_hz": float(r["frequency_hz"]),
        "trim": {k: float(v) for k, v in r["values"].items()},
        "mean_velocity": {k: float(v) for k, v in r["mean_velocity"].items()},
        "peak_to_peak": {k: float(v) for k, v in r["peak_to_peak"].items()},
        "lift_to_weight": l_w,
        "converged": bool(r["converged"]),
        "residual": float(r["residual"]),
        "speed_mps": float(r["speed_mps"]),
        "climb_mps": float(r["climb_mps"]),
        "mean_lift_coefficient": float(r["mean_lift_coefficient"]),
        "aerodynamic_power_W": float(r["aerodynamic_power_W"]),
        "flapping_power_W": float(r["flapping_power_W"]),
        # extras
        "body_angle_deg": float(r["body_angle_deg"]),
        "rms_r2_speed_mps": float(r["rms_r2_speed_mps"]),
        "mean_earth_velocity_mps": [float(v) for v in r["mean_earth_velocity_mps"]],
        "variables": list(variables) if hover is None else list(FORWARD_VARIABLES),
        "free_pitch": free_pitch if hover is None else True,
        # a forward trim's start is the hover trim
        "untrimmed": {k: float(v) for k, v in r["initial_values"].items()},
        "initial_state": {
            "u": float(y0[7] / units["velocity_mps"]),
            "w": float(y0[9] / units["velocity_mps"]),
            "q": float(y0[11] / units["angular_velocity_radps"]),
            "pitch_deg": float(math.degrees(2.0 * math.atan2(y0[5], y0[3]))),
        },
        "iterations": int(r["iterations"]),
        "meets_one_percent_rule": bool(r["meets_one_percent_rule"]),
        "lift_to_weight_trimmed_at_rest": float(r["lift_to_weight_trimmed"]),
        "orbit_lift_to_weight": float(r["orbit_lift_to_weight"]),
        "steps_per_wingbeat": int(r["steps_per_wingbeat"]),
        "study_trim_of_its_model": dict(STUDY_TRIM),
        "model": model.describe(),
    }
    if hover is not None:
        out["started_from_hover_trim"] = {k: float(v) for k, v in hover["values"].items()}
        out["held"] = {
            k: float(v) for k, v in hover["values"].items() if k not in FORWARD_VARIABLES
        }
    hovering = speed_mps == 0.0 and climb_mps == 0.0
    if kinematics == "measured" and tuple(variables) != STUDY_VARIABLES and hovering:
        out["study_variables_in_our_model"] = study_variables_attempt(kinematics, model)
    out["_orbit"] = {"times_s": r["orbit_times"], "states": r["orbit_states"], "units": units}
    return out


def public(result: dict[str, Any]) -> dict[str, Any]:
    """The result without its private (non-JSON) keys."""
    return {k: v for k, v in result.items() if not k.startswith("_")}
