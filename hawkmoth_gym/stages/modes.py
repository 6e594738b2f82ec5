"""The ``modes`` stage: the six free-flight disturbance responses
(:mod:`hawkmoth_gym.analyses.modes`)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses import modes as analysis
from ..analyses.modes import (
    LINEAR_SCALE,
    MAX_TILT_DEG,
    MAX_VELOCITY_U,
    SHORT_WINDOW,
    STATES,
    UNITS,
)
from ..atomic import save_figure
from ..markdown import figure, md_table, sig, times_cell
from ..model import DEFAULT_MODEL, ModelSpec, model_from_args
from ..names import STATE_NAMES
from .base import AnalysisResult, Renderers, Stage
from .text import fmt as _fmt
from .text import pad as _pad


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth modes`` runs."""

    #: Keep the time histories the figures need (dropped once they are drawn).
    figures: bool = True
    #: A progress bar on stderr.
    progress: bool = True
    #: The model's preset and ``--set`` overrides (:mod:`hawkmoth_gym.model`).
    model: ModelSpec = DEFAULT_MODEL


#: A modes result is :func:`hawkmoth_gym.analyses.modes.run_modes`'s dict.
Result = AnalysisResult


def format_table(result: dict[str, Any]) -> str:
    """A readable summary of :func:`~hawkmoth_gym.analyses.modes.run_modes`' result."""
    lines = [
        "Free-flight disturbance responses (MODEL.md §6–7): "
        f"{result['kinematics']} kinematics, f = {result['frequency_hz']:.2f} Hz, "
        f"{result['steps_per_wingbeat']} steps/wingbeat",
        f"  short window: wingbeats {result['short_window_wingbeats'][0]:g}–"
        f"{result['short_window_wingbeats'][1]:g}; long window: "
        f"{result['long_window_wingbeats']} wingbeats; linear range ends at tilt > "
        f"{MAX_TILT_DEG:g}° or |Δ(u,v,w)| > {MAX_VELOCITY_U:g} U",
    ]
    for name, m in result["modes"].items():
        dist = ", ".join(f"{k} = {v:+g}" for k, v in m["disturbance"].items())
        div = m["diverged_at_wingbeat"]
        how = ""
        if m.get("divergence"):
            d = m["divergence"]
            how = f" ({d['criterion']}; leading {', '.join(d['leading_states'])})"
        lines += [
            "",
            f"  {name} [{dist}] — leaves the linear range at wingbeat {_fmt(div, '.1f')}{how}",
            f"    {'state':<7}{'max |Δ|':>10}  {'unit':<5}{'t_half':>8}{'t_double':>10}"
            f"  {'main freqs (Hz)':<26}{'slow (Hz)':>9}",
        ]
        for s in STATES:
            sw = m["short_window"].get(s)
            fr = m["main_frequencies_hz"].get(s)
            if sw is None and fr is None:
                continue
            freqs = ", ".join(f"{f:.2f}" for f in (fr or []))
            mark = "" if sw is None or sw["coupling"] == "direct" else " *"
            lines.append(
                f"    {s + mark:<7}{_fmt(sw and sw['max_abs'], '.4f'):>10}  "
                f"{_pad(UNITS[s], 5)}{_fmt(sw and sw['t_half']):>8}"
                f"{_fmt(sw and sw['t_double']):>10}  {freqs:<26}"
                f"{_fmt(m['mode_frequency_hz'].get(s)):>9}"
            )
        lin = m.get("linear_range")
        if lin and "stroboscopic_multiplier" in lin:
            mu = lin["stroboscopic_multiplier"]
            lines.append(
                f"    linear range (pulse ×{lin['scale']:g}, wingbeats "
                f"{lin['window_wingbeats'][0]:g}–{lin['window_wingbeats'][1]:.1f}): dominant "
                f"multiplier |μ| = {mu['abs']:.4f}, t_half {_fmt(lin['t_half'])}, t_double "
                f"{_fmt(lin['t_double'])}, {lin['frequency_hz']:.2f} Hz"
            )
    lines += [
        "",
        "  t_half / t_double in wingbeats (log-linear fit of the per-wingbeat envelope); "
        "* = moved through nonlinear coupling only",
    ]
    if "elapsed_s" in result:
        lines.append(f"  ({len(result['modes'])} disturbance sets in {result['elapsed_s']:.1f} s)")
    return "\n".join(lines)


_PANELS = (
    ("u", "u (U)", 1.0),
    ("v", "v (U)", 1.0),
    ("w", "w (U)", 1.0),
    ("p", "p (U/c̄)", 1.0),
    ("q", "q (U/c̄)", 1.0),
    ("r", "r (U/c̄)", 1.0),
    ("X", "X (R)", 1.0),
    ("Y", "Y (R)", 1.0),
    ("Z", "Z (R, down)", 1.0),
    ("roll", "roll (°)", 180.0 / math.pi),
    ("pitch", "pitch (°)", 180.0 / math.pi),
    ("yaw", "yaw (°)", 180.0 / math.pi),
)


def plot_modes(result: dict[str, Any], out_dir: Path | str) -> list[Path]:
    """One PNG per disturbance set (``modes_<name>.png``): the deviations from the orbit
    against wingbeats — body-frame u v w, p q r (top rows), global X Y Z and roll pitch yaw
    (bottom rows); the linear-range run scaled back up (dashed), the short window shaded,
    the end of the linear range marked. Needs ``run_modes(..., keep_traces=True)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    traces = result.get("_traces")
    if traces is None:
        raise ValueError("plot_modes needs run_modes(..., keep_traces=True)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, tr in traces.items():
        m = result["modes"][name]
        # 40 points per wingbeat resolve the wingbeat ripple; every RK4 step is not needed
        stride = max(1, round(1.0 / (tr["t"][1] - tr["t"][0])) // 40)
        t, dev = tr["t"][::stride], tr["dev"][::stride]
        small_dev = None
        lin = m.get("linear_range")
        if tr["small"] is not None and lin is not None:
            # the linear-range run, rescaled, up to where it leaves its linear range
            small_dev = tr["small"][0][::stride] / LINEAR_SCALE
            small_dev[t > lin["window_wingbeats"][1]] = np.nan
        fig = Figure(figsize=(12, 10))
        FigureCanvasAgg(fig)
        axes = fig.subplots(4, 3, sharex=True)
        # fixed margins: constrained layout costs more than the drawing here
        fig.subplots_adjust(left=0.07, right=0.99, bottom=0.05, top=0.94, hspace=0.15, wspace=0.28)
        div = m["diverged_at_wingbeat"]
        for ax, (s, label, k) in zip(axes.flat, _PANELS, strict=True):
            j = STATES.index(s)
            ax.axvspan(*SHORT_WINDOW, color="0.93", zorder=0)
            ax.plot(t, k * dev[:, j], lw=0.7, color="C0", label="study pulse")
            if small_dev is not None:
                small = small_dev[:, j]
                lim = np.max(np.abs(k * dev[:, j])) * 1.5 + 1e-12
                with np.errstate(invalid="ignore"):
                    shown = np.where(np.abs(k * small) > lim, np.nan, k * small)
                ax.plot(
                    t,
                    shown,
                    lw=0.7,
                    ls="--",
                    color="C1",
                    label=f"linear (pulse ×{LINEAR_SCALE:g}, rescaled)",
                )
            if div is not None:
                ax.axvline(div, color="C3", lw=0.8, ls=":")
            ax.axhline(0.0, color="k", lw=0.4)
            ax.set_ylabel(f"Δ{label}", fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        for ax in axes[-1]:
            ax.set_xlabel("time (wingbeats)")
        axes[0, 0].legend(fontsize=7, loc="upper left")
        dist = ", ".join(f"{a} = {v:+g}" for a, v in m["disturbance"].items())
        fig.suptitle(
            f"{name} ({dist}): deviation from the hover orbit; body frame (rows 1–2), "
            f"global (rows 3–4); linear range ends at wingbeat {_fmt(div, '.1f')}",
            fontsize=10,
        )
        path = out / f"modes_{name}.png"
        save_figure(fig, path, dpi=90)
        written.append(path)
    return written


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """Runs the six responses."""
    data = analysis.run_modes(
        progress=config.progress, keep_traces=config.figures, model=config.model
    )
    return AnalysisResult(data, RENDERERS)


def forces(disturbance: Mapping[str, float]) -> str:
    """A disturbance pulse in markdown: ``F<sub>x</sub> = +0.1 W`` …"""
    parts = []
    for k, v in disturbance.items():
        unit = "W" if k.startswith("F") else "W c̄"
        parts.append(f"{k[0]}<sub>{k[1:]}</sub> = {v:+g} {unit}")
    return ", ".join(parts)


def markdown_section(m: Mapping[str, Any], figs: Sequence[Path], out_dir: Path) -> list[str]:
    """The REPORT.md section of a modes result."""
    md: list[str] = []
    sw = m["short_window_wingbeats"]
    md.append(
        f"`hawkmoth modes`: the study's six one-wingbeat force/moment pulses from the hover "
        f"orbit ({m['kinematics']} kinematics, f = {sig(m['frequency_hz'])} Hz, "
        f"{m['steps_per_wingbeat']} RK4 steps per wingbeat), deviations from the undisturbed "
        f"orbit. Short window: wingbeats {sw[0]:g}–{sw[1]:g} (after the pulse); long "
        f"window: {m['long_window_wingbeats']} wingbeats. The linear range ends at a tilt of "
        f"{m['divergence_criteria']['max_tilt_deg']:g}° or a body-velocity deviation of "
        f"{m['divergence_criteria']['max_velocity_U']:g} U. Times in wingbeats: "
        "½ = t_half, ×2 = t_double (log-linear fit of the per-wingbeat envelope)."
    )
    rows = []
    for name, x in m["modes"].items():
        div = x.get("divergence") or {}
        lin = x.get("linear_range") or {}
        mu = lin.get("stroboscopic_multiplier")
        rows.append(
            [
                name,
                forces(x["disturbance"]),
                sig(x["diverged_at_wingbeat"]),
                f"{div['criterion']} ({', '.join(div['leading_states'])})" if div else "—",
                sig(x.get("max_tilt_deg")),
                "—" if mu is None else f"{sig(mu['abs'])} ({times_cell(lin)})",
            ]
        )
    md += md_table(
        [
            "set",
            "pulse",
            "leaves the linear range at wingbeat",
            "criterion (leading states)",
            "max tilt (°)",
            "linear range: dominant |μ| (time)",
        ],
        rows,
        "llrlrr",
    )
    by_name = {Path(f).stem.removeprefix("modes_"): f for f in figs}
    for name, x in m["modes"].items():
        md += [f"### {name}", "", f"Pulse {forces(x['disturbance'])} over the first wingbeat."]
        rows = []
        states = list(dict.fromkeys([*x["short_window"], *x["main_frequencies_hz"]]))
        order = STATE_NAMES
        states.sort(key=lambda s: order.index(s) if s in order else len(order))
        for s in states:
            e = x["short_window"].get(s)
            freqs = x["main_frequencies_hz"].get(s) or []
            rows.append(
                [
                    s,
                    "—" if e is None else e["coupling"],
                    "—" if e is None else f"{sig(e['max_abs'])} {e['unit']}",
                    sig(e and e["t_half"]),
                    sig(e and e["t_double"]),
                    ", ".join(sig(f) for f in freqs) or "—",
                    sig(x.get("mode_frequency_hz", {}).get(s)),
                ]
            )
        md += md_table(
            [
                "state",
                "coupling",
                "max abs deviation",
                "t_half",
                "t_double",
                "main frequencies (Hz)",
                "slow peak (Hz)",
            ],
            rows,
            "llrrrrr",
        )
        div = x.get("diverged_at_wingbeat")
        line = (
            "Stays in the linear range over the long window."
            if div is None
            else f"Leaves the linear range at wingbeat **{sig(div)}**"
            f" ({x['divergence']['criterion']})."
        )
        lin = x.get("linear_range") or {}
        if lin.get("stroboscopic_multiplier"):
            mu = lin["stroboscopic_multiplier"]
            line += (
                f" Linear range (pulse × {lin['scale']:g}, wingbeats "
                f"{sig(lin['window_wingbeats'][0])}–{sig(lin['window_wingbeats'][1])}): "
                f"stroboscopic multiplier |μ| = {sig(mu['abs'])}, "
                f"{times_cell(lin)} wingbeats, {sig(lin.get('frequency_hz'))} Hz."
            )
        md += [line, ""]
        if name in by_name:
            md += [figure(out_dir, by_name[name], f"{name} response"), ""]
    return md


def config_from_args(args: argparse.Namespace) -> Config:
    return Config(figures=args.plot is not None, model=model_from_args(args))


def _plot_and_release(data: dict[str, Any], out_dir: Path) -> list[Path]:
    """The figures, then the time histories they needed are let go."""
    figures = plot_modes(data, out_dir)
    data.pop("_traces", None)
    return figures


RENDERERS = Renderers(
    document="modes",
    to_json=analysis.to_json,
    table=format_table,
    plot=_plot_and_release,
    markdown=markdown_section,
)

STAGE = Stage(
    name="modes",
    help="the six free-flight disturbance responses",
    description="The six free-flight disturbance responses (MODEL.md sections 6-7).",
    run=run,
    config=Config,
    config_from_args=config_from_args,
    heading="Disturbance modes (free flight)",
)
