"""``hawkmoth floquet``: linear stability of the hover periodic orbit (MODEL.md §7).

The monodromy matrix M of the hover orbit over one wingbeat by central finite differences
of the RK4 one-wingbeat map (:class:`OrbitSection`: in the core, ``_core.monodromy``, the
columns in parallel; :func:`monodromy_fd` for any Python map), its multipliers and modes
(:func:`floquet_modes`), a step-size study, the 12-state and Jacobian-product
cross-checks, and the comparison with the cycle-averaged model and with the nonlinear
disturbance responses (:func:`run_floquet`). Method, definitions of every JSON key and
results: docs/analyses.md, section 4.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..atomic import save_figure
from ..model import DEFAULT_MODEL, ModelSpec
from . import linear as lin
from .modes import (
    CLASS_BODY_STATES,
    MODE_NAMES,
    multiplier_times,
    response_scales,
    symmetry_class,
)
from .trim import HoverReference, hover_reference

#: The reduced state of the contract (position and heading are neutral).
REDUCED_STATES: tuple[str, ...] = ("u", "v", "w", "p", "q", "r", "roll", "pitch")
#: The full state (the order of the linear models).
FULL_STATES: tuple[str, ...] = lin.STATE_NAMES
#: The neutral states of the full version.
NEUTRAL_STATES: tuple[str, ...] = ("yaw", "X", "Y", "Z")
#: Finite-difference steps of the step-size study (nondimensional).
EPSILONS: tuple[float, ...] = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
#: An eigenvector component is dominant at this fraction of the largest (scaled).
DOMINANT_FRACTION = 0.2
#: Agreement tolerances of the comparison with the nonlinear responses: relative doubling
#: time and frequency, linear range and study amplitude; frequency floor (Hz).
LINEAR_TOLERANCE = 0.1
STUDY_TOLERANCE = 0.3
FREQUENCY_FLOOR_HZ = 0.1

_LATERAL = {"v", "p", "r", "roll", "yaw", "Y"}
_LONGITUDINAL = {"u", "w", "q", "pitch", "X", "Z"}


# --- the generic finite-difference monodromy ----------------------------------------------


def monodromy_fd(flow: Callable[[np.ndarray], np.ndarray], n: int, eps: float) -> np.ndarray:
    """Central-difference Jacobian of a one-period map ``flow`` (deviation at the start →
    deviation one period later, both ``n``-vectors) at zero: column j is
    ``(flow(ε e_j) − flow(−ε e_j)) / 2ε``."""
    M = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = eps
        M[:, j] = (np.asarray(flow(e)) - np.asarray(flow(-e))) / (2.0 * eps)
    return M


class OrbitSection:
    """The hover orbit's Poincaré section at t = 0 (start of a downstroke): the monodromy
    matrices of its one-wingbeat map over a list of states (nondimensional deviations,
    the attitude part a body-axis rotation vector), computed in the core on ``threads``
    threads (default: the CPUs available).

    A column depends only on its own state and step, so each is computed once, with all
    twelve rows, and kept: the 12-state matrix at a step of the study reuses the study's
    eight columns and computes only yaw, X, Y and Z (the position ones cost no integration,
    see ``Section::flow`` in rust/analysis/sensitivity.rs). The numbers are those of a
    direct computation, bit for bit."""

    def __init__(self, ref: HoverReference, threads: int | None = None) -> None:
        self.ref = ref
        self.units = ref.units
        self.steps = ref.steps_per_wingbeat
        self.threads = threads
        #: (state, ε) → the column over FULL_STATES.
        self._columns: dict[tuple[str, float], np.ndarray] = {}

    def monodromies(self, states: Sequence[str], epsilons: Sequence[float]) -> list[np.ndarray]:
        """The central-difference monodromy over ``states`` at each step of ``epsilons``
        (all missing columns of all steps in one parallel run)."""
        epsilons = [float(e) for e in epsilons]
        # the steps that miss the same columns, in one core call each
        groups: dict[tuple[str, ...], list[float]] = {}
        for eps in dict.fromkeys(epsilons):
            missing = tuple(s for s in states if (s, eps) not in self._columns)
            if missing:
                groups.setdefault(missing, []).append(eps)
        for missing, group in groups.items():
            mats = _core.monodromy(
                self.ref.simulator(),
                list(missing),
                group,
                steps=self.steps,
                threads=self.threads,
                rows=list(FULL_STATES),
            )
            for eps, M in zip(group, mats, strict=True):
                for j, s in enumerate(missing):
                    self._columns[(s, eps)] = M[:, j]
        rows = [FULL_STATES.index(s) for s in states]
        return [
            np.column_stack([self._columns[(s, eps)][rows] for s in states]) for eps in epsilons
        ]

    def monodromy(self, states: Sequence[str], eps: float) -> np.ndarray:
        """The central-difference monodromy of the one-wingbeat map over ``states``."""
        return self.monodromies(states, [eps])[0]


# --- multipliers and modes ----------------------------------------------------------------


def sort_multipliers(mu: np.ndarray) -> np.ndarray:
    """Multipliers by decreasing modulus, a conjugate pair's positive-imaginary one first."""
    mu = np.asarray(mu, dtype=complex)
    return mu[np.lexsort((-mu.imag, -np.round(np.abs(mu), 12)))]


def _match(reference: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` reordered to pair greedily with the nearest ``reference`` entries."""
    left = list(range(len(values)))
    out = np.empty(len(reference), dtype=complex)
    for i, r in enumerate(reference):
        j = min(left, key=lambda k: abs(values[k] - r))
        out[i] = values[j]
        left.remove(j)
    return out


def _classify(weights: dict[str, float]) -> str:
    top = max(weights.values())
    lat = max((v for s, v in weights.items() if s in _LATERAL), default=0.0)
    lon = max((v for s, v in weights.items() if s in _LONGITUDINAL), default=0.0)
    if lat <= 1e-6 * top:
        return "longitudinal"
    if lon <= 1e-6 * top:
        return "lateral"
    return "mixed"


def floquet_modes(
    M: np.ndarray,
    states: Sequence[str],
    frequency_hz: float,
    scales: dict[str, float],
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Multipliers (sorted, :func:`sort_multipliers`) and the modes of ``M`` (one per real
    multiplier or conjugate pair; see the module docstring for the keys)."""
    mu, V = np.linalg.eig(M)
    order = np.lexsort((-mu.imag, -np.round(np.abs(mu), 12)))
    mu, V = mu[order], V[:, order]
    modes: list[dict[str, Any]] = []
    skip = set()
    for i, m in enumerate(mu):
        if i in skip:
            continue
        if abs(m.imag) > 1e-12:
            j = next(
                (
                    k
                    for k in range(i + 1, len(mu))
                    if k not in skip and abs(mu[k] - np.conj(m)) < 1e-9 * max(1.0, abs(m))
                ),
                None,
            )
            if j is not None:
                skip.add(j)
            if m.imag < 0:
                m, v = np.conj(m), np.conj(V[:, i])
            else:
                v = V[:, i]
        else:
            m, v = complex(m.real, 0.0), V[:, i]
        a = abs(m)
        th, td = multiplier_times(a)
        theta = abs(math.atan2(m.imag, m.real))
        f0 = theta / (2.0 * math.pi) * frequency_hz
        weights = {s: abs(v[k]) / scales[s] for k, s in enumerate(states)}
        top = max(weights.values())
        weights = {s: w / top for s, w in weights.items()}
        kmax = int(np.argmax([weights[s] for s in states]))
        phase = {
            s: math.degrees(float(np.angle(v[k] / v[kmax]))) if weights[s] > 1e-9 else 0.0
            for k, s in enumerate(states)
        }
        dominant = sorted(
            (s for s in states if weights[s] >= DOMINANT_FRACTION), key=lambda s: -weights[s]
        )
        rho = complex(math.log(a), math.atan2(m.imag, m.real)) if a > 0 else complex(-math.inf)
        modes.append(
            {
                "multiplier_abs": a,
                "frequency_hz": f0,
                "stable": bool(a < 1.0),
                "t_half": th,
                "t_double": td,
                "dominant_states": dominant,
                # extras
                "multiplier": {"re": float(m.real), "im": float(m.imag)},
                "oscillatory": bool(abs(m.imag) > 1e-12),
                "exponent_per_wingbeat": {"re": rho.real, "im": rho.imag},
                "exponent_per_s": {"re": rho.real * frequency_hz, "im": rho.imag * frequency_hz},
                "frequency_aliases_hz": [f0, frequency_hz - f0, frequency_hz + f0],
                "symmetry_class": _classify(weights),
                "eigenvector_scaled": weights,
                "eigenvector_phase_deg": phase,
            }
        )
    return mu, modes


def step_size_study(
    section: OrbitSection,
    states: Sequence[str] = REDUCED_STATES,
    epsilons: Sequence[float] = EPSILONS,
) -> dict[str, Any]:
    """Multipliers at every ε, their change between neighbouring ε, and the chosen ε (the
    plateau: the smallest larger-of-both-neighbours change)."""
    runs = []
    ref_mu: np.ndarray | None = None
    matrices = {}
    for eps, M in zip(epsilons, section.monodromies(states, epsilons), strict=True):
        mu = sort_multipliers(np.linalg.eigvals(M))
        if ref_mu is not None:
            mu = _match(ref_mu, mu)
        ref_mu = mu
        runs.append(mu)
        matrices[eps] = M
    change = [float(np.max(np.abs(runs[i + 1] - runs[i]))) for i in range(len(runs) - 1)]
    score = []
    for i in range(len(runs)):
        neighbours = [change[k] for k in (i - 1, i) if 0 <= k < len(change)]
        score.append(max(neighbours) if len(runs) > 1 else 0.0)
    interior = range(1, len(runs) - 1) if len(runs) > 2 else range(len(runs))
    best = min(interior, key=lambda i: score[i])
    return {
        "epsilons": [float(e) for e in epsilons],
        "multipliers": [[{"re": float(z.real), "im": float(z.imag)} for z in mu] for mu in runs],
        "max_change_to_next": change,
        "chosen_epsilon": float(epsilons[best]),
        "plateau_spread": float(
            max(np.max(np.abs(runs[i] - runs[best])) for i in range(len(runs)))
        ),
        "_matrices": matrices,
    }


# --- the cross-checks ---------------------------------------------------------------------


def _jacobian_check(ref: HoverReference) -> dict[str, Any]:
    sim = ref.simulator()
    J, _, mean = lin.orbit_jacobians(sim, ref.steps_per_wingbeat)
    idx = [FULL_STATES.index(s) for s in REDUCED_STATES]
    sub = J[:, idx][:, :, idx]
    M = lin.jacobian_product(sub)
    mu = sort_multipliers(np.linalg.eigvals(M))
    lam = np.linalg.eigvals(sub.mean(axis=0))
    return {
        "multipliers": [{"re": float(z.real), "im": float(z.imag)} for z in mu],
        "averaged_exp_eigenvalues": [
            {"re": float(z.real), "im": float(z.imag)} for z in sort_multipliers(np.exp(lam))
        ],
        "orbit_mean_derivative_max": float(np.max(np.abs(mean))),
        "note": (
            "monodromy rebuilt as the product of expm(J_k Δt) of the instantaneous Jacobians "
            "along the 160-step orbit; 'averaged_exp_eigenvalues' are exp of the eigenvalues "
            "of the mean of the same Jacobians (a cycle-averaged model of the same orbit)"
        ),
    }


def _classified(values: np.ndarray, vectors: np.ndarray, states: Sequence[str]) -> dict:
    """Eigenvalues split by the symmetry class of their eigenvectors, each class sorted by
    decreasing real part (then imaginary part)."""
    out: dict[str, list[complex]] = {"longitudinal": [], "lateral": [], "mixed": []}
    for k, z in enumerate(values):
        w = {s: abs(vectors[i, k]) for i, s in enumerate(states)}
        out[_classify(w)].append(complex(z))
    for v in out.values():
        v.sort(key=lambda z: (-round(z.real, 12), -z.imag))
    return out


def _cycle_averaged(
    M: np.ndarray, frequency_hz: float, model: lin.LinearModel | None
) -> dict[str, Any]:
    if model is None:
        model = lin.cycle_averaged_model()
    A8, _ = model.submodel(REDUCED_STATES)
    lam8, W = np.linalg.eig(A8)
    mu, V = np.linalg.eig(M)
    rho = np.log(mu.astype(complex))
    fl = _classified(rho, V, REDUCED_STATES)
    av = _classified(lam8, W, REDUCED_STATES)
    rows = []
    # side by side per symmetry class, each sorted by growth rate: the two models need
    # not have the same mode structure (here they do not), so no one-to-one pairing
    for cls in ("longitudinal", "lateral", "mixed"):
        for k in range(max(len(fl[cls]), len(av[cls]))):
            r = fl[cls][k] if k < len(fl[cls]) else None
            lam = av[cls][k] if k < len(av[cls]) else None
            row: dict[str, Any] = {"symmetry_class": cls}
            if r is not None:
                m = np.exp(r)
                row.update(
                    {
                        "floquet_multiplier": {"re": float(m.real), "im": float(m.imag)},
                        "floquet_exponent_per_wingbeat": {
                            "re": float(r.real),
                            "im": float(r.imag),
                        },
                        "floquet_stable": bool(r.real < 0.0),
                        "floquet_frequency_hz": abs(r.imag) / (2 * math.pi) * frequency_hz,
                    }
                )
            if lam is not None:
                e = np.exp(lam)
                row.update(
                    {
                        "averaged_eigenvalue_per_wingbeat": {
                            "re": float(lam.real),
                            "im": float(lam.imag),
                        },
                        "averaged_multiplier_equivalent": {
                            "re": float(e.real),
                            "im": float(e.imag),
                        },
                        "averaged_stable": bool(lam.real < 0.0),
                        "averaged_frequency_hz": abs(lam.imag) / (2 * math.pi) * model.frequency_hz,
                    }
                )
            rows.append(row)
    ctrl = model.controllability()
    ctrl_d = model.controllability(0.5)
    unstable_f = {c: sum(1 for z in v if z.real > 0 and z.imag >= 0) for c, v in fl.items()}
    unstable_a = {c: sum(1 for z in v if z.real > 0 and z.imag >= 0) for c, v in av.items()}
    return {
        "model": (
            "hawkmoth_gym.analyses.linear.cycle_averaged_model() — the env's default config, "
            f"its trimmed orbit at {model.steps_per_wingbeat} RK4 steps/wingbeat"
        ),
        "frequency_hz": model.frequency_hz,
        "eigenvalues_per_wingbeat": [
            {"re": float(z.real), "im": float(z.imag)} for z in model.eigenvalues()
        ],
        "modes": model.modes(),
        "reduced_block_eigenvalues_per_wingbeat": [
            {"re": float(z.real), "im": float(z.imag)} for z in lam8
        ],
        "side_by_side": rows,
        "unstable_count_floquet": unstable_f,
        "unstable_count_averaged": unstable_a,
        "agree_on_stability": unstable_f == unstable_a,
        "controllable": ctrl["controllable"],
        "controllability_rank": ctrl["rank"],
        "controllability_pbh_min_relative": ctrl["pbh_min_relative"],
        "controllable_zoh_half_wingbeat": ctrl_d["controllable"],
        "action_names": list(model.action_names),
    }


def _median(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def compare_with_modes(
    modes_floquet: list[dict[str, Any]], modes_result: dict[str, Any], frequency_hz: float
) -> list[dict[str, Any]]:
    """For every unstable Floquet mode: the :mod:`.modes` responses of its symmetry class,
    at the study's pulse size and in the linear range (see the module docstring)."""
    out = []
    for i, fm in enumerate(modes_floquet):
        if fm["stable"]:
            continue
        cls = fm["symmetry_class"]
        same_class = [m for m in modes_floquet if m["symmetry_class"] == cls and not m["stable"]]
        leading = max(m["multiplier_abs"] for m in same_class)
        masked = fm["multiplier_abs"] < leading - 1e-9
        dom = [s for s in fm["dominant_states"] if s in CLASS_BODY_STATES.get(cls, ())]
        ftol = max(FREQUENCY_FLOOR_HZ, LINEAR_TOLERANCE * fm["frequency_hz"])
        sets = {}
        for name, m in modes_result["modes"].items():
            if symmetry_class(name) != cls:
                continue
            entry: dict[str, Any] = {"diverged_at_wingbeat": m["diverged_at_wingbeat"]}
            lr = m.get("linear_range")
            if lr and lr.get("t_double") is not None:
                ratio = lr["t_double"] / fm["t_double"]
                df = lr["frequency_hz"] - fm["frequency_hz"]
                entry["linear_range"] = {
                    "multiplier_abs": lr["stroboscopic_multiplier"]["abs"],
                    "t_double": lr["t_double"],
                    "frequency_hz": lr["frequency_hz"],
                    "t_double_ratio": ratio,
                    "frequency_difference_hz": df,
                    "window_wingbeats": lr["window_wingbeats"],
                    "agrees": bool(abs(ratio - 1.0) <= LINEAR_TOLERANCE and abs(df) <= ftol),
                }
            sw = m["short_window"]
            td = {s: sw[s]["t_double"] for s in dom if s in sw}
            th = {s: sw[s]["t_half"] for s in dom if s in sw}
            slow = {s: m["mode_frequency_hz"].get(s) for s in dom}
            td_med = _median(list(td.values()))
            f_med = _median(list(slow.values()))
            study: dict[str, Any] = {
                "dominant_states_move": all(s in sw for s in dom),
                "t_double_per_state": td,
                "t_half_per_state": th,
                "t_double_median": td_med,
                "t_double_ratio": None if td_med is None else td_med / fm["t_double"],
                "slow_frequency_hz_per_state": slow,
                "slow_frequency_median_hz": f_med,
            }
            grows = td_med is not None and all(v is not None for v in td.values())
            t_ok = grows and abs(td_med / fm["t_double"] - 1.0) <= STUDY_TOLERANCE
            if fm["oscillatory"]:
                f_ok = f_med is not None and abs(f_med - fm["frequency_hz"]) <= max(
                    FREQUENCY_FLOOR_HZ, STUDY_TOLERANCE * fm["frequency_hz"]
                )
            else:
                f_ok = None  # a real multiplier: no frequency to compare
            study["grows"] = bool(grows)
            study["t_double_agrees"] = bool(t_ok)
            study["frequency_agrees"] = f_ok
            entry["study_amplitude"] = study
            sets[name] = entry
        out.append(
            {
                "floquet_mode": i,
                "symmetry_class": cls,
                "multiplier_abs": fm["multiplier_abs"],
                "t_double": fm["t_double"],
                "frequency_hz": fm["frequency_hz"],
                "dominant_states": fm["dominant_states"],
                "masked_by_a_faster_mode": bool(masked),
                "disturbance_sets": sets,
                "linear_range_agrees": all(
                    e.get("linear_range", {}).get("agrees", False) for e in sets.values()
                )
                and not masked,
            }
        )
    return out


# --- the analysis -------------------------------------------------------------------------


def run_floquet(
    kinematics: str = "measured",
    epsilons: Sequence[float] = EPSILONS,
    progress: bool = True,
    with_modes: bool = True,
    with_cycle_averaged: bool = True,
    linear_model: lin.LinearModel | None = None,
    modes_result: dict[str, Any] | None = None,
    model: ModelSpec = DEFAULT_MODEL,
    speed_mps: float = 0.0,
    climb_mps: float = 0.0,
) -> dict[str, Any]:
    """Runs the Floquet analysis (see the module docstring).

    Args:
        kinematics: the kinematic set of the hover reference.
        epsilons: the finite-difference steps of the step-size study.
        progress: tqdm progress bar on stderr.
        with_modes: also run :func:`.modes.run_modes` for ``comparison_with_modes``.
        with_cycle_averaged: also build the cycle-averaged model (key ``cycle_averaged``).
        linear_model: a ready cycle-averaged model to compare with (default: built).
        modes_result: a ready :func:`.modes.run_modes` result for the comparison (default:
            run here when ``with_modes``).
        model: the model's preset and overrides (:mod:`hawkmoth_gym.model`); the
            cycle-averaged model and ``modes_result`` must be of the same model.
        speed_mps: the forward speed of the trimmed orbit, m/s (default 0: hover; the
            cycle-averaged and disturbance-response comparisons are of hover, so they are
            left out at other speeds).
        climb_mps: the climb rate of the trimmed orbit, m/s, positive up (default 0; the
            trim of ``hawkmoth trim --climb``; the comparisons are left out as for a speed).

    Returns:
        ``{"multipliers": [...], "modes": [...], …}`` per the CLI contract plus extras.
    """
    from tqdm import tqdm

    started = time.perf_counter()
    if speed_mps != 0.0 or climb_mps != 0.0:
        with_modes = with_cycle_averaged = False
    ref = hover_reference(kinematics, model=model, speed_mps=speed_mps, climb_mps=climb_mps)
    f_hz = ref.frequency_hz
    units = ref.units
    scales = response_scales(units)
    stages = 2 + int(with_modes) + int(with_cycle_averaged) + 1
    with tqdm(total=stages, desc="floquet", unit="stage", disable=not progress) as bar:
        bar.set_postfix_str("step-size study")
        section = OrbitSection(ref)
        study = step_size_study(section, REDUCED_STATES, epsilons)
        eps = study["chosen_epsilon"]
        M = study.pop("_matrices")[eps]
        bar.update()
        mu, modes = floquet_modes(M, REDUCED_STATES, f_hz, scales)
        bar.set_postfix_str("12-state version")
        M12 = section.monodromy(FULL_STATES, eps)
        mu12, modes12 = floquet_modes(M12, FULL_STATES, f_hz, scales)
        neutral_idx = [FULL_STATES.index(s) for s in NEUTRAL_STATES]
        body_idx = [FULL_STATES.index(s) for s in REDUCED_STATES]
        unit = np.eye(12)
        column_dev = max(float(np.max(np.abs(M12[:, j] - unit[:, j]))) for j in neutral_idx)
        column_dev_body = max(
            float(np.max(np.abs(M12[[*body_idx, j], j] - unit[[*body_idx, j], j])))
            for j in neutral_idx
        )
        near_one = sorted(mu12, key=lambda z: abs(z - 1.0))[: len(NEUTRAL_STATES)]
        bar.update()
        bar.set_postfix_str("Jacobian product")
        jac = _jacobian_check(ref)
        bar.update()
        cyc = None
        if with_cycle_averaged:
            bar.set_postfix_str("cycle-averaged model")
            cyc = _cycle_averaged(M, f_hz, linear_model)
            bar.update()
        comparison = None
        modes_summary = None
        if with_modes:
            bar.set_postfix_str("disturbance responses")
            from .modes import run_modes

            mres = (
                modes_result
                if modes_result is not None
                else run_modes(progress=False, kinematics=kinematics, model=model)
            )
            comparison = compare_with_modes(modes, mres, f_hz)
            modes_summary = {
                name: {
                    "diverged_at_wingbeat": mres["modes"][name]["diverged_at_wingbeat"],
                    "linear_range": mres["modes"][name].get("linear_range"),
                }
                for name in MODE_NAMES
            }
            bar.update()
    result: dict[str, Any] = {
        "model": model.describe(),
        "multipliers": [{"re": float(z.real), "im": float(z.imag)} for z in mu],
        "modes": modes,
        # extras
        "states": list(REDUCED_STATES),
        "state_units": [lin.STATE_UNITS[s] for s in REDUCED_STATES],
        "kinematics": kinematics,
        "speed_mps": float(speed_mps),
        "climb_mps": float(climb_mps),
        "frequency_hz": f_hz,
        "steps_per_wingbeat": ref.steps_per_wingbeat,
        "time_unit": "wingbeats",
        "epsilon": eps,
        "stable": bool(all(abs(z) < 1.0 for z in mu)),
        "spectral_radius": float(np.max(np.abs(mu))),
        "monodromy": M.tolist(),
        "floquet_exponents_per_wingbeat": [
            {"re": float(np.log(z).real), "im": float(np.log(z).imag)} for z in mu.astype(complex)
        ],
        "frequency_convention": (
            "frequency_hz = |arg μ|·f/2π, the principal alias in [0, f/2]; the true frequency "
            "is one of frequency_aliases_hz (F₀, f − F₀, f + F₀, …) — one sample per wingbeat "
            "cannot tell them apart"
        ),
        "attitude_parametrisation": (
            "body-axis rotation vector δ: q = q*(0) ⊗ exp(δ/2), mapped back by "
            "δ = 2 log(q*(T)⁻¹ ⊗ q(T)); components (roll, pitch, yaw)"
        ),
        "response_scales": {s: scales[s] for s in FULL_STATES},
        "step_size_study": study,
        "full_state": {
            "states": list(FULL_STATES),
            "multipliers": [{"re": float(z.real), "im": float(z.imag)} for z in mu12],
            "modes": modes12,
            "neutral_states": list(NEUTRAL_STATES),
            "neutral_multipliers": [{"re": float(z.real), "im": float(z.imag)} for z in near_one],
            "neutral_multipliers_max_error": float(max(abs(z - 1.0) for z in near_one)),
            "neutral_columns_max_deviation_from_unit": column_dev,
            "neutral_columns_body_rows_max_deviation": column_dev_body,
            "neutral_columns_note": (
                "a heading change turns the orbit about the vertical through its start, so "
                "the position rows of the yaw column pick up the orbit's drift per wingbeat "
                "times the turn (drift ≈ 1.3e-5 m per wingbeat); the body rows and the "
                "diagonal are exact"
            ),
            "monodromy": M12.tolist(),
        },
        "jacobian_product": jac,
        "units_si": {k: float(v) for k, v in units.items()},
    }
    if cyc is not None:
        result["cycle_averaged"] = cyc
    if comparison is not None:
        result["comparison_with_modes"] = comparison
        result["modes_summary"] = modes_summary
    result["elapsed_s"] = time.perf_counter() - started
    return result


# --- across forward speed ---------------------------------------------------------------------

#: Forward speeds (m/s) of the report's root locus (docs/analyses.md §8).
REPORT_SPEEDS: tuple[float, ...] = tuple(0.5 * k for k in range(11))


def across_speed(
    speeds: Sequence[float] = REPORT_SPEEDS,
    kinematics: str = "measured",
    model: ModelSpec = DEFAULT_MODEL,
) -> dict[str, Any]:
    """The Floquet multipliers and modes of the trimmed orbit at each of ``speeds`` (m/s)
    and their :func:`root_locus` (a speed whose trim does not converge is skipped, its
    error recorded)."""
    points: list[dict[str, Any]] = []
    for v in speeds:
        try:
            r = run_floquet(
                kinematics, progress=False, with_modes=False, model=model, speed_mps=float(v)
            )
        except _core.NotConvergedError as err:
            points.append({"values": {"speed": float(v)}, "result": None, "error": str(err)})
            continue
        keep = ("multipliers", "modes", "spectral_radius", "frequency_hz", "epsilon")
        points.append({"values": {"speed": float(v)}, "result": {k: r[k] for k in keep}})
    return {"points": points, "root_locus": root_locus({"points": points})}


def _mode_label(modes: Sequence[Mapping[str, Any]], z: complex) -> tuple[str, list[str]]:
    """The symmetry class and dominant states of the mode whose multiplier (or its
    conjugate) is nearest ``z``."""
    best = min(
        modes,
        key=lambda m: abs(
            complex(m["multiplier"]["re"], abs(m["multiplier"]["im"]))
            - complex(z.real, abs(z.imag))
        ),
    )
    return str(best["symmetry_class"]), list(best["dominant_states"])


#: The axes a root locus may follow: grid key → (the tracks' and events' key, the axis's
#: label in the figure).
LOCUS_PARAMS: dict[str, tuple[str, str]] = {
    "speed": ("speed_mps", "forward speed"),
    "climb": ("climb_mps", "climb rate"),
}


def root_locus(grid: Mapping[str, Any], param: str = "speed") -> dict[str, Any]:
    """The multipliers of a ``floquet`` grid over ``speed`` (``{"points": [{"values":
    {"speed": V}, "result": run_floquet(…) or None}, …]}``) followed across speed.

    Each track is one multiplier, paired from one speed to the next with the nearest
    (greedy, in the complex plane; the first speed's order is
    :func:`sort_multipliers`'). Per track and speed: the
    multiplier, its mode's symmetry class and dominant states. ``events`` are where a track
    crosses the unit circle (speed interpolated linearly in |μ|) or turns from oscillatory
    (complex) to real or back (between two grid speeds). Failed points are skipped.

    ``param`` is the grid's axis, a key of :data:`LOCUS_PARAMS`: ``"speed"`` (the keys
    ``speed_mps``) or ``"climb"`` (a ``floquet`` grid over the climb rate: the same tracks
    and events keyed ``climb_mps``)."""
    if param not in LOCUS_PARAMS:
        raise ValueError(f"param must be one of {sorted(LOCUS_PARAMS)}, got {param!r}")
    at = LOCUS_PARAMS[param][0]
    pts = sorted(
        (p for p in grid["points"] if p["result"] is not None), key=lambda p: p["values"][param]
    )
    tracks: list[list[dict[str, Any]]] = []
    previous: list[complex] = []
    for p in pts:
        r = p["result"]
        mu = [complex(z["re"], z["im"]) for z in r["multipliers"]]
        if previous:
            left = list(range(len(mu)))
            order = []
            for z0 in previous:
                j = min(left, key=lambda k: abs(mu[k] - z0))
                order.append(j)
                left.remove(j)
            mu = [mu[j] for j in order]
        else:
            tracks = [[] for _ in mu]
        for track, z in zip(tracks, mu, strict=True):
            cls, dominant = _mode_label(r["modes"], z)
            track.append(
                {
                    at: float(p["values"][param]),
                    "multiplier": {"re": z.real, "im": z.imag},
                    "abs": abs(z),
                    "oscillatory": bool(abs(z.imag) > 1e-12),
                    "symmetry_class": cls,
                    "dominant_states": dominant,
                }
            )
        previous = mu
    events: list[dict[str, Any]] = []
    for i, track in enumerate(tracks):
        for a, b in itertools.pairwise(track):
            if (a["abs"] - 1.0) * (b["abs"] - 1.0) < 0.0:
                s = (1.0 - a["abs"]) / (b["abs"] - a["abs"])
                events.append(
                    {
                        "track": i,
                        "kind": "leaves the unit circle"
                        if b["abs"] > 1.0
                        else "enters the unit circle",
                        at: a[at] + s * (b[at] - a[at]),
                        "between_mps": [a[at], b[at]],
                        "symmetry_class": b["symmetry_class"],
                        "dominant_states": b["dominant_states"],
                    }
                )
            if a["oscillatory"] != b["oscillatory"]:
                events.append(
                    {
                        "track": i,
                        "kind": "oscillatory to real"
                        if a["oscillatory"]
                        else "real to oscillatory",
                        at: None,
                        "between_mps": [a[at], b[at]],
                        "symmetry_class": b["symmetry_class"],
                        "dominant_states": b["dominant_states"],
                    }
                )
    # a conjugate pair is two tracks with the same events: keep the first of each
    seen = set()
    unique = []
    for e in events:
        key = (e["kind"], tuple(e["between_mps"]), e["symmetry_class"], tuple(e["dominant_states"]))
        if key not in seen:
            seen.add(key)
            unique.append(e)
    return {"tracks": tracks, "events": unique}


def plot_root_locus(
    grid: Mapping[str, Any],
    out_dir: Path,
    name: str = "grid_floquet_root_locus.png",
    param: str = "speed",
) -> list[Path]:
    """The root-locus figure of a ``floquet`` grid over ``param`` (``speed`` or ``climb``,
    :data:`LOCUS_PARAMS`): the multipliers in the complex plane coloured by the parameter
    (unit circle drawn), and the Floquet exponents' real parts ln|μ| per wingbeat against
    it, each track labelled by its mode's symmetry class and dominant states, the events
    of :func:`root_locus` marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    at, label_axis = LOCUS_PARAMS[param]
    locus = grid.get("root_locus") or root_locus(grid, param)
    tracks = locus["tracks"]
    if not tracks or not tracks[0]:
        return []
    axis = [q[at] for q in tracks[0]]
    vmin, vmax = min(axis), max(axis)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5.2))
    th = np.linspace(0.0, 2.0 * np.pi, 400)
    ax1.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8, ls="--")
    sc = None
    labelled: set[str] = set()
    for i, track in enumerate(tracks):
        re = [q["multiplier"]["re"] for q in track]
        im = [q["multiplier"]["im"] for q in track]
        v = [q[at] for q in track]
        ax1.plot(re, im, color="0.7", lw=0.8, zorder=1)
        sc = ax1.scatter(re, im, c=v, cmap="viridis", vmin=vmin, vmax=vmax, s=18, zorder=2)
        if track[-1]["multiplier"]["im"] < 0:
            continue  # a conjugate pair is drawn once on the right panel
        last = track[-1]
        label = f"{last['symmetry_class']}: {', '.join(last['dominant_states'][:3])}"
        style = "-" if last["symmetry_class"] == "longitudinal" else "--"
        line = ax2.plot(
            v,
            [math.log(max(q["abs"], 1e-300)) for q in track],
            style,
            marker="o",
            ms=3,
            label=label if label not in labelled else None,
        )[0]
        labelled.add(label)
        ax2.annotate(
            f"{i}", (v[-1], math.log(max(last["abs"], 1e-300))), fontsize=7, color=line.get_color()
        )
    for e in locus["events"]:
        lo, hi = e["between_mps"]
        x = e[at] if e[at] is not None else 0.5 * (lo + hi)
        ax2.axvline(x, color="C3" if "circle" in e["kind"] else "0.6", lw=0.7, ls=":")
    ax1.set_aspect("equal")
    ax1.set_xlabel("Re μ")
    ax1.set_ylabel("Im μ")
    ax1.set_title(f"Floquet multipliers (colour: {label_axis})", fontsize=10)
    if sc is not None:
        fig.colorbar(sc, ax=ax1, label=f"{param} (m/s)")
    ax2.axhline(0.0, color="0.5", lw=0.8)
    ax2.set_xlabel(f"{label_axis} (m/s)")
    ax2.set_ylabel("Re ρ = ln|μ| per wingbeat (> 0 unstable)")
    ax2.set_title(
        "growth per wingbeat; dotted: unit-circle crossing (red), real/complex change", fontsize=9
    )
    ax2.legend(fontsize=7, loc="best")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return [path]


# --- output -------------------------------------------------------------------------------


def to_json(result: dict[str, Any]) -> str:
    """The result as JSON."""
    return json.dumps(
        {k: v for k, v in result.items() if not k.startswith("_")},
        indent=2,
        ensure_ascii=False,
        allow_nan=False,
    )


__all__ = [
    "DOMINANT_FRACTION",
    "EPSILONS",
    "FULL_STATES",
    "LOCUS_PARAMS",
    "NEUTRAL_STATES",
    "REDUCED_STATES",
    "OrbitSection",
    "across_speed",
    "compare_with_modes",
    "floquet_modes",
    "monodromy_fd",
    "plot_root_locus",
    "root_locus",
    "run_floquet",
    "sort_multipliers",
    "step_size_study",
    "to_json",
]
