"""A half-life read from a fit to the wingbeat-averaged response (``hawkmoth damping
--t-half-method fit``).

The first-crossing reading (:func:`hawkmoth_gym.analyses.signals.half_life_interval`: the
first time the envelope falls to half its initial value) rests on two samples of a rippled
signal, so a small change of the response moves it by whole wingbeats. The fit uses every
wingbeat of the decay instead:

- **Samples**: the response's mean over each whole wingbeat k (every harmonic of the
  wingbeat averages out), at the wingbeat's middle t_k = k + ½ (wingbeats).
- **Model**: an exponential ``y = A exp(−σ t)``; where the wingbeat means change sign
  before the decay is done (the DOF oscillates more slowly than the wingbeat), a damped
  oscillation ``y = A exp(−σ t) cos(2π ν t + φ)``. t_half = ln 2 / σ either way.
- **Window**: the exponential uses the samples up to and including the first that falls
  below :data:`FIT_FLOOR` of the first (two half-lives: the decay's own rate, before any
  slow tail of the held system takes over) or, if earlier, the last before |y| grows
  again, at least :data:`MIN_SAMPLES`; the damped
  oscillation the samples until its envelope stays below the floor.
- **A rotation with its attitude** (:func:`fit_rate_with_attitude`, for p and q): turning
  the body moves the wings' mass, offset from the body centre of mass, in gravity, so the
  rate's wingbeat means obey ``y_{k+1} = a y_k + b₁ S_k + b₂ C_k`` with S_k, C_k the
  wingbeat means of sin Θ and cos Θ of the turn Θ (each less its reference's): the
  gravity moment of a mass offset turned by Θ about a fixed axis is a combination of
  sin Θ and cos Θ, exactly. Linear least squares gives the rate's own multiplier a per
  step, free of the attitude mode the turn excites (which otherwise adds to or takes from
  the decay by sign and size of the perturbation); t_half = ln 2 / −ln a. Window: the
  samples down to :data:`RATE_FLOOR` of the first (below it the means carry the
  references' round-off, not the rate), at least :data:`RATE_MIN_SAMPLES`.
- **Confidence interval**: from the fit's covariance (Gauss–Newton, the residual variance
  scaled), σ ± z·s_σ with z = 1.96 (95 %), mapped to t_half = ln 2/σ (an interval that is
  not symmetric about t_half). A fit with as many parameters as samples has no residual
  to scale by: the interval is then ``None``.

Times are in the unit of ``t`` (the analyses pass wingbeats), frequencies in cycles per
that unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

#: The exponential's window ends at the first sample below this fraction of the first.
FIT_FLOOR = 0.25
#: Fewest samples a fit uses (where the response has fallen further, the first few).
MIN_SAMPLES = 3
#: The attitude regression's window ends at the first sample below this fraction of the
#: first; it uses at least :data:`RATE_MIN_SAMPLES` samples (three coefficients and two
#: residual degrees of freedom, whatever the floor).
RATE_FLOOR = 0.01
RATE_MIN_SAMPLES = 5
#: Two-sided normal quantile of the confidence interval (95 %).
Z_95 = 1.959963984540054


@dataclass(frozen=True)
class DecayFit:
    """One fit: ``kind`` ("exponential" or "damped_oscillation"), ``t_half`` (unit of t),
    its 95 % interval ``ci`` (``None`` when the fit has no residual to scale by), the
    parameters (``amplitude`` in the unit of y, ``rate`` σ per unit of t, ``frequency`` ν,
    ``phase_rad``), the samples used (``window``: the first and last sample time)."""

    kind: str
    t_half: float | None
    ci: tuple[float, float] | None
    amplitude: float
    rate: float
    frequency: float
    phase_rad: float
    window: tuple[float, float]
    samples: int
    #: ``rate_with_attitude``: the gravity terms b₁, b₂ (unit of y per step, per unit of
    #: sin Θ and cos Θ); empty for the other kinds.
    attitude_coefficients: tuple[float, ...] = ()

    def curve(self, t: npt.ArrayLike) -> np.ndarray:
        """The fitted model at times ``t`` (``rate_with_attitude``: the rate's own decay,
        the attitude's part left out)."""
        ta = np.asarray(t, dtype=np.float64)
        decay = self.amplitude * np.exp(-self.rate * ta)
        if self.kind in ("exponential", "rate_with_attitude"):
            return decay
        return decay * np.cos(2.0 * math.pi * self.frequency * ta + self.phase_rad)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DecayFit:
        """The fit of :meth:`to_dict`'s output, for its curve (the interval left out)."""
        names = {f.name for f in fields(cls)} - {"ci", "window", "attitude_coefficients"}
        return cls(
            ci=None,
            window=(float(d["window"][0]), float(d["window"][1])),
            attitude_coefficients=tuple(d.get("attitude_coefficients", ())),
            **{k: v for k, v in d.items() if k in names},
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "t_half": self.t_half,
            # an upper end of ∞ (σ not distinguishable from 0) as null
            "ci": None
            if self.ci is None
            else [self.ci[0], self.ci[1] if math.isfinite(self.ci[1]) else None],
            "amplitude": self.amplitude,
            "rate": self.rate,
            "frequency": self.frequency,
            "phase_rad": self.phase_rad,
            "window": list(self.window),
            "samples": self.samples,
            "attitude_coefficients": list(self.attitude_coefficients),
        }


def wingbeat_means(t: npt.ArrayLike, x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The mean of ``x`` over each whole period of ``t`` (unit 1, starting at ``t[0]``;
    ``t`` evenly spaced, the sample at a period's end counted in the next), at the periods'
    middles."""
    ta = np.asarray(t, dtype=np.float64)
    xa = np.asarray(x, dtype=np.float64)
    if ta.ndim != 1 or xa.shape != ta.shape or ta.size < 3:
        raise ValueError("t and x must be 1-D of equal length >= 3")
    dt = float(ta[1] - ta[0])
    per = round(1.0 / dt)
    if per < 2 or abs(per * dt - 1.0) > 1e-9:
        raise ValueError(f"t must hold a whole number (>= 2) of samples per period, dt = {dt}")
    n = (ta.size - 1) // per
    if n < 1:
        raise ValueError("t must span at least one period")
    means = xa[: n * per].reshape(n, per).mean(axis=1)
    return ta[0] + np.arange(n) + 0.5, means


def _half_life(rate: float) -> float | None:
    return math.log(2.0) / rate if rate > 0.0 else None


def _interval(rate: float, se: float | None) -> tuple[float, float] | None:
    """The t_half interval of σ ± z·se (an upper end of ∞ where σ − z·se ≤ 0)."""
    if se is None or not math.isfinite(se) or rate <= 0.0:
        return None
    lo_rate, hi_rate = rate + Z_95 * se, rate - Z_95 * se
    hi = math.log(2.0) / hi_rate if hi_rate > 0.0 else math.inf
    return (math.log(2.0) / lo_rate, hi)


def _covariance_se(jac: np.ndarray, resid: np.ndarray, index: int) -> float | None:
    m, k = jac.shape
    if m <= k:
        return None
    s2 = float(resid @ resid) / (m - k)
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
    except np.linalg.LinAlgError:
        return None
    v = float(cov[index, index])
    return math.sqrt(v) if v >= 0.0 else None


def _fit_exponential(tk: np.ndarray, yk: np.ndarray) -> DecayFit:
    from scipy.optimize import least_squares

    sign = 1.0 if yk[0] >= 0.0 else -1.0
    a = np.abs(yk)
    # start: log-linear regression of the samples that have not crossed zero
    ok = a > 0.0
    if np.count_nonzero(ok) >= 2:
        slope, icept = np.polyfit(tk[ok], np.log(a[ok]), 1)
        r0, a0 = max(-float(slope), 1e-6), math.exp(float(icept))
    else:
        r0, a0 = 1.0, float(a[0]) or 1.0

    def res(p: np.ndarray) -> np.ndarray:
        return sign * p[0] * np.exp(-p[1] * tk) - yk

    def jac(p: np.ndarray) -> np.ndarray:
        e = np.exp(-p[1] * tk)
        return np.column_stack([sign * e, -sign * p[0] * tk * e])

    fit = least_squares(res, [a0, r0], jac=jac, method="lm")
    amp, rate = float(fit.x[0]), float(fit.x[1])
    se = _covariance_se(jac(fit.x), fit.fun, 1)
    return DecayFit(
        "exponential",
        _half_life(rate),
        _interval(rate, se),
        sign * amp,
        rate,
        0.0,
        0.0,
        (float(tk[0]), float(tk[-1])),
        int(tk.size),
    )


def _fit_oscillation(tk: np.ndarray, yk: np.ndarray) -> DecayFit:
    from scipy.optimize import least_squares

    crossings = np.nonzero(np.diff(np.sign(yk)) != 0)[0]
    # start: the first zero crossing is a quarter period in (cos from its crest)
    t_cross = float(tk[crossings[0]] + tk[crossings[0] + 1]) / 2.0 - float(tk[0])
    nu0 = min(0.25 / max(t_cross, 0.5), 0.45)
    env = np.maximum.accumulate(np.abs(yk)[::-1])[::-1]
    slope = np.polyfit(tk, np.log(np.maximum(env, 1e-12 * env[0])), 1)[0]
    r0 = max(-float(slope), 1e-3)
    p0 = [float(yk[0]) * math.exp(r0 * tk[0]), r0, nu0, -2.0 * math.pi * nu0 * float(tk[0])]

    def res(p: np.ndarray) -> np.ndarray:
        return p[0] * np.exp(-p[1] * tk) * np.cos(2.0 * math.pi * p[2] * tk + p[3]) - yk

    fit = least_squares(res, p0, method="lm")
    amp, rate, nu, ph = (float(v) for v in fit.x)
    if amp < 0.0:
        amp, ph = -amp, ph + math.pi
    if nu < 0.0:
        nu, ph = -nu, -ph
    ph = math.remainder(ph, 2.0 * math.pi)
    se = _covariance_se(fit.jac, fit.fun, 1)
    return DecayFit(
        "damped_oscillation",
        _half_life(rate),
        _interval(rate, se),
        amp,
        rate,
        nu,
        ph,
        (float(tk[0]), float(tk[-1])),
        int(tk.size),
    )


def fit_decay(tk: npt.ArrayLike, yk: npt.ArrayLike) -> DecayFit | None:
    """The half-life fit of the samples ``(tk, yk)`` (e.g. :func:`wingbeat_means`; see the
    module docstring for the model and the window); ``None`` when there are fewer than
    :data:`MIN_SAMPLES` samples or the first is zero."""
    t = np.asarray(tk, dtype=np.float64)
    y = np.asarray(yk, dtype=np.float64)
    if t.size < MIN_SAMPLES or y[0] == 0.0 or not np.all(np.isfinite(y)):
        return None
    a = np.abs(y) / abs(y[0])
    below = np.nonzero(a < FIT_FLOOR)[0]
    end = int(below[0]) + 1 if below.size else t.size
    # the decay ends where |y| stops falling (a slower part of the held system, e.g. a
    # pitch-angle mode, takes over there)
    rising = np.nonzero(np.diff(a[:end]) > 0.0)[0]
    if rising.size:
        end = int(rising[0]) + 1
    end = max(end, MIN_SAMPLES)
    head = y[:end]
    flips = np.nonzero(np.sign(head[1:]) != np.sign(head[0]))[0]
    if flips.size == 0:
        return _fit_exponential(t[:end], y[:end])
    # oscillates: samples until the envelope (largest |y| from there on) stays below the
    # floor; at least four (the damped oscillation has four parameters) plus one
    env = np.maximum.accumulate(a[::-1])[::-1]
    stay = np.nonzero(env < FIT_FLOOR)[0]
    end = int(stay[0]) + 1 if stay.size else t.size
    end = min(max(end, 5), t.size)
    if end < 5:
        return _fit_exponential(t[: max(flips[0] + 1, MIN_SAMPLES)], y[: max(flips[0] + 1, 3)])
    return _fit_oscillation(t[:end], y[:end])


def fit_rate_with_attitude(
    tk: npt.ArrayLike, yk: npt.ArrayLike, sin_k: npt.ArrayLike, cos_k: npt.ArrayLike
) -> DecayFit | None:
    """The rate's own half-life of a rotation (module docstring): the samples ``(tk, yk)``
    of the rate (evenly spaced, e.g. :func:`wingbeat_means`) and the means ``sin_k``,
    ``cos_k`` of sin Θ and cos Θ over the same steps, each less its reference's. ``None``
    with fewer than :data:`RATE_MIN_SAMPLES` samples above the floor, a first sample of
    zero or a multiplier outside (0, 1) (no decay to read)."""
    t = np.asarray(tk, dtype=np.float64)
    y = np.asarray(yk, dtype=np.float64)
    s = np.asarray(sin_k, dtype=np.float64)
    c = np.asarray(cos_k, dtype=np.float64)
    if t.size != y.size or s.shape != y.shape or c.shape != y.shape:
        raise ValueError("tk, yk, sin_k and cos_k must have one length")
    if t.size < RATE_MIN_SAMPLES or y[0] == 0.0 or not np.all(np.isfinite(y)):
        return None
    below = np.nonzero(np.abs(y) < RATE_FLOOR * abs(y[0]))[0]
    end = max(int(below[0]) if below.size else t.size, RATE_MIN_SAMPLES)
    # y_{k+1} from (y_k, S_k, C_k), k < end − 1
    a = np.column_stack([y[: end - 1], s[: end - 1], c[: end - 1]])
    b = y[1:end]
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    mult = float(coef[0])
    if not 0.0 < mult < 1.0:
        return None
    dt = float(t[1] - t[0])
    rate = -math.log(mult) / dt
    # the multiplier's standard error, mapped to σ (dσ/da = −1 / (a dt))
    se_a = _covariance_se(a, a @ coef - b, 0)
    se = None if se_a is None else se_a / (mult * dt)
    return DecayFit(
        "rate_with_attitude",
        _half_life(rate),
        _interval(rate, se),
        float(y[0] * math.exp(rate * t[0])),
        rate,
        0.0,
        0.0,
        (float(t[0]), float(t[end - 1])),
        int(end),
        attitude_coefficients=(float(coef[1]), float(coef[2])),
    )


def pooled_interval(
    t_halves: list[float | None], cis: list[tuple[float, float] | None]
) -> tuple[float, float] | None:
    """The 95 % interval of the mean of several fitted half-lives: each run's standard
    error from its interval (its width / 2z, the larger side), combined as the standard
    error of a mean of independent estimates. ``None`` if any run lacks an interval."""
    if not t_halves or any(t is None for t in t_halves) or any(c is None for c in cis):
        return None
    errs = []
    for t, c in zip(t_halves, cis, strict=True):
        assert t is not None and c is not None
        errs.append(max(t - c[0], c[1] - t) / Z_95)
    mean = float(np.mean([t for t in t_halves if t is not None]))
    se = math.sqrt(sum(e * e for e in errs)) / len(errs)
    if not math.isfinite(se):
        return None
    return (mean - Z_95 * se, mean + Z_95 * se)


__all__ = [
    "FIT_FLOOR",
    "MIN_SAMPLES",
    "RATE_FLOOR",
    "RATE_MIN_SAMPLES",
    "DecayFit",
    "fit_decay",
    "fit_rate_with_attitude",
    "pooled_interval",
    "wingbeat_means",
]
