"""The ``damping`` stage: the single-DOF passive-damping experiment
(:mod:`hawkmoth_gym.analyses.damping`)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses import damping as analysis
from ..analyses.damping import (
    BASELINE_SUBTRACTED,
    DEFAULT_STEPS_PER_WINGBEAT,
    DEFAULT_WINGBEATS,
    ROTATION_INITIAL_U_OVER_CBAR,
    TRANSLATION_INITIAL_U,
    TRANSLATIONS,
)
from ..analyses.decay import DecayFit, wingbeat_means
from ..analyses.signals import envelope
from ..atomic import save_figure
from ..markdown import figure, md_table, sig
from ..model import DEFAULT_MODEL, ModelSpec, model_from_args
from .base import AnalysisResult, Renderers, Stage
from .text import fmt as _fmt
from .text import pad as _pad

#: Damping figures embedded in the report (all six are linked).
DAMPING_EMBEDDED: tuple[str, ...] = ("u", "w", "p")


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth damping`` runs."""

    #: RK4 steps per wingbeat (even).
    steps_per_wingbeat: int = DEFAULT_STEPS_PER_WINGBEAT
    #: Length of every run, wingbeats.
    wingbeats: int = DEFAULT_WINGBEATS
    #: Keep the time histories the figures need.
    figures: bool = True
    #: A progress bar on stderr.
    progress: bool = True
    #: The model's preset and ``--set`` overrides (:mod:`hawkmoth_gym.model`).
    model: ModelSpec = DEFAULT_MODEL
    #: ``trimmed`` or ``free`` (:data:`~hawkmoth_gym.analyses.damping.REFERENCES`).
    reference: str = "trimmed"
    #: ``fit`` or ``first-crossing`` (:data:`~hawkmoth_gym.analyses.damping.T_HALF_METHODS`).
    t_half_method: str = "fit"
    #: Trim u and w each on their own orbit (the trimmed reference only).
    per_dof_trim: bool = False


#: A damping result is :func:`hawkmoth_gym.analyses.damping.run_damping`'s dict.
Result = AnalysisResult


def _t_half_rows(d: Mapping[str, Any]) -> list[tuple[str, Any, Any, Any, Any]]:
    """Per mean-t_half key of a damping result: ``(key, t_half, fit CI, runs' min–max,
    free-reference t_half)`` (None where absent), what both tables show."""
    ci = d.get("t_half_ci") or {}
    spread = d.get("t_half_spread") or {}
    free = d.get("t_half_free_reference") or {}
    return [
        (key, value, ci.get(key), spread.get(key), free.get(key))
        for key, value in d["t_half"].items()
    ]


def _span(pair: Sequence[float] | None, show: Any) -> str:
    """``"a–b"`` with ``show`` for each end, or ``"—"`` for none."""
    return "—" if not pair else f"{show(pair[0])}–{show(pair[1])}"


def _not_halved(d: Mapping[str, Any]) -> str:
    """The runs that did not halve within the window, as ``dof ±initial`` items."""
    return ", ".join(f"{r['dof']} {r['initial']:+.2f}" for r in d["not_halved"])


def _run_label(run: Mapping[str, Any], gap: str) -> str:
    """A run's DOF, w with its direction (``gap`` between the two)."""
    if run["dof"] != "w":
        return run["dof"]
    return "w" + gap + ("↑" if run.get("vertical") == "ascending" else "↓")


def format_table(result: dict[str, Any]) -> str:
    """A readable summary of a :func:`~hawkmoth_gym.analyses.damping.run_damping` result:
    one row per run, then the per-DOF means."""
    kin = result.get("kinematics", {})
    lines = [
        "Single-DOF passive damping (MODEL.md §7): "
        f"sinusoidal kinematics, f = {_fmt(kin.get('frequency_hz'), '.2f')} Hz, "
        f"{result.get('steps_per_wingbeat')} steps/wingbeat, "
        f"{result.get('window_wingbeats')} wingbeats per run, gravity on",
        "",
        f"  {'DOF':<4}{'initial':>14}  {'t_half (wingbeats)':>19}  {'main freq (× f)':>16}"
        "  others (× f)",
    ]
    for r in result["runs"]:
        label = _run_label(r, "")
        others = ", ".join(f"{f:.2f}" for f in r.get("main_frequencies_over_f", [])[1:])
        unit = _pad(r.get("unit", ""), 5)
        lines.append(
            f"  {label:<4}{r['initial']:>+8.2f} {unit}  {_fmt(r['t_half']):>19}"
            f"  {_fmt(r['main_frequency_over_f']):>16}  {others}"
        )
    names = {
        "u": "u (x_sp)",
        "v": "v (y_sp)",
        "w_ascending": "w ascending",
        "w_descending": "w descending",
        "p": "p (x_sp)",
        "q": "q (y_sp)",
        "r": "r (z_sp)",
    }
    ref = result.get("reference", {})
    method = result.get("t_half_method", "first-crossing")
    lines += ["", f"  reference: {ref.get('kind', 'free')}"]
    if ref.get("trim"):
        t = ref["trim_detail"]
        lines.append(
            f"    trim: stroke mean {t['stroke_mean_deg']:+.4f}°, feathering mean "
            f"{t['feathering_mean_deg']:.4f}° (held body: Fx {t['Fx_W']:+.1e} W, My "
            f"{t['My_Wc']:+.1e} W c̄, Fz {t['Fz_W']:+.4f} W, lift/weight {t['lift_to_weight']:.4f})"
        )
        for dof, per in ref.get("per_dof_trim", {}).items():
            lines.append(
                f"    {dof}'s own trim: stroke mean {per['stroke_mean_deg']:+.4f}°, feathering "
                f"mean {per['feathering_mean_deg']:.4f}° ({', '.join(per['balances'])})"
            )
        lines.append(
            "    drift over the window / perturbation: "
            + ", ".join(f"{d} {v:.1e}" for d, v in ref["drift_over_perturbation"].items())
            + f" (limit {ref['drift_limit']:.0%})"
        )
        if ref.get("drifting"):
            lines.append(f"    DRIFTING (> limit): {', '.join(ref['drifting'])}")
        for dof, text in ref.get("missing_balance", {}).items():
            lines.append(f"    {dof}: {text}")
    free = bool(result.get("t_half_free_reference"))
    lines += [
        "",
        f"  mean t_half per DOF (wingbeats, {method}):",
        f"    {'':<14}{'t_half':>8}{'fit 95% CI':>18}{'runs min–max':>18}"
        + (f"{'free ref.':>11}" if free else ""),
    ]
    for key, value, ci, spread, free_value in _t_half_rows(result):
        three = "{:.3g}".format
        lines.append(
            f"    {names.get(key, key):<14}{_fmt(value):>8}{_span(ci, three):>18}"
            f"{_span(spread, three):>18}" + (f"{_fmt(free_value):>11}" if free else "")
        )
    if result.get("not_halved"):
        lines.append("  did not halve within the window: " + _not_halved(result))
    if "elapsed_s" in result:
        lines.append(f"  ({len(result['runs'])} runs in {result['elapsed_s']:.1f} s)")
    return "\n".join(lines)


def plot_damping(result: dict[str, Any], out_dir: Path | str) -> list[Path]:
    """Writes one PNG per DOF (``damping_<dof>.png``) into ``out_dir``: every run's
    response (nondimensional) against wingbeats, its envelope points, the half level and
    its t_half marked, the span up to the DOF's mean t_half shaded.

    Needs a result of ``run_damping(..., keep_traces=True)``. Uses matplotlib's Agg
    canvas directly (no pyplot, no window, no global backend switch).

    Returns:
        The paths written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    traces = result.get("traces")
    if traces is None:
        raise ValueError("plot_damping needs run_damping(..., keep_traces=True)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(traces["t"])
    written: list[Path] = []
    dofs = list(dict.fromkeys(r["dof"] for r in result["runs"]))
    for dof in dofs:
        idx = [i for i, r in enumerate(result["runs"]) if r["dof"] == dof]
        show_baseline = dof in BASELINE_SUBTRACTED and dof in traces["baselines"]
        fig = Figure(figsize=(9, 6.5 if show_baseline else 5), layout="constrained")
        FigureCanvasAgg(fig)
        if show_baseline:
            ax, ax_base = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
        else:
            ax, ax_base = fig.add_subplot(), None
        spans = [
            (r["t_half_from"], r["t_half_from"] + r["t_half"])
            for r in (result["runs"][i] for i in idx)
            if r["t_half"] is not None
        ]
        if spans:
            # shaded: from the start of the halving to the DOF's mean half-life
            start = min(a for a, _ in spans)
            ax.axvspan(start, float(np.mean([b for _, b in spans])), color="0.92", zorder=0)
        colours = [f"C{k}" for k in range(len(idx))]
        for colour, i in zip(colours, idx, strict=True):
            r = result["runs"][i]
            x = np.asarray(traces["runs"][i])
            label = f"{r['initial']:+.2f} {r.get('unit', '')}"
            if dof == "w":
                label += " (ascending)" if r.get("vertical") == "ascending" else " (descending)"
            ax.plot(t, x, color=colour, lw=0.7, label=label)
            env = envelope(t, x, 1.0)
            sign = 1.0 if r["initial"] > 0 else -1.0
            ax.plot(env.t, sign * env.value, ".", color=colour, ms=3)
            fit = r.get("fit")
            if fit is not None:
                # the wingbeat means and the fitted decay over its window
                tk, yk = wingbeat_means(t, x)
                ax.plot(tk, yk, "x", color=colour, ms=4)
                tf = np.linspace(fit["window"][0], fit["window"][1], 200)
                ax.plot(tf, DecayFit.from_dict(fit)
                        .curve(tf), color=colour, lw=2.0, alpha=0.5)  # fmt: skip
            half = 0.5 * r["envelope_initial"]
            if r["t_half"] is not None:
                end = r["t_half_from"] + r["t_half"]
                ax.axvline(end, color=colour, ls="--", lw=0.8)
                ax.plot([end], [sign * half], "o", color=colour, mfc="none")
        unit = "U" if dof in TRANSLATIONS else "U/c̄"
        sub = " − unperturbed" if dof in BASELINE_SUBTRACTED else ""
        summary = result["t_half"]
        if dof == "w":
            title_th = (
                f"ascending {_fmt(summary.get('w_ascending'))}, "
                f"descending {_fmt(summary.get('w_descending'))}"
            )
        else:
            title_th = _fmt(summary.get(dof))
        ci = result.get("t_half_ci", {}).get("w_ascending" if dof == "w" else dof)
        spread = result.get("t_half_spread", {}).get(dof)
        ci_txt = "" if dof == "w" or not ci else f" (95% CI {ci[0]:.3g}–{ci[1]:.3g}"
        if ci_txt:
            ci_txt += f"; runs {spread[0]:.3g}–{spread[1]:.3g})" if spread else ")"
        ax.set_title(
            f"{dof}: single-DOF response ({result.get('reference', {}).get('kind', 'free')} "
            f"reference), mean t_half ({result.get('t_half_method', 'first-crossing')}) = "
            f"{title_th}{ci_txt} wingbeats\n× wingbeat means, thick: fit"
            + (
                " (the rate's own decay, gravity's attitude part regressed out)"
                if dof in analysis.ATTITUDE_MODE_DOFS
                else ""
            ),
            fontsize=9,
        )
        ax.set_ylabel(f"{dof}{sub} ({unit})")
        ax.axhline(0.0, color="k", lw=0.4)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="upper right")
        if ax_base is not None:
            ax_base.plot(t, traces["baselines"][dof], color="0.4", lw=0.6)
            ax_base.set_ylabel(f"unperturbed {dof} ({unit})", fontsize=8)
            ax_base.grid(alpha=0.3)
            ax_base.set_xlabel("time (wingbeats)")
        else:
            ax.set_xlabel("time (wingbeats)")
        path = out / f"damping_{dof}.png"
        save_figure(fig, path, dpi=110)
        written.append(path)
    return written


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """Runs the experiment of ``config``."""
    return AnalysisResult(
        analysis.run_damping(
            steps_per_wingbeat=config.steps_per_wingbeat,
            wingbeats=config.wingbeats,
            progress=config.progress,
            keep_traces=config.figures,
            model=config.model,
            reference=config.reference,
            t_half_method=config.t_half_method,
            per_dof_trim=config.per_dof_trim,
        ),
        RENDERERS,
    )


def _frequency_summary(values: Sequence[float | None]) -> str:
    """Distinct values (3 significant figures); a cluster within 2 % as a range."""
    v = sorted(float(x) for x in values if x)
    if not v:
        return "—"
    groups: list[list[float]] = [[v[0]]]
    for x in v[1:]:
        if x - groups[-1][0] <= 0.02 * x:
            groups[-1].append(x)
        else:
            groups.append([x])
    parts = []
    for g in groups:
        lo, hi = sig(g[0]), sig(g[-1])
        parts.append(lo if lo == hi else f"{lo}–{hi}")
    return ", ".join(parts)


def markdown_section(d: Mapping[str, Any], figs: Sequence[Path], out_dir: Path) -> list[str]:
    """The REPORT.md section of a damping result."""
    md: list[str] = []
    kin = d.get("kinematics", {})
    trans = ", ".join(f"±{v:.1f}" for v in TRANSLATION_INITIAL_U)
    rot = ", ".join(f"±{v:.2f}" for v in ROTATION_INITIAL_U_OVER_CBAR)
    md.append(
        f"`hawkmoth damping`: one stroke-plane DOF free at a time, the study's sinusoidal "
        f"kinematics (f = {sig(kin.get('frequency_hz'))} Hz), gravity on, "
        f"{d['steps_per_wingbeat']} RK4 steps per wingbeat, {d['window_wingbeats']} wingbeats "
        f"per run; initial velocities {trans} U (translations) and {rot} U/c̄ "
        f"(rotations). For {', '.join(d['baseline_subtracted'])} the unperturbed "
        "run is subtracted. t_half: the envelope falls to half its initial value; main "
        "frequency: the strongest spectral peak, as a multiple of f."
    )
    names = {
        "u": ("u", "u"),
        "v": ("v", "v"),
        "w_ascending": ("w, ascending (w < 0)", "w"),
        "w_descending": ("w, descending (w > 0)", "w"),
        "p": ("p", "p"),
        "q": ("q", "q"),
        "r": ("r", "r"),
    }
    rows = []
    for key, th, ci, spread, free in _t_half_rows(d):
        label, dof = names.get(key, (key, key))
        runs = [x for x in d["runs"] if x["dof"] == dof]
        if key.startswith("w_"):
            runs = [x for x in runs if x.get("vertical") == key[2:]]
        freqs = _frequency_summary([x["main_frequency_over_f"] for x in runs])
        th_s = d.get("t_half_s", {}).get(key)
        rows.append(
            [
                label,
                sig(th),
                _span(ci, sig),
                _span(spread, sig),
                sig(free) if d.get("t_half_free_reference") else "—",
                "—" if th_s is None else sig(1e3 * th_s),
                str(len(runs)),
                freqs,
            ]
        )
    ref = d.get("reference") or {"kind": "free"}
    if ref.get("trim"):
        t = ref["trim_detail"]
        md.append(
            f"Reference: **trimmed** — the sinusoidal set's mean stroke angle "
            f"{sig(t['stroke_mean_deg'], 4)}° and mean feathering angle "
            f"{sig(t['feathering_mean_deg'], 4)}° zero the held body's wingbeat-mean Fx and "
            f"My (Fz = {sig(t['Fz_W'])} W with the weight: lift/weight "
            f"{sig(t['lift_to_weight'], 4)})"
            + "".join(
                f"; {dof} its own trim ({', '.join(p['balances'])}): "
                f"{sig(p['stroke_mean_deg'], 4)}°, {sig(p['feathering_mean_deg'], 4)}°"
                for dof, p in ref.get("per_dof_trim", {}).items()
            )
            + ". Every run starts on its DOF's periodic orbit; the reference's drift over "
            "the window per perturbation: "
            + ", ".join(f"{k} {sig(v, 2)}" for k, v in ref["drift_over_perturbation"].items())
            + f" (limit {sig(ref['drift_limit'])})."
        )
        for dof, text in ref.get("missing_balance", {}).items():
            md.append(f"- {dof}: {text}.")
        md.append("")
    md += md_table(
        ["DOF", f"mean t_half (wingbeats, {d.get('t_half_method', 'first-crossing')})",
         "fit's 95 % CI", "runs min–max", "free reference", "t_half (ms)", "runs",
         "main frequency (× f)"],
        rows,
    )  # fmt: skip
    if d.get("not_halved"):
        md.append("Did not halve within the window: " + _not_halved(d) + ".")
        md.append("")
    run_rows = []
    for x in d["runs"]:
        label = _run_label(x, " ")
        others = x.get("main_frequencies_over_f", [])[1:]
        run_rows.append(
            [
                label,
                f"{x['initial']:+.2f} {x.get('unit', '')}",
                sig(x["t_half"]),
                sig(x["main_frequency_over_f"]),
                ", ".join(sig(f) for f in others) or "—",
            ]
        )
    md += ["<details><summary>Every run</summary>"]
    md += md_table(
        ["DOF", "initial", "t_half (wingbeats)", "main frequency (× f)", "next peaks (× f)"],
        run_rows,
        "llrrr",
    )
    md += ["</details>", ""]
    by_dof = {Path(f).stem.removeprefix("damping_"): f for f in figs}
    if by_dof:
        md.append(
            "Figures: "
            + ", ".join(figure(out_dir, f, dof, embed=False) for dof, f in by_dof.items())
            + "."
        )
        md.append("")
        for dof in DAMPING_EMBEDDED:
            if dof in by_dof:
                md += [figure(out_dir, by_dof[dof], f"damping of {dof}"), ""]
    return md


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--reference",
        choices=analysis.REFERENCES,
        default="trimmed",
        help="trimmed: the sinusoidal set trimmed (mean stroke and feathering angles) and "
        "every run about the single-DOF periodic orbit; free: the set as given, runs from "
        "rest (default: %(default)s)",
    )
    parser.add_argument(
        "--t-half-method",
        choices=analysis.T_HALF_METHODS,
        default="fit",
        help="fit: exponential (or damped oscillation) fitted to the wingbeat means, for p "
        "and q the rate's own decay with gravity's moment on the turned body regressed "
        "out; first-crossing: the envelope's first fall to half (default: %(default)s)",
    )
    parser.add_argument(
        "--per-dof-trim",
        action="store_true",
        help="with --reference trimmed: trim u and w each on their own orbit (periodic, "
        "zero mean, the held My still 0) in place of the held body's Fx",
    )


def config_from_args(args: argparse.Namespace) -> Config:
    return Config(
        figures=args.plot is not None,
        model=model_from_args(args),
        reference=getattr(args, "reference", "trimmed"),
        t_half_method=getattr(args, "t_half_method", "fit"),
        per_dof_trim=bool(getattr(args, "per_dof_trim", False)),
    )


RENDERERS = Renderers(
    document="damping",
    to_json=analysis.to_json,
    table=format_table,
    plot=plot_damping,
    markdown=markdown_section,
)

STAGE = Stage(
    name="damping",
    help="single-DOF passive-damping experiment",
    description="The single-DOF passive-damping experiment (MODEL.md section 7).",
    run=run,
    config=Config,
    add_arguments=add_arguments,
    config_from_args=config_from_args,
    heading="Passive damping (single DOF)",
)
