"""``hawkmoth damping``: the single-DOF passive-damping experiment (MODEL.md §7).

The study's experiment, on our model:

- **Kinematics**: the study's simplified sinusoidal set (MODEL.md §3; the model TOML
  ``[kinematics.law] kind = "sinusoidal"`` with its default parameters, f = 29.46 Hz).
- **One DOF at a time**: exactly one DOF of the stroke-plane frame is free — translation
  along x_sp, y_sp, z_sp (u, v, w) or rotation about them (p, q, r), axes through the body
  centre of mass (``Simulator.set_constraint``); the other five are held (their velocities
  stay exactly zero).
- **Initial velocity** along (or about) the free axis, from the hover reference attitude
  (body x horizontal) at rest otherwise: ±0.1, ±0.2, ±0.3 U for translations,
  ±0.05, ±0.10, ±0.15 U/c̄ for rotations (table N: U = 2.81 m/s, U/c̄ = 155 rad/s). The
  simulation starts at t = 0, mid-stroke of the sinusoidal set (φ = φ_amp sin 2πft is 0
  there; its stroke reversals fall at T/4 and 3T/4).
- **Gravity stays on**, as in the study. It acts on the free DOF: along x_sp it pulls with
  g sin β (β = 15°), about the rotation axes it acts through the wings' mass offset from the
  body centre of mass. With the zero-velocity start's aerodynamic forces it makes the
  *unperturbed* response of the longitudinal DOFs drift and oscillate with the wingbeat
  (u settles near +0.32 U, q near +0.5 U/c̄ — the sinusoidal set carries a net nose-up
  moment, so the body pitches round about 0.42 times per wingbeat). So for u, w and q the
  response analysed is the run minus the unperturbed (zero-initial-velocity) run of the
  same DOF (:data:`BASELINE_SUBTRACTED`). For v, p and r the unperturbed run stays at zero
  by the mirror symmetry of the kinematics and nothing is subtracted. That is the ``free``
  reference (``--reference free``).
- **The trimmed reference** (``--reference trimmed``, the default): the sinusoidal set's
  unstated mean stroke angle and mean feathering angle are trimmed first
  (:func:`trim_sinusoidal`: the held body's wingbeat-mean Fx and My vanish; Fz against the
  weight is reported), q with its own orbit trim (:func:`trim_pitch_orbit`); every DOF then
  runs about its periodic orbit (:func:`periodic_start`), perturbed runs start there plus
  the perturbation, and the reference run is subtracted for every DOF. The reference's
  drift over the window relative to the smallest perturbation is checked against
  :data:`DRIFT_LIMIT` (:func:`reference_drift`); what stays unbalanced is said per DOF.
- **t_half** (``--t-half-method``): ``fit``, an exponential or damped oscillation fitted
  to the wingbeat means with a confidence interval (:mod:`.decay`; for p and q the rate's
  own decay with gravity's moment on the turned body regressed out,
  :data:`ATTITUDE_MODE_DOFS`), or ``first-crossing``, below; every run carries both.
- **Measures**, per run, on the response in nondimensional units against time in
  wingbeats (:mod:`.signals`): the first-crossing t_half, the time for the envelope
  (largest |response| per wingbeat, refined between the ripple's crests) to fall to half
  its initial value (the
  first wingbeat's largest |response|), timed from the instant of that value — t = 0 for
  every DOF but p, whose first crest comes about 0.3 wingbeats in (the roll rate first
  rises as the wings' roll inertia changes over the stroke); in wingbeats (the run's
  ``t_half_from`` says where the halving starts); and the main frequency of the
  response (the strongest spectral peak of the detrended, Hann-windowed, zero-padded FFT
  with at least :data:`MIN_CYCLES` cycles in the window — slower content is the decay
  itself), as a multiple of f.
- **Summary** per DOF: the mean t_half over its six runs; for w separately over the
  ascending and over the descending starts.

**Which w is ascending.** The inertial frame is NED (Z down); z_sp = (−sin β, 0, cos β)
in body axes points down and slightly backward at the hover attitude. A positive w moves
the body along +z_sp, i.e. *down*: **w > 0 is descending, w < 0 ascending**. The code
derives this from the DOF axis and the attitude (the sign of the inertial Z velocity at
the start, Z down), not from a literal.

Units in the result: ``initial`` in U (translations) or U/c̄ (rotations), times in
wingbeats (T = 1/f), frequencies as multiples of f (and in Hz under ``_hz`` keys). SI
values carry ``_si``/``_s``/``_hz`` suffixes.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .._core import SimulationDivergedError, Simulator, quat_rotate
from ..model import DEFAULT_MODEL, ModelSpec, merge_document
from .decay import DecayFit, fit_decay, fit_rate_with_attitude, pooled_interval, wingbeat_means
from .signals import envelope, half_life_interval, main_frequencies

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef, import-not-found]

#: The six stroke-plane DOFs, in the study's order.
DOFS: tuple[str, ...] = ("u", "v", "w", "p", "q", "r")
#: Translational DOFs (initial velocity in U); the others are rotations (in U/c̄).
TRANSLATIONS: tuple[str, ...] = ("u", "v", "w")
#: Initial speeds of the translations, U (each used with both signs).
TRANSLATION_INITIAL_U: tuple[float, ...] = (0.1, 0.2, 0.3)
#: Initial angular speeds of the rotations, U/c̄ (each used with both signs).
ROTATION_INITIAL_U_OVER_CBAR: tuple[float, ...] = (0.05, 0.10, 0.15)
#: DOFs whose unperturbed (zero-initial-velocity) response is subtracted (MODEL.md §7).
BASELINE_SUBTRACTED: tuple[str, ...] = ("u", "w", "q")
#: Default length of every run, wingbeats. The slowest DOF (v) halves after ≈ 18
#: wingbeats at the default settings; 30 leaves room and resolves the main frequency.
DEFAULT_WINGBEATS = 30
#: Default RK4 steps per wingbeat (docs/conventions.md: 160 for analyses).
DEFAULT_STEPS_PER_WINGBEAT = 160
#: A main frequency must make at least this many cycles in the run's window (below, the
#: spectrum is the decay trend itself, not an oscillation).
MIN_CYCLES = 4.0

_VEL = slice(7, 10)
_OMEGA = slice(10, 13)


# --- model configuration ----------------------------------------------------------------


def _read_table(config: str, table: str) -> dict[str, Any]:
    """The table ``table`` (dotted path) of the model TOML ``config``, read by a TOML
    library; an absent table is empty."""
    node: Any = tomllib.loads(config)
    for part in table.split("."):
        node = node.get(part, {}) if isinstance(node, dict) else {}
    return node if isinstance(node, dict) else {}


def damping_config(
    steps_per_wingbeat: int = DEFAULT_STEPS_PER_WINGBEAT, model: ModelSpec = DEFAULT_MODEL
) -> str:
    """The model TOML of the experiment: the default model with the study's sinusoidal
    kinematics (its default parameters) and ``steps_per_wingbeat`` RK4 steps per wingbeat,
    then the preset and overrides of ``model``. Gravity and aerodynamics stay on."""
    if steps_per_wingbeat < 2 or steps_per_wingbeat % 2:
        raise ValueError(f"steps_per_wingbeat must be even and >= 2, got {steps_per_wingbeat}")
    doc = json.loads(Simulator().config_json())  # the default model, in the core's form
    doc["kinematics"]["law"] = {"kind": "sinusoidal"}
    doc["integration"]["steps_per_wingbeat"] = int(steps_per_wingbeat)
    # the core validates the document and fills in the sinusoidal set's defaults
    return model.apply(Simulator(json.dumps(doc)).config())


# --- configuration edits and stepping (each behind one function) -------------------------


def with_values(config: str, patch: Mapping[str, Any]) -> str:
    """``config`` (a model TOML) with the nested tables of ``patch`` merged in, as the
    core's normalised TOML (the core validates it: a bad value raises ConfigError)."""
    doc = tomllib.loads(config)
    merge_document(doc, patch)
    return Simulator(json.dumps(doc)).config()


def _trajectory(sim: Simulator, n: int) -> np.ndarray:
    """The states of ``sim`` at its current step and after each of the next ``n`` steps,
    ``(n + 1, 13)``."""
    run = sim.trajectory(n)  # in one call, bit for bit what step(1) in a loop gives
    if run["diverged_s"] is not None:
        raise SimulationDivergedError(f"the damping run diverged at t = {run['diverged_s']:.6g} s")
    return np.asarray(run["state"], dtype=np.float64)


# --- the sinusoidal set's own hover trim ---------------------------------------------------


def held_loads(config: str) -> dict[str, Any]:
    """The wingbeat-mean aerodynamic force (W) and moment (W c̄, about the body centre of
    mass) in body axes with the body held at rest at the hover reference attitude, and the
    weight in body axes (W) there. The wings' inertial loads average to zero over a cycle
    at rest."""
    sim = Simulator(config)
    units = sim.units()
    rest = np.zeros(13)
    rest[3] = 1.0
    n = int(sim.steps_per_wingbeat)
    f = np.zeros(3)
    m = np.zeros(3)
    for _ in range(n):
        sim.state = rest
        d = sim.diagnostics()
        f += d["aero_force_body_n"]
        m += d["aero_moment_body_nm"]
        sim.step(1)
    # the hover reference attitude is the identity: the weight points along body z (NED)
    gravity = (0.0, 0.0, 1.0)
    return {
        "force_W": (f / n / units["force_n"]).tolist(),
        "moment_Wc": (m / n / units["moment_nm"]).tolist(),
        "weight_W": [float(v) for v in gravity],
    }


def dof_load(config: str, dof: str) -> float:
    """The wingbeat-mean load on ``dof`` with the body held (:func:`held_loads`): the
    force along its axis, weight included (W), or the moment about it (W c̄)."""
    loads = held_loads(config)
    axis = np.asarray(Simulator(config).dof_axis(dof))
    if dof in TRANSLATIONS:
        return float((np.asarray(loads["force_W"]) + np.asarray(loads["weight_W"])) @ axis)
    return float(np.asarray(loads["moment_Wc"]) @ axis)


#: The trim's unknowns: the sinusoidal set's mean stroke angle and mean feathering angle
#: (``[kinematics.law]`` fields, degrees), which the study does not state.
TRIM_FIELDS: tuple[str, ...] = ("stroke_mean_deg", "feathering_mean_deg")
#: Newton's tolerance of the trim (W and W c̄).
TRIM_TOLERANCE = 1e-12


def _law(config: str, values: Sequence[float] | np.ndarray) -> str:
    law = {k: float(v) for k, v in zip(TRIM_FIELDS, values, strict=True)}
    return with_values(config, {"kinematics": {"law": law}})


def trim_sinusoidal(config: str, dof: str | None = None) -> dict[str, Any]:
    """Trims the sinusoidal set of ``config``: its mean stroke angle and mean feathering
    angle so that, with the body held at rest, the wingbeat-mean Fx (body axes) and My
    vanish (``dof`` given, a translation: the force along that DOF's axis, weight included,
    in place of Fx — the DOF's own balance). Newton with forward-difference Jacobians.

    Returns:
        ``converged``, ``residual`` (largest |load|, W or W c̄), the two values
        (degrees), ``Fz_W`` (the net downward force, weight included: 0 when the lift
        carries the weight), ``lift_to_weight``, the other loads, ``iterations``,
        ``balances`` (what was zeroed) and ``config`` (the trimmed model TOML).
    """
    law = _read_table(config, "kinematics.law")
    if law.get("kind") != "sinusoidal":
        raise ValueError("trim_sinusoidal needs the sinusoidal kinematics")
    axis = None if dof is None else np.asarray(Simulator(config).dof_axis(dof))
    if dof is not None and dof not in TRANSLATIONS:
        raise ValueError(f"a per-DOF trim balances a translation, got {dof!r}")

    def loads(x: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        held = held_loads(_law(config, x))
        f = np.asarray(held["force_W"])
        first = f[0] if axis is None else float((f + np.asarray(held["weight_W"])) @ axis)
        return np.array([first, held["moment_Wc"][1]]), held

    x = np.array([float(law.get(k, 0.0 if k == "stroke_mean_deg" else 90.0)) for k in TRIM_FIELDS])
    r, held = loads(x)
    iterations = 0
    for iterations in range(1, 21):  # noqa: B007 - the count is reported
        if np.max(np.abs(r)) < TRIM_TOLERANCE:
            break
        jac = np.empty((2, 2))
        h = 1e-3
        for j in range(2):
            xp = x.copy()
            xp[j] += h
            jac[:, j] = (loads(xp)[0] - r) / h
        try:
            dx = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            break
        dx *= min(1.0, 20.0 / max(float(np.max(np.abs(dx))), 1e-300))  # ≤ 20° a step
        x = x + dx
        r, held = loads(x)
    f = held["force_W"]
    return {
        "converged": bool(np.max(np.abs(r)) < 1e-9),
        "residual": float(np.max(np.abs(r))),
        **{k: float(v) for k, v in zip(TRIM_FIELDS, x, strict=True)},
        "balances": ["Fx" if dof is None else f"force along {dof}", "My"],
        "Fx_W": float(f[0]),
        "Fz_W": float(f[2] + 1.0),
        "My_Wc": float(held["moment_Wc"][1]),
        "lift_to_weight": float(-f[2]),
        "iterations": iterations,
        "config": _law(config, x),
    }


# --- one run ------------------------------------------------------------------------------


def initial_velocities(dof: str) -> list[float]:
    """The study's initial velocities of ``dof``, nondimensional (U or U/c̄):
    ``[+a1, +a2, +a3, −a1, −a2, −a3]``."""
    base = TRANSLATION_INITIAL_U if dof in TRANSLATIONS else ROTATION_INITIAL_U_OVER_CBAR
    return [float(a) for a in base] + [-float(a) for a in base]


def simulate(
    dof: str,
    initial: float,
    config: str,
    wingbeats: int,
    angle_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """One constrained run: ``dof`` free, started with ``initial`` (U or U/c̄) along its
    axis, everything else at the hover reference at rest; for a rotation, the body turned
    by ``angle_rad`` about the DOF's axis from the hover reference attitude.

    Returns:
        ``(t, states, axis)``: times in wingbeats (every RK4 step, ``t[0] = 0``), the state
        vectors ``[X, Y, Z, qw, qx, qy, qz, u, v, w, p, q, r]`` (SI, body axes) at those
        times, and the DOF's unit axis in body axes.
    """
    if dof not in DOFS:
        raise ValueError(f"unknown DOF {dof!r} (expected one of {' '.join(DOFS)})")
    sim = Simulator(config)
    sim.set_constraint(dof)
    axis = list(sim.dof_axis(dof))
    units = sim.units()
    state = sim.state
    a = np.asarray(axis)
    if dof in TRANSLATIONS:
        state[_VEL] = initial * units["velocity_mps"] * a
    else:
        state[_OMEGA] = initial * units["angular_velocity_radps"] * a
        if angle_rad:
            state[3:7] = [np.cos(angle_rad / 2.0), *(np.sin(angle_rad / 2.0) * a)]
    sim.state = state
    steps = sim.steps_per_wingbeat
    n = int(wingbeats) * steps
    states = _trajectory(sim, n)
    return np.arange(n + 1) / steps, states, axis


def dof_response(
    dof: str, states: np.ndarray, axis: Sequence[float], units: Mapping[str, float]
) -> np.ndarray:
    """The free DOF's velocity, nondimensional (U for u v w, U/c̄ for p q r), from states."""
    a = np.asarray(axis)
    if dof in TRANSLATIONS:
        return states[:, _VEL] @ a / units["velocity_mps"]
    return states[:, _OMEGA] @ a / units["angular_velocity_radps"]


def dof_angle(states: np.ndarray, axis: Sequence[float]) -> np.ndarray:
    """The body's turn about ``axis`` (rad) from the hover reference attitude (a rotation
    DOF's attitude: the constraint keeps it a turn about that axis)."""
    a = np.asarray(axis)
    return 2.0 * np.arctan2(states[:, 4:7] @ a, states[:, 3])


def _vertical_direction(states0: np.ndarray, axis: Sequence[float], initial: float) -> str:
    """'ascending' or 'descending' for a translation started with ``initial`` along
    ``axis``: the sign of the inertial Z velocity (NED, Z down) at the start."""
    vz = quat_rotate(states0[3:7], np.asarray(axis, dtype=np.float64) * initial)[2]
    return "ascending" if vz < 0.0 else "descending"


# --- the reference --------------------------------------------------------------------------


def periodic_start(dof: str, config: str, tolerance: float = 1e-10) -> dict[str, Any]:
    """The start of the single-DOF system's periodic orbit through the hover reference
    attitude: the DOF's velocity at t = 0 that the system returns to one wingbeat later,
    the body at the reference attitude. Newton on the one-wingbeat map with forward
    differences (the map is nearly affine: two or three iterations). For a rotation the
    orbit also returns to the reference attitude only where the moment balances on the
    orbit (:func:`trim_pitch_orbit`); :func:`reference_drift` measures it.

    Returns:
        ``velocity`` (U or U/c̄), ``angle_rad`` (0), ``residual`` (the velocity's change
        over one wingbeat, nondimensional), ``iterations``.
    """
    units = Simulator(config).units()

    def step_map(v: float) -> float:
        _, states, axis = simulate(dof, v, config, 1)
        return float(dof_response(dof, states[-1:], axis, units)[0]) - v

    v, r = 0.0, step_map(0.0)
    iterations = 0
    for iterations in range(1, 9):  # noqa: B007 - the count is reported
        if abs(r) < tolerance:
            break
        slope = (step_map(v + 1e-4) - r) / 1e-4
        if slope == 0.0:
            break
        v -= r / slope
        r = step_map(v)
    return {"velocity": float(v), "angle_rad": 0.0, "residual": abs(r), "iterations": iterations}


def trim_dof_orbit(config: str, dof: str, tolerance: float = 1e-11) -> dict[str, Any]:
    """A single-DOF system's own trim: the sinusoidal set's mean stroke angle and mean
    feathering angle, and the DOF's velocity v0 at t = 0, so that with only ``dof`` free
    the system returns to v0 after one wingbeat with a zero mean (the balance holds *on
    the orbit*, where the DOF oscillates with the wingbeat, not with the body held). The
    third equation is the held body's other balance: for q, the wingbeat-mean Fx (q's
    zero mean is its return to the hover reference attitude); for u and w, the
    wingbeat-mean My. Newton on the three equations, forward differences.

    Returns:
        :func:`trim_sinusoidal`'s keys (``Fx_W`` and ``My_Wc`` are the held body's, which
        the orbit's balance leaves) and ``v0`` (U or U/c̄; for q also as ``q0``).
    """
    if dof not in ("u", "w", "q"):
        raise ValueError(f"an orbit trim is for u, w or q, got {dof!r}")
    held = trim_sinusoidal(config)
    units = Simulator(config).units()

    def resid(x: np.ndarray) -> np.ndarray:
        cfg = _law(config, x[:2])
        loads = held_loads(cfg)
        other = loads["force_W"][0] if dof == "q" else loads["moment_Wc"][1]
        _, states, axis = simulate(dof, float(x[2]), cfg, 1)
        v = dof_response(dof, states, axis, units)
        if dof == "q":
            mean = float(dof_angle(states[-1:], axis)[0])
        else:
            mean = float(np.mean(v[:-1]))
        return np.array([other, float(v[-1]) - x[2], mean])

    x = np.array([held["stroke_mean_deg"], held["feathering_mean_deg"], 0.0])
    r = resid(x)
    iterations = 0
    for iterations in range(1, 13):  # noqa: B007 - the count is reported
        if np.max(np.abs(r)) < tolerance:
            break
        jac = np.empty((3, 3))
        for j in range(3):
            xp = x.copy()
            xp[j] += 1e-4
            jac[:, j] = (resid(xp) - r) / 1e-4
        try:
            dx = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            break
        x = x + dx * min(1.0, 20.0 / max(float(np.max(np.abs(dx[:2]))), 1e-300))
        r = resid(x)
    cfg = _law(config, x[:2])
    loads = held_loads(cfg)
    f = loads["force_W"]
    balances = (
        ["Fx", "q periodic", "pitch periodic at the reference attitude"]
        if dof == "q"
        else ["My", f"{dof} periodic", f"{dof}'s orbit mean 0"]
    )
    out = {
        "converged": bool(np.max(np.abs(r)) < 1e-9),
        "residual": float(np.max(np.abs(r))),
        **{k: float(v) for k, v in zip(TRIM_FIELDS, x[:2], strict=True)},
        "balances": balances,
        "Fx_W": float(f[0]),
        "Fz_W": float(f[2] + 1.0),
        "My_Wc": float(loads["moment_Wc"][1]),
        "lift_to_weight": float(-f[2]),
        "v0": float(x[2]),
        "iterations": iterations,
        "config": cfg,
    }
    if dof == "q":
        out["q0"] = float(x[2])
    return out


def trim_pitch_orbit(config: str, tolerance: float = 1e-11) -> dict[str, Any]:
    """q's orbit trim (:func:`trim_dof_orbit` for q): the body returns after one wingbeat
    to the same q and to the hover reference attitude, the held body's Fx still 0."""
    return trim_dof_orbit(config, "q", tolerance)


#: Largest reference drift over the window a trimmed reference may have, as a fraction of
#: the DOF's smallest perturbation.
DRIFT_LIMIT = 0.01


def reference_drift(t: np.ndarray, x: np.ndarray, perturbation: float) -> dict[str, float]:
    """How a reference run ``x`` (nondimensional, against ``t`` in wingbeats) moves over
    the window: its mean over the first and over the last wingbeat, the change between
    them and the mean over the window, each also over ``perturbation`` (> 0, the DOF's
    smallest initial velocity)."""
    first = float(np.mean(x[t <= 1.0][:-1]))
    last = float(np.mean(x[t >= t[-1] - 1.0][:-1]))
    mean = float(np.mean(x[:-1]))
    return {
        "first_wingbeat_mean": first,
        "last_wingbeat_mean": last,
        "drift": last - first,
        "drift_over_perturbation": abs(last - first) / perturbation,
        "mean": mean,
        "mean_over_perturbation": abs(mean) / perturbation,
    }


def _missing_balance(dof: str, load: float, drift: Mapping[str, float]) -> str | None:
    """What keeps ``dof``'s reference from hovering (``None``: nothing within the limit)."""
    moving = drift["drift_over_perturbation"] >= DRIFT_LIMIT
    off = drift["mean_over_perturbation"] >= DRIFT_LIMIT
    if not (moving or off):
        return None
    unit = "W" if dof in TRANSLATIONS else "W c̄"
    what = "along" if dof in TRANSLATIONS else "about"
    text = (
        f"the wingbeat-mean {'force' if dof in TRANSLATIONS else 'moment'} {what} the {dof} "
        f"axis with the body held is {load:+.3g} {unit}"
        + (" (weight included)" if dof in TRANSLATIONS else "")
    )
    if dof in ("u", "w") and abs(load) > 1e-9:
        text += (
            ": the trim balances Fx and My, not the weight (Fz ≠ 0), and the weight has a "
            f"component along {dof}"
        )
    elif dof in ("u", "w", "q"):
        text += f": the held balance is not the balance on {dof}'s orbit"
    if moving:
        text += f"; the reference drifts by {drift['drift']:+.3g} over the window"
    else:
        text += f"; the periodic reference settles at a mean {dof} of {drift['mean']:+.3g}"
    if dof in ("u", "w"):
        text += " (--per-dof-trim trims this DOF's own orbit)"
    return text


# --- the experiment -----------------------------------------------------------------------


#: Where the single-DOF runs start (``--reference``): ``trimmed``, the sinusoidal set
#: trimmed (:func:`trim_sinusoidal`) and every run about the single-DOF system's periodic
#: orbit (:func:`periodic_start`), the reference subtracted for every DOF; ``free``, the
#: set as given, every run from rest, the unperturbed run subtracted for
#: :data:`BASELINE_SUBTRACTED`.
REFERENCES: tuple[str, ...] = ("trimmed", "free")
#: How t_half is read (``--t-half-method``): ``fit``, from a fit to the wingbeat-averaged
#: response (:mod:`.decay`); ``first-crossing``, the first time the envelope falls to half
#: its initial value (:func:`.signals.half_life_interval`, the study's words).
T_HALF_METHODS: tuple[str, ...] = ("fit", "first-crossing")


def _sinusoidal_parameters(config: str) -> dict[str, Any]:
    law = _read_table(config, "kinematics.law")
    kin = _read_table(config, "kinematics")
    return {"frequency_hz": kin.get("frequency_hz"), **law}


def _mean(values: Iterable[float | None]) -> float | None:
    v = list(values)
    numbers = [x for x in v if x is not None]
    if not v or len(numbers) < len(v):
        return None
    return float(np.mean(numbers))


def _summary_keys(dofs: Sequence[str]) -> list[tuple[str, str, str | None]]:
    out: list[tuple[str, str, str | None]] = []
    for dof in dofs:
        if dof == "w":
            out += [("w_ascending", "w", "ascending"), ("w_descending", "w", "descending")]
        else:
            out.append((dof, dof, None))
    return out


#: Rotations whose turn feeds back on their rate: turning the body about x_sp or y_sp
#: (near horizontal at the hover attitude) swings the wings' mass, offset from the body
#: centre of mass, in gravity, a moment that depends on the turn. The single-DOF state is
#: then the turn and the rate, and a perturbed run excites an attitude mode beside the
#: rate's decay; their fit regresses the gravity terms out (:func:`.decay.fit_rate_with_attitude`).
#: A body turning in place meets aerodynamic and inertial loads that do not depend on its
#: attitude; about z_sp (15° from the vertical) the swing in gravity is small, and r
#: halves within a wingbeat (the one-mode fit).
ATTITUDE_MODE_DOFS: tuple[str, ...] = ("p", "q")


def _turn_terms(
    states: np.ndarray, ref_states: np.ndarray, axis: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """sin Θ and cos Θ of the turn about ``axis`` of a run, each less the reference's."""
    turn, ref = dof_angle(states, axis), dof_angle(ref_states, axis)
    return np.sin(turn) - np.sin(ref), np.cos(turn) - np.cos(ref)


def _read_t_half(
    t: np.ndarray,
    x: np.ndarray,
    turn: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[float | None, tuple[float, float] | None, DecayFit | None]:
    """(first-crossing t_half, its span, the fit) of one response; with ``turn`` (sin and
    cos terms of :func:`_turn_terms`) the fit of the rate with its attitude."""
    span = half_life_interval(t, x, period=1.0)
    crossing = None if span is None else span[1] - span[0]
    tk, yk = wingbeat_means(t, x)
    fit = None
    if turn is not None:
        fit = fit_rate_with_attitude(
            tk, yk, wingbeat_means(t, turn[0])[1], wingbeat_means(t, turn[1])[1]
        )
    return crossing, span, fit if fit is not None else fit_decay(tk, yk)


def _experiment(
    configs: Mapping[str, str],
    starts: Mapping[str, Mapping[str, float]],
    subtract: Sequence[str],
    wingbeats: int,
    method: str,
    units: Mapping[str, float],
    tick: Any,
    initials: Mapping[str, Sequence[float]] | None = None,
) -> dict[str, Any]:
    """The runs of every DOF of ``configs`` (DOF → model TOML) from ``starts`` (DOF →
    ``velocity``, ``angle_rad``), the reference run subtracted for ``subtract``."""
    f_hz = 1.0 / units["time_s"]
    fmin = MIN_CYCLES / wingbeats
    runs: list[dict[str, Any]] = []
    traces: list[np.ndarray] = []
    references: dict[str, np.ndarray] = {}
    drifts: dict[str, dict[str, float]] = {}
    axes: dict[str, list[float]] = {}
    t = np.zeros(1)
    for dof, config in configs.items():
        start = starts[dof]
        v0, angle = float(start["velocity"]), float(start["angle_rad"])
        values = list(initials[dof]) if initials is not None else initial_velocities(dof)
        t, ref_states, axis = simulate(dof, v0, config, wingbeats, angle)
        axes[dof] = axis
        ref = dof_response(dof, ref_states, axis, units)
        references[dof] = ref
        drifts[dof] = reference_drift(t, ref, min(abs(a) for a in values))
        tick()
        for initial in values:
            t, states, _ = simulate(dof, v0 + initial, config, wingbeats, angle)
            x = dof_response(dof, states, axis, units)
            if dof in subtract:
                x = x - ref
            turn = _turn_terms(states, ref_states, axis) if dof in ATTITUDE_MODE_DOFS else None
            crossing, span, fit = _read_t_half(t, x, turn)
            # a fitted half-life beyond the run is an extrapolation: not halved in the window
            t_fit = None if fit is None or (fit.t_half or math.inf) > wingbeats else fit.t_half
            t_half = t_fit if method == "fit" else crossing
            env = envelope(t, x, 1.0)
            freqs = main_frequencies(t, x, 3, fmin=fmin)
            translation = dof in TRANSLATIONS
            run: dict[str, Any] = {
                "dof": dof,
                "initial": initial,
                "t_half": t_half,
                "main_frequency_over_f": freqs[0] if freqs else None,
                "unit": "U" if translation else "U/c̄",
                "initial_si": initial
                * (units["velocity_mps"] if translation else units["angular_velocity_radps"]),
                "t_half_fit": t_fit,
                "t_half_ci": None if fit is None else fit.to_dict()["ci"],
                "fit": None if fit is None else fit.to_dict(),
                "t_half_first_crossing": crossing,
                "main_frequencies_over_f": freqs,
                "main_frequency_hz": freqs[0] * f_hz if freqs else None,
                "t_half_s": None if t_half is None else t_half * units["time_s"],
                "envelope_initial": float(env.value[0]),
                "t_half_from": None if span is None else span[0],
                "final_envelope": float(np.max(np.abs(x[t >= t[-1] - 1.0]))),
                "baseline_subtracted": dof in subtract,
            }
            if dof == "w":
                run["vertical"] = _vertical_direction(states[0], axis, initial)
            runs.append(run)
            traces.append(x)
            tick()
    return {
        "t": t,
        "runs": runs,
        "traces": traces,
        "references": references,
        "drift": drifts,
        "axes": axes,
    }


def _summaries(runs: Sequence[Mapping[str, Any]], dofs: Sequence[str]) -> dict[str, Any]:
    """Per summary key: the mean t_half of the chosen method, of each method, the fit's
    pooled interval and the runs' spread."""
    out: dict[str, dict[str, Any]] = {
        "t_half": {},
        "fit": {},
        "first-crossing": {},
        "ci": {},
        "spread": {},
    }
    for key, dof, vertical in _summary_keys(dofs):
        mine = [
            r for r in runs if r["dof"] == dof and (vertical is None or r["vertical"] == vertical)
        ]
        out["t_half"][key] = _mean(r["t_half"] for r in mine)
        out["fit"][key] = _mean(r["t_half_fit"] for r in mine)
        out["first-crossing"][key] = _mean(r["t_half_first_crossing"] for r in mine)
        chosen = [r["t_half"] for r in mine]
        out["spread"][key] = (
            None if not chosen or None in chosen else [float(min(chosen)), float(max(chosen))]
        )
        cis = [
            None if r["t_half_ci"] is None or None in r["t_half_ci"] else tuple(r["t_half_ci"])
            for r in mine
        ]
        ci = pooled_interval([r["t_half_fit"] for r in mine], cis)
        out["ci"][key] = None if ci is None else [float(ci[0]), float(ci[1])]
    return out


def run_damping(
    steps_per_wingbeat: int = DEFAULT_STEPS_PER_WINGBEAT,
    wingbeats: int = DEFAULT_WINGBEATS,
    progress: bool = True,
    dofs: Sequence[str] = DOFS,
    keep_traces: bool = False,
    model: ModelSpec = DEFAULT_MODEL,
    reference: str = "trimmed",
    t_half_method: str = "fit",
    per_dof_trim: bool = False,
    with_free_reference: bool = True,
    initials: Mapping[str, Sequence[float]] | None = None,
) -> dict[str, Any]:
    """Runs the single-DOF passive-damping experiment (see the module docstring).

    Args:
        steps_per_wingbeat: RK4 steps per wingbeat (even).
        wingbeats: length of every run, wingbeats.
        progress: show a tqdm progress bar over the runs (on stderr).
        dofs: the DOFs to run (default all six; a subset gives a partial result whose
            ``t_half`` holds only those DOFs).
        keep_traces: also return the time histories under ``"traces"`` (for
            :func:`hawkmoth_gym.stages.damping.plot_damping`; dropped by :func:`to_json`).
        model: the model's preset and overrides (:mod:`hawkmoth_gym.model`).
        reference: ``"trimmed"`` or ``"free"`` (:data:`REFERENCES`).
        t_half_method: ``"fit"`` or ``"first-crossing"`` (:data:`T_HALF_METHODS`); both
            are in every run and in ``t_half_by_method``.
        per_dof_trim: with the trimmed reference, trim u and w each on their own orbit
            (:func:`trim_dof_orbit`: periodic with a zero mean, the held My still 0).
        with_free_reference: with the trimmed reference, also run the free one and give
            its summary as ``t_half_free_reference``.
        initials: DOF → initial velocities (U or U/c̄) in place of the study's six (a
            cheaper experiment, e.g. for the calibration).

    Returns:
        The CLI contract's dict (shared/spec/CLI.md, ``hawkmoth damping``): ``units``,
        ``t_half`` per DOF (wingbeats; ``None`` if a run did not halve in the window) and
        ``runs`` (``dof``, ``initial`` in U or U/c̄, ``t_half`` in wingbeats,
        ``main_frequency_over_f``), ``t_half_ci`` (the fit's 95 % interval of the mean
        over the runs, whichever method ``t_half`` uses), ``t_half_spread`` (the runs'
        smallest and largest ``t_half``), ``reference``, ``t_half_free_reference``, plus
        extra keys documented in the result itself.
    """
    from tqdm import tqdm

    unknown = [d for d in dofs if d not in DOFS]
    if unknown:
        raise ValueError(f"unknown DOF(s) {unknown} (expected among {' '.join(DOFS)})")
    if int(wingbeats) != wingbeats or wingbeats < 2:
        raise ValueError(f"wingbeats must be a whole number >= 2, got {wingbeats}")
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    if t_half_method not in T_HALF_METHODS:
        raise ValueError(f"t_half_method must be one of {T_HALF_METHODS}, got {t_half_method!r}")
    dofs = [d for d in DOFS if d in dofs]
    wingbeats = int(wingbeats)
    config = damping_config(steps_per_wingbeat, model)
    probe = Simulator(config)
    units = probe.units()
    f_hz = 1.0 / units["time_s"]
    n_runs = sum(len(initials[d]) if initials else 6 for d in dofs) + len(dofs)
    free_too = reference == "trimmed" and with_free_reference

    started = time.perf_counter()
    bar = tqdm(total=n_runs * (2 if free_too else 1), desc="damping", unit="run",
               disable=not progress)  # fmt: skip
    ref_info: dict[str, Any] = {"kind": reference}

    def free_experiment() -> dict[str, Any]:
        """The free reference: the set as given, every run from rest."""
        return _experiment(
            {d: config for d in dofs},
            {d: {"velocity": 0.0, "angle_rad": 0.0} for d in dofs},
            [d for d in BASELINE_SUBTRACTED if d in dofs],
            wingbeats, t_half_method, units, bar.update, initials,
        )  # fmt: skip

    free_summary: dict[str, Any] | None = None
    if reference == "trimmed":
        trim = trim_sinusoidal(config)
        configs = {d: trim["config"] for d in dofs}
        per_dof: dict[str, Any] = {}
        if "q" in dofs:
            # the held body's My = 0 leaves q's reference pitching away (the moment of the
            # wingbeat-locked q oscillation): q always gets its own orbit trim
            per = trim_pitch_orbit(config)
            configs["q"] = per["config"]
            per_dof["q"] = {k: v for k, v in per.items() if k != "config"}
        if per_dof_trim:
            for d in dofs:
                if d in ("u", "w"):
                    per = trim_dof_orbit(config, d)
                    configs[d] = per["config"]
                    per_dof[d] = {k: v for k, v in per.items() if k != "config"}
        starts = {d: periodic_start(d, configs[d]) for d in dofs}
        loads = {d: dof_load(configs[d], d) for d in dofs}
        exp = _experiment(configs, starts, dofs, wingbeats, t_half_method, units, bar.update,
                          initials)  # fmt: skip
        drift = exp["drift"]
        missing = {d: _missing_balance(d, loads[d], drift[d]) for d in dofs}
        ref_info.update(
            {
                "trim": {k: trim[k] for k in TRIM_FIELDS},
                "trim_detail": {k: v for k, v in trim.items() if k != "config"},
                "per_dof_trim": per_dof,
                "periodic_start": starts,
                "held_load_on_dof": loads,
                "drift_over_perturbation": {d: drift[d]["drift_over_perturbation"] for d in dofs},
                "mean_over_perturbation": {d: drift[d]["mean_over_perturbation"] for d in dofs},
                "drift_limit": DRIFT_LIMIT,
                "drifting": [d for d in dofs if drift[d]["drift_over_perturbation"] >= DRIFT_LIMIT],
                "missing_balance": {d: m for d, m in missing.items() if m is not None},
                "detail": drift,
            }
        )
        if free_too:
            free_summary = _summaries(free_experiment()["runs"], dofs)
    else:
        exp = free_experiment()
        drift = exp["drift"]
        ref_info.update(
            {
                "trim": None,
                "drift_over_perturbation": {d: drift[d]["drift_over_perturbation"] for d in dofs},
                "mean_over_perturbation": {d: drift[d]["mean_over_perturbation"] for d in dofs},
                "drift_limit": None,
                "detail": drift,
            }
        )
    bar.close()
    elapsed = time.perf_counter() - started
    runs = exp["runs"]
    summ = _summaries(runs, dofs)
    summary = summ["t_half"]
    subtracted = list(dofs) if reference == "trimmed" else [
        d for d in BASELINE_SUBTRACTED if d in dofs
    ]  # fmt: skip
    t = exp["t"]
    result: dict[str, Any] = {
        "model": model.describe(),
        "units": "wingbeats",
        "t_half": summary,
        "runs": runs,
        "t_half_method": t_half_method,
        "t_half_ci": summ["ci"],
        "t_half_spread": summ["spread"],
        "t_half_by_method": {"fit": summ["fit"], "first-crossing": summ["first-crossing"]},
        "reference": ref_info,
        "t_half_free_reference": None if free_summary is None else free_summary["t_half"],
        "t_half_free_reference_by_method": None
        if free_summary is None
        else {"fit": free_summary["fit"], "first-crossing": free_summary["first-crossing"]},
        "t_half_s": {k: None if v is None else v * units["time_s"] for k, v in summary.items()},
        "not_halved": [
            {"dof": r["dof"], "initial": r["initial"]} for r in runs if r["t_half"] is None
        ],
        "initial_units": {"u": "U", "v": "U", "w": "U", "p": "U/c̄", "q": "U/c̄", "r": "U/c̄"},
        "w_sign": "w > 0 moves along +z_sp, downward (NED, Z down): descending; w < 0 ascending",
        "kinematics": _sinusoidal_parameters(config),
        "frequency_hz": f_hz,
        "steps_per_wingbeat": int(probe.steps_per_wingbeat),
        "window_wingbeats": wingbeats,
        "gravity": bool(_read_table(config, "physics").get("gravity", True)),
        "baseline_subtracted": subtracted,
        "baseline_last_wingbeat_mean": {
            d: float(np.mean(b[t >= t[-1] - 1.0]))
            for d, b in exp["references"].items()
            if d in subtracted
        },
        "dof_axes_body": exp["axes"],
        "units_si": {k: float(v) for k, v in units.items()},
        "elapsed_s": elapsed,
    }
    if keep_traces:
        result["traces"] = {
            "t": t,
            "runs": exp["traces"],
            "baselines": {d: b for d, b in exp["references"].items() if d in subtracted},
        }
    return result


#: The calibration's cheap experiment: per summary key, the DOF, one initial velocity
#: (U or U/c̄; the middle of the study's three) and the run's length in wingbeats (about
#: twice the study's t_half, at least 6: the fit needs the decay, not its tail).
QUICK_RUNS: dict[str, tuple[str, float, int]] = {
    "u": ("u", 0.2, 16),
    "v": ("v", 0.2, 24),
    "w_ascending": ("w", -0.2, 16),
    "w_descending": ("w", 0.2, 16),
    "p": ("p", 0.10, 6),
    "q": ("q", 0.10, 10),
    "r": ("r", 0.10, 6),
}


def quick_half_lives(config: str) -> dict[str, Any]:
    """The half-lives of the trimmed experiment, cheaply: one run per summary key
    (:data:`QUICK_RUNS`) about the same trimmed periodic references as
    :func:`run_damping` (q its own orbit trim), both readings of t_half.

    Returns:
        ``fit`` and ``first-crossing`` (key → t_half in wingbeats or ``None``), the
        largest reference ``drift_over_perturbation``, the ``trim`` values and
        ``lift_to_weight`` of the held body.
    """
    trim = trim_sinusoidal(config)
    configs = {d: trim["config"] for d in DOFS}
    configs["q"] = trim_pitch_orbit(config)["config"]
    units = Simulator(config).units()
    starts: dict[str, dict[str, Any]] = {}
    refs: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}
    out: dict[str, Any] = {"fit": {}, "first-crossing": {}}
    drift = 0.0
    for key, (dof, initial, wingbeats) in QUICK_RUNS.items():
        if dof not in starts:
            starts[dof] = periodic_start(dof, configs[dof])
        v0 = starts[dof]["velocity"]
        if (dof, wingbeats) not in refs:
            t, states, axis = simulate(dof, v0, configs[dof], wingbeats)
            refs[(dof, wingbeats)] = (dof_response(dof, states, axis, units), states)
            d = reference_drift(t, refs[(dof, wingbeats)][0], abs(initial))
            drift = max(drift, d["drift_over_perturbation"])
        ref, ref_states = refs[(dof, wingbeats)]
        t, states, axis = simulate(dof, v0 + initial, configs[dof], wingbeats)
        x = dof_response(dof, states, axis, units) - ref
        turn = _turn_terms(states, ref_states, axis) if dof in ATTITUDE_MODE_DOFS else None
        crossing, _, fit = _read_t_half(t, x, turn)
        out["fit"][key] = None if fit is None else fit.t_half
        out["first-crossing"][key] = crossing
    out["drift_over_perturbation"] = drift
    out["trim"] = {k: trim[k] for k in TRIM_FIELDS}
    out["lift_to_weight"] = trim["lift_to_weight"]
    return out


# --- output -------------------------------------------------------------------------------


def to_json(result: dict[str, Any]) -> str:
    """The result as JSON (the time histories under ``"traces"`` left out)."""
    return json.dumps(
        {k: v for k, v in result.items() if k != "traces"},
        indent=2,
        ensure_ascii=False,
        allow_nan=False,
    )


__all__ = [
    "ATTITUDE_MODE_DOFS",
    "BASELINE_SUBTRACTED",
    "DEFAULT_STEPS_PER_WINGBEAT",
    "DEFAULT_WINGBEATS",
    "DOFS",
    "DRIFT_LIMIT",
    "MIN_CYCLES",
    "QUICK_RUNS",
    "REFERENCES",
    "ROTATION_INITIAL_U_OVER_CBAR",
    "TRANSLATIONS",
    "TRANSLATION_INITIAL_U",
    "TRIM_FIELDS",
    "T_HALF_METHODS",
    "damping_config",
    "dof_angle",
    "dof_load",
    "dof_response",
    "held_loads",
    "initial_velocities",
    "periodic_start",
    "quick_half_lives",
    "reference_drift",
    "run_damping",
    "simulate",
    "to_json",
    "trim_dof_orbit",
    "trim_pitch_orbit",
    "trim_sinusoidal",
    "with_values",
]
