"""The ``sensitivity`` and ``calibrate`` stages: the study's model, choice by choice
(:mod:`hawkmoth_gym.analyses.conventions`). Subcommands only, not report sections."""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..analyses import conventions as analysis
from ..atomic import save_figure
from ..markdown import md_table, sig
from ..model import DEFAULT_MODEL, ModelSpec, model_from_args
from .base import AnalysisResult, Renderers, Stage
from .text import fmt as _fmt

_LABELS = {"Fx_W": "Fx (W)", "Fz_W": "Fz (W)", "My_Wc": "My (W c̄)"}


def _public(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in data.items() if not k.startswith("_")}


def _to_json(data: dict[str, Any]) -> str:
    return json.dumps(_public(data), indent=2, ensure_ascii=False, allow_nan=False)


def _end(value: Any) -> str:
    return value if isinstance(value, str) else sig(value, 3)


# --------------------------------------------------------------------------- sensitivity


@dataclass(frozen=True)
class SensitivityConfig:
    """What ``hawkmoth sensitivity`` runs."""

    #: Parameter names (default: every one of :data:`~..analyses.conventions.PARAMETERS`).
    parameters: tuple[str, ...] = ()
    #: RK4 steps per wingbeat of the trims and balances.
    steps_per_wingbeat: int = analysis.STEPS_PER_WINGBEAT
    #: A progress bar on stderr.
    progress: bool = True
    #: The model's preset and ``--set`` overrides.
    model: ModelSpec = DEFAULT_MODEL


def sensitivity_table(r: Mapping[str, Any]) -> str:
    """The terminal table of a sensitivity result."""
    b, t = r["balance"], r["trim"]
    lines = [
        f"Balance at rest, measured kinematics at {r['frequency_hz']} Hz "
        f"({r['steps_per_wingbeat']} steps/wingbeat): Fx {b['Fx_W']:+.4f} W, "
        f"Fz {b['Fz_W']:+.4f} W (weight included), My {b['My_Wc']:+.4f} W c̄",
        f"Study's two-variable trim (Θ₀ = 0): converged {t['converged']}, residual "
        f"{t['residual']:.2e}, a0 φ {t['phi_a0']:+.4f}, a0 α {t['alpha_a0']:.4f}; hover "
        f"frequency {_fmt(t['hover_frequency_hz'], '.2f')} Hz",
        "",
        f"  {'parameter':<28}{'low':>17}{'high':>17}{'dFx W':>9}{'dFz W':>9}{'dMy Wc̄':>9}"
        f"{'res low':>10}{'res high':>10}{'f low':>8}{'f high':>8}",
    ]
    for p in r["parameters"]:
        lo, hi = p["low_result"]["trim"], p["high_result"]["trim"]
        lines.append(
            f"  {p['name']:<28}{_end(p['low']):>17}{_end(p['high']):>17}"
            f"{p['dFx_W']:>+9.4f}{p['dFz_W']:>+9.4f}{p['dMy_Wc']:>+9.4f}"
            f"{lo['residual']:>10.1e}{hi['residual']:>10.1e}"
            f"{_fmt(lo['hover_frequency_hz'], '.2f'):>8}{_fmt(hi['hover_frequency_hz'], '.2f'):>8}"
        )
    return "\n".join(lines)


def plot_tornado(r: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """The tornado figure: each parameter's change of Fx, Fz, My (at rest) and of the
    two-variable trim residual from its low to its high end, sorted by the largest."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = list(r["parameters"])
    base = {**r["balance"], "residual": r["trim"]["residual"]}

    def value(p: Mapping[str, Any], end: str, key: str) -> float:
        res = p[f"{end}_result"]
        return float(res["trim"]["residual"] if key == "residual" else res["balance"][key])

    keys = ("Fx_W", "Fz_W", "My_Wc", "residual")
    titles = ("Fx (W)", "Fz (W, weight incl.)", "My (W c̄)", "2-variable trim residual")
    scale = {k: max(abs(value(p, e, k) - base[k]) for p in rows for e in ("low", "high"))
             or 1.0 for k in keys}  # fmt: skip
    rows.sort(
        key=lambda p: max(
            abs(value(p, e, k) - base[k]) / scale[k] for k in keys[:3] for e in ("low", "high")
        )
    )
    fig, axes = plt.subplots(1, 4, figsize=(15, 0.45 * len(rows) + 1.8), sharey=True)
    y = range(len(rows))
    for ax, key, title in zip(axes, keys, titles, strict=True):
        for i, p in enumerate(rows):
            lo, hi = value(p, "low", key) - base[key], value(p, "high", key) - base[key]
            ax.barh(i, lo, color="C0", alpha=0.8, label="low end" if i == 0 else None)
            ax.barh(i, hi, color="C3", alpha=0.8, label="high end" if i == 0 else None)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(f"{title}\nbase {sig(base[key])}", fontsize=9)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(list(y))
    axes[0].set_yticklabels(
        [f"{p['name']}  [{_end(p['low'])} … {_end(p['high'])}]" for p in rows], fontsize=8
    )
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle(
        f"Sensitivity of the balance at rest and of the study's trim "
        f"(measured kinematics, {r['frequency_hz']} Hz; change from the base model)",
        fontsize=10,
    )
    fig.tight_layout()
    path = out_dir / "sensitivity_tornado.png"
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return [path]


def sensitivity_markdown(
    r: Mapping[str, Any], figs: Sequence[Path] = (), out_dir: Path | None = None
) -> list[str]:
    """The sensitivity table as markdown (docs/analyses.md §6 quotes it)."""
    b, t = r["balance"], r["trim"]
    md = [
        f"Base model `{r['model']['preset']}`"
        + (f" with {r['model']['overrides']}" if r["model"]["overrides"] else "")
        + ": balance at "
        f"rest Fx = {sig(b['Fx_W'])} W, Fz = {sig(b['Fz_W'])} W (weight included), "
        f"My = {sig(b['My_Wc'])} W c̄; the study's two-variable trim at Θ₀ = 0: converged "
        f"{sig(t['converged'])}, residual {sig(t['residual'])}, a0 φ = {sig(t['phi_a0'], 4)}, "
        f"a0 α = {sig(t['alpha_a0'], 4)}; with the frequency as a third variable the hover "
        f"needs {sig(t['hover_frequency_hz'], 4)} Hz.",
    ]
    rows = []
    for p in r["parameters"]:
        lo, hi = p["low_result"]["trim"], p["high_result"]["trim"]
        rows.append(
            [
                f"`{p['name']}`",
                _end(p["low"]),
                _end(p["high"]),
                sig(p["dFx_W"]),
                sig(p["dFz_W"]),
                sig(p["dMy_Wc"]),
                f"{sig(lo['residual'], 2)} / {sig(hi['residual'], 2)}",
                f"{sig(lo['phi_a0'], 3)} / {sig(hi['phi_a0'], 3)}",
                f"{sig(lo['alpha_a0'], 4)} / {sig(hi['alpha_a0'], 4)}",
                f"{sig(lo['hover_frequency_hz'], 4)} / {sig(hi['hover_frequency_hz'], 4)}",
            ]
        )
    md += md_table(
        [
            "parameter",
            "low",
            "high",
            "ΔFx (W)",
            "ΔFz (W)",
            "ΔMy (W c̄)",
            "trim residual low / high",
            "a0 φ low / high",
            "a0 α low / high",
            "hover f (Hz) low / high",
        ],
        rows,
        "lllrrrrrrr",
    )
    return md


def run_sensitivity(
    config: SensitivityConfig = SensitivityConfig(), inputs: Mapping[str, Any] | None = None
) -> AnalysisResult:
    names = config.parameters or tuple(p.name for p in analysis.PARAMETERS)
    unknown = [n for n in names if n not in analysis.BY_NAME]
    if unknown:
        from .._core import ConfigError

        raise ConfigError(
            f"invalid configuration `sensitivity.parameters`: unknown {unknown}; expected "
            f"among {list(analysis.BY_NAME)}"
        )
    data = analysis.sensitivity(
        config.model,
        [analysis.BY_NAME[n] for n in names],
        steps=config.steps_per_wingbeat,
        progress=config.progress,
    )
    return AnalysisResult(data, SENSITIVITY_RENDERERS)


def _names(text: str | None) -> tuple[str, ...]:
    return tuple(n.strip() for n in (text or "").split(",") if n.strip())


def _add_sensitivity_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--parameters",
        default="",
        help="comma-separated parameter names (default: all; see docs/conventions.md)",
    )
    parser.add_argument(
        "--steps-per-wingbeat",
        type=int,
        default=analysis.STEPS_PER_WINGBEAT,
        help="RK4 steps per wingbeat of the trims (default: %(default)s)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _sensitivity_config(args: argparse.Namespace) -> SensitivityConfig:
    return SensitivityConfig(
        parameters=_names(args.parameters),
        steps_per_wingbeat=args.steps_per_wingbeat,
        progress=not args.no_progress,
        model=model_from_args(args),
    )


SENSITIVITY_RENDERERS = Renderers(
    document="sensitivity",
    to_json=_to_json,
    table=sensitivity_table,
    plot=plot_tornado,
    markdown=sensitivity_markdown,
)

SENSITIVITY = Stage(
    name="sensitivity",
    help="the cycle-averaged balance and the study's trim against every convention",
    description=(
        "Balance at rest (Fx, Fz, My) and the study's two-variable trim at 29.46 Hz at "
        "both ends of each convention's plausible range (docs/conventions.md)."
    ),
    run=run_sensitivity,
    config=SensitivityConfig,
    add_arguments=_add_sensitivity_arguments,
    config_from_args=_sensitivity_config,
)


# --------------------------------------------------------------------------- calibrate


@dataclass(frozen=True)
class CalibrateConfig:
    """What ``hawkmoth calibrate`` fits."""

    #: The numeric parameters to fit (default
    #: :data:`~..analyses.conventions.DEFAULT_CALIBRATION`).
    parameters: tuple[str, ...] = analysis.DEFAULT_CALIBRATION
    #: RK4 steps per wingbeat of the fit's trims (the result is re-checked at 160).
    steps_per_wingbeat: int = analysis.STEPS_PER_WINGBEAT
    #: At most this many trims (``targets="trim"``), or evaluations a fit
    #: (``targets="study"``; the CLI then defaults to 100, the budget the `study` preset
    #: was fitted with).
    max_evaluations: int = 300
    #: A progress bar on stderr.
    progress: bool = True
    #: Write the calibrated model as a preset TOML here.
    write_preset: Path | None = None
    #: The model's preset and ``--set`` overrides (the base of the fit).
    model: ModelSpec = DEFAULT_MODEL
    #: ``trim`` (the study's two-variable trim alone) or ``study`` (its stated results,
    #: :data:`~..analyses.conventions.STUDY_TARGETS`).
    targets: str = "trim"
    #: ``--targets study``: start points of every fit (the base model, then seeded draws).
    starts: int = 2
    #: ``--targets study``: the seed of the drawn start points.
    seed: int = 0
    #: ``--targets study``: how many discrete combinations (of the screened) are fitted.
    fit_best: int = 2


def _fitted_cells(r: Mapping[str, Any], name: str) -> list[str]:
    """A calibrated parameter's first Markdown cells: its name, start and fitted value."""
    return [f"`{name}`", sig(r["initial"][name], 4), f"**{sig(r['calibrated'][name], 4)}**"]


def _preset_written(r: Mapping[str, Any]) -> list[str]:
    """The terminal tables' last line when the calibration wrote a preset."""
    return [f"  wrote preset {r['preset_written']}"] if r.get("preset_written") else []


def study_targets_table(r: Mapping[str, Any]) -> str:
    """The terminal table of a ``--targets study`` calibration."""
    cost = r["evaluation_cost_s"]
    lines = [
        f"Calibration on the study's stated results (base {r['model']}): "
        f"{r['evaluations']} evaluations ({r['starts']} starts, ≤ "
        f"{r['max_evaluations_per_fit']} a fit, one ≈ {_fmt(cost['mean'], '.2f')} s), "
        f"{r['elapsed_s']:.0f} s",
        f"  discrete: {r['discrete']}, t_half method {r['t_half_method']}; cost {r['cost']:.4g}",
        "",
        f"  {'target':<22}{'study':>10}{'model':>12}{'ratio':>8}{'weight':>8}  met (×1.15)",
    ]
    for row in r["targets"]:
        lines.append(
            f"  {row['name']:<22}{sig(row['target'], 4):>10}{sig(row['value'], 4):>12}"
            f"{sig(row['ratio'], 3):>8}{row['weight']:>8.2g}  {'yes' if row['met'] else 'NO'}"
        )
    lines += ["", f"  {'parameter':<32}{'start':>10}{'fitted':>10}{'± 1σ':>10}{'range':>16}"]
    unc = r["identifiability"]["uncertainty"]
    for n, (a, b) in r["bounds"].items():
        lines.append(
            f"  {n:<32}{r['initial'][n]:>10.4g}{r['calibrated'][n]:>10.4g}{unc[n]:>10.2g}"
            f"{f'[{a:g}, {b:g}]':>16}"
        )
    ident = r["identifiability"]
    lines += [
        "",
        "  normalised Jacobian's singular values: "
        + ", ".join(f"{v:.3g}" for v in ident["singular_values"]),
        f"  pinned combinations: {len(ident['pinned'])}, free: {len(ident['free'])}",
    ]
    for u in r["unmet"]:
        lines.append(
            f"  not met: {u['name']} (ratio {sig(u['ratio'], 3)}), most sensitive to "
            + ", ".join(m["parameter"] for m in u["most_sensitive_to"])
            + (f"; at bounds: {', '.join(u['parameters_at_bounds'])}"
               if u["parameters_at_bounds"] else "")
        )  # fmt: skip
        reach = u.get("reach")
        if reach is not None:
            lines.append(
                f"    needs its residual {reach['needed']:.3g} smaller; inside the bounds with "
                f"the hover held it moves by at most {_fmt(reach['reach'], '.3g')} (Θ₀ free "
                f"{_fmt(reach['reach_without_hover'], '.3g')}); meeting it would take "
                f"{reach['ranges_to_meet']:.3g} ranges: "
                + ", ".join(f"{k} {v:+.3g}" for k, v in reach["meet_move"].items())
            )
            if reach.get("meeting_it_moves") is not None:
                lines.append(
                    "    met inside the bounds (hover held), it takes "
                    + (", ".join(f"{k} to {sig(v, 3)}" for k, v in
                                 reach["meeting_it_moves"].items()) or "no other target")
                    + f" across the band; cost {reach['cost_before']:.3g} → "
                    f"{reach['cost_after_meeting']:.3g}"
                )  # fmt: skip
    return "\n".join(lines + _preset_written(r))


def study_targets_markdown(
    r: Mapping[str, Any], figs: Sequence[Path] = (), out_dir: Path | None = None
) -> list[str]:
    rows = [
        [f"`{row['name']}`", sig(row["target"], 4), sig(row["value"], 4), sig(row["ratio"], 3),
         sig(row["weight"]), "yes" if row["met"] else "**no**"]
        for row in r["targets"]
    ]  # fmt: skip
    md = md_table(["target", "study", "model", "ratio", "weight", "within 1.15×"], rows, "lrrrrl")
    unc = r["identifiability"]["uncertainty"]
    rows = [
        [*_fitted_cells(r, n), sig(unc[n], 2), f"{a:g} – {b:g}"]
        for n, (a, b) in r["bounds"].items()
    ]
    md += md_table(["parameter", "start", "fitted", "± 1σ", "range"], rows, "lrrrl")
    return md


def calibrate_table(r: Mapping[str, Any]) -> str:
    if r.get("targets_set") == "study":
        return study_targets_table(r)
    t = r["trim"]
    lines = [
        f"Calibration of {', '.join(r['calibrated'])} (base {r['model']}): "
        f"{r['evaluations']} trims",
        f"  study's trim after: converged {r['converged']}, residual {r['residual']:.2e}, "
        f"a0 φ {t['phi_a0']:+.5f} (study 0.05964), a0 α {t['alpha_a0']:.5f} (study 3.8918)",
        f"  cost {r['initial_cost']:.4g} → {r['cost']:.4g}; at bounds: {r['at_bounds'] or '-'}",
        "",
        f"  {'parameter':<32}{'initial':>10}{'fitted':>10}{'range':>18}",
    ]
    for p in r["parameters"]:
        n = p["name"]
        span = f"[{p['low']}, {p['high']}]"
        lines.append(f"  {n:<32}{r['initial'][n]:>10.4f}{r['calibrated'][n]:>10.4f}{span:>18}")
    c = r["costs_elsewhere"]
    lines += [
        "",
        f"  lift/weight at rest (measured kinematics): "
        f"{c['balance_before']['lift_to_weight']:.4f} → {c['balance_after']['lift_to_weight']:.4f}",
        "  orbit peak-to-peak u, w (U), q (U/c̄), pitch (°): "
        + ", ".join(
            f"{k} {c['orbit_peak_to_peak_before'][k]:.4f} → {c['orbit_peak_to_peak_after'][k]:.4f}"
            for k in ("u", "w", "q", "pitch_deg")
        ),
    ]
    if "verified" in r:
        v = r["verified"]
        lines.append(
            f"  at {v['steps_per_wingbeat']} steps: converged {v['converged']}, residual "
            f"{v['residual']:.2e}, a0 φ {v['phi_a0']:+.5f}, a0 α {v['alpha_a0']:.5f}"
        )
    return "\n".join(lines + _preset_written(r))


def calibrate_markdown(
    r: Mapping[str, Any], figs: Sequence[Path] = (), out_dir: Path | None = None
) -> list[str]:
    if r.get("targets_set") == "study":
        return study_targets_markdown(r, figs, out_dir)
    rows = [[*_fitted_cells(r, p["name"]), f"{p['low']} – {p['high']}"] for p in r["parameters"]]
    t = r["trim"]
    md = md_table(["parameter", "start", "fitted", "plausible range"], rows, "lrrl")
    md.append(
        f"Study's trim after the fit: converged **{sig(r['converged'])}**, residual "
        f"{sig(r['residual'])}, a0 φ = {sig(t['phi_a0'], 4)} (study 0.05964), a0 α = "
        f"{sig(t['alpha_a0'], 5)} (study 3.8918); the hover would need "
        f"{sig(t.get('hover_frequency_hz'), 4)} Hz with the frequency free."
    )
    return md


def _write_preset_document(
    r: Mapping[str, Any], path: Path, model: ModelSpec, header: Sequence[str]
) -> Path:
    """Writes the calibrated model as a preset document: the base preset's document and
    overrides, then the fitted values, under the comment lines ``header``."""
    from ..atomic import write_text
    from ..model import dumps, preset_document

    doc: dict[str, Any] = {}
    analysis._merge(doc, preset_document(model.preset))
    patches = [analysis._nest(k, v) for k, v in model.overrides]
    patches += analysis._patches_for(r["calibrated"])
    for p in patches:
        analysis._merge(doc, p)
    return write_text(path, "\n".join([*header, ""]) + dumps(doc))


def write_preset(
    r: Mapping[str, Any], path: Path, model: ModelSpec, command: str | None = None
) -> Path:
    """The calibrated model as a preset document: the base preset's document and
    overrides, then the fitted values, with a header saying where it came from."""
    t = r.get("verified", r["trim"])
    steps = t.get("steps_per_wingbeat", r["steps_per_wingbeat"])
    header = [
        "# The `study_trim_only` preset: unstated parameters fitted to the study's two-variable"
        "\n# trim alone (hawkmoth calibrate --targets trim; the `study` preset fits all the "
        "study's\n# stated results).",
        f"# Written by `{command or 'hawkmoth calibrate'}`.",
        f"# Fitted: {', '.join(f'{k} = {v:.6g}' for k, v in r['calibrated'].items())}.",
        f"# Study's two-variable trim at 29.46 Hz ({steps} steps/wingbeat): converged "
        f"{t['converged']}, residual {t['residual']:.3e}, "
        f"a0 phi {t['phi_a0']:.5f}, a0 alpha {t['alpha_a0']:.5f}.",
        "# docs/conventions.md says what each field means and why the default differs.",
        "",
    ]
    return _write_preset_document(r, path, model, header)


def write_study_preset(r: Mapping[str, Any], path: Path, model: ModelSpec, command: str) -> Path:
    """The ``--targets study`` calibration as a preset document, its provenance (targets,
    weights, residuals, the command) in the header."""
    header = [
        "# The `study` preset: the study's model, fitted where the study is silent to what it",
        "# states (hawkmoth calibrate --targets study; docs/analyses.md §6.3).",
        f"# Written by `{command}`.",
        f"# Fitted ({r['evaluations']} evaluations, cost {r['cost']:.4g}; t_half read by "
        f"{r['t_half_method']}): "
        + ", ".join(
            f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in r["calibrated"].items()
        )
        + ".",
        "# Targets (name: study, model, ratio, weight):",
    ]
    for row in r["targets"]:
        ratio = "-" if row["ratio"] is None else f"{row['ratio']:.3f}"
        header.append(
            f"#   {row['name']}: {row['target']:.6g}, {row['value']:.6g}, {ratio}, "
            f"{row['weight']:g}{'' if row['met'] else ' (not within 1.15x)'}"
        )
    header += [
        "# The trim-only calibration this replaces is the preset `study_trim_only`.",
        "",
    ]
    return _write_preset_document(r, path, model, header)


def _command(config: CalibrateConfig, names: Sequence[str]) -> str:
    """The ``hawkmoth calibrate`` command line that reproduces ``config`` (a preset's
    provenance)."""
    sets = "".join(f" --set {k}={v}" for k, v in config.model.overrides)
    words = [
        f"hawkmoth calibrate --targets {config.targets} --preset {config.model.preset}{sets}",
        f"--parameters {','.join(names)} --max-evaluations {config.max_evaluations}",
    ]
    if config.targets == "study":
        words.append(f"--starts {config.starts} --seed {config.seed} --fit-best {config.fit_best}")
    words.append(f"--write-preset {config.write_preset}")
    return " ".join(words)


def run_calibrate(
    config: CalibrateConfig = CalibrateConfig(), inputs: Mapping[str, Any] | None = None
) -> AnalysisResult:
    if config.targets == "study":
        names = (
            analysis.STUDY_CALIBRATION
            if config.parameters == analysis.DEFAULT_CALIBRATION
            else config.parameters
        )
        data = analysis.calibrate_study(
            config.model,
            names,
            steps=config.steps_per_wingbeat,
            max_evaluations=config.max_evaluations,
            starts=config.starts,
            seed=config.seed,
            progress=config.progress,
            fit_best=config.fit_best,
        )
        writer = write_study_preset
    elif config.targets == "trim":
        names = config.parameters
        data = analysis.calibrate(
            config.model,
            names,
            steps=config.steps_per_wingbeat,
            max_evaluations=config.max_evaluations,
            progress=config.progress,
        )
        writer = write_preset
    else:
        from .._core import ConfigError

        raise ConfigError(
            f"invalid configuration `calibrate.targets`: {config.targets!r}; expected trim or study"
        )
    if config.write_preset is not None:
        path = writer(data, Path(config.write_preset), config.model, _command(config, names))
        data["preset_written"] = str(path)
    return AnalysisResult(data, CALIBRATE_RENDERERS)


def _add_calibrate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--parameters",
        default=",".join(analysis.DEFAULT_CALIBRATION),
        help="comma-separated numeric parameters to fit (default: %(default)s)",
    )
    parser.add_argument(
        "--steps-per-wingbeat",
        type=int,
        default=analysis.STEPS_PER_WINGBEAT,
        help="RK4 steps per wingbeat of the fit's trims (default: %(default)s)",
    )
    parser.add_argument(
        "--max-evaluations",
        type=int,
        default=None,
        help="at most this many evaluations (--targets trim: trims in all, default 300; "
        "--targets study: per fit, default 100)",
    )
    parser.add_argument(
        "--targets",
        choices=("trim", "study"),
        default="trim",
        help="trim: the study's two-variable trim alone; study: its stated results "
        "(Table 6 t_half, Fig. 6 peak-to-peak, the trim; default: %(default)s)",
    )
    parser.add_argument(
        "--starts", type=int, default=2, help="--targets study: start points a fit (default 2)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="--targets study: seed of the drawn starts"
    )
    parser.add_argument(
        "--fit-best",
        type=int,
        default=2,
        help="--targets study: fit this many of the screened discrete combinations (default 2)",
    )
    parser.add_argument(
        "--write-preset", type=Path, metavar="PATH", help="write the fitted model as a preset"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _calibrate_config(args: argparse.Namespace) -> CalibrateConfig:
    if args.write_preset is not None:
        from ..atomic import check_output_file

        check_output_file(args.write_preset, "--write-preset")  # before any work
    targets = getattr(args, "targets", "trim")
    for name in ("starts", "fit_best", "max_evaluations"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            from .._core import ConfigError

            raise ConfigError(f"invalid configuration `calibrate.{name}`: must be >= 1")
    if targets == "study":
        from ..config import check_seed

        check_seed(args.seed, "calibrate.seed")
    model = model_from_args(args)
    # the step count is the core's to check, before any progress bar starts
    model.with_overrides([("integration.steps_per_wingbeat", args.steps_per_wingbeat)]).apply_dict()
    max_evals = args.max_evaluations
    if max_evals is None:
        max_evals = 100 if targets == "study" else 300
    return CalibrateConfig(
        parameters=_names(args.parameters),
        steps_per_wingbeat=args.steps_per_wingbeat,
        max_evaluations=max_evals,
        progress=not args.no_progress,
        write_preset=args.write_preset,
        model=model,
        targets=targets,
        starts=getattr(args, "starts", 2),
        seed=getattr(args, "seed", 0),
        fit_best=getattr(args, "fit_best", 2),
    )


CALIBRATE_RENDERERS = Renderers(
    document="calibrate",
    to_json=_to_json,
    table=calibrate_table,
    plot=lambda data, out_dir: [],
    markdown=calibrate_markdown,
    exit_code=lambda data: 0,
)

CALIBRATE = Stage(
    name="calibrate",
    help="fit unstated parameters so that the study's stated hover holds",
    description=(
        "Fit a subset of the unstated parameters inside their plausible ranges so that "
        "the measured kinematics at 29.46 Hz, trimmed with a0 of phi and alpha only, give "
        "a periodic hover with a0 values as close to the study's as the model allows. "
        "Only the study's statements are targets; no analysis output enters."
    ),
    run=run_calibrate,
    config=CalibrateConfig,
    add_arguments=_add_calibrate_arguments,
    config_from_args=_calibrate_config,
)
