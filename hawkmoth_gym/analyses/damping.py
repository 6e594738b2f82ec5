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
  simulation starts at t = 0, the start of a downstroke of the sinusoidal set.
- **Gravity stays on**, as in the study. It acts on the free DOF: along x_sp it pulls with
  g sin β (β = 15°), about the rotation axes it acts through the wings' mass offset from the
  body centre of mass. With the zero-velocity start's aerodynamic forces it makes the
  *unperturbed* response of the longitudinal DOFs drift and oscillate with the wingbeat
  (u settles near +0.32 U, q near +0.5 U/c̄ — the sinusoidal set carries a net nose-up
  moment, so the body pitches round about 0.42 times per wingbeat). So for u, w and q the
  response analysed is the run minus the unperturbed (zero-initial-velocity) run of the
  same DOF (:data:`BASELINE_SUBTRACTED`). For v, p and r the unperturbed run stays at zero
  by the mirror symmetry of the kinematics and nothing is subtracted.
- **Measures**, per run, on the response in nondimensional units against time in
  wingbeats (:mod:`.signals`): t_half, the time for the envelope (largest |response| per
  wingbeat, refined between the ripple's crests) to fall to half its initial value (the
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
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .._core import Simulator, quat_rotate
from ..model import DEFAULT_MODEL, ModelSpec
from .signals import envelope, half_life_interval, main_frequencies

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


def _table_name(line: str) -> str | None:
    s = line.strip()
    if s.startswith("[[") and s.endswith("]]"):
        return s[2:-2].strip()
    if s.startswith("[") and s.endswith("]"):
        return s[1:-1].strip()
    return None


def _replace_tables(text: str, name: str, block: str) -> str:
    """``text`` (TOML) with the table ``name`` and its sub-tables replaced by ``block``."""
    out: list[str] = []
    inside = False
    inserted = False
    for line in text.splitlines():
        table = _table_name(line)
        if table is not None:
            inside = table == name or table.startswith(name + ".")
            if inside and not inserted:
                out.extend(block.rstrip("\n").splitlines())
                out.append("")
                inserted = True
        if not inside:
            out.append(line)
    if not inserted:
        out.extend(["", *block.rstrip("\n").splitlines()])
    return "\n".join(out) + "\n"


def _set_key(text: str, table: str, key: str, value: str) -> str:
    """``text`` (TOML) with ``key = value`` in ``[table]`` (added if missing)."""
    lines = text.splitlines()
    current: str | None = None
    header: int | None = None
    for i, line in enumerate(lines):
        name = _table_name(line)
        if name is not None:
            current = name
            if name == table:
                header = i
            continue
        if current == table and line.split("=", 1)[0].strip() == key:
            lines[i] = f"{key} = {value}"
            return "\n".join(lines) + "\n"
    if header is None:
        lines.extend(["", f"[{table}]", f"{key} = {value}"])
    else:
        lines.insert(header + 1, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def _read_table(text: str, table: str) -> dict[str, Any]:
    """The plain ``key = value`` entries (numbers, booleans, strings) of ``[table]``."""
    values: dict[str, Any] = {}
    current: str | None = None
    for line in text.splitlines():
        name = _table_name(line)
        if name is not None:
            current = name
            continue
        if current != table or "=" not in line:
            continue
        key, raw = (s.strip() for s in line.split("=", 1))
        if raw in ("true", "false"):
            values[key] = raw == "true"
        elif raw.startswith('"') and raw.endswith('"'):
            values[key] = raw[1:-1]
        else:
            try:
                values[key] = int(raw)
            except ValueError:
                try:
                    values[key] = float(raw)
                except ValueError:
                    values[key] = raw
    return values


def damping_config(
    steps_per_wingbeat: int = DEFAULT_STEPS_PER_WINGBEAT, model: ModelSpec = DEFAULT_MODEL
) -> str:
    """The model TOML of the experiment: the default model with the study's sinusoidal
    kinematics (its default parameters) and ``steps_per_wingbeat`` RK4 steps per wingbeat,
    then the preset and overrides of ``model``. Gravity and aerodynamics stay on."""
    if steps_per_wingbeat < 2 or steps_per_wingbeat % 2:
        raise ValueError(f"steps_per_wingbeat must be even and >= 2, got {steps_per_wingbeat}")
    text = _replace_tables(
        Simulator.default_config(), "kinematics.law", '[kinematics.law]\nkind = "sinusoidal"\n'
    )
    text = _set_key(text, "integration", "steps_per_wingbeat", str(int(steps_per_wingbeat)))
    # the core validates the document and fills in the sinusoidal set's defaults
    return model.apply(Simulator(text).config())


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
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """One constrained run: ``dof`` free, started with ``initial`` (U or U/c̄) along its
    axis, everything else at the hover reference at rest.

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
    if dof in TRANSLATIONS:
        state[_VEL] = initial * units["velocity_mps"] * np.asarray(axis)
    else:
        state[_OMEGA] = initial * units["angular_velocity_radps"] * np.asarray(axis)
    sim.state = state
    steps = sim.steps_per_wingbeat
    n = int(wingbeats) * steps
    states = np.empty((n + 1, state.size))
    states[0] = sim.state
    for i in range(1, n + 1):
        sim.step(1)
        states[i] = sim.state
    return np.arange(n + 1) / steps, states, axis


def dof_response(dof: str, states: np.ndarray, axis: Sequence[float], units: dict) -> np.ndarray:
    """The free DOF's velocity, nondimensional (U for u v w, U/c̄ for p q r), from states."""
    a = np.asarray(axis)
    if dof in TRANSLATIONS:
        return states[:, _VEL] @ a / units["velocity_mps"]
    return states[:, _OMEGA] @ a / units["angular_velocity_radps"]


def _vertical_direction(states0: np.ndarray, axis: Sequence[float], initial: float) -> str:
    """'ascending' or 'descending' for a translation started with ``initial`` along
    ``axis``: the sign of the inertial Z velocity (NED, Z down) at the start."""
    vz = quat_rotate(states0[3:7], np.asarray(axis, dtype=np.float64) * initial)[2]
    return "ascending" if vz < 0.0 else "descending"


# --- the experiment -----------------------------------------------------------------------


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


def run_damping(
    steps_per_wingbeat: int = DEFAULT_STEPS_PER_WINGBEAT,
    wingbeats: int = DEFAULT_WINGBEATS,
    progress: bool = True,
    dofs: Sequence[str] = DOFS,
    keep_traces: bool = False,
    model: ModelSpec = DEFAULT_MODEL,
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

    Returns:
        The CLI contract's dict (shared/spec/CLI.md, ``hawkmoth damping``): ``units``,
        ``t_half`` per DOF (wingbeats; ``None`` if a run did not halve in the window) and
        ``runs`` (``dof``, ``initial`` in U or U/c̄, ``t_half`` in wingbeats,
        ``main_frequency_over_f``), plus extra keys documented in the result itself.
    """
    from tqdm import tqdm

    unknown = [d for d in dofs if d not in DOFS]
    if unknown:
        raise ValueError(f"unknown DOF(s) {unknown} (expected among {' '.join(DOFS)})")
    if int(wingbeats) != wingbeats or wingbeats < 2:
        raise ValueError(f"wingbeats must be a whole number >= 2, got {wingbeats}")
    dofs = [d for d in DOFS if d in dofs]
    config = damping_config(steps_per_wingbeat, model)
    probe = Simulator(config)
    units = probe.units()
    f_hz = 1.0 / units["time_s"]
    fmin = MIN_CYCLES / wingbeats
    jobs: list[tuple[str, float]] = [(d, 0.0) for d in dofs if d in BASELINE_SUBTRACTED]
    jobs += [(d, a) for d in dofs for a in initial_velocities(d)]

    started = time.perf_counter()
    baselines: dict[str, np.ndarray] = {}
    runs: list[dict[str, Any]] = []
    run_traces: list[np.ndarray] = []
    axes: dict[str, list[float]] = {}
    t = np.zeros(1)
    with tqdm(total=len(jobs), desc="damping", unit="run", disable=not progress) as bar:
        for dof, initial in jobs:
            bar.set_postfix_str(f"{dof} {initial:+.2f}")
            t, states, axis = simulate(dof, initial, config, wingbeats)
            axes[dof] = axis
            x = dof_response(dof, states, axis, units)
            if initial == 0.0:
                baselines[dof] = x
                bar.update()
                continue
            if dof in BASELINE_SUBTRACTED:
                x = x - baselines[dof]
            span = half_life_interval(t, x, period=1.0)
            t_half = None if span is None else span[1] - span[0]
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
                "main_frequencies_over_f": freqs,
                "main_frequency_hz": freqs[0] * f_hz if freqs else None,
                "t_half_s": None if t_half is None else t_half * units["time_s"],
                "envelope_initial": float(env.value[0]),
                "t_half_from": None if span is None else span[0],
                "final_envelope": float(np.max(np.abs(x[t >= t[-1] - 1.0]))),
                "baseline_subtracted": dof in BASELINE_SUBTRACTED,
            }
            if dof == "w":
                run["vertical"] = _vertical_direction(states[0], axis, initial)
            runs.append(run)
            run_traces.append(x)
            bar.update()
    elapsed = time.perf_counter() - started

    def dof_runs(dof: str, vertical: str | None = None) -> list[dict[str, Any]]:
        return [
            r for r in runs if r["dof"] == dof and (vertical is None or r["vertical"] == vertical)
        ]

    summary: dict[str, float | None] = {}
    for dof in dofs:
        if dof == "w":
            summary["w_ascending"] = _mean(r["t_half"] for r in dof_runs("w", "ascending"))
            summary["w_descending"] = _mean(r["t_half"] for r in dof_runs("w", "descending"))
        else:
            summary[dof] = _mean(r["t_half"] for r in dof_runs(dof))

    result: dict[str, Any] = {
        "model": model.describe(),
        "units": "wingbeats",
        "t_half": summary,
        "runs": runs,
        "t_half_s": {k: None if v is None else v * units["time_s"] for k, v in summary.items()},
        "not_halved": [
            {"dof": r["dof"], "initial": r["initial"]} for r in runs if r["t_half"] is None
        ],
        "initial_units": {"u": "U", "v": "U", "w": "U", "p": "U/c̄", "q": "U/c̄", "r": "U/c̄"},
        "w_sign": "w > 0 moves along +z_sp, downward (NED, Z down): descending; w < 0 ascending",
        "kinematics": _sinusoidal_parameters(config),
        "frequency_hz": f_hz,
        "steps_per_wingbeat": int(probe.steps_per_wingbeat),
        "window_wingbeats": int(wingbeats),
        "gravity": bool(_read_table(config, "physics").get("gravity", True)),
        "baseline_subtracted": [d for d in BASELINE_SUBTRACTED if d in dofs],
        "baseline_last_wingbeat_mean": {
            d: float(np.mean(b[t >= t[-1] - 1.0])) for d, b in baselines.items()
        },
        "dof_axes_body": axes,
        "units_si": {k: float(v) for k, v in units.items()},
        "elapsed_s": elapsed,
    }
    if keep_traces:
        result["traces"] = {"t": t, "runs": run_traces, "baselines": baselines}
    return result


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
    "BASELINE_SUBTRACTED",
    "DEFAULT_STEPS_PER_WINGBEAT",
    "DEFAULT_WINGBEATS",
    "DOFS",
    "MIN_CYCLES",
    "ROTATION_INITIAL_U_OVER_CBAR",
    "TRANSLATIONS",
    "TRANSLATION_INITIAL_U",
    "damping_config",
    "dof_response",
    "initial_velocities",
    "run_damping",
    "simulate",
    "to_json",
]
