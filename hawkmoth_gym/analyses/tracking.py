"""The closed-loop frequency response of flower tracking (docs/tasks.md).

The flower follows a sum of sines whose frequencies are all multiples of ``1 / period_s``
(the default's common period is 10 s). Over a window of whole common periods every
stimulus frequency falls exactly on a DFT bin, and the other stimulus components are
orthogonal to it: the moth's position ``y`` and the flower's ``u``, projected onto
``e^{−2πi f t}`` at a stimulus frequency ``f``, give the response ``H(f) = Y(f) / U(f)``
with no leakage. Gain is ``|H|``, phase ``arg H`` in degrees (negative: the moth lags).

Coherence at ``f``: the window is split into ``M ≥ 2`` segments of one common period each,
and ``γ² = |Σ_m Y_m U_m*|² / (Σ_m |Y_m|² Σ_m |U_m|²)`` (1 for a response that is the same
linear function of the stimulus in every segment; less with noise, drift or
nonlinearity). With a single period it is not defined (``None``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# defined in hawkmoth_gym.errors; importable from here too
from ..errors import PolicyMismatchError as PolicyMismatchError
from ..errors import PolicyNotFoundError as PolicyNotFoundError


@dataclass(frozen=True)
class FrequencyPoint:
    """The response at one stimulus frequency."""

    #: stimulus frequency, Hz
    frequency_hz: float
    #: |Y / U|
    gain: float
    #: arg(Y / U), degrees in (−180, 180]
    phase_deg: float
    #: magnitude-squared coherence over whole-period segments, or None with one segment
    coherence: float | None

    def to_json(self) -> dict[str, float | None]:
        return {
            "frequency_hz": self.frequency_hz,
            "gain": self.gain,
            "phase_deg": self.phase_deg,
            "coherence": self.coherence,
        }


def _bin(x: np.ndarray, t: np.ndarray, f: float) -> complex:
    """``(2 / N) Σ x_n e^{−2πi f t_n}``: the complex amplitude of ``x`` at ``f``."""
    return complex(2.0 / len(x) * np.sum(x * np.exp(-2j * np.pi * f * t)))


def whole_periods(n_samples: int, dt_s: float, period_s: float) -> int:
    """How many whole common periods ``n_samples`` samples ``dt_s`` apart hold."""
    return int(np.floor(n_samples * dt_s / period_s + 1e-9))


def frequency_response(
    stimulus: np.ndarray,
    response: np.ndarray,
    dt_s: float,
    frequencies_hz: Sequence[float],
    period_s: float,
    skip_periods: int = 0,
) -> list[FrequencyPoint]:
    """Gain, phase and coherence of ``response`` against ``stimulus`` (equal length, sampled
    every ``dt_s`` from t = 0) at each of ``frequencies_hz``, every one a whole multiple of
    ``1 / period_s``, over the whole common periods after the first ``skip_periods`` (the
    transient), up to the end of the last whole one. ``period_s`` must be a whole
    number of samples. Raises ``ValueError`` otherwise or for a record shorter than one
    period."""
    u = np.asarray(stimulus, dtype=np.float64)
    y = np.asarray(response, dtype=np.float64)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f"stimulus {u.shape} and response {y.shape} must be equal 1-D")
    per = period_s / dt_s
    if abs(per - round(per)) > 1e-6 * per:
        raise ValueError(f"the period {period_s} s is not a whole number of {dt_s} s samples")
    per = round(per)
    for f in frequencies_hz:
        k = f * period_s
        if abs(k - round(k)) > 1e-6 * max(k, 1.0) or round(k) < 1:
            raise ValueError(f"{f} Hz is not a whole multiple of 1 / {period_s} s")
    start = int(skip_periods) * per
    m = (len(u) - start) // per
    if m < 1:
        raise ValueError(
            f"{len(u)} samples hold no whole period of {per} after {skip_periods} skipped"
        )
    t = np.arange(len(u), dtype=np.float64) * dt_s
    out = []
    for f in frequencies_hz:
        sl = slice(start, start + m * per)
        uf, yf = _bin(u[sl], t[sl], f), _bin(y[sl], t[sl], f)
        h = yf / uf
        coherence = None
        if m >= 2:
            cross, pu, py = 0j, 0.0, 0.0
            for j in range(m):
                s = slice(start + j * per, start + (j + 1) * per)
                us, ys = _bin(u[s], t[s], f), _bin(y[s], t[s], f)
                cross += ys * np.conj(us)
                pu += abs(us) ** 2
                py += abs(ys) ** 2
            coherence = float(abs(cross) ** 2 / (pu * py)) if pu * py > 0 else 0.0
        out.append(
            FrequencyPoint(
                frequency_hz=float(f),
                gain=float(abs(h)),
                phase_deg=float(np.degrees(np.angle(h))),
                coherence=coherence,
            )
        )
    return out


#: The default stimulus's frequencies as multiples of its 0.1 Hz fundamental (the core's
#: ``DEFAULT_FREQUENCIES_HZ``: 0.2, 0.3, 0.5, …, 19.9 Hz).
DEFAULT_MULTIPLES = (2, 3, 5, 7, 11, 17, 29, 43, 79, 137, 199)


def snap_frequencies(
    multiples: Sequence[int], dt_s: float, period_s: float = 10.0
) -> tuple[list[float], int]:
    """Stimulus frequencies ``k / (N dt)`` for the ``multiples`` k, with ``N`` the whole
    number of samples (control steps ``dt_s`` apart) nearest ``period_s``: the common
    period is then exactly ``N`` samples and every frequency falls on a DFT bin. The
    control period (a half stroke of the trimmed wingbeat) is not a divisor of 10 s, so the
    nominal 0.1 Hz multiples move by less than ``dt / (2 · period)`` relative (< 0.1 %).
    Returns ``(frequencies_hz, N)``."""
    n = round(period_s / dt_s)
    return [k / (n * dt_s) for k in multiples], n


#: The stimuli of ``hawkmoth tracking --stimulus`` (the env's ``flower.signal`` with ``-``).
STIMULI = ("sum-of-sines", "chirp", "sine")
#: Chirp of the frequency response (``--stimulus chirp``): amplitude (R), band (Hz),
#: duration (s) and the length of the H1 estimate's segments (s).
CHIRP_AMPLITUDE_R = 0.1
CHIRP_BAND_HZ = (0.2, 20.0)
CHIRP_DURATION_S = 40.0
CHIRP_SEGMENT_S = 8.0
#: Single sine (``--stimulus sine``): amplitude (R) and nominal frequency (Hz; snapped to a
#: whole number of cycles per common period).
SINE_AMPLITUDE_R = 0.5
SINE_FREQUENCY_HZ = 1.0


def chirp_response(
    stimulus: np.ndarray,
    response: np.ndarray,
    dt_s: float,
    frequencies_hz: Sequence[float],
    segment_s: float = CHIRP_SEGMENT_S,
) -> list[FrequencyPoint]:
    """The H1 estimate of the response to a broadband stimulus (a chirp), at each of
    ``frequencies_hz``: the record is cut into Hann-windowed segments of ``segment_s``
    overlapping by half, each segment's complex amplitudes ``U_m(f)``, ``Y_m(f)`` are
    taken at exactly ``f`` (a DFT at ``f``, not on the bins), and

        ``H1 = Σ_m Y_m U_m* / Σ_m |U_m|²``,  ``γ² = |Σ_m Y_m U_m*|² / (Σ|U_m|² Σ|Y_m|²)``.

    Each segment weighs in by the stimulus energy it holds at ``f`` (a linear chirp passes
    through ``f`` once), so the estimate is unbiased for a linear system and noise on the
    response falls out of the cross-spectrum; the resolution is the Hann main lobe,
    ``±2 / segment_s``. Coherence is 1 for a linear, noise-free response whose impulse
    response is short against a segment (less with nonlinearity, noise or a response
    longer than the segment). Raises ``ValueError`` for unequal inputs or a record
    shorter than one segment."""
    u = np.asarray(stimulus, dtype=np.float64)
    y = np.asarray(response, dtype=np.float64)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f"stimulus {u.shape} and response {y.shape} must be equal 1-D")
    n = round(segment_s / dt_s)
    if n < 8 or n > len(u):
        raise ValueError(f"segments of {segment_s} s do not fit a record of {len(u)} samples")
    hop = n // 2
    w = np.hanning(n)
    t = np.arange(n) * dt_s
    out = []
    for f in frequencies_hz:
        e = w * np.exp(-2j * np.pi * f * t)
        cross, pu, py = 0j, 0.0, 0.0
        for start in range(0, len(u) - n + 1, hop):
            us = complex(np.dot(u[start : start + n], e))
            ys = complex(np.dot(y[start : start + n], e))
            cross += ys * np.conj(us)
            pu += abs(us) ** 2
            py += abs(ys) ** 2
        h = cross / pu if pu > 0 else 0j
        out.append(
            FrequencyPoint(
                frequency_hz=float(f),
                gain=float(abs(h)),
                phase_deg=float(np.degrees(np.angle(h))),
                coherence=float(abs(cross) ** 2 / (pu * py)) if pu * py > 0 else 0.0,
            )
        )
    return out


def chirp_lowest_frequency(
    duration_s: float = CHIRP_DURATION_S, segment_s: float = CHIRP_SEGMENT_S
) -> float:
    """The lowest frequency the chirp's H1 resolves: a linear sweep at ``rate`` Hz/s stays
    within a segment's Hann main lobe (``±2 / segment_s``) for ``4 / (segment_s · rate)``
    seconds, which must hold two cycles of ``f`` — else the loop never reaches its
    steady response there: ``f ≥ rate · segment_s / 2`` (2.0 Hz for the default 0.2–20 Hz
    over 40 s, 8 s segments)."""
    lo, hi = CHIRP_BAND_HZ
    return (hi - lo) / duration_s * segment_s / 2.0


@dataclass(frozen=True)
class Stimulus:
    """What the flower does in one frequency-response run, and how it is analysed."""

    #: One of :data:`STIMULI`.
    name: str
    #: ``gym.make`` keywords that set the flower's signal.
    overrides: dict[str, Any]
    #: The frequencies the response is reported at, Hz.
    frequencies_hz: list[float]
    #: The common period, in control steps (sum of sines, sine), or 0 (chirp).
    period_steps: int
    #: How many control steps the run lasts.
    steps: int


def make_stimulus(
    name: str,
    dt_s: float,
    periods: int = 3,
    *,
    frequency_hz: float = SINE_FREQUENCY_HZ,
    chirp_duration_s: float = CHIRP_DURATION_S,
) -> Stimulus:
    """The stimulus ``name`` for a control step of ``dt_s``: the default sum of sines or a
    sine of ``frequency_hz``, each snapped (:func:`snap_frequencies`) onto a 10 s common
    period, ``periods`` of them; or the chirp of :data:`CHIRP_BAND_HZ` over
    ``chirp_duration_s``, reported at the default stimulus frequencies inside its band
    from :func:`chirp_lowest_frequency` up.
    ``ValueError`` names the bad argument."""
    if name not in STIMULI:
        raise ValueError(f"stimulus must be one of {', '.join(STIMULI)}, got {name!r}")
    if periods < 1:
        raise ValueError(f"periods must be at least 1, got {periods}")
    if name == "sum-of-sines":
        freqs, n = snap_frequencies(DEFAULT_MULTIPLES, dt_s)
        return Stimulus(name, {"flower__frequencies_hz": freqs}, freqs, n, periods * n)
    if name == "sine":
        k = round(frequency_hz * 10.0)
        if k < 1:
            raise ValueError(f"frequency_hz must be at least 0.1 Hz, got {frequency_hz}")
        freqs, n = snap_frequencies([k], dt_s)
        ov = {
            "flower__signal": "sine",
            "flower__frequency_hz": freqs[0],
            "flower__amplitude_r": SINE_AMPLITUDE_R,
        }
        return Stimulus(name, ov, freqs, n, periods * n)
    lo, hi = CHIRP_BAND_HZ
    f_min = chirp_lowest_frequency(chirp_duration_s)
    freqs = [0.1 * k for k in DEFAULT_MULTIPLES if max(lo, f_min) <= 0.1 * k <= hi]
    ov = {
        "flower__signal": "chirp",
        "flower__chirp_start_hz": lo,
        "flower__chirp_end_hz": hi,
        "flower__chirp_duration_s": chirp_duration_s,
        "flower__amplitude_r": CHIRP_AMPLITUDE_R,
    }
    return Stimulus(name, ov, freqs, 0, round(chirp_duration_s / dt_s))


def control_period_s(env_overrides: Mapping[str, Any] | None = None) -> float:
    """The flower env's control period (s) for ``env_overrides``."""
    import gymnasium as gym

    import hawkmoth_gym  # noqa: F401  (registers the env)

    probe: Any = gym.make("HawkmothFlowerTrack-v0", **dict(env_overrides or {})).unwrapped
    dt = float(probe._core.control_period_s)
    probe.close()
    return dt


def run_frequency_response(
    controller: Any,
    env_overrides: Mapping[str, Any] | None = None,
    stimulus: str | Stimulus = "sum-of-sines",
    *,
    periods: int = 3,
    seed: int = 0,
) -> dict[str, Any]:
    """The closed-loop frequency response of flower tracking: the clean entry point
    (controller, env config → result).

    Runs ``HawkmothFlowerTrack-v0`` (``env_overrides``: ``gym.make`` keywords) under
    ``controller`` (``act(obs_batch)``; or a callable ``env -> controller`` building it for
    the env, e.g. for its observation names) with the flower on ``stimulus``
    (:func:`make_stimulus`; ``periods`` common periods, the first skipped as the
    transient when two or more survive) and returns the CLI document of
    ``hawkmoth tracking`` without ``controller``: ``stimulus``, ``axis``,
    ``frequency_response`` (per frequency: ``frequency_hz``, ``gain``, ``phase_deg``,
    ``coherence``, and the extras ``error_ratio`` = |1 − H|, the fraction of the flower's
    motion at that frequency the moth does not follow, and ``stimulus_amplitude_r``),
    ``tracking_error_rms_R`` (the env's ``position_error_r`` over the run), ``survived``
    and the extras ``survived_s``, ``periods_analysed``, ``method``, ``seed``. The
    response is the moth's CM against the flower's displacement along the flower's axis,
    both in R."""
    import gymnasium as gym

    import hawkmoth_gym  # noqa: F401  (registers the env)

    overrides = dict(env_overrides or {})
    dt = control_period_s(overrides)
    stim = stimulus if isinstance(stimulus, Stimulus) else make_stimulus(stimulus, dt, periods)
    env: Any = gym.make(
        "HawkmothFlowerTrack-v0", max_wingbeats=1e6, **{**overrides, **stim.overrides}
    ).unwrapped
    if callable(controller) and not hasattr(controller, "act"):
        controller = controller(env)
    if hasattr(controller, "reset"):
        controller.reset()
    axis = str(env.config["flower"]["axis"])
    k, sign = {"lateral": (1, 1.0), "vertical": (2, -1.0), "fore_aft": (0, 1.0)}[axis]
    length = env.config["model"]["wing"]["span_mm"] * 1e-3  # R, m
    obs, _ = env.reset(seed=seed)
    u, y, err = [], [], []
    survived = True
    for _ in range(stim.steps):
        a = np.asarray(controller.act(obs[None, :]))[0].astype(np.float32)
        obs, _, terminated, _, info = env.step(a)
        com, target, _ = env._core.positions(0)
        u.append(sign * target[k] / length)
        y.append(sign * com[k] / length)
        err.append(info["position_error_r"])
        if terminated:
            survived = False
            break
    env.close()
    uu, yy = np.array(u), np.array(y)
    points: list[FrequencyPoint] = []
    analysed = 0
    if stim.period_steps:
        whole = len(u) // stim.period_steps
        skip = 1 if whole >= 2 else 0
        if whole >= 1:
            m = whole * stim.period_steps
            points = frequency_response(
                uu[:m], yy[:m], dt, stim.frequencies_hz, stim.period_steps * dt, skip
            )
            analysed = whole - skip
        method = "dft at the stimulus frequencies over whole common periods"
        amps = []
        for p in points:
            s0 = skip * stim.period_steps
            sl = slice(s0, s0 + analysed * stim.period_steps)
            amps.append(abs(_bin(uu[sl], np.arange(len(u))[sl] * dt, p.frequency_hz)))
    else:
        # a run lost part-way: the record up to one segment before the loss (the
        # divergence is no linear response), at the frequencies the sweep had passed a
        # Hann main lobe before that (its frequency rises linearly over its duration)
        lo, hi = CHIRP_BAND_HZ
        kept = len(u) if survived else max(0, len(u) - round(CHIRP_SEGMENT_S / dt))
        reached = lo + (hi - lo) * min(1.0, kept / stim.steps) - 2.0 / CHIRP_SEGMENT_S
        freqs = [f for f in stim.frequencies_hz if survived or f < reached]
        if freqs and kept * dt >= CHIRP_SEGMENT_S:
            points = chirp_response(uu[:kept], yy[:kept], dt, freqs)
        method = f"H1 cross-spectral estimate, Hann segments of {CHIRP_SEGMENT_S} s, 50 % overlap"
        amps = [CHIRP_AMPLITUDE_R] * len(points)
    response = []
    for p, amp in zip(points, amps, strict=True):
        h = p.gain * np.exp(1j * np.radians(p.phase_deg))
        response.append(
            {**p.to_json(), "error_ratio": float(abs(1.0 - h)), "stimulus_amplitude_r": amp}
        )
    return {
        "stimulus": stim.name,
        "axis": axis,
        "frequency_response": response,
        "tracking_error_rms_R": float(np.sqrt(np.mean(np.square(err)))) if err else 0.0,
        "survived": survived,
        "survived_s": len(u) * dt,
        "periods_analysed": analysed,
        "method": method,
        "seed": seed,
    }


def survival(
    controller: Any,
    env_overrides: Mapping[str, Any] | None = None,
    seeds: Sequence[int] = (0, 1, 2, 3),
    *,
    periods: int = 3,
    stimulus: str = "sum-of-sines",
) -> dict[str, Any]:
    """Repeats of :func:`run_frequency_response` over ``seeds`` (gusts as in
    ``env_overrides``, e.g. ``gust="moderate"``): ``runs``, ``survived`` (how many),
    ``mean_survived_s`` and the rms tracking error of each run."""
    runs = [
        run_frequency_response(controller, env_overrides, stimulus, periods=periods, seed=s)
        for s in seeds
    ]
    return {
        "gust": dict(env_overrides or {}).get("gust"),
        "seeds": list(seeds),
        "runs": len(runs),
        "survived": sum(bool(r["survived"]) for r in runs),
        "mean_survived_s": float(np.mean([r["survived_s"] for r in runs])) if runs else 0.0,
        "tracking_error_rms_R": [r["tracking_error_rms_R"] for r in runs],
    }


def measure_tracking(
    controller: object, periods: int = 3, seed: int = 0, **overrides: Any
) -> dict[str, object]:
    """:func:`run_frequency_response` on the default sum of sines, with ``overrides`` as
    ``gym.make`` keywords; ``controller`` may also be a callable ``obs_names ->
    controller``."""
    ctrl: Any = controller
    if callable(controller) and not hasattr(controller, "act"):
        build: Callable[[Any], Any] = controller

        def ctrl(env: Any) -> Any:
            return build(env.obs_names)

    return run_frequency_response(ctrl, overrides, "sum-of-sines", periods=periods, seed=seed)
