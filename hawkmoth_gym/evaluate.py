"""``hawkmoth evaluate``: open-loop against closed-loop hover on one fixed, seeded scenario set.

The scenarios (:func:`scenario_set`):

- the six disturbance sets of MODEL.md §6 (``longitudinal_1`` … ``lateral_3``), each a
  one-wingbeat force/moment pulse at the start of the first downstroke (wingbeat 0) from
  the hover reference, in calm air (gusts off);
- ``episodes_per_level`` random-gust episodes at each gust level ``none``, ``light``,
  ``moderate``, ``severe``, with fixed seeds (``seed + 1000·level_index + k``).

All scenarios of a controller run in one native batch (:func:`run_scenarios`; no autoreset:
an environment whose episode ended is frozen out of the statistics). Per scenario:
``survived_wingbeats`` (time of termination, or the episode length), ``survived`` (reached
the time limit), ``rms_position_R`` (RMS of the distance from the target over the control
steps until the end), ``max_tilt_deg``; for the disturbance sets also the closed-loop half
or doubling time (wingbeats) of every state the pulse moves noticeably, over a short window
(10 wingbeats after the pulse), of the response minus the undisturbed (calm) run — the
method of MODEL.md §7. The summary has the contract's ``survival_rate`` and
``mean_survived_wingbeats`` plus per-gust-level survival and mean RMS position.

The states recorded are the true ones, from the core (the step info's ``linear_state``:
no sensor noise, no latency, whatever the controller observes), and each episode's
``ended_by`` is the reason the core gives (``info["termination_reason"]``: ``tilt``,
``position``, ``diverged``, ``time_limit`` or, on the cruise task, ``speed``).

:func:`compare` runs several controllers on the same scenarios and draws the figures:
time histories on a disturbance, survival against gust level, X–Z / X–Y trajectories.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from ._core import TERMINATION_REASONS, BatchEnv
from .analyses.signals import growth_time
from .atomic import save_figure
from .config import build_config
from .controllers import control_period_wingbeats
from .names import MODE_NAMES, STATE_NAMES

#: The six disturbance sets of MODEL.md §6.
STUDY_DISTURBANCES: tuple[str, ...] = MODE_NAMES
#: The named gust levels, in increasing severity.
GUST_LEVELS: tuple[str, ...] = ("none", "light", "moderate", "severe")
#: Default number of seeded random-gust episodes per gust level.
EPISODES_PER_LEVEL = 20
#: Default episode length of the evaluation, wingbeats.
MAX_WINGBEATS = 150.0
#: States whose closed-loop half/doubling times are reported for the disturbance sets.
RESPONSE_STATES: tuple[str, ...] = ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw")
#: A state "moves noticeably" when its response exceeds this (table N units, rad):
#: about a tenth of what a study pulse gives it in one wingbeat (0.25 m/s ≈ 0.09 U;
#: 2.5 rad/s ≈ 0.016 U/c̄; ~0.08 rad).
NOTICEABLE: dict[str, float] = {
    "u": 0.005,
    "v": 0.005,
    "w": 0.005,
    "p": 0.0015,
    "q": 0.0015,
    "r": 0.0015,
    "roll": 0.008,
    "pitch": 0.008,
    "yaw": 0.008,
}
#: Length of the short fitting window after the pulse, wingbeats.
SHORT_WINDOW_WINGBEATS = 10.0
#: Env options that belong to a controller's interface (what it observes and drives);
#: the scenario physics is the same for every controller.
INTERFACE_KEYS: tuple[str, ...] = (
    "action_set",
    "action_ranges",
    "control_period",
    "blend_fraction",
    "sensors",
    "sensor_noise",
    "latency_wingbeats",
)

#: Panels of the time-history figures: the states each disturbance set excites.
_PANELS = {
    "longitudinal": ("u", "w", "q", "pitch", "X", "Z"),
    "lateral": ("v", "p", "r", "roll", "yaw", "Y"),
}
_LABELS = {
    "u": "u (U)",
    "v": "v (U)",
    "w": "w (U)",
    "p": "p (U/c̄)",
    "q": "q (U/c̄)",
    "r": "r (U/c̄)",
    "roll": "roll (°)",
    "pitch": "pitch (°)",
    "yaw": "yaw (°)",
    "X": "X (R)",
    "Y": "Y (R)",
    "Z": "Z (R, down)",
}


@dataclass(frozen=True)
class Scenario:
    """One evaluation episode: a named study disturbance in calm air, or a gust episode."""

    name: str
    gust: str
    seed: int
    disturbance: str | None = None

    @property
    def kind(self) -> str:
        return "disturbance" if self.disturbance else "gust"


def scenario_set(
    episodes_per_level: int = EPISODES_PER_LEVEL,
    seed: int = 0,
    *,
    disturbances: Sequence[str] = STUDY_DISTURBANCES,
    levels: Sequence[str] = GUST_LEVELS,
) -> list[Scenario]:
    """The fixed, seeded scenario set: the disturbance sets, then the gust episodes."""
    out = [Scenario(d, "none", seed, d) for d in disturbances]
    for li, level in enumerate(levels):
        li_all = GUST_LEVELS.index(level) if level in GUST_LEVELS else li
        for k in range(episodes_per_level):
            out.append(Scenario(f"gust_{level}_{k:02d}", level, seed + 1000 * li_all + k))
    return out


@dataclass
class EpisodeResult:
    """What one scenario gave (histories at the control steps, from t = 0)."""

    scenario: Scenario
    survived_wingbeats: float
    survived: bool
    rms_position_R: float
    max_tilt_deg: float
    ended_by: str | None
    episode_return: float
    control_steps: int
    t: np.ndarray = field(repr=False)
    states: np.ndarray = field(repr=False)  # (len(t), len(STATE_NAMES))
    actions: np.ndarray = field(repr=False)  # (len(t) - 1, action_dim)
    short_window: dict[str, dict[str, float | None]] | None = None

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "name": self.scenario.name,
            "survived_wingbeats": round(float(self.survived_wingbeats), 6),
            "survived": bool(self.survived),
            "rms_position_R": float(self.rms_position_R),
            "max_tilt_deg": float(self.max_tilt_deg),
            "kind": self.scenario.kind,
            "gust": self.scenario.gust,
            "seed": int(self.scenario.seed),
            "ended_by": self.ended_by,
            "return": float(self.episode_return),
        }
        if self.scenario.disturbance:
            d["disturbance"] = self.scenario.disturbance
            d["short_window"] = self.short_window or {}
        return d


def interface_overrides(controller: Any) -> dict[str, Any]:
    """The env options of ``controller.env_overrides`` that belong to its interface."""
    ov = getattr(controller, "env_overrides", None) or {}
    return {k: v for k, v in ov.items() if k.split("__")[0] in INTERFACE_KEYS}


def _check_policy_fits(controller: Any, obs_dim: int, action_dim: int) -> None:
    """A learned policy (``controller.model``, an SB3 model) must take the envs'
    observations and give their actions: else PolicyMismatchError (``field``
    ``controller``) before any episode runs (a flower policy on the hover envs crashed)."""
    model = getattr(controller, "model", None)
    space = getattr(model, "observation_space", None)
    if space is None:
        return
    from .analyses.tracking import PolicyMismatchError

    have = tuple(space.shape)
    if have != (obs_dim,):
        raise PolicyMismatchError(
            f"--controller: the policy takes observations of shape {have}, these envs give "
            f"({obs_dim},) (a policy of another task or action set)"
        )
    actions = getattr(getattr(model, "action_space", None), "shape", None)
    if actions is not None and tuple(actions) != (action_dim,):
        raise PolicyMismatchError(
            f"--controller: the policy gives actions of shape {tuple(actions)}, these envs "
            f"take ({action_dim},)"
        )


def run_scenarios(
    controller: Any,
    scenarios: Sequence[Scenario],
    *,
    config: Mapping[str, Any] | None = None,
    env_overrides: Mapping[str, Any] | None = None,
    max_wingbeats: float = MAX_WINGBEATS,
    threads: int | None = None,
    disturbance_start_wingbeat: float = 0.0,
    progress: bool = False,
    desc: str | None = None,
) -> list[EpisodeResult]:
    """Runs ``controller`` on every scenario in one native batch (no autoreset).

    ``env_overrides`` (keyword env options) apply to every scenario after the controller's
    interface options; each scenario then sets its gust level and ``max_wingbeats``.
    ``config`` (a nested env configuration, e.g. with a ``flower`` section for
    ``HawkmothFlowerTrack-v0``) is the base they apply to (default: the hover's).
    """
    if not scenarios:
        return []
    overrides = {**interface_overrides(controller), **dict(env_overrides or {})}
    configs = [
        build_config(
            dict(config) if config else None,
            **{**overrides, "gust": sc.gust, "max_wingbeats": max_wingbeats},
        )
        for sc in scenarios
    ]
    seeds = [int(sc.seed) for sc in scenarios]
    n = len(scenarios)
    if threads is None:
        threads = 1 if n < 16 else 2
    core = BatchEnv(configs, seeds, threads=max(1, threads), autoreset=False)
    _check_policy_fits(controller, core.obs_dim, core.action_dim)
    obs = core.reset(seeds)
    for i, sc in enumerate(scenarios):
        if sc.disturbance:
            core.set_study_disturbance(i, sc.disturbance, disturbance_start_wingbeat)
    _, n_steps, _ = core.timing()
    if tuple(core.linear_state_names()) != STATE_NAMES:
        raise RuntimeError("the core's linear states are not names.STATE_NAMES")
    reasons = np.asarray(TERMINATION_REASONS, dtype=object)

    ns = len(STATE_NAMES)
    t = np.full((n_steps + 1, n), np.nan)
    states = np.full((n_steps + 1, n, ns), np.nan)
    actions = np.full((n_steps, n, core.action_dim), np.nan)
    t[0] = 0.0
    states[0] = core.linear_states()
    alive = np.ones(n, dtype=bool)
    steps = np.zeros(n, dtype=int)
    ret = np.zeros(n)
    sq_err = np.zeros(n)
    max_tilt = np.zeros(n)
    survived_wb = np.zeros(n)
    survived = np.zeros(n, dtype=bool)
    ended_by: list[str | None] = [None] * n

    if hasattr(controller, "reset"):
        controller.reset()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, desc=desc or "evaluate", unit="step", leave=False)
    try:
        for k in range(n_steps):
            a = np.asarray(controller.act(obs), dtype=np.float64).reshape(n, core.action_dim)
            a = np.where(alive[:, None], np.clip(a, -1.0, 1.0), 0.0)
            a = np.nan_to_num(a, nan=0.0)
            obs, reward, term, trunc, info = core.step(np.ascontiguousarray(a))
            live = alive.copy()
            actions[k, live] = a[live]
            t[k + 1, live] = info["wingbeats"][live]
            states[k + 1, live] = info["linear_state"][live]
            steps[live] += 1
            ret[live] += reward[live]
            sq_err[live] += info["position_error_r"][live] ** 2
            max_tilt[live] = np.maximum(max_tilt[live], info["tilt_deg"][live])
            done = live & (term | trunc)
            for i in np.flatnonzero(done).tolist():
                survived_wb[i] = info["wingbeats"][i]
                survived[i] = bool(trunc[i] and not term[i])
                ended_by[i] = str(reasons[info["termination_reason"][i]])
            alive &= ~done
            if bar is not None:
                bar.update(1)
            if not alive.any():
                break
    finally:
        if bar is not None:
            bar.close()
    for i in np.flatnonzero(alive).tolist():  # cannot happen with a time limit; be safe
        survived_wb[i] = float(np.nanmax(t[:, i]))
        survived[i] = True
        ended_by[i] = "time_limit"

    out = []
    for i, sc in enumerate(scenarios):
        m = steps[i] + 1
        out.append(
            EpisodeResult(
                scenario=sc,
                survived_wingbeats=float(survived_wb[i]),
                survived=bool(survived[i]),
                rms_position_R=float(math.sqrt(sq_err[i] / max(steps[i], 1))),
                max_tilt_deg=float(max_tilt[i]),
                ended_by=ended_by[i],
                episode_return=float(ret[i]),
                control_steps=int(steps[i]),
                t=t[:m, i].copy(),
                states=states[:m, i].copy(),
                actions=actions[: steps[i], i].copy(),
            )
        )
    return out


# --------------------------------------------------------------------------------------
# half / doubling times


def _as_pair(value: Any) -> tuple[float | None, float | None]:
    if isinstance(value, Mapping):
        value = (value.get("t_half"), value.get("t_double"))
    th, td = value

    def num(v: Any) -> float | None:
        if v is None:
            return None
        v = float(v)
        return v if math.isfinite(v) else None

    return num(th), num(td)


def response_times(
    disturbed: EpisodeResult,
    reference: EpisodeResult,
    *,
    start_wingbeat: float = 0.0,
    window: float = SHORT_WINDOW_WINGBEATS,
    states: Sequence[str] = RESPONSE_STATES,
) -> dict[str, dict[str, float | None]]:
    """Half/doubling times of ``disturbed − reference`` over ``window`` wingbeats after the
    pulse (which lasts one wingbeat from ``start_wingbeat``), for every state that moves
    noticeably (:data:`NOTICEABLE`); both runs are cut at the earlier end."""
    m = min(len(disturbed.t), len(reference.t))
    t = disturbed.t[:m]
    t0 = start_wingbeat + 1.0
    sel = (t >= t0 - 1e-9) & (t <= t0 + window + 1e-9)
    out: dict[str, dict[str, float | None]] = {}
    for s in states:
        j = STATE_NAMES.index(s)
        dx = disturbed.states[:m, j] - reference.states[:m, j]
        if s == "yaw":
            dx = (dx + math.pi) % (2 * math.pi) - math.pi
        whole = dx[(t >= start_wingbeat - 1e-9) & (t <= t0 + window + 1e-9)]
        if whole.size == 0 or np.nanmax(np.abs(whole)) < NOTICEABLE.get(s, 0.0):
            continue
        if sel.sum() < 3:
            out[s] = {"t_half": None, "t_double": None}
            continue
        th, td = _as_pair(growth_time(t[sel] - t0, dx[sel]))
        out[s] = {"t_half": th, "t_double": td}
    return out


# --------------------------------------------------------------------------------------
# evaluation of one controller


@dataclass
class Evaluation:
    """The scenarios of one controller, with the calm reference run."""

    controller: str
    results: list[EpisodeResult]
    reference: EpisodeResult | None
    settings: dict[str, Any]
    wall_time_s: float

    def by_name(self, name: str) -> EpisodeResult:
        for r in self.results:
            if r.scenario.name == name:
                return r
        raise KeyError(name)

    def summary(self) -> dict[str, Any]:
        rs = self.results
        out: dict[str, Any] = {
            "survival_rate": _mean([r.survived for r in rs]),
            "mean_survived_wingbeats": _mean([r.survived_wingbeats for r in rs]),
            "mean_rms_position_R": _mean([r.rms_position_R for r in rs]),
            "episodes": len(rs),
        }
        dist = [r for r in rs if r.scenario.kind == "disturbance"]
        out["disturbance_sets"] = {
            "survival_rate": _mean([r.survived for r in dist]),
            "mean_survived_wingbeats": _mean([r.survived_wingbeats for r in dist]),
            "mean_rms_position_R": _mean([r.rms_position_R for r in dist]),
            "episodes": len(dist),
        }
        levels: dict[str, Any] = {}
        for level in GUST_LEVELS:
            g = [r for r in rs if r.scenario.kind == "gust" and r.scenario.gust == level]
            if not g:
                continue
            levels[level] = {
                "survival_rate": _mean([r.survived for r in g]),
                "mean_survived_wingbeats": _mean([r.survived_wingbeats for r in g]),
                "mean_rms_position_R": _mean([r.rms_position_R for r in g]),
                "mean_max_tilt_deg": _mean([r.max_tilt_deg for r in g]),
                "episodes": len(g),
            }
        out["per_gust_level"] = levels
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "controller": self.controller,
            "scenarios": [r.to_json() for r in self.results],
            "summary": self.summary(),
            "settings": self.settings,
            "units": {
                "time": "wingbeats",
                "position": "R (wing length)",
                "tilt": "degrees",
                "velocity": "U",
                "angular_velocity": "U/c̄",
            },
            "wall_time_s": self.wall_time_s,
            "version": __version__,
        }


def _mean(values: Sequence[Any]) -> float:
    return float(np.mean(np.asarray(values, dtype=float))) if len(values) else 0.0


def evaluate_controller(
    controller: Any,
    name: str | None = None,
    *,
    episodes_per_level: int = EPISODES_PER_LEVEL,
    seed: int = 0,
    scenarios: Sequence[Scenario] | None = None,
    env_overrides: Mapping[str, Any] | None = None,
    max_wingbeats: float = MAX_WINGBEATS,
    threads: int | None = None,
    disturbance_start_wingbeat: float = 0.0,
    progress: bool = False,
) -> Evaluation:
    """Runs ``controller`` on the scenario set (default :func:`scenario_set`) plus the calm,
    undisturbed reference run, and fits the disturbance responses."""
    name = str(name or getattr(controller, "name", type(controller).__name__))
    if scenarios is None:
        scenarios = scenario_set(episodes_per_level, seed)
    scenarios = list(scenarios)
    has_dist = any(sc.disturbance for sc in scenarios)
    batch = scenarios + ([Scenario("reference_calm", "none", seed)] if has_dist else [])
    start = time.perf_counter()
    results = run_scenarios(
        controller,
        batch,
        env_overrides=env_overrides,
        max_wingbeats=max_wingbeats,
        threads=threads,
        disturbance_start_wingbeat=disturbance_start_wingbeat,
        progress=progress,
        desc=f"evaluate {name}",
    )
    reference = results.pop() if has_dist else None
    if reference is not None:
        for r in results:
            if r.scenario.disturbance:
                r.short_window = response_times(
                    r, reference, start_wingbeat=disturbance_start_wingbeat
                )
    overrides = {**interface_overrides(controller), **dict(env_overrides or {})}
    cfg = json.loads(build_config(None, **overrides))
    settings = {
        "episodes_per_level": episodes_per_level,
        "seed": seed,
        "max_wingbeats": max_wingbeats,
        "disturbance_start_wingbeat": disturbance_start_wingbeat,
        "short_window_wingbeats": SHORT_WINDOW_WINGBEATS,
        "control_period_wingbeats": control_period_wingbeats(cfg),
        "env_overrides": overrides,
        "growth_time": "analyses.signals.growth_time",
        "reference_calm": None
        if reference is None
        else {
            "survived_wingbeats": reference.survived_wingbeats,
            "survived": reference.survived,
            "max_tilt_deg": reference.max_tilt_deg,
        },
    }
    return Evaluation(name, results, reference, settings, time.perf_counter() - start)


# --------------------------------------------------------------------------------------
# tables


def _fmt_times(sw: Mapping[str, Mapping[str, float | None]] | None) -> str:
    if not sw:
        return ""
    parts = []
    for s, v in sw.items():
        if v.get("t_half") is not None:
            parts.append(f"{s} ½{v['t_half']:.1f}")
        elif v.get("t_double") is not None:
            parts.append(f"{s} ×2 {v['t_double']:.1f}")
        else:
            parts.append(f"{s} –")
    return ", ".join(parts)


def format_table(ev: Evaluation) -> str:
    """A readable table of one controller's evaluation."""
    lines = [
        f"controller {display_name(ev.controller)}: {len(ev.results)} scenarios, "
        f"{ev.settings['max_wingbeats']:g} wingbeats max ({ev.wall_time_s:.1f} s)",
        f"{'scenario':<22}{'survived':>9}{'wingbeats':>11}{'rms pos R':>11}{'max tilt °':>12}"
        f"  {'ended by':<11} half (½) / doubling (×2) times, wingbeats",
    ]
    for r in ev.results:
        if r.scenario.kind != "disturbance":
            continue
        lines.append(
            f"{r.scenario.name:<22}{'yes' if r.survived else 'no':>9}"
            f"{r.survived_wingbeats:>11.1f}{r.rms_position_R:>11.3f}{r.max_tilt_deg:>12.1f}"
            f"  {r.ended_by or '':<11} {_fmt_times(r.short_window)}"
        )
    summ = ev.summary()
    for level, s in summ["per_gust_level"].items():
        label = f"gust {level} ({s['episodes']})"
        lines.append(
            f"{label:<22}{100 * s['survival_rate']:>8.0f}%{s['mean_survived_wingbeats']:>11.1f}"
            f"{s['mean_rms_position_R']:>11.3f}{s['mean_max_tilt_deg']:>12.1f}"
        )
    lines.append(
        f"{'all':<22}{100 * summ['survival_rate']:>8.0f}%{summ['mean_survived_wingbeats']:>11.1f}"
        f"{summ['mean_rms_position_R']:>11.3f}"
    )
    return "\n".join(lines)


def display_name(name: str) -> str:
    """A short label of a controller: ``ppo (run/model.zip)`` for a saved policy path."""
    if name.endswith(".zip"):
        p = Path(name)
        return f"ppo ({p.parent.name}/{p.name})" if p.parent.name else f"ppo ({p.name})"
    return name


def comparison_table(evals: Mapping[str, Evaluation]) -> str:
    """One row per disturbance set and gust level, one column block per controller:
    survival (yes/no, or % of the level's episodes), mean survived wingbeats and mean RMS
    distance from the target (R)."""
    names = list(evals)
    w = 34
    head = f"{'scenario':<18}" + "".join(f"{display_name(n)[: w - 2]:>{w}}" for n in names)
    sub = f"{'survival':>14}{'wingbeats':>10}{'rms R':>10}"
    lines = [head, f"{'':<18}" + sub * len(names)]

    def cell(surv: str, wb: float, rms: float) -> str:
        return f"{surv:>14}{wb:>10.1f}{rms:>10.3f}"

    first = evals[names[0]]
    for r in first.results:
        if r.scenario.kind != "disturbance":
            continue
        row = f"{r.scenario.name:<18}"
        for n in names:
            try:
                x = evals[n].by_name(r.scenario.name)
            except KeyError:
                row += " " * w
                continue
            row += cell("yes" if x.survived else "no", x.survived_wingbeats, x.rms_position_R)
        lines.append(row)
    summaries = {n: evals[n].summary() for n in names}
    for level in GUST_LEVELS:
        if not any(level in summaries[n]["per_gust_level"] for n in names):
            continue
        row = f"{'gust ' + level:<18}"
        for n in names:
            s = summaries[n]["per_gust_level"].get(level)
            if s is None:
                row += " " * w
                continue
            row += cell(
                f"{100 * s['survival_rate']:.0f}%",
                s["mean_survived_wingbeats"],
                s["mean_rms_position_R"],
            )
        lines.append(row)
    row = f"{'all':<18}"
    for n in names:
        s = summaries[n]
        row += cell(
            f"{100 * s['survival_rate']:.0f}%",
            s["mean_survived_wingbeats"],
            s["mean_rms_position_R"],
        )
    lines.append(row)
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# figures


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _state_series(r: EpisodeResult, s: str) -> np.ndarray:
    x = r.states[:, STATE_NAMES.index(s)]
    return np.degrees(x) if s in ("roll", "pitch", "yaw") else x


def cycle_mean(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Running mean of ``x`` over the last wingbeat of samples (the control-step samples
    of the periodic orbit alternate in phase; this shows the slow motion)."""
    if len(t) < 3:
        return x
    dt = float(np.median(np.diff(t)))
    k = max(1, round(1.0 / dt)) if dt > 0 else 1
    if k <= 1:
        return x
    c = np.cumsum(np.concatenate([[0.0], x]))
    out = x.copy()
    out[k - 1 :] = (c[k:] - c[:-k]) / k
    return out


def plot_time_histories(
    evals: Mapping[str, Evaluation], disturbance: str, path: str | Path
) -> Path:
    """Time histories of every controller on one disturbance set (six states): the
    control-step samples (thin) and their one-wingbeat running mean (thick)."""
    plt = _plt()
    panels = _PANELS["lateral" if disturbance.startswith("lateral") else "longitudinal"]
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    for name, ev in evals.items():
        try:
            r = ev.by_name(disturbance)
        except KeyError:
            continue
        for ax, s in zip(axes.flat, panels, strict=True):
            x = _state_series(r, s)
            (line,) = ax.plot(r.t, x, lw=0.5, alpha=0.35)
            ax.plot(
                r.t, cycle_mean(r.t, x), lw=1.5, color=line.get_color(), label=display_name(name)
            )
            if not r.survived:
                ax.plot(r.t[-1], x[-1], "x", color=line.get_color())
    for ax, s in zip(axes.flat, panels, strict=True):
        ax.set_ylabel(_LABELS[s])
        ax.grid(alpha=0.3)
        ax.axvspan(0.0, 1.0, color="0.9", zorder=0)
    for ax in axes[-1]:
        ax.set_xlabel("time (wingbeats)")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{disturbance}: response to the study pulse (grey: pulse; ×: end)")
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_survival(evals: Mapping[str, Evaluation], path: str | Path) -> Path:
    """Survival rate and mean survived wingbeats against gust level."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for name, ev in evals.items():
        levels = ev.summary()["per_gust_level"]
        xs = [GUST_LEVELS.index(lv) for lv in levels]
        label = display_name(name)
        a1.plot(xs, [100 * v["survival_rate"] for v in levels.values()], "o-", label=label)
        a2.plot(xs, [v["mean_survived_wingbeats"] for v in levels.values()], "o-", label=label)
    for ax in (a1, a2):
        ax.set_xticks(range(len(GUST_LEVELS)), GUST_LEVELS)
        ax.set_xlabel("gust level")
        ax.grid(alpha=0.3)
    a1.set_ylabel("survival (%)")
    a1.set_ylim(-5, 105)
    a2.set_ylabel("mean survived (wingbeats)")
    a1.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_trajectories(
    evals: Mapping[str, Evaluation], scenarios: Sequence[str], path: str | Path
) -> Path:
    """Centre-of-mass paths, X–Z (height −Z up) and X–Y, for the named scenarios."""
    plt = _plt()
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(10, 3.6 * len(scenarios)), squeeze=False)
    for row, sc in zip(axes, scenarios, strict=True):
        for name, ev in evals.items():
            try:
                r = ev.by_name(sc)
            except KeyError:
                continue
            X, Y, Z = (r.states[:, STATE_NAMES.index(s)] for s in ("X", "Y", "Z"))
            (line,) = row[0].plot(X, -Z, label=display_name(name), lw=1.2)
            row[1].plot(X, Y, lw=1.2, color=line.get_color())
            for ax, yy in ((row[0], -Z), (row[1], Y)):
                ax.plot(X[0], yy[0], "o", color=line.get_color(), ms=4)
                if not r.survived:
                    ax.plot(X[-1], yy[-1], "x", color=line.get_color())
        row[0].set_title(f"{sc}: side view")
        row[1].set_title(f"{sc}: top view")
        row[0].set_xlabel("X (R)")
        row[0].set_ylabel("height −Z (R)")
        row[1].set_xlabel("X (R)")
        row[1].set_ylabel("Y (R)")
        for ax in row:
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        row[0].legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def write_figures(evals: Mapping[str, Evaluation], plot_dir: str | Path) -> list[Path]:
    """Every figure of :func:`compare` for evaluations already run."""
    plot_dir = Path(plot_dir)
    plot_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    first = next(iter(evals.values()))
    dist = [r.scenario.name for r in first.results if r.scenario.kind == "disturbance"]
    for d in dist:
        paths.append(plot_time_histories(evals, d, plot_dir / f"response_{d}.png"))
    if first.summary()["per_gust_level"]:
        paths.append(plot_survival(evals, plot_dir / "survival_vs_gust.png"))
    traj: list[str] = [d for d in ("longitudinal_1", "lateral_1") if d in dist]
    gusty = [
        r.scenario.name
        for r in first.results
        if r.scenario.kind == "gust" and r.scenario.gust in ("moderate", "severe")
    ]
    traj += gusty[:1]
    if traj:
        paths.append(plot_trajectories(evals, traj, plot_dir / "trajectories.png"))
    return paths


def compare(
    controllers: Mapping[str, Any],
    *,
    episodes_per_level: int = EPISODES_PER_LEVEL,
    seed: int = 0,
    scenarios: Sequence[Scenario] | None = None,
    plot_dir: str | Path | None = None,
    max_wingbeats: float = MAX_WINGBEATS,
    threads: int | None = None,
    progress: bool = False,
    evaluations: Mapping[str, Evaluation] | None = None,
) -> dict[str, Any]:
    """Runs every controller (``{name: controller}``) on the same scenarios and, with
    ``plot_dir``, writes the figures: ``response_<set>.png`` (time histories of all
    controllers on each disturbance set), ``survival_vs_gust.png`` and
    ``trajectories.png``. ``evaluations`` are reused instead of re-running those names.

    Returns ``{"evaluations": {name: Evaluation}, "results": {name: JSON result},
    "table": str, "figures": [paths]}``.
    """
    evals: dict[str, Evaluation] = dict(evaluations or {})
    if scenarios is None:
        scenarios = scenario_set(episodes_per_level, seed)
    for name, ctrl in controllers.items():
        if name in evals:
            continue
        evals[name] = evaluate_controller(
            ctrl,
            name,
            episodes_per_level=episodes_per_level,
            seed=seed,
            scenarios=scenarios,
            max_wingbeats=max_wingbeats,
            threads=threads,
            progress=progress,
        )
    figures = write_figures(evals, plot_dir) if plot_dir is not None else []
    return {
        "evaluations": evals,
        "results": {n: e.to_json() for n, e in evals.items()},
        "table": comparison_table(evals),
        "figures": [str(p) for p in figures],
    }
