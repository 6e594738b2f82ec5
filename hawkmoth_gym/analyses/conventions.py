"""The study's model, choice by choice: the balance of forces against every
unstated convention (``hawkmoth sensitivity``) and a calibration of some of them against
what the study *states* (``hawkmoth calibrate``).

**Balance** (:func:`balance_at_rest`): the body held at rest at the hover attitude (body x
axis horizontal, χ and β as configured), the wings flapping the measured kinematics at
29.46 Hz, the aerodynamic force and moment averaged over a wingbeat (the wings' inertial
loads average to zero over a cycle at rest). ``Fx_W`` is the forward force and ``Fz_W``
the net downward force including the weight, both in W (``Fz_W`` = 1 − lift/weight:
negative means more lift than weight); ``My_Wc`` the nose-up moment about the body centre
of mass in W c̄. The same at the study's own trim (a0 φ = 0.05964, a0 α = 3.8918) is
``balance_at_study_trim``: the study says its model hovers there.

**The study's trim** (:func:`study_trim`): the two-variable trim (a0 of φ and α, with
u₀ w₀ q₀ solved, the body at the reference attitude Θ₀ = 0 where χ and β are defined) on
the free orbit at 29.46 Hz, its residual (0 when a periodic hover exists; the trim is then
a least-squares problem, 5 unknowns for 6 equations, so the residual measures how far the
model is from the study's statement) and the values it reaches; and the wingbeat
frequency the hover needs when it is the third trim variable (``hover_frequency_hz``:
29.46 if the study's statement holds). The pitch-free variant (6 unknowns) wanders off to
body attitudes 15–80° from the reference in our models, so it is not the measure.

**Plausible ranges** (:data:`PARAMETERS`): each option and unstated parameter with the
range its sources allow; ``basis`` says why.

**Calibration** (:func:`calibrate`): bounded least squares over a chosen subset of the
numeric parameters, each inside its plausible range, so that the study's stated hover
holds in our model: the measured kinematics at 29.46 Hz trimmed with a0 φ and a0 α only
give a periodic hover, at the body's reference attitude, with a0 φ and a0 α as close to
0.05964 / 3.8918 as the model allows. Only those statements of the study enter; the
analyses' outputs (damping, disturbance responses, Floquet) are never computed here, so
they remain a validation (tests/test_conventions.py checks it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from ..model import DEFAULT_MODEL, ModelSpec, dumps, merge_document
from .damping import held_loads
from .trim import STUDY_TRIM, STUDY_VARIABLES, model_toml

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef, import-not-found]

#: Steps per wingbeat of the sensitivity and calibration trims and balances (the analyses'
#: count; a two-variable trim takes ≈ 0.1 s at it).
STEPS_PER_WINGBEAT = 160
#: Steps per wingbeat of the calibrated point's final check when the fit ran at fewer.
VERIFY_STEPS = 160
#: The study's wingbeat frequency, Hz.
STUDY_FREQUENCY_HZ = 29.46
#: Trim tolerance counted as "a periodic hover" (the trim's own default).
TRIM_TOLERANCE = 1e-10

Scalar = bool | int | float | str
Patch = dict[str, Any]


def _nest(path: str, value: Any) -> Patch:
    out: Patch = {}
    node = out
    parts = path.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return out


def _merge(doc: dict[str, Any], patch: Mapping[str, Any]) -> None:
    merge_document(doc, patch)


def apply_patch(model_text: str, patches: Iterable[Mapping[str, Any]]) -> str:
    """``model_text`` (a ModelConfig TOML) with the nested ``patches`` merged in, as the
    core's normalised TOML (the core validates it: a bad value raises ConfigError)."""
    doc = tomllib.loads(_core.Simulator(model_text).config())
    for p in patches:
        _merge(doc, p)
    return _core.Simulator(dumps(doc)).config()


@dataclass(frozen=True)
class Parameter:
    """One convention or unstated parameter and its plausible range."""

    #: Dotted ModelConfig path (the option's field).
    name: str
    #: The range's ends (for an option: the default and the alternative).
    low: Scalar
    high: Scalar
    #: The project's default.
    default: Scalar
    #: Unit of a numeric parameter ("" for options and pure numbers).
    unit: str
    #: Where the range comes from.
    basis: str
    #: Extra fields set with the ``high`` end (e.g. the dorsal pivot's height).
    with_high: tuple[tuple[str, Scalar], ...] = ()

    @property
    def numeric(self) -> bool:
        """A number range (else an option: a default and an alternative)."""
        return not isinstance(self.low, str | bool)

    @property
    def start(self) -> float:
        """Where a fit of this parameter starts: the default (C_rot: the theory value at
        the default x̂0, π/2)."""
        if self.name == "aero.rotational_coefficient":
            return math.pi * (0.75 - 0.25)
        return float(self.default)

    def patch(self, value: Scalar) -> list[Patch]:
        """The patches that set this parameter to ``value``."""
        if self.name == "aero.rotational_coefficient":
            if value == "theory":
                return [_nest(self.name, {"kind": "theory"})]
            return [_nest(self.name, {"kind": "constant", "value": float(value)})]
        out = [_nest(self.name, value)]
        if value == self.high and not self.numeric:
            out += [_nest(k, v) for k, v in self.with_high]
        return out

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "default": self.default,
            "unit": self.unit,
            "basis": self.basis,
            **({"with_high": dict(self.with_high)} if self.with_high else {}),
        }


#: Every option and unstated parameter with its plausible range (docs/conventions.md).
PARAMETERS: tuple[Parameter, ...] = (
    Parameter(
        "kinematics.deviation_sign",
        "dorsal_positive",
        "ventral_positive",
        "dorsal_positive",
        "",
        "Willmott & Ellington publish θ positive dorsal; the study's eq 13 (V_vert = y θ̇ + "
        "w_sp + …, w_sp down) implies θ positive ventral",
    ),
    Parameter(
        "aero.rotational_rate",
        "wing_spin",
        "effective_angle",
        "wing_spin",
        "",
        "eq 8's α̇: the wing's spin about its span, or literally the rate of eq 14's "
        "effective angle α_i (inflow turning included)",
    ),
    Parameter(
        "body.hinge_placement",
        "long_axis",
        "dorsal_pivot",
        "long_axis",
        "",
        "l1 = 0.27 L along the long axis, or as the straight distance to a pivot on the "
        "thorax's back (5.46 mm = the thorax's semi-axis above the long axis)",
        with_high=(("body.hinge_dorsal_offset_mm", 5.46),),
    ),
    Parameter(
        "wing.mass_distribution",
        "uniform_plate",
        "root_tapered",
        "uniform_plate",
        "",
        "the study gives mass and thickness only; areal density ∝ (1 − r/R) puts the mass "
        "r̂2 at 0.39 (uniform plate: 0.51)",
        with_high=(("wing.mass_taper_exponent", 1.0),),
    ),
    Parameter(
        "aero.rotational_coefficient",
        1.0,
        2.2,
        "theory",
        "",
        "the study used Sane & Dickinson's measured C_rot (not available here); a constant "
        "over ±40 % of the theory value π(0.75 − x̂0) = 1.57",
    ),
    Parameter(
        "body.stroke_plane_angle_deg",
        10.0,
        25.0,
        15.0,
        "°",
        "MODEL.md: sources give β = 15–20°; widened by 5° each way",
    ),
    Parameter(
        "body.body_angle_deg",
        31.0,
        37.0,
        35.0,
        "°",
        "hovering Manduca hold χ = 34 ± 3°",
    ),
    Parameter(
        "wing.pitch_axis_x0_hat",
        0.15,
        0.35,
        0.25,
        "",
        "feathering axis x̂0: unstated; between the leading-edge vein region and the third chord",
    ),
    Parameter(
        "aero.translational_cp_x_hat",
        0.2,
        0.5,
        0.25,
        "",
        "translational centre of pressure: quarter chord (thin plate, low α) to mid chord "
        "(flat plate at 90°)",
    ),
    Parameter(
        "aero.rotational_cp_x_hat",
        0.25,
        0.75,
        0.5,
        "",
        "rotational centre of pressure: unstated; quarter to three-quarter chord",
    ),
    Parameter(
        "body.hinge_dorsal_offset_mm",
        0.0,
        5.46,
        0.0,
        "mm",
        "hinge height above the long axis: 0 to the thorax's dorsal surface (semi-axis 5.46 mm)",
    ),
    Parameter(
        "aero.symmetry_window_deg",
        0.0,
        10.0,
        10.0,
        "°",
        "ours, not the study's: the fits blended into the plate's symmetry within this "
        "window of 0° and 90°; the study used the fits as they are (0)",
    ),
    Parameter(
        "wing.mass_taper_exponent",
        0.0,
        2.0,
        0.0,
        "",
        "root-tapered wing mass (sets wing.mass_distribution = root_tapered; 0 = uniform "
        "plate): mass r̂2 from 0.51 down to 0.31 at k = 2, the veins' mass near the root",
    ),
)

#: The parameters by name.
BY_NAME: dict[str, Parameter] = {p.name: p for p in PARAMETERS}

#: Parameters ``hawkmoth calibrate`` fits by default: numeric parameters no source pins
#: that move the study's two-variable trim (docs/analyses.md §6.1: with the wing's mass
#: taper, x̂0, β and a constant C_rot the `study` preset's trim holds exactly; in an earlier
#: 7-parameter fit the hinge offset (0.002 mm) and the centres of pressure (0.24, 0.51) stayed
#: near their defaults).
DEFAULT_CALIBRATION: tuple[str, ...] = (
    "wing.mass_taper_exponent",
    "wing.pitch_axis_x0_hat",
    "body.stroke_plane_angle_deg",
    "aero.rotational_coefficient",
)


def _patches_for(values: Mapping[str, Scalar]) -> list[Patch]:
    out: list[Patch] = []
    for name, value in values.items():
        if name == "wing.mass_taper_exponent":
            # a taper needs the tapered distribution; 0 is the uniform plate itself
            if float(value) > 0.0:
                out.append(_nest("wing.mass_distribution", "root_tapered"))
                out.append(_nest(name, float(value)))
            else:
                out.append(_nest("wing.mass_distribution", "uniform_plate"))
            continue
        if isinstance(value, np.generic):
            value = value.item()
        out += BY_NAME[name].patch(value) if name in BY_NAME else [_nest(name, value)]
    return out


def model_text(
    model: ModelSpec = DEFAULT_MODEL,
    values: Mapping[str, Scalar] | None = None,
    steps: int = STEPS_PER_WINGBEAT,
) -> str:
    """The measured-kinematics model TOML of ``model`` with ``values`` (parameter name →
    value, see :data:`PARAMETERS`) applied, at the study's 29.46 Hz."""
    base = model_toml("measured", steps, model)
    patches = [_nest("kinematics.frequency_hz", STUDY_FREQUENCY_HZ), *_patches_for(values or {})]
    return apply_patch(base, patches)


def _with_kinematics(text: str, phi_a0: float, alpha_a0: float) -> str:
    law = {"kinematics": {"law": {"phi": {"a0": phi_a0}, "alpha": {"a0": alpha_a0}}}}
    return apply_patch(text, [law])


def balance_at_rest(text: str) -> dict[str, float]:
    """The cycle-averaged aerodynamic force and moment with the body held at rest at the
    reference attitude (see the module docstring): ``Fx_W``, ``Fz_W`` (weight included),
    ``My_Wc``, and ``lift_to_weight``."""
    held = held_loads(text)
    force, moment = held["force_W"], held["moment_Wc"]
    return {
        "Fx_W": float(force[0]),
        "Fz_W": float(force[2] + 1.0),
        "My_Wc": float(moment[1]),
        "lift_to_weight": float(-force[2]),
    }


def study_trim(
    text: str, steps: int = STEPS_PER_WINGBEAT, with_frequency: bool = True
) -> dict[str, Any]:
    """The study's two-variable trim (a0 φ, a0 α; Θ₀ = 0) of the model ``text`` on the
    free orbit: ``converged``, ``residual``, ``phi_a0``, ``alpha_a0``, the orbit's mean
    velocities, ``orbit_lift_to_weight``, its peak-to-peak of u, w (U), q (U/c̄), pitch
    (°); with ``with_frequency`` also ``hover_frequency_hz`` (the frequency as a third trim
    variable; ``None`` if that trim fails)."""
    r = _core.trim(text, variables=list(STUDY_VARIABLES), steps_per_wingbeat=steps)
    p2p = r["peak_to_peak"]
    out: dict[str, Any] = {
        "converged": bool(r["converged"]),
        "residual": float(r["residual"]),
        "phi_a0": float(r["values"]["phi_a0"]),
        "alpha_a0": float(r["values"]["alpha_a0"]),
        "mean_velocity": {k: float(r["mean_velocity"][k]) for k in ("u", "w", "q")},
        "orbit_lift_to_weight": float(r["orbit_lift_to_weight"]),
        "peak_to_peak": {k: float(p2p[k]) for k in ("u", "w", "q", "pitch_deg")},
        # the orbit's position excursion, R
        "xz_peak_to_peak": [float(p2p["X"]), float(p2p["Z"])],
    }
    if with_frequency:
        f = _core.trim(text, variables=[*STUDY_VARIABLES, "frequency_hz"], steps_per_wingbeat=steps)
        out["hover_frequency_hz"] = float(f["frequency_hz"]) if f["converged"] else None
    return out


def evaluate(
    model: ModelSpec = DEFAULT_MODEL,
    values: Mapping[str, Scalar] | None = None,
    steps: int = STEPS_PER_WINGBEAT,
) -> dict[str, Any]:
    """Balance at rest (measured kinematics and the study's trim) and the study's trim of
    ``model`` with ``values``."""
    text = model_text(model, values, steps)
    study = _with_kinematics(text, STUDY_TRIM["phi_a0"], STUDY_TRIM["alpha_a0"])
    return {
        "balance": balance_at_rest(text),
        "balance_at_study_trim": balance_at_rest(study),
        "trim": study_trim(text, steps),
    }


_BALANCE_KEYS = ("Fx_W", "Fz_W", "My_Wc")


def sensitivity(
    model: ModelSpec = DEFAULT_MODEL,
    parameters: Sequence[Parameter] = PARAMETERS,
    steps: int = STEPS_PER_WINGBEAT,
    progress: bool = True,
) -> dict[str, Any]:
    """The balance and the study's trim of ``model``, then at both ends of every
    parameter's range (one at a time). ``d*`` = value at ``high`` − value at ``low``."""
    from tqdm.auto import tqdm

    start = time.perf_counter()
    bar = tqdm(total=1 + 2 * len(parameters), desc="sensitivity", disable=not progress)
    base = evaluate(model, None, steps)
    bar.update()
    rows = _rows(model, None, parameters, steps, bar.update)
    bar.close()
    return {
        "model": model.describe(),
        "kinematics": "measured",
        "frequency_hz": STUDY_FREQUENCY_HZ,
        "steps_per_wingbeat": steps,
        "study_trim_of_its_model": dict(STUDY_TRIM),
        **base,
        "parameters": rows,
        # the CLI contract's keys shared with `calibrate`: nothing fitted here; the
        # base model's two-variable trim
        "calibrated": {},
        "residual": base["trim"]["residual"],
        "converged": base["trim"]["converged"],
        "elapsed_s": time.perf_counter() - start,
    }


def _rows(
    model: ModelSpec,
    values: Mapping[str, Scalar] | None,
    parameters: Sequence[Parameter],
    steps: int,
    tick: Callable[[], Any],
) -> list[dict[str, Any]]:
    """One sensitivity row per parameter: both ends of its range on top of ``values``."""
    rows = []
    for p in parameters:
        ends = {}
        for end in ("low", "high"):
            ends[end] = evaluate(model, {**(values or {}), p.name: getattr(p, end)}, steps)
            tick()
        lo, hi = ends["low"], ends["high"]
        row = p.describe()
        for k in _BALANCE_KEYS:
            row[f"d{k}"] = hi["balance"][k] - lo["balance"][k]
        row["dresidual"] = hi["trim"]["residual"] - lo["trim"]["residual"]
        f_lo, f_hi = lo["trim"]["hover_frequency_hz"], hi["trim"]["hover_frequency_hz"]
        row["dhover_frequency_hz"] = None if None in (f_lo, f_hi) else f_hi - f_lo
        row["low_result"], row["high_result"] = lo, hi
        rows.append(row)
    return rows


#: Scales of the calibration's residual terms: the two a0 values in rad; the pitch Θ₀ of
#: the pitch-free two-variable trim in rad, so small that the hover at the reference
#: attitude comes first (at Θ₀ = 0 the study's trim, pitch held, has an exact solution);
#: a pitch-free trim that does not converge adds its residual in units of 1e-6.
CALIBRATION_SCALES = {"phi_a0": 0.05, "alpha_a0": 0.05, "pitch_rad": 1e-4, "trim": 1e-6}


def _free_pitch_trim(
    text: str, steps: int, start: tuple[float, float] | None = None
) -> dict[str, Any]:
    """The pitch-free two-variable trim (a0 φ, a0 α and Θ₀ free) the fits drive to
    Θ₀ = 0 (a signed, smooth target, where the pitch-held trim's residual is not), Newton
    started from the a0 values ``start`` (else the model's own): converged, residual, a0
    values, ``pitch_rad`` and the orbit's peak-to-peak (u, w in U, q in U/c̄, pitch in °,
    X and Z in R)."""
    if start is not None:
        text = _with_kinematics(text, *start)
    r = _core.trim(text, variables=list(STUDY_VARIABLES), free_pitch=True, steps_per_wingbeat=steps)
    y0 = np.asarray(r["initial_state"])
    p2p = r["peak_to_peak"]
    return {
        "converged": bool(r["converged"]),
        "residual": float(r["residual"]),
        "phi_a0": float(r["values"]["phi_a0"]),
        "alpha_a0": float(r["values"]["alpha_a0"]),
        "pitch_rad": float(2.0 * math.atan2(y0[5], y0[3])),
        "peak_to_peak": {k: float(p2p[k]) for k in ("u", "w", "q", "pitch_deg")},
        "xz_peak_to_peak": [float(p2p["X"]), float(p2p["Z"])],
    }


def _secant(
    fun: Callable[[float], float],
    x0: float,
    f0: float,
    slope: float,
    lo: float,
    hi: float,
    tolerance: float = 1e-13,
) -> tuple[float, int]:
    """A root of ``fun`` inside [lo, hi] by the secant method from ``x0`` (``fun(x0) =
    f0``, the first step along ``slope``), at most 12 evaluations, stopping where |fun| <
    ``tolerance``: the last iterate whose |fun| fell below its predecessor's (``x0`` if
    none did), and the evaluations made."""
    if abs(f0) < tolerance:
        return x0, 0
    best, x_prev, f_prev = x0, x0, f0
    x = min(max(x0 - f0 / slope, lo), hi)
    n = 0
    for n in range(1, 13):  # noqa: B007 - the count is returned
        f = fun(x)
        if not math.isfinite(f):
            break
        if abs(f) < abs(f_prev):
            best = x
        if abs(f) < tolerance or f == f_prev:
            break
        x, x_prev, f_prev = min(max(x - f * (x - x_prev) / (f - f_prev), lo), hi), x, f
    return best, n


def _held_residual(trim: Mapping[str, Any]) -> np.ndarray:
    """Phase 1's residual: the pitch-held trim's residual (scale 1e-5), then the a0s."""
    s = CALIBRATION_SCALES
    return np.array(
        [
            trim["residual"] / 1e-5,
            (trim["phi_a0"] - STUDY_TRIM["phi_a0"]) / s["phi_a0"],
            (trim["alpha_a0"] - STUDY_TRIM["alpha_a0"]) / s["alpha_a0"],
        ]
    )


def _calibration_residual(trim: Mapping[str, Any]) -> np.ndarray:
    s = CALIBRATION_SCALES
    return np.array(
        [
            trim["pitch_rad"] / s["pitch_rad"],
            (trim["phi_a0"] - STUDY_TRIM["phi_a0"]) / s["phi_a0"],
            (trim["alpha_a0"] - STUDY_TRIM["alpha_a0"]) / s["alpha_a0"],
            0.0 if trim["converged"] else trim["residual"] / s["trim"],
        ]
    )


def numeric_parameters(names: Sequence[str]) -> list[Parameter]:
    """The numeric :data:`PARAMETERS` called ``names``; another name raises
    :class:`~hawkmoth_gym.ConfigError` naming ``calibrate.parameters``."""
    out = []
    for n in names:
        if n not in BY_NAME or not BY_NAME[n].numeric:
            raise _core.ConfigError(
                f"invalid configuration `calibrate.parameters`: {n!r} is not a numeric "
                f"parameter of {[p.name for p in PARAMETERS if p.numeric]}"
            )
        out.append(BY_NAME[n])
    return out


class _Budget(Exception):
    """The calibration used up its trims."""


def calibrate(
    model: ModelSpec = DEFAULT_MODEL,
    names: Sequence[str] = DEFAULT_CALIBRATION,
    steps: int = STEPS_PER_WINGBEAT,
    max_evaluations: int = 300,
    progress: bool = True,
    verify: bool = True,
    on_evaluation: Callable[[dict[str, float], np.ndarray], None] | None = None,
) -> dict[str, Any]:
    """Fits ``names`` (numeric :data:`PARAMETERS`) inside their ranges so that the study's
    two-variable trim of ``model`` gives a periodic hover at the reference attitude with
    a0 φ, a0 α nearest the study's (module docstring). Bounded least squares
    (``scipy.optimize.least_squares``, trust region reflective) with forward-difference
    Jacobians; each evaluation is one trim."""
    from scipy.optimize import least_squares
    from tqdm.auto import tqdm

    params = numeric_parameters(names)
    lo = np.array([float(p.low) for p in params])
    hi = np.array([float(p.high) for p in params])
    x0 = np.clip(np.array([p.start for p in params]), lo, hi)
    start = time.perf_counter()
    bar = tqdm(total=max_evaluations, desc="calibrate", disable=not progress)
    history: list[dict[str, Any]] = []

    def values_of(x: np.ndarray) -> dict[str, float]:
        return {p.name: float(v) for p, v in zip(params, x, strict=True)}

    def phase(
        x_start: np.ndarray,
        trim_of: Callable[[str], dict[str, Any]],
        residual_of: Callable[[Mapping[str, Any]], np.ndarray],
        budget: int,
        name: str,
    ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        """One bounded least-squares fit; its evaluations and the optimizer's status."""
        mine: list[dict[str, Any]] = []
        cache: dict[tuple[float, ...], np.ndarray] = {}

        def fun(x: np.ndarray) -> np.ndarray:
            key = tuple(float(v) for v in x)
            if key in cache:
                return cache[key]
            if len(mine) >= budget:
                raise _Budget
            trim = trim_of(model_text(model, values_of(x), steps))
            r = residual_of(trim)
            cache[key] = r
            entry = {"phase": name, "values": values_of(x), "cost": float(0.5 * r @ r)}
            mine.append({**entry, "trim": trim})
            history.append(entry)
            if on_evaluation is not None:
                on_evaluation(values_of(x), r)
            bar.update()
            return r

        fun(x_start)
        try:
            fit = least_squares(
                fun, x_start, bounds=(lo, hi), x_scale=hi - lo, diff_step=1e-3,
                max_nfev=budget, method="trf",
            )  # fmt: skip
            status = {"phase": name, "status": int(fit.status), "message": str(fit.message)}
        except _Budget:
            status = {"phase": name, "status": 0, "message": f"stopped after {budget} trims"}
        return mine, status

    # 1: the pitch-held trim's residual (0: a hover at the reference attitude) first, then
    #    the a0 values; it finds the region where such a hover exists
    budget1 = max(1, (2 * max_evaluations) // 3)
    first, status1 = phase(
        x0,
        lambda text: study_trim(text, steps, with_frequency=False),
        _held_residual,
        budget1,
        "held",
    )
    best1 = min(first, key=lambda h: h["cost"])
    # 2: from there, the pitch-free trim's Θ₀ → 0 (signed and smooth): exact hovers
    x1 = np.array([best1["values"][p.name] for p in params])
    a0_start = (best1["trim"]["phi_a0"], best1["trim"]["alpha_a0"])
    second, status2 = phase(
        x1,
        lambda text: _free_pitch_trim(text, steps, a0_start),
        _calibration_residual,
        max(1, max_evaluations - len(first)),
        "free",
    )
    converged_free = [h for h in second if h["trim"]["converged"]]
    best2 = min(converged_free or second, key=lambda h: h["cost"])
    calibrated = dict(best2["values"])
    # 3: Θ₀ = 0 exactly, by the secant method on the parameter Θ₀ depends on most (the
    #    others held): the pitch-held trim then has an exact solution
    if converged_free:

        def pitch_at(values: Mapping[str, float]) -> float:
            t = _free_pitch_trim(model_text(model, values, steps), steps, a0_start)
            history.append({"phase": "root", "values": dict(values), "cost": None})
            bar.update()
            return t["pitch_rad"] if t["converged"] else float("nan")

        p0 = best2["trim"]["pitch_rad"]
        slopes = {}
        for p, a, b in zip(params, lo, hi, strict=True):
            h = 1e-3 * (b - a) * (1.0 if calibrated[p.name] + 1e-3 * (b - a) <= b else -1.0)
            slopes[p.name] = (pitch_at({**calibrated, p.name: calibrated[p.name] + h}) - p0) / h
        name = max(
            (n for n in slopes if math.isfinite(slopes[n])),
            key=lambda n: abs(slopes[n]) * (float(BY_NAME[n].high) - float(BY_NAME[n].low)),
            default=None,
        )
        if name is not None:
            calibrated[name] = float(
                _secant(
                    lambda v: pitch_at({**calibrated, name: v}),
                    calibrated[name], p0, slopes[name],
                    float(BY_NAME[name].low), float(BY_NAME[name].high),
                )[0]
            )  # fmt: skip
    bar.close()
    before = evaluate(model, None, steps)
    after = evaluate(model, calibrated, steps)
    if not after["trim"]["converged"]:
        # phase 2 did not land on an exact hover: keep phase 1's point if it is closer
        alt = evaluate(model, best1["values"], steps)
        if alt["trim"]["residual"] < after["trim"]["residual"]:
            calibrated, after = best1["values"], alt
    final = after["trim"]
    initial = _held_residual(first[0]["trim"])
    status = [status1, status2]
    out: dict[str, Any] = {
        "model": model.describe(),
        "balance": after["balance"],
        "balance_at_study_trim": after["balance_at_study_trim"],
        # each fitted parameter's range around the calibrated model
        "parameters": _rows(model, calibrated, params, steps, lambda: None),
        "calibrated": calibrated,
        "initial": values_of(x0),
        "residual": float(final["residual"]),
        "converged": bool(final["converged"]),
        "trim": final,
        "targets": {"frequency_hz": STUDY_FREQUENCY_HZ, **dict(STUDY_TRIM), "pitch_deg": 0.0},
        "cost": float(0.5 * _held_residual(final) @ _held_residual(final)),
        "initial_cost": float(0.5 * initial @ initial),
        "evaluations": len(history),
        "optimizer": status,
        "history": history,
        "at_bounds": [
            n
            for n, v, a, b in zip(names, calibrated.values(), lo, hi, strict=True)
            if min(v - a, b - v) <= 1e-6 * (b - a)
        ],
        "costs_elsewhere": {
            "balance_before": before["balance"],
            "balance_after": after["balance"],
            "balance_at_study_trim_before": before["balance_at_study_trim"],
            "balance_at_study_trim_after": after["balance_at_study_trim"],
            "orbit_peak_to_peak_before": before["trim"]["peak_to_peak"],
            "orbit_peak_to_peak_after": final["peak_to_peak"],
        },
        "steps_per_wingbeat": steps,
    }
    if verify and steps != VERIFY_STEPS:
        out["verified"] = study_trim(model_text(model, calibrated, VERIFY_STEPS), VERIFY_STEPS)
        out["verified"]["steps_per_wingbeat"] = VERIFY_STEPS
    out["elapsed_s"] = time.perf_counter() - start
    return out


__all__ = [
    "BY_NAME",
    "DEFAULT_CALIBRATION",
    "PARAMETERS",
    "Parameter",
    "apply_patch",
    "balance_at_rest",
    "calibrate",
    "evaluate",
    "model_text",
    "sensitivity",
    "study_trim",
]


# --------------------------------------------------------------------------- the study's targets

#: The study's stated results ``hawkmoth calibrate --targets study`` fits (our units, MODEL.md
#: table N): ``(name, target, weight, kind)``. Kinds: ``log`` (residual log(value/target)),
#: ``signed`` ((value − target)/|target|, for a value that may change sign), ``at_most``
#: (log(value/target) where value > target, else 0). Table 6: t_half in wingbeats of the
#: single-DOF runs (sinusoidal set, trimmed reference); Fig. 6: peak-to-peak over the hover
#: wingbeat (measured set, trimmed: u, w in U, q in U/c̄, pitch in °, the X–Z excursion in R);
#: the study's trim (a0 of φ and α, rad, the two variables alone at 29.46 Hz).
STUDY_TARGETS: tuple[tuple[str, float, float, str], ...] = (
    ("damping.u", 7.10, 1.0, "log"),
    ("damping.v", 17.95, 1.0, "log"),
    ("damping.w_ascending", 7.13, 1.0, "log"),
    ("damping.w_descending", 5.77, 1.0, "log"),
    ("damping.p", 0.68, 1.0, "log"),
    ("damping.q", 2.39, 1.0, "log"),
    ("damping.r", 0.25, 1.0, "log"),
    ("orbit.u", 0.108, 1.0, "log"),
    ("orbit.w", 0.0919, 1.0, "log"),
    ("orbit.q", 0.108, 1.0, "log"),
    ("orbit.pitch_deg", 3.761, 1.0, "log"),
    ("orbit.xz_excursion", 0.04, 1.0, "at_most"),
    ("trim.phi_a0", STUDY_TRIM["phi_a0"], 1.0, "signed"),
    ("trim.alpha_a0", STUDY_TRIM["alpha_a0"], 1.0, "log"),
)
#: The trim must give a hover at the reference attitude: the pitch-free two-variable trim's
#: body pitch Θ₀ (signed and smooth in the parameters, where the pitch-held trim's residual
#: is not) enters as Θ₀ / this scale (rad) with weight 1; a pitch-free trim that does not
#: converge adds its residual / :data:`TRIM_RESIDUAL_SCALE`. The optimum is then polished to
#: Θ₀ = 0 exactly (:func:`calibrate_study`), where the pitch-held trim has an exact solution.
PITCH_SCALE_RAD = 1e-4
TRIM_RESIDUAL_SCALE = 1e-6
#: The fits solve the hover to |Θ₀| below this (rad) in every evaluation; the optimum is
#: then polished to 1e-13.
HOVER_TOLERANCE_RAD = 1e-10
#: A target counts as met within this factor (either way).
TARGET_FACTOR = 1.15

#: The continuous unstated choices ``--targets study`` fits (each inside its range of
#: :data:`PARAMETERS`).
STUDY_CALIBRATION: tuple[str, ...] = (
    "body.stroke_plane_angle_deg",
    "body.body_angle_deg",
    "wing.pitch_axis_x0_hat",
    "aero.rotational_coefficient",
    "aero.translational_cp_x_hat",
    "aero.rotational_cp_x_hat",
    "wing.mass_taper_exponent",
    "body.hinge_dorsal_offset_mm",
)
#: The discrete conventions, enumerated (each combination fitted): eq 13's deviation sign
#: and eq 8's rotational rate; the half-life reading is the third, and both readings come
#: out of every evaluation.
STUDY_DISCRETE: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("kinematics.deviation_sign", ("dorsal_positive", "ventral_positive")),
    ("aero.rotational_rate", ("wing_spin", "effective_angle")),
)
HALF_LIFE_METHODS: tuple[str, ...] = ("fit", "first-crossing")


def damping_text(
    model: ModelSpec = DEFAULT_MODEL,
    values: Mapping[str, Scalar] | None = None,
    steps: int = STEPS_PER_WINGBEAT,
) -> str:
    """The sinusoidal-set model TOML of the damping experiment for ``model`` with
    ``values`` applied."""
    from .damping import damping_config

    return apply_patch(damping_config(steps, model), _patches_for(values or {}))


#: Where the study's targets' pitch-free trim starts Newton: the study's own a0 values.
_STUDY_START = (STUDY_TRIM["phi_a0"], STUDY_TRIM["alpha_a0"])


def target_values(
    model: ModelSpec = DEFAULT_MODEL,
    values: Mapping[str, Scalar] | None = None,
    steps: int = STEPS_PER_WINGBEAT,
) -> dict[str, Any]:
    """One evaluation of the study's targets: the two-variable trim of the measured set
    with the body's pitch free (:func:`_free_pitch_trim` from the study's a0 values: its
    a0 values, Θ₀ and orbit peak-to-peak; at Θ₀ = 0 it is the study's pitch-held trim)
    and the cheap damping experiment (:func:`hawkmoth_gym.analyses.damping.quick_half_lives`,
    both t_half readings)."""
    from .damping import quick_half_lives

    trim = _free_pitch_trim(model_text(model, values, steps), steps, _STUDY_START)
    damp = quick_half_lives(damping_text(model, values, steps))
    return {
        "trim": trim,
        "damping": damp,
        "orbit": {**trim["peak_to_peak"], "xz_excursion": max(trim["xz_peak_to_peak"])},
    }


def target_residuals(
    values: Mapping[str, Any], method: str = "fit"
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """The weighted residual vector of :func:`target_values` ``values`` (:data:`STUDY_TARGETS`
    then the trim residual) and one row per target (name, target, value, ratio, weight,
    residual)."""
    rows: list[dict[str, Any]] = []
    res: list[float] = []
    for name, target, weight, kind in STUDY_TARGETS:
        group, key = name.split(".", 1)
        if group == "damping":
            value = values["damping"][method].get(key)
        elif group == "orbit":
            value = values["orbit"][key]
        else:
            value = values["trim"][key]
        if value is None or (kind != "signed" and value <= 0.0):
            r = 5.0  # not halved in the window (or no such value): a factor e^5 off
            ratio = None
        elif kind == "signed":
            r = (value - target) / abs(target)
            ratio = value / target
        else:
            ratio = value / target
            r = math.log(ratio) if kind == "log" else max(0.0, math.log(ratio))
        res.append(weight * r)
        rows.append(
            {
                "name": name,
                "target": target,
                "value": value,
                "ratio": ratio,
                "weight": weight,
                "kind": kind,
                "residual": weight * r,
                "met": ratio is not None
                and (
                    (kind == "at_most" and ratio <= TARGET_FACTOR)
                    or (1.0 / TARGET_FACTOR <= ratio <= TARGET_FACTOR)
                ),
            }
        )
    trim = values["trim"]
    pitch_r = trim["pitch_rad"] / PITCH_SCALE_RAD
    res.append(pitch_r)
    rows.append(
        {
            "name": "trim.pitch_rad",
            "target": 0.0,
            "value": trim["pitch_rad"],
            "ratio": None,
            "weight": 1.0,
            "kind": f"value / {PITCH_SCALE_RAD:g}",
            "residual": pitch_r,
            "met": bool(trim["converged"]) and abs(trim["pitch_rad"]) <= 1e-9,
        }
    )
    trim_r = 0.0 if trim["converged"] else trim["residual"] / TRIM_RESIDUAL_SCALE
    res.append(trim_r)
    rows.append(
        {
            "name": "trim.residual",
            "target": 0.0,
            "value": trim["residual"],
            "ratio": None,
            "weight": 1.0,
            "kind": f"residual / {TRIM_RESIDUAL_SCALE:g} unless converged",
            "residual": trim_r,
            "met": bool(trim["converged"]),
        }
    )
    return np.asarray(res), rows


#: A singular value of the normalised Jacobian at or above this pins its combination.
PINNED_SINGULAR_VALUE = 0.1


def identifiability(
    jac: np.ndarray, names: Sequence[str], residual: np.ndarray, ranges: np.ndarray
) -> dict[str, Any]:
    """The normalised Jacobian ``jac`` (d residual / d (parameter / its range)) at the
    optimum: singular values, the parameter combinations they pin (right singular vectors
    with σ ≥ :data:`PINNED_SINGULAR_VALUE`: a move of one range along them changes the
    weighted log-ratios by ≥ 0.1 in norm, a 10 % change of a target), those left free, and
    the parameters' 1-σ uncertainty (the
    residual's variance per degree of freedom through the pseudo-inverse of JᵀJ, in the
    parameters' units)."""
    _u, sv, vt = np.linalg.svd(jac, full_matrices=True)
    pinned = [i for i, s in enumerate(sv) if s >= PINNED_SINGULAR_VALUE]
    free = [i for i in range(len(names)) if i not in pinned]

    def vector(i: int) -> list[float]:
        return [float(c) for c in vt[i]]

    def combo(i: int) -> dict[str, float]:
        return {n: float(c) for n, c in zip(names, vt[i], strict=True) if abs(c) >= 0.05}

    m, n = jac.shape
    dof = max(m - n, 1)
    s2 = float(residual @ residual) / dof
    cov = np.linalg.pinv(jac.T @ jac) * s2
    sigma = np.sqrt(np.maximum(np.diag(cov), 0.0)) * ranges
    return {
        "singular_values": [float(s) for s in sv],
        # the combinations as unit vectors over `parameter_order`, and by name (|c| ≥ 0.05)
        "parameter_order": list(names),
        "pinned": [vector(i) for i in pinned],
        "free": [vector(i) for i in free],
        "pinned_by_name": [combo(i) for i in pinned],
        "free_by_name": [combo(i) for i in free],
        "uncertainty": {k: float(v) for k, v in zip(names, sigma, strict=True)},
        "uncertainty_note": "1-σ, from the residual's variance per degree of freedom "
        "through pinv(JᵀJ); a free combination's parameters are not determined by the "
        "targets (their uncertainty is then the pseudo-inverse's, along pinned directions "
        "only)",
        "jacobian": [[float(v) for v in row] for row in jac],
    }


def _needed(residual: float, kind: str) -> float:
    """How far a target's residual must fall in size to come within
    :data:`TARGET_FACTOR` (log-ratio, or (value − target)/|target| for ``signed``)."""
    if kind == "signed":
        ratio = 1.0 + residual
        if ratio > TARGET_FACTOR:
            return ratio - TARGET_FACTOR
        return max(0.0, 1.0 / TARGET_FACTOR - ratio)
    return max(0.0, abs(residual) - math.log(TARGET_FACTOR))


def target_reach(
    row: np.ndarray,
    hover: np.ndarray,
    room_low: np.ndarray,
    room_high: np.ndarray,
    residual: float,
    kind: str,
    names: Sequence[str],
    span: np.ndarray,
) -> dict[str, Any]:
    """How far one unmet target can move inside the bounds, linearised at the optimum:
    ``row`` is its line of the normalised Jacobian, ``hover`` the hover's (Θ₀) line,
    ``room_low``/``room_high`` each parameter's distance to its bounds in ranges.

    Returns ``needed`` (how far the residual must fall in size to come within
    :data:`TARGET_FACTOR`), ``reach`` (the most it falls by any move inside the bounds
    that keeps Θ₀ = 0, a linear program; this target alone, the others left to move),
    ``reach_without_hover`` (the same with Θ₀ free), ``best_move`` (the move that reaches
    it, parameter units), ``ranges_to_meet`` (the shortest move that meets the target with
    Θ₀ held, bounds ignored, in ranges) and ``meet_move`` (that move, parameter units,
    its components ≥ 5 % of its size)."""
    from scipy.optimize import linprog

    sign = 1.0 if residual > 0.0 else -1.0
    c = sign * np.asarray(row, dtype=np.float64)
    bounds = list(zip(room_low.tolist(), room_high.tolist(), strict=True))
    held = linprog(c, A_eq=hover[None, :], b_eq=[0.0], bounds=bounds, method="highs")
    free = linprog(c, bounds=bounds, method="highs")
    need = _needed(residual, kind)
    # the shortest move meeting the target with Θ₀ held: along the row's part orthogonal
    # to the hover's line
    h = np.asarray(hover, dtype=np.float64)
    g = c - (c @ h) / (h @ h) * h if h @ h > 0.0 else c
    meet = -need * g / (g @ g) if g @ g > 0.0 else np.full_like(g, np.nan)
    size = float(np.linalg.norm(meet))
    return {
        "needed": need,
        "move_ranges": held.x.tolist() if held.success else None,
        "reach": float(-held.fun) if held.success else None,
        "reach_without_hover": float(-free.fun) if free.success else None,
        "best_move": None
        if not held.success
        else {n: float(v * w) for n, v, w in zip(names, held.x, span, strict=True) if v != 0.0},
        "ranges_to_meet": size,
        "meet_move": {
            n: float(v * w)
            for n, v, w in zip(names, meet, span, strict=True)
            if abs(v) >= 0.05 * size
        },
    }


def _ratio_of(residual: float, row: Mapping[str, Any]) -> float | None:
    """A target's value/target from its weighted residual (``None`` for ``at_most``
    below its bound, where the residual is 0 whatever the ratio)."""
    r = residual / row["weight"]
    if row["kind"] == "signed":
        return 1.0 + r
    if row["kind"] == "at_most" and r <= 0.0:
        return None
    return math.exp(r)


def _met(ratio: float | None, row: Mapping[str, Any]) -> bool:
    if row["kind"] == "at_most":
        return ratio is None or ratio <= TARGET_FACTOR
    return ratio is not None and 1.0 / TARGET_FACTOR <= ratio <= TARGET_FACTOR


def _price_of_meeting(
    reach: Mapping[str, Any],
    jac: np.ndarray,
    residual: np.ndarray,
    rows: Sequence[Mapping[str, Any]],
    index: int,
) -> dict[str, Any]:
    """What meeting target ``index`` inside the bounds costs the others, linearised: the
    bounded move of :func:`target_reach` scaled to just meet it (where it reaches), the
    targets it takes out of (or brings into) the band, with their ratios after, and the
    cost after (before: ½|r|²)."""
    move, reach_, need = reach["move_ranges"], reach["reach"], reach["needed"]
    if move is None or reach_ is None or reach_ < need or reach_ <= 0.0:
        return {"meeting_it_moves": None, "cost_after_meeting": None}
    after = residual + jac @ (np.asarray(move) * (need / reach_))
    moved = {}
    for k, row in enumerate(rows):
        if k == index or row["ratio"] is None:
            continue
        ratio = _ratio_of(float(after[k]), row)
        if _met(ratio, row) != row["met"]:
            moved[row["name"]] = ratio
    rows_t = [k for k, row in enumerate(rows) if row["ratio"] is not None]
    return {
        "meeting_it_moves": moved,
        "cost_after_meeting": float(0.5 * after[rows_t] @ after[rows_t]),
        "cost_before": float(0.5 * residual[rows_t] @ residual[rows_t]),
    }


def base_values(model: ModelSpec, names: Sequence[str]) -> dict[str, float]:
    """The values ``model`` itself gives the numeric parameters ``names`` (C_rot
    "theory": π(0.75 − x̂0); a uniform-plate wing: mass taper 0)."""
    doc = tomllib.loads(model_text(model))
    out: dict[str, float] = {}
    for n in names:
        if n == "aero.rotational_coefficient":
            rc = doc["aero"]["rotational_coefficient"]
            x0 = float(doc["wing"]["pitch_axis_x0_hat"])
            out[n] = float(rc["value"]) if rc.get("kind") == "constant" else math.pi * (0.75 - x0)
        elif n == "wing.mass_taper_exponent":
            wing = doc["wing"]
            tapered = wing.get("mass_distribution") == "root_tapered"
            out[n] = float(wing.get("mass_taper_exponent", 0.0)) if tapered else 0.0
        else:
            node: Any = doc
            for part in n.split("."):
                node = node[part]
            out[n] = float(node)
    return out


def calibrate_study(
    model: ModelSpec = DEFAULT_MODEL,
    names: Sequence[str] = STUDY_CALIBRATION,
    steps: int = STEPS_PER_WINGBEAT,
    max_evaluations: int = 100,
    starts: int = 2,
    seed: int = 0,
    progress: bool = True,
    discrete: Sequence[tuple[str, Sequence[str]]] = STUDY_DISCRETE,
    methods: Sequence[str] = HALF_LIFE_METHODS,
    fit_best: int = 2,
) -> dict[str, Any]:
    """Fits ``names`` inside their ranges to :data:`STUDY_TARGETS`. Every combination of
    the ``discrete`` conventions and half-life ``methods`` is evaluated at the start points
    (the base model's own values, then ``starts − 1`` seeded uniform draws inside the
    bounds); the ``fit_best`` combinations of lowest cost are fitted, from each start, by
    bounded least squares on the weighted log-ratios (``scipy.optimize.least_squares``,
    trust region reflective, forward differences of 2 % of each range: the half-lives are
    read from finite runs, so a finer step sees their jitter), at most
    ``max_evaluations`` evaluations a fit. Every evaluation first solves the hover
    (Θ₀ = 0, to :data:`HOVER_TOLERANCE_RAD`) by the secant method on the parameter Θ₀
    moves most, so the fit runs over the others along the hover (Θ₀'s residual, scaled by
    :data:`PITCH_SCALE_RAD`, makes the unconstrained valley too steep and curved for a
    trust region to follow). Returns the best fit's optimum, its
    identifiability (:func:`identifiability`) and per-target residuals."""
    import itertools

    from scipy.optimize import least_squares
    from tqdm.auto import tqdm

    params = numeric_parameters(names)
    bad = [m for m in methods if m not in HALF_LIFE_METHODS]
    if bad:
        raise _core.ConfigError(
            f"invalid configuration `calibrate.methods`: {bad}; expected among "
            f"{list(HALF_LIFE_METHODS)}"
        )
    lo = np.array([float(p.low) for p in params])
    hi = np.array([float(p.high) for p in params])
    span = hi - lo
    rng = np.random.default_rng(seed)
    base = base_values(model, [p.name for p in params])
    x_base = np.clip(np.array([base[p.name] for p in params]), lo, hi)
    points = [x_base] + [lo + span * rng.random(len(params)) for _ in range(max(starts, 1) - 1)]
    combos = [dict(zip([k for k, _ in discrete], c, strict=True))
              for c in itertools.product(*[v for _, v in discrete])]  # fmt: skip
    started = time.perf_counter()
    evaluations = 0
    n_fits = max(1, min(fit_best, len(combos) * len(methods))) * len(points)
    bar = tqdm(
        total=len(combos) * len(points) + n_fits * max_evaluations,
        desc="calibrate",
        disable=not progress,
    )
    fits: list[dict[str, Any]] = []
    eval_times: list[float] = []
    screening: list[dict[str, Any]] = []
    evaluators: dict[int, tuple[Any, Any, Any]] = {}
    hover_trims = 0
    hover_parameter: dict[int, str | None] = {}

    def pitch_at(values: Mapping[str, Scalar]) -> float:
        nonlocal hover_trims
        hover_trims += 1
        t = _free_pitch_trim(model_text(model, values, steps), steps, _STUDY_START)
        return t["pitch_rad"] if t["converged"] else float("nan")

    for ci, combo in enumerate(combos):
        cache: dict[tuple[float, ...], dict[str, Any]] = {}

        def values_of(x: np.ndarray, combo: dict[str, str] = combo) -> dict[str, Scalar]:
            return {**combo, **{p.name: float(v) for p, v in zip(params, x, strict=True)}}

        # the hover is solved in every evaluation: Θ₀ = 0 by the secant method on the
        # parameter it moves most per range at the base point (the fit then runs over the
        # others, along the hover's curved valley instead of across its steep walls)
        p_base = pitch_at(values_of(x_base))
        slopes = np.zeros(len(params))
        for j in range(len(params)):
            xj = x_base.copy()
            xj[j] += 1e-3 * span[j] * (1.0 if x_base[j] + 1e-3 * span[j] <= hi[j] else -1.0)
            slopes[j] = (pitch_at(values_of(xj)) - p_base) / (xj[j] - x_base[j])
        finite = np.where(np.isfinite(slopes) & (slopes != 0.0), np.abs(slopes) * span, -1.0)
        # no finite slope: the pitch-free trim does not converge at the base point, there
        # is no hover to follow, and the fit runs over every parameter
        hj = int(np.argmax(finite)) if np.max(finite) > 0.0 else -1
        hover_parameter[ci] = params[hj].name if hj >= 0 else None
        solved: dict[tuple[float, ...], float] = {}

        def hovering(
            x: np.ndarray,
            hj: int = hj,
            slope: float = float(slopes[hj]) if hj >= 0 else math.nan,
            values_of: Any = values_of,
            solved: dict = solved,
        ) -> np.ndarray:
            out = np.array(x, dtype=float)
            if hj < 0:
                return out
            key = tuple(float(v) for i, v in enumerate(x) if i != hj)
            if key not in solved:
                f0 = pitch_at(values_of(out))
                if not math.isfinite(f0) or slope == 0.0 or not math.isfinite(slope):
                    solved[key] = float(out[hj])
                else:

                    def along(v: float) -> float:
                        xv = out.copy()
                        xv[hj] = v
                        return pitch_at(values_of(xv))

                    solved[key] = _secant(
                        along, float(out[hj]), f0, slope, float(lo[hj]), float(hi[hj]),
                        tolerance=HOVER_TOLERANCE_RAD,
                    )[0]  # fmt: skip
            out[hj] = solved[key]
            return out

        def evaluate_at(x: np.ndarray, cache: dict = cache, values_of: Any = values_of) -> Any:
            nonlocal evaluations
            key = tuple(float(v) for v in x)
            if key not in cache:
                t0 = time.perf_counter()
                cache[key] = target_values(model, values_of(x), steps)
                eval_times.append(time.perf_counter() - t0)
                evaluations += 1
                bar.update()
            return cache[key]

        evaluators[ci] = (evaluate_at, values_of, hovering)
        for k, x0 in enumerate(points):
            at0 = evaluate_at(hovering(x0))
            for method in methods:
                r0 = target_residuals(at0, method)[0]
                screening.append(
                    {"combo": ci, "discrete": combo, "t_half_method": method, "start": k,
                     "cost": float(0.5 * r0 @ r0)}
                )  # fmt: skip
    ranked: list[tuple[int, str]] = []
    for row in sorted(screening, key=lambda r: r["cost"]):
        pair = (row["combo"], row["t_half_method"])
        if pair not in ranked:
            ranked.append(pair)
    for ci, method in ranked[: max(1, fit_best)]:
        combo = combos[ci]
        evaluate_at, values_of, hovering = evaluators[ci]
        solved_on = hover_parameter[ci]
        hj = -1 if solved_on is None else [p.name for p in params].index(solved_on)
        rest = [j for j in range(len(params)) if j != hj]
        for k, x0 in enumerate(points):
            count = 0
            x_start = hovering(x0)

            def full(
                xr: np.ndarray, x_start: np.ndarray = x_start, rest: list = rest
            ) -> np.ndarray:
                x = x_start.copy()
                x[rest] = xr
                return x

            def fun(
                xr: np.ndarray,
                method: str = method,
                evaluate_at: Any = evaluate_at,
                hovering: Any = hovering,
                full: Any = full,
            ) -> np.ndarray:
                nonlocal count
                if count >= max_evaluations:
                    raise _Budget
                count += 1
                return target_residuals(evaluate_at(hovering(full(xr))), method)[0]

            best: dict[str, Any] = {}

            def tracked(
                xr: np.ndarray, fun: Any = fun, best: dict = best, hovering: Any = hovering,
                full: Any = full,
            ) -> np.ndarray:  # fmt: skip
                r = fun(xr)
                c = float(0.5 * r @ r)
                if c < best["cost"]:
                    best.update(cost=c, x=hovering(full(xr)))
                return r

            best["cost"], best["x"] = math.inf, x_start
            try:
                fit = least_squares(
                    tracked, x_start[rest], bounds=(lo[rest], hi[rest]), x_scale=span[rest],
                    diff_step=0.02, max_nfev=max_evaluations, method="trf",
                )  # fmt: skip
                status = str(fit.message)
            except _Budget:
                status = f"stopped after {max_evaluations} evaluations"
            fits.append(
                {
                    "discrete": combo,
                    "t_half_method": method,
                    "start": k,
                    "x": best["x"],
                    "cost": best["cost"],
                    "status": status,
                    "evaluate": evaluate_at,
                    "values_of": values_of,
                }
            )
    bar.close()
    winner = min(fits, key=lambda f: f["cost"])
    x = winner["x"]
    method = winner["t_half_method"]
    at = winner["evaluate"](x)
    r, rows = target_residuals(at, method)
    # the normalised Jacobian at the optimum (central differences, 2 % of each range)
    jac = np.empty((r.size, len(params)))
    for j in range(len(params)):
        h = 0.02
        xp, xm = x.copy(), x.copy()
        xp[j] = min(x[j] + h * span[j], hi[j])
        xm[j] = max(x[j] - h * span[j], lo[j])
        rp = target_residuals(winner["evaluate"](xp), method)[0]
        rm = target_residuals(winner["evaluate"](xm), method)[0]
        jac[:, j] = (rp - rm) / ((xp[j] - xm[j]) / span[j])
    ident = identifiability(jac, [p.name for p in params], r, span)
    # polish: Θ₀ = 0 exactly by the secant method on the parameter Θ₀ moves most (per
    # range; the others held), so that the study's pitch-held trim has an exact solution
    pitch_row = [row["name"] for row in rows].index("trim.pitch_rad")
    j_best = int(np.argmax(np.abs(jac[pitch_row])))
    polish: dict[str, Any] = {"parameter": params[j_best].name, "iterations": 0}

    def pitch_of(xv: np.ndarray) -> float:
        t = _free_pitch_trim(model_text(model, winner["values_of"](xv), steps), steps, _STUDY_START)
        return t["pitch_rad"] if t["converged"] else float("nan")

    f0 = pitch_of(x)
    polish["pitch_before_rad"] = f0
    if math.isfinite(f0) and jac[pitch_row, j_best] != 0.0:

        def pitch_along(v: float) -> float:
            xv = x.copy()
            xv[j_best] = v
            return pitch_of(xv)

        root, polish["iterations"] = _secant(
            pitch_along, float(x[j_best]), f0,
            float(jac[pitch_row, j_best] * PITCH_SCALE_RAD / span[j_best]),
            float(lo[j_best]), float(hi[j_best]),
        )  # fmt: skip
        x = x.copy()
        x[j_best] = root
    polish["pitch_after_rad"] = pitch_of(x)
    at = winner["evaluate"](x)
    r, rows = target_residuals(at, method)
    calibrated = winner["values_of"](x)
    held = study_trim(model_text(model, calibrated, steps), steps, with_frequency=False)
    names_list = [p.name for p in params]
    unmet = []
    for i, row in enumerate(rows):
        if row["met"]:
            continue
        # which parameters move this target most, and are they at a bound?
        sens = sorted(((abs(jac[i, j]), names_list[j]) for j in range(len(params))), reverse=True)[
            :3
        ]
        bounds = [
            n for n, v, a, b in zip(names_list, x, lo, hi, strict=True)
            if min(v - a, b - v) <= 1e-3 * (b - a)
        ]  # fmt: skip
        entry = {
            "name": row["name"],
            "ratio": row["ratio"],
            "most_sensitive_to": [
                {"parameter": n, "d_residual_per_range": float(s)} for s, n in sens
            ],
            "parameters_at_bounds": bounds,
        }
        if row["ratio"] is not None and i != pitch_row:
            reach = target_reach(
                jac[i] / row["weight"], jac[pitch_row], (lo - x) / span, (hi - x) / span,
                row["residual"] / row["weight"], row["kind"], names_list, span,
            )  # fmt: skip
            reach.update(_price_of_meeting(reach, jac, r, rows, i))
            entry["reach"] = reach
        unmet.append(entry)
    measured = model_text(model, calibrated, steps)
    return {
        "model": model.describe(),
        # the CLI contract's keys shared with the trim-only calibration
        "balance": balance_at_rest(measured),
        # each fitted parameter's range around the calibrated model (the sensitivity rows)
        "parameters": _rows(model, calibrated, params, steps, lambda: None),
        "residual": float(held["residual"]),
        "converged": bool(held["converged"]),
        "targets_set": "study",
        "polish": polish,
        "study_trim": held,
        "targets": rows,
        "weights": {name: w for name, _, w, _ in STUDY_TARGETS}
        | {"trim.pitch_rad": 1.0, "trim.residual": 1.0},
        "calibrated": calibrated,
        "t_half_method": method,
        "discrete": winner["discrete"],
        "initial": {p.name: float(v) for p, v in zip(params, x_base, strict=True)},
        "bounds": {p.name: [float(p.low), float(p.high)] for p in params},
        "cost": float(0.5 * r @ r),
        "fits": [
            {
                k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in f.items()
                if k not in ("evaluate", "values_of")
            }
            for f in fits
        ],
        "identifiability": ident,
        "unmet": unmet,
        "at_bounds": [
            n
            for n, v, a, b in zip(names_list, x, lo, hi, strict=True)
            if min(v - a, b - v) <= 1e-3 * (b - a)
        ],
        "evaluations": evaluations,
        "hover_solved_by": {
            "parameter": hover_parameter,
            "trims": hover_trims,
            "tolerance_rad": HOVER_TOLERANCE_RAD,
            "what": "in every evaluation Θ₀ = 0 by the secant method on this parameter "
            "(per discrete combination, its index in `screening`), the fit over the others; "
            "null: the pitch-free trim does not converge at the base point, no hover to follow",
        },
        "evaluation_cost_s": {
            "mean": float(np.mean(eval_times)) if eval_times else None,
            "what": "one evaluation: the measured set's pitch-free two-variable trim (the "
            "model's steps per wingbeat) and the cheap damping experiment (7 runs, 94 wingbeats, "
            "the references' trims and periodic starts)",
        },
        "max_evaluations_per_fit": max_evaluations,
        "screening": screening,
        "starts": len(points),
        "seed": seed,
        "steps_per_wingbeat": steps,
        "values_at_optimum": {
            "trim": {k: v for k, v in at["trim"].items()},
            "damping": at["damping"],
            "orbit": at["orbit"],
        },
        "elapsed_s": time.perf_counter() - started,
    }
