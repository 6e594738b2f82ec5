"""``hawkmoth modes``: the six free-flight disturbance responses (MODEL.md §6–7).

**Runs.** From the hover reference (``hawkmoth_gym.analyses.trim``, measured kinematics,
160 RK4 steps per wingbeat, the periodic orbit's start t = 0 = start of a downstroke),
each of the study's six disturbance sets (body-frame force/moment pulse, one wingbeat,
cubic smooth step; ``Simulator.add_study_disturbance``) is applied at t = 0 and the fully
coupled 6-DOF motion integrated for :data:`LONG_WINDOW_WINGBEATS` wingbeats. The
undisturbed orbit is integrated alongside (one run shared by the six) and subtracted, so
every response is a **deviation from the orbit**: body velocities u v w (U) and angular
velocities p q r (U/c̄), inertial position X Y Z (R), 3-2-1 Euler angles roll pitch yaw
(rad in the JSON, degrees in the figures; continued through ±90° pitch by
:func:`euler321_continuous`; the differences are unwrapped in time, so a body that
spins keeps counting).

**Short window** (:data:`SHORT_WINDOW`, the 10 wingbeats after the pulse has ended, so
that the free response is measured, not the forcing): for every state that moves
*noticeably* — its largest |deviation| in the window is at least
:data:`NOTICEABLE_FRACTION` (5 %) of the largest among the states of the same unit (u v w;
p q r; roll pitch yaw; X Y Z) and above :data:`NOTICEABLE_FLOOR` (round-off: by the mirror
symmetry the lateral states of a longitudinal set stay at 0 to ~1e-13) — a half-life or a
doubling time from :func:`.signals.growth_time` (log-linear fit of the per-wingbeat
envelope, wingbeats; exactly one is a number). ``coupling`` says whether the state belongs
to the set's own symmetry class (``direct``) or is moved through the nonlinear coupling
of a large lateral motion (``nonlinear``: a rolled moth loses lift, so lateral sets move u
and w too; to first order they cannot).

**Phases, as the study reads its responses** (a fast subsidence right after the pulse,
then a slow divergence, or the reverse): ``initial`` — per state of the short window, t_half
or t_double of the **initial phase**, the same log-linear fit of the per-wingbeat envelope
over :data:`INITIAL_WINDOW` (the first two wingbeats after the pulse: the crests of those
two wingbeats), so that the initial and short-window numbers come from one envelope and
agree where the response is one exponential; ``long_window`` — the **outcome** over the
long window (``diverges``: leaves the linear range, see below; ``decays``: stays in it and
every short-window state's envelope over the last wingbeat is below
:data:`DECAYED_FRACTION` of its short-window maximum; else ``bounded``), whether the body
turned over (tilt beyond 90°), and per state the **later phase**: t_half or t_double from
the end of the initial window to where the motion leaves the linear range (or the end of
the long window), when that spans at least :data:`LATER_PHASE_MIN_WINGBEATS`.
``slow_frequencies_hz`` — per state that moves noticeably over the long window, up to three
**slow frequencies** (Hz, strongest first) from the FFT of the **wingbeat-averaged** signal
(running mean over one wingbeat, which removes every wingbeat harmonic exactly;
:func:`.signals.slow_frequencies`) over the long window after the pulse, between two
frequency resolutions and f/2 — apart from ``main_frequencies_hz``, the FFT peaks of the
raw signal, where the wingbeat and its harmonics lead.

**Long window** (:data:`LONG_WINDOW_WINGBEATS`): ``diverged_at_wingbeat`` is when the
motion first leaves the linear range: the body tilts more than :data:`MAX_TILT_DEG` (30°)
from the orbit's attitude (angle between the body z axes of the disturbed and the
undisturbed runs; heading does not count), or a body-velocity deviation exceeds
:data:`MAX_VELOCITY_U` (0.5 U), or the simulator diverges; ``None`` if none happens.
``divergence`` says which criterion and which states lead (deviations at that instant
relative to their criterion — velocities / 0.5 U, roll and pitch / 30° — at least half of
the largest). ``main_frequencies_hz``: the three strongest peaks (Hz) of the FFT of each
state's deviation over the whole long window (``signals.main_frequencies``: linear trend
removed, Hann window, zero-padded, peaks standing out of the spectrum), for the states
that move noticeably over the long window; the wingbeat frequency and its harmonics show
as the ripple of the disturbed orbit. ``mode_frequency_hz``: the strongest peak below
f/2 (the body motion, not the wingbeat ripple).

**Linear range** (extra key ``linear_range``): the same pulse scaled by
:data:`LINEAR_SCALE` (1e-4), so the response stays linear for most of the long window;
responses are divided by the scale (per unit study disturbance). Up to the instant it
reaches :data:`LINEAR_LIMIT` (10 %) of the divergence thresholds, from wingbeat
:data:`LINEAR_FIT_START` (stable transients have died out) it gives, per state of the
set's symmetry class, t_half or t_double (as above), and from the stroboscopic samples
(one per wingbeat, at the start of each downstroke — the Floquet section) of those states
a least-squares linear recurrence (:func:`stroboscopic_multiplier`) whose dominant root
estimates the dominant Floquet multiplier. :mod:`.floquet` compares it with the
monodromy matrix.

Units in the result: deviations in table N units, times in wingbeats, frequencies in Hz.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import _core, names
from ..model import DEFAULT_MODEL, ModelSpec
from ..names import STATE_NAMES
from .signals import growth_time, main_frequencies, slow_frequencies
from .trim import HoverReference, hover_reference

#: The six disturbance sets, in the study's order (CLI keys).
MODE_NAMES: tuple[str, ...] = names.MODE_NAMES
#: Peak body-frame force (W) and moment (W c̄) of each set (MODEL.md §6).
DISTURBANCES: dict[str, dict[str, float]] = {
    "longitudinal_1": {"Fx": 2.0, "My": 0.1},
    "longitudinal_2": {"Fx": 2.0, "My": -0.1},
    "longitudinal_3": {"Fz": 2.0},
    "lateral_1": {"Fy": 2.0, "Mx": 0.1},
    "lateral_2": {"Fy": 2.0, "Mx": -0.1},
    "lateral_3": {"Mx": 0.1, "Mz": -0.1},
}
#: Response states, in order.
STATES: tuple[str, ...] = STATE_NAMES
#: States of the same unit ("noticeably" is judged within a group).
GROUPS: dict[str, tuple[str, ...]] = {
    "velocity": ("u", "v", "w"),
    "angular_velocity": ("p", "q", "r"),
    "attitude": ("roll", "pitch", "yaw"),
    "position": ("X", "Y", "Z"),
}
UNITS: dict[str, str] = {
    **dict.fromkeys(GROUPS["velocity"], "U"),
    **dict.fromkeys(GROUPS["angular_velocity"], "U/c̄"),
    **dict.fromkeys(GROUPS["attitude"], "rad"),
    **dict.fromkeys(GROUPS["position"], "R"),
}
#: Symmetry classes: the states each class of disturbance moves to first order.
CLASS_STATES: dict[str, tuple[str, ...]] = {
    "longitudinal": ("u", "w", "q", "pitch", "X", "Z"),
    "lateral": ("v", "p", "r", "roll", "yaw", "Y"),
}
#: Body states of each class (velocities and attitude; position and heading are neutral).
CLASS_BODY_STATES: dict[str, tuple[str, ...]] = {
    "longitudinal": ("u", "w", "q", "pitch"),
    "lateral": ("v", "p", "r", "roll"),
}
#: Short window, wingbeats from t = 0: the 10 wingbeats after the one-wingbeat pulse.
SHORT_WINDOW: tuple[float, float] = (1.0, 11.0)
#: Long window, wingbeats.
LONG_WINDOW_WINGBEATS = 50
#: Initial phase, wingbeats from t = 0: the first two wingbeats after the pulse.
INITIAL_WINDOW: tuple[float, float] = (1.0, 3.0)
#: The later phase is fitted if it spans at least this many wingbeats (two envelope points).
LATER_PHASE_MIN_WINGBEATS = 2.0
#: A response has decayed when every state's envelope over the last wingbeat is below this
#: fraction of its largest |deviation| in the short window.
DECAYED_FRACTION = 0.5
#: Tilt from the orbit's attitude beyond which the body has turned over, degrees.
TURNED_OVER_DEG = 90.0
#: Slow frequencies reported per state (strongest first).
SLOW_FREQUENCIES = 3
#: A state moves noticeably if its largest |deviation| reaches this fraction of the largest
#: among the states of its unit group …
NOTICEABLE_FRACTION = 0.05
#: … and exceeds this (nondimensional; round-off level of a symmetric zero is ~1e-13).
NOTICEABLE_FLOOR = 1e-9
#: The linear range ends at this tilt from the orbit's attitude, degrees …
MAX_TILT_DEG = 30.0
#: … or at this body-velocity deviation, U.
MAX_VELOCITY_U = 0.5
#: Scale of the pulse of the linear-range runs.
LINEAR_SCALE = 1e-4
#: Fraction of the divergence thresholds that ends the fit of the linear-range runs.
LINEAR_LIMIT = 0.1
#: First wingbeat of the linear-range fits (stable transients have decayed).
LINEAR_FIT_START = 10.0
#: Response scales of the study's pulses (MODEL.md §6: a translational pulse leaves about
#: 0.25 m/s, a rotational one about 2.5 rad/s); angles and positions are those rates over
#: one wingbeat. Used to weigh states against each other (dominant states).
RESPONSE_SCALES_SI: dict[str, float] = {"velocity": 0.25, "angular_velocity": 2.5}


def symmetry_class(name: str) -> str:
    """``"longitudinal"`` or ``"lateral"``."""
    return "longitudinal" if name.startswith("longitudinal") else "lateral"


def response_scales(units: dict[str, float]) -> dict[str, float]:
    """Per-state response scale in table N units (see :data:`RESPONSE_SCALES_SI`)."""
    v = RESPONSE_SCALES_SI["velocity"]
    w = RESPONSE_SCALES_SI["angular_velocity"]
    t = units["time_s"]
    out: dict[str, float] = {}
    for s in GROUPS["velocity"]:
        out[s] = v / units["velocity_mps"]
    for s in GROUPS["angular_velocity"]:
        out[s] = w / units["angular_velocity_radps"]
    for s in GROUPS["attitude"]:
        out[s] = w * t
    for s in GROUPS["position"]:
        out[s] = v * t / units["length_m"]
    return out


# --- runs ---------------------------------------------------------------------------------


def simulate(
    ref: HoverReference,
    disturbance: str | None,
    wingbeats: int,
    scale: float | None = None,
) -> tuple[np.ndarray, float | None]:
    """One run from the orbit's start: ``(states, diverged_s)``, the SI states at every RK4
    step (``wingbeats × steps + 1`` rows unless the simulator diverged: then up to the last
    finite one, and ``diverged_s`` is when).

    ``disturbance``: a set of :data:`DISTURBANCES` at t = 0, or None (the undisturbed
    orbit); ``scale``: None for the study's pulse (``add_study_disturbance``), or a factor
    on it (the same pulse through ``add_pulse``)."""
    sim = ref.simulator()
    if disturbance is not None:
        if scale is None:
            sim.add_study_disturbance(disturbance, 0.0)
        else:
            un = ref.units
            d = DISTURBANCES[disturbance]
            w, c = un["force_n"], un["mean_chord_m"]
            force = [scale * d.get(k, 0.0) * w for k in ("Fx", "Fy", "Fz")]
            moment = [scale * d.get(k, 0.0) * w * c for k in ("Mx", "My", "Mz")]
            sim.add_pulse(0.0, ref.period_s, force, moment)
    n = int(wingbeats) * sim.steps_per_wingbeat
    run = sim.trajectory(n, record=["state"])  # the whole run in one core call
    return run["state"], run["diverged_s"]


def euler321_continuous(q: np.ndarray) -> np.ndarray:
    """3-2-1 Euler angles ``[roll, pitch, yaw]`` of a time series of quaternions (rows),
    continued through ±90° pitch.

    Every attitude has two triples, (φ, θ, ψ) with |θ| ≤ 90° and (φ + π, ±π − θ, ψ + π).
    When the body pitches over, the first jumps by 180° in roll and yaw; here the series
    switches to the other triple at every such jump (a jump of roll by more than 90°
    between samples, which no real roll rate makes in one RK4 step), so roll and yaw stay
    continuous and pitch runs beyond 90°.
    """
    e = _core.euler_321_from_quat(q)[..., ::-1]  # the core's (yaw, pitch, roll), reversed
    if len(e) < 2:
        return e

    def wrap(a: np.ndarray) -> np.ndarray:
        return (a + math.pi) % (2.0 * math.pi) - math.pi

    jump = np.abs(wrap(np.diff(e[:, 0]))) > 0.5 * math.pi
    branch = np.r_[False, (np.cumsum(jump) % 2).astype(bool)]
    alt = np.column_stack(
        [
            wrap(e[:, 0] + math.pi),
            np.where(e[:, 1] >= 0.0, math.pi, -math.pi) - e[:, 1],
            wrap(e[:, 2] + math.pi),
        ]
    )
    return np.where(branch[:, None], alt, e)


def deviations(states: np.ndarray, reference: np.ndarray, units: dict[str, float]) -> np.ndarray:
    """Deviation of ``states`` from ``reference`` (same times, SI, rows from t = 0),
    columns :data:`STATES` in table N units (Euler-angle differences continuous in time,
    starting within ±π)."""
    n = len(states)
    ref = reference[:n]
    d = np.empty((n, 12))
    d[:, 0:3] = (states[:, 7:10] - ref[:, 7:10]) / units["velocity_mps"]
    d[:, 3:6] = (states[:, 10:13] - ref[:, 10:13]) / units["angular_velocity_radps"]
    e = euler321_continuous(states[:, 3:7]) - euler321_continuous(ref[:, 3:7])
    d[:, 6:9] = np.unwrap((e + math.pi) % (2.0 * math.pi) - math.pi, axis=0)
    d[:, 9:12] = (states[:, 0:3] - ref[:, 0:3]) / units["length_m"]
    return d


def tilt_deg(states: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Angle between the body z axes of ``states`` and ``reference`` (inertial), degrees."""
    n = len(states)
    ez = np.zeros((n, 3))
    ez[:, 2] = 1.0
    a = _core.quat_rotate(states[:, 3:7], ez)
    b = _core.quat_rotate(reference[:n, 3:7], ez)
    c = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def linear_range_end(dev: np.ndarray, tilt: np.ndarray, fraction: float = 1.0) -> int | None:
    """First sample index where the tilt exceeds ``fraction × MAX_TILT_DEG`` or a body
    velocity deviation ``fraction × MAX_VELOCITY_U``; ``None`` if never."""
    bad = (tilt > fraction * MAX_TILT_DEG) | np.any(
        np.abs(dev[:, 0:3]) > fraction * MAX_VELOCITY_U, axis=1
    )
    idx = np.flatnonzero(bad)
    return int(idx[0]) if idx.size else None


def noticeable(dev: np.ndarray, mask: np.ndarray | None = None) -> dict[str, bool]:
    """Which states move noticeably over the rows ``mask`` (see the module docstring)."""
    d = dev if mask is None else dev[mask]
    peak = np.max(np.abs(d), axis=0) if len(d) else np.zeros(12)
    out: dict[str, bool] = {}
    for members in GROUPS.values():
        top = max(peak[STATES.index(s)] for s in members)
        for s in members:
            v = peak[STATES.index(s)]
            out[s] = bool(v > NOTICEABLE_FLOOR and v >= NOTICEABLE_FRACTION * top)
    return out


def stroboscopic_multiplier(samples: np.ndarray) -> dict[str, Any]:
    """The dominant multiplier of a sequence of state vectors sampled once per wingbeat.

    Fits one scalar linear recurrence shared by all channels (columns) of ``samples``
    (rows = wingbeats) by least squares — order 1, ``z_{k+1} = c z_k``, and order 2,
    ``z_{k+2} = c₁ z_{k+1} + c₀ z_k`` — and takes the order-2 fit when it leaves less than
    half the order-1 residual (an oscillation needs it; a real mode does not). Of the
    order-2 characteristic roots, the one whose fitted component is the larger at the end
    of the samples estimates the dominant multiplier μ.

    Returns ``{"re", "im", "abs", "order", "relative_residual"}``.
    """
    Z = np.asarray(samples, dtype=np.float64)
    if Z.ndim == 1:
        Z = Z[:, None]
    if len(Z) < 4:
        raise ValueError("need at least four wingbeats of samples")
    y1, x1 = Z[1:].ravel(), Z[:-1].ravel()
    c = float(x1 @ y1 / (x1 @ x1))
    res1 = float(np.linalg.norm(y1 - c * x1) / np.linalg.norm(y1))
    y2 = Z[2:].ravel()
    X2 = np.column_stack([Z[1:-1].ravel(), Z[:-2].ravel()])
    coef, *_ = np.linalg.lstsq(X2, y2, rcond=None)
    res2 = float(np.linalg.norm(y2 - X2 @ coef) / np.linalg.norm(y2))
    if res2 < 0.5 * res1:
        roots = np.roots([1.0, -coef[0], -coef[1]]).astype(complex)
        # the root that carries the most of the data at the end of the window (a nearly
        # one-dimensional sequence leaves the other root poorly determined)
        k = np.arange(len(Z))
        V = np.column_stack([roots[0] ** k, roots[1] ** k])
        amps, *_ = np.linalg.lstsq(V, Z.astype(complex), rcond=None)
        weight = [np.linalg.norm(amps[i]) * abs(roots[i]) ** k[-1] for i in range(2)]
        mu = complex(roots[int(np.argmax(weight))])
        order, res = 2, res2
    else:
        mu, order, res = complex(c), 1, res1
    return {
        "re": mu.real,
        "im": abs(mu.imag),
        "abs": abs(mu),
        "order": order,
        "relative_residual": res,
    }


def multiplier_times(abs_mu: float) -> tuple[float | None, float | None]:
    """``(t_half, t_double)`` in wingbeats of a multiplier's modulus (ln 2 / |ln |μ||)."""
    if abs_mu <= 0.0:
        return 0.0, None
    g = math.log(abs_mu)
    if g < 0.0:
        return math.log(2.0) / -g, None
    if g > 0.0:
        return None, math.log(2.0) / g
    return None, None


def _growth(t: np.ndarray, x: np.ndarray) -> dict[str, float | None]:
    try:
        th, td = growth_time(t, x)
    except ValueError:
        return {"t_half": None, "t_double": None}
    if th is not None and not math.isfinite(th):
        th = None
    return {"t_half": th, "t_double": td}


def _slow_peak(t_s: np.ndarray, x: np.ndarray, f_hz: float, duration_s: float) -> float | None:
    freqs = main_frequencies(t_s, x, 1, fmin=1.0 / duration_s, fmax=0.5 * f_hz)
    return freqs[0] if freqs else None


def _slow_frequencies(t_s: np.ndarray, x: np.ndarray, f_hz: float) -> list[float]:
    try:
        return slow_frequencies(t_s, x, 1.0 / f_hz, SLOW_FREQUENCIES)
    except ValueError:  # less than one wingbeat after the pulse (the simulator diverged)
        return []


def _long_window(
    t: np.ndarray,
    dev: np.ndarray,
    tilt: np.ndarray,
    short: np.ndarray,
    short_window: dict[str, Any],
    diverged_at: float | None,
    divergence: dict[str, Any] | None,
) -> dict[str, Any]:
    """The long-window outcome and the later phase (see the module docstring)."""
    end = float(t[-1]) if diverged_at is None else min(float(diverged_at), float(t[-1]))
    later = (t >= INITIAL_WINDOW[1] - 1e-9) & (t <= end + 1e-9)
    fitted = end - INITIAL_WINDOW[1] >= LATER_PHASE_MIN_WINGBEATS - 1e-9
    states: dict[str, Any] = {}
    if fitted:
        for s in short_window:
            states[s] = _growth(t[later], dev[later, STATES.index(s)])
    if diverged_at is not None:
        outcome = "diverges"
    else:
        last = t >= t[-1] - 1.0 - 1e-9
        decayed = all(
            np.max(np.abs(dev[last, STATES.index(s)]))
            < DECAYED_FRACTION * np.max(np.abs(dev[short, STATES.index(s)]))
            for s in short_window
        )
        outcome = "decays" if decayed and short_window else "bounded"
    return {
        "outcome": outcome,
        "left_linear_range_at_wingbeat": diverged_at,
        "criterion": None if divergence is None else divergence["criterion"],
        "turned_over": bool(np.max(tilt) > TURNED_OVER_DEG) if len(tilt) else False,
        "later_phase_wingbeats": [INITIAL_WINDOW[1], end] if fitted else None,
        "states": states,
    }


def analyse_mode(
    name: str,
    t: np.ndarray,
    dev: np.ndarray,
    tilt: np.ndarray,
    diverged_s: float | None,
    f_hz: float,
    small: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, Any]:
    """The result of one disturbance set from its deviations (see the module docstring).

    ``t``: wingbeats; ``dev``: deviations (:func:`deviations`); ``tilt``: degrees;
    ``small``: the linear-range run's ``(dev_unscaled, tilt)``, or None.
    """
    cls = symmetry_class(name)
    short = (t >= SHORT_WINDOW[0] - 1e-9) & (t <= SHORT_WINDOW[1] + 1e-9)
    moves = noticeable(dev, short)
    short_window: dict[str, Any] = {}
    for j, s in enumerate(STATES):
        if not moves[s]:
            continue
        g = _growth(t[short], dev[short, j])
        short_window[s] = {
            **g,
            "max_abs": float(np.max(np.abs(dev[short, j]))),
            "unit": UNITS[s],
            "coupling": "direct" if s in CLASS_STATES[cls] else "nonlinear",
        }
    # initial phase: the same envelope fit over the first two wingbeats after the pulse
    first = (t >= INITIAL_WINDOW[0] - 1e-9) & (t <= INITIAL_WINDOW[1] + 1e-9)
    initial = {s: _growth(t[first], dev[first, STATES.index(s)]) for s in short_window}
    # long window
    t_s = t / f_hz
    duration_s = float(t_s[-1] - t_s[0])
    moves_long = noticeable(dev)
    after = t >= SHORT_WINDOW[0] - 1e-9
    freqs: dict[str, list[float]] = {}
    slow: dict[str, float | None] = {}
    slow_averaged: dict[str, list[float]] = {}
    for j, s in enumerate(STATES):
        if moves_long[s]:
            freqs[s] = main_frequencies(t_s, dev[:, j], 3, fmin=2.0 / duration_s)
            slow[s] = _slow_peak(t_s, dev[:, j], f_hz, duration_s)
            slow_averaged[s] = _slow_frequencies(t_s[after], dev[after, j], f_hz)
    end = linear_range_end(dev, tilt)
    diverged_at: float | None = None
    divergence: dict[str, Any] | None = None
    if end is not None or diverged_s is not None:
        if end is not None:
            k = end
            criterion = "tilt" if tilt[k] > MAX_TILT_DEG else "velocity"
        else:
            k = len(t) - 1
            criterion = "simulator"
        if end is None and diverged_s is not None:  # the simulator diverged first
            diverged_at = float(diverged_s * f_hz)
        else:
            diverged_at = float(t[k])
        ratio = {
            "u": abs(dev[k, 0]) / MAX_VELOCITY_U,
            "v": abs(dev[k, 1]) / MAX_VELOCITY_U,
            "w": abs(dev[k, 2]) / MAX_VELOCITY_U,
            "roll": math.degrees(abs(dev[k, 6])) / MAX_TILT_DEG,
            "pitch": math.degrees(abs(dev[k, 7])) / MAX_TILT_DEG,
        }
        top = max(ratio.values())
        leading = sorted((s for s in ratio if ratio[s] >= 0.5 * top), key=lambda s: -ratio[s])
        vel = np.abs(dev[k, 0:3]) / MAX_VELOCITY_U
        divergence = {
            "criterion": criterion,
            "leading_states": leading,
            "relative_to_threshold": ratio,
            "tilt_deg": float(tilt[k]),
            "max_velocity_U": float(np.max(vel) * MAX_VELOCITY_U),
            "deviation": {s: float(dev[k, j]) for j, s in enumerate(STATES)},
        }
    long_window = _long_window(t, dev, tilt, short, short_window, diverged_at, divergence)
    result: dict[str, Any] = {
        "disturbance": dict(DISTURBANCES[name]),
        "short_window": short_window,
        "main_frequencies_hz": freqs,
        "diverged_at_wingbeat": diverged_at,
        "initial": initial,
        "slow_frequencies_hz": slow_averaged,
        "long_window": long_window,
        # extras
        "symmetry_class": cls,
        "mode_frequency_hz": slow,
        "divergence": divergence,
        "simulator_diverged_at_wingbeat": None if diverged_s is None else diverged_s * f_hz,
        "peak_deviation": {s: float(np.max(np.abs(dev[:, j]))) for j, s in enumerate(STATES)},
        "max_tilt_deg": float(np.max(tilt)),
    }
    if small is not None:
        result["linear_range"] = analyse_linear_range(name, t, small[0], small[1], f_hz)
    return result


def analyse_linear_range(
    name: str, t: np.ndarray, dev_unscaled: np.ndarray, tilt: np.ndarray, f_hz: float
) -> dict[str, Any]:
    """The linear-range measures of a scaled-down run (see the module docstring)."""
    cls = symmetry_class(name)
    end = linear_range_end(dev_unscaled, tilt, LINEAR_LIMIT)
    t_end = float(t[-1]) if end is None else float(t[end])
    start = LINEAR_FIT_START if t_end - LINEAR_FIT_START >= 5.0 else SHORT_WINDOW[0]
    mask = (t >= start - 1e-9) & (t <= t_end + 1e-9)
    dev = dev_unscaled / LINEAR_SCALE
    t_s = t / f_hz
    per_state: dict[str, Any] = {}
    for s in CLASS_BODY_STATES[cls]:
        j = STATES.index(s)
        per_state[s] = {
            **_growth(t[mask], dev[mask, j]),
            "slow_frequency_hz": _slow_peak(
                t_s[mask], dev[mask, j], f_hz, float(t_s[mask][-1] - t_s[mask][0])
            ),
        }
    # stroboscopic samples: the start of every wingbeat in the window
    steps = round(1.0 / (t[1] - t[0]))
    k0, k1 = math.ceil(start - 1e-9), math.floor(t_end + 1e-9)
    idx = [k * steps for k in range(k0, k1 + 1) if k * steps < len(t)]
    cols = [STATES.index(s) for s in CLASS_BODY_STATES[cls]]
    out: dict[str, Any] = {
        "scale": LINEAR_SCALE,
        "window_wingbeats": [float(start), t_end],
        "limit_fraction_of_thresholds": LINEAR_LIMIT,
        "states": per_state,
    }
    if len(idx) >= 4:
        mu = stroboscopic_multiplier(dev[np.ix_(idx, cols)])
        th, td = multiplier_times(mu["abs"])
        out["stroboscopic_multiplier"] = mu
        out["t_half"] = th
        out["t_double"] = td
        out["frequency_hz"] = math.atan2(mu["im"], mu["re"]) / (2.0 * math.pi) * f_hz
    return out


def run_modes(
    names: Sequence[str] = MODE_NAMES,
    wingbeats: int = LONG_WINDOW_WINGBEATS,
    progress: bool = True,
    linear_check: bool = True,
    keep_traces: bool = False,
    kinematics: str = "measured",
    model: ModelSpec = DEFAULT_MODEL,
) -> dict[str, Any]:
    """Runs the disturbance responses (see the module docstring).

    Args:
        names: the disturbance sets (default all six).
        wingbeats: long-window length.
        progress: tqdm progress bar on stderr.
        linear_check: also run the scaled-down linear-range responses.
        keep_traces: keep the time histories under ``"_traces"`` (for the figures,
            :func:`hawkmoth_gym.stages.modes.plot_modes`; left out of the JSON).
        kinematics: the kinematic set of the hover reference.
        model: the model's preset and overrides (:mod:`hawkmoth_gym.model`).

    Returns:
        ``{"modes": {name: {...}}, …}`` per the CLI contract plus extras.
    """
    from tqdm import tqdm

    unknown = [n for n in names if n not in MODE_NAMES]
    if unknown:
        raise ValueError(f"unknown disturbance set(s) {unknown}; expected among {MODE_NAMES}")
    started = time.perf_counter()
    ref = hover_reference(kinematics, model=model)
    units = ref.units
    f_hz = ref.frequency_hz
    jobs = 1 + len(names) * (2 if linear_check else 1)
    traces: dict[str, Any] = {}
    modes: dict[str, Any] = {}
    with tqdm(total=jobs, desc="modes", unit="run", disable=not progress) as bar:
        bar.set_postfix_str("reference")
        reference, _ = simulate(ref, None, wingbeats)
        bar.update()
        steps = ref.steps_per_wingbeat
        for name in names:
            bar.set_postfix_str(name)
            states, div_s = simulate(ref, name, wingbeats)
            bar.update()
            t = np.arange(len(states)) / steps
            dev = deviations(states, reference, units)
            tilt = tilt_deg(states, reference)
            small = None
            if linear_check:
                bar.set_postfix_str(f"{name} ×{LINEAR_SCALE:g}")
                s_states, _ = simulate(ref, name, wingbeats, LINEAR_SCALE)
                # (the scaled pulse never diverges; a shorter run is padded, never used)
                s_states = s_states[: len(t)]
                pad = len(t) - len(s_states)
                s_states = np.pad(s_states, ((0, pad), (0, 0)), mode="edge")
                small = (deviations(s_states, reference, units), tilt_deg(s_states, reference))
                bar.update()
            modes[name] = analyse_mode(name, t, dev, tilt, div_s, f_hz, small)
            if keep_traces:
                traces[name] = {"t": t, "dev": dev, "tilt": tilt, "small": small}
    result: dict[str, Any] = {
        "model": model.describe(),
        "modes": modes,
        "units": dict(UNITS),
        "time_unit": "wingbeats",
        "frequency_unit": "Hz",
        "kinematics": kinematics,
        "frequency_hz": f_hz,
        "steps_per_wingbeat": ref.steps_per_wingbeat,
        "short_window_wingbeats": list(SHORT_WINDOW),
        "initial_window_wingbeats": list(INITIAL_WINDOW),
        "slow_frequencies": {
            "signal": "running mean over one wingbeat (wingbeat harmonics removed)",
            "window_wingbeats": [SHORT_WINDOW[0], float(wingbeats)],
            "band": "2 / duration to f / 2",
        },
        "long_window_wingbeats": int(wingbeats),
        "noticeable": {
            "fraction_of_group_max": NOTICEABLE_FRACTION,
            "floor": NOTICEABLE_FLOOR,
            "groups": {k: list(v) for k, v in GROUPS.items()},
        },
        "divergence_criteria": {
            "max_tilt_deg": MAX_TILT_DEG,
            "max_velocity_U": MAX_VELOCITY_U,
            "simulator": "SimulationDivergedError",
        },
        "units_si": {k: float(v) for k, v in units.items()},
        "elapsed_s": time.perf_counter() - started,
    }
    if keep_traces:
        result["_traces"] = traces
    return result


# --- output -------------------------------------------------------------------------------


def public(result: dict[str, Any]) -> dict[str, Any]:
    """The result without its private keys (time histories)."""
    return {k: v for k, v in result.items() if not k.startswith("_")}


def to_json(result: dict[str, Any]) -> str:
    """The result as JSON."""
    return json.dumps(public(result), indent=2, ensure_ascii=False, allow_nan=False)


__all__ = [
    "CLASS_BODY_STATES",
    "CLASS_STATES",
    "DECAYED_FRACTION",
    "DISTURBANCES",
    "GROUPS",
    "INITIAL_WINDOW",
    "LATER_PHASE_MIN_WINGBEATS",
    "LINEAR_SCALE",
    "LONG_WINDOW_WINGBEATS",
    "MAX_TILT_DEG",
    "MAX_VELOCITY_U",
    "MODE_NAMES",
    "NOTICEABLE_FRACTION",
    "SHORT_WINDOW",
    "SLOW_FREQUENCIES",
    "STATES",
    "TURNED_OVER_DEG",
    "analyse_mode",
    "deviations",
    "multiplier_times",
    "public",
    "response_scales",
    "run_modes",
    "simulate",
    "stroboscopic_multiplier",
    "symmetry_class",
    "tilt_deg",
    "to_json",
]
