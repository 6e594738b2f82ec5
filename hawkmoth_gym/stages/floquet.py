"""The ``floquet`` stage: the Floquet stability of the hover orbit with the cycle-averaged
model beside it (:mod:`hawkmoth_gym.analyses.floquet`, :mod:`hawkmoth_gym.analyses.linear`):
its terminal table, figures and REPORT.md section."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses import floquet as analysis
from ..analyses import linear
from ..analyses.floquet import DOMINANT_FRACTION, LINEAR_TOLERANCE, STUDY_TOLERANCE
from ..atomic import save_figure
from ..markdown import cplx, figure, md_table, sig
from ..model import DEFAULT_MODEL, ModelSpec, model_from_args
from .base import Stage
from .text import fmt as _fmt


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth floquet`` runs."""

    #: A progress bar on stderr.
    progress: bool = True
    #: Also run the disturbance responses for ``comparison_with_modes`` (the slow part;
    #: ``hawkmoth grid floquet`` leaves it out).
    with_modes: bool = True
    #: The model's preset and ``--set`` overrides (:mod:`hawkmoth_gym.model`).
    model: ModelSpec = DEFAULT_MODEL
    #: Forward speed of the trimmed orbit, m/s (0: hover).
    speed_mps: float = 0.0
    #: Climb rate of the trimmed orbit, m/s, positive up (0: level; ``hawkmoth grid
    #: floquet --param climb=…``).
    climb_mps: float = 0.0
    #: Also follow the multipliers across forward speed
    #: (:data:`~hawkmoth_gym.analyses.floquet.REPORT_SPEEDS`, ≈ 2 s; key ``across_speed``
    #: and the root-locus figure) — the report sets it; at the default model and V = 0.
    figures: bool = False


@dataclass
class Result:
    """A Floquet result (:func:`hawkmoth_gym.analyses.floquet.run_floquet`'s dict) and
    the cycle-averaged model it was compared with."""

    data: dict[str, Any]
    model: linear.LinearModel
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        model = json.dumps(self.model.to_dict(), indent=2, ensure_ascii=False, allow_nan=False)
        return {"floquet": analysis.to_json(self.data), "linear": model}

    def table(self) -> str:
        return format_table(self.data)

    def plot(self, out_dir: Path) -> list[Path]:
        self.figures = plot_floquet(self.data, Path(out_dir))
        if "across_speed" in self.data:
            self.figures += analysis.plot_root_locus(
                self.data["across_speed"], Path(out_dir), "floquet_root_locus_speed.png"
            )
        return self.figures

    def markdown(self, out_dir: Path) -> list[str]:
        return markdown_section(self.data, self.figures, out_dir)

    def exit_code(self) -> int:
        return 0


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """The cycle-averaged model, then the Floquet analysis compared with it and with the
    disturbance responses (``inputs["modes"]`` when the modes stage ran, else run here)."""
    modes = (inputs or {}).get("modes")
    model = linear.cycle_averaged_model()
    data = analysis.run_floquet(
        progress=config.progress,
        with_modes=config.with_modes,
        # the cycle-averaged model is the env's default model: compared only with it
        with_cycle_averaged=config.model == DEFAULT_MODEL,
        model=config.model,
        speed_mps=config.speed_mps,
        climb_mps=config.climb_mps,
        linear_model=model,
        modes_result=None if modes is None else modes.data,
    )
    level_hover = config.speed_mps == 0.0 and config.climb_mps == 0.0
    if config.figures and level_hover and config.model == DEFAULT_MODEL:
        data["across_speed"] = analysis.across_speed(model=config.model)
    return Result(data, model)


def _c(z: dict[str, float], spec: str = "+.5f") -> str:
    return f"{format(z['re'], spec)} {'+' if z['im'] >= 0 else '−'} {abs(z['im']):.5f}i"


def format_table(result: dict[str, Any]) -> str:
    """A readable summary of :func:`~hawkmoth_gym.analyses.floquet.run_floquet`'s result."""
    f = result["frequency_hz"]
    lines = [
        "Floquet stability of the hover orbit (MODEL.md §7): "
        f"{result['kinematics']} kinematics, f = {f:.2f} Hz, "
        f"{result['steps_per_wingbeat']} steps/wingbeat, ε = {result['epsilon']:g}",
        f"  reduced state {' '.join(result['states'])}; spectral radius "
        f"{result['spectral_radius']:.4f} → {'stable' if result['stable'] else 'UNSTABLE'}",
        "",
        f"  {'multiplier μ':<28}{'|μ|':>8}{'ln μ (/wingbeat)':>24}{'f (Hz)':>8}"
        f"{'t_half':>8}{'t_double':>9}  class         dominant states",
    ]
    for m in result["modes"]:
        z = m["multiplier"]
        mu_txt = _c(z) if m["oscillatory"] else f"{z['re']:+.5f}"
        if m["oscillatory"]:
            mu_txt = mu_txt.replace(" + ", " ± ")
        e = m["exponent_per_wingbeat"]
        lines.append(
            f"  {mu_txt:<28}{m['multiplier_abs']:>8.4f}{_c(e, '+.4f'):>24}"
            f"{m['frequency_hz']:>8.2f}{_fmt(m['t_half']):>8}{_fmt(m['t_double']):>9}  "
            f"{m['symmetry_class']:<14}{', '.join(m['dominant_states'])}"
        )
    st = result["step_size_study"]
    lines += ["", "  step-size study (largest change of any multiplier to the next ε):"]
    for eps, ch in zip(st["epsilons"], [*st["max_change_to_next"], None], strict=True):
        mark = "  ← used" if eps == st["chosen_epsilon"] else ""
        lines.append(f"    ε = {eps:<8g}{_fmt(ch, '.2e'):>10}{mark}")
    lines.append(f"    spread of every multiplier over all ε: {st['plateau_spread']:.1e}")
    fs = result["full_state"]
    lines += [
        "",
        f"  12-state version: neutral multipliers ({', '.join(fs['neutral_states'])}) = 1 "
        f"within {fs['neutral_multipliers_max_error']:.1e}; their columns of M are unit "
        f"vectors in the body rows within {fs['neutral_columns_body_rows_max_deviation']:.1e}"
        f" (position rows: {fs['neutral_columns_max_deviation_from_unit']:.1e}, the orbit's "
        "drift × the turn)",
    ]
    jac = result.get("jacobian_product")
    if jac:
        mus = ", ".join(f"{math.hypot(z['re'], z['im']):.4f}" for z in jac["multipliers"])
        avg = ", ".join(
            f"{math.hypot(z['re'], z['im']):.4f}" for z in jac["averaged_exp_eigenvalues"]
        )
        lines += [
            f"  product of the orbit's instantaneous Jacobians: |μ| = {mus}",
            f"  mean of the same Jacobians (averaged, exp λ):  |μ| = {avg}",
        ]
    cyc = result.get("cycle_averaged")
    if cyc:
        lines += [
            "",
            "  Floquet against the cycle-averaged model (linear.cycle_averaged_model, env "
            "orbit), per wingbeat:",
            "    (each symmetry class sorted by growth rate; the two need not pair one to one)",
            f"    {'class':<14}{'Floquet ln μ':<24}{'f (Hz)':>7}   {'averaged λ':<24}{'f (Hz)':>7}",
        ]
        for r in cyc["side_by_side"]:
            fe = r.get("floquet_exponent_per_wingbeat")
            ae = r.get("averaged_eigenvalue_per_wingbeat")
            lines.append(
                f"    {r['symmetry_class']:<14}{(_c(fe, '+.4f') if fe else '—'):<24}"
                f"{_fmt(r.get('floquet_frequency_hz')):>7}   "
                f"{(_c(ae, '+.4f') if ae else '—'):<24}{_fmt(r.get('averaged_frequency_hz')):>7}"
            )
        uf, ua = cyc["unstable_count_floquet"], cyc["unstable_count_averaged"]
        lines.append(
            "    unstable modes (longitudinal/lateral; a pair counts once): Floquet "
            f"{uf['longitudinal']}/{uf['lateral']}, cycle-averaged "
            f"{ua['longitudinal']}/{ua['lateral']} → agree on stability: "
            f"{cyc['agree_on_stability']}"
        )
        lines.append(
            f"    (A, B) controllable with "
            f"{len(cyc['action_names'])} actions: {cyc['controllable']} (Kalman rank "
            f"{cyc['controllability_rank']}, PBH min {cyc['controllability_pbh_min_relative']:.1e}"
            f"; ZOH at 0.5 wingbeat: {cyc['controllable_zoh_half_wingbeat']})"
        )
    comp = result.get("comparison_with_modes")
    if comp:
        lines += [
            "",
            "  unstable Floquet modes against the disturbance responses (modes.py; linear: "
            f"pulse × 1e-4, ok within {LINEAR_TOLERANCE:.0%}; study pulse: short-window fit "
            f"of the dominant states, ok within {STUDY_TOLERANCE:.0%}):",
        ]
        for c in comp:
            lines.append(
                f"    {c['symmetry_class']} |μ| = {c['multiplier_abs']:.4f}: t_double "
                f"{c['t_double']:.2f} wingbeats, {c['frequency_hz']:.2f} Hz, dominant "
                f"{', '.join(c['dominant_states'])}"
                + (" (masked by a faster mode)" if c["masked_by_a_faster_mode"] else "")
            )
            lines.append(
                f"      {'set':<16}{'linear: t_double':>17}{'f (Hz)':>8}{'ok':>4}   "
                f"{'study pulse: t_double (median)':>31}{'ok':>4}{'slow f (Hz)':>12}  diverges at"
            )
            for name, e in c["disturbance_sets"].items():
                lr = e.get("linear_range", {})
                sa = e["study_amplitude"]
                lines.append(
                    f"      {name:<16}{_fmt(lr.get('t_double')):>17}"
                    f"{_fmt(lr.get('frequency_hz')):>8}"
                    f"{('yes' if lr.get('agrees') else 'no'):>4}   "
                    f"{_fmt(sa['t_double_median']):>31}"
                    f"{('yes' if sa['t_double_agrees'] else 'no'):>4}"
                    f"{_fmt(sa['slow_frequency_median_hz']):>12}  "
                    f"{_fmt(e['diverged_at_wingbeat'], '.1f')}"
                )
    if "elapsed_s" in result:
        lines.append(f"\n  ({result['elapsed_s']:.1f} s)")
    return "\n".join(lines)


def plot_floquet(result: dict[str, Any], out_dir: Path | str) -> list[Path]:
    """``floquet_multipliers.png`` (the multipliers in the complex plane with the unit
    circle: reduced, 12-state and the cycle-averaged model's exp λ) and
    ``floquet_eigenvectors.png`` (each mode's scaled eigenvector components as bars)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    fig = Figure(figsize=(6.5, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8, label="unit circle")
    z12 = np.array([complex(z["re"], z["im"]) for z in result["full_state"]["multipliers"]])
    ax.plot(z12.real, z12.imag, "o", mfc="none", mec="C2", ms=11, label="12-state")
    z = np.array([complex(m["re"], m["im"]) for m in result["multipliers"]])
    ax.plot(z.real, z.imag, "o", color="C0", ms=6, label="reduced (8-state)")
    cyc = result.get("cycle_averaged")
    if cyc:
        za = np.array(
            [
                complex(
                    r["averaged_multiplier_equivalent"]["re"],
                    r["averaged_multiplier_equivalent"]["im"],
                )
                for r in cyc["side_by_side"]
                if "averaged_multiplier_equivalent" in r
            ]
        )
        ax.plot(za.real, za.imag, "x", color="C3", ms=8, label="cycle-averaged exp(λ)")
    for m in result["modes"]:
        mu = m["multiplier"]
        ax.annotate(
            f"{m['symmetry_class'][:3]} {', '.join(m['dominant_states'][:2])}",
            (mu["re"], mu["im"]),
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=7,
        )
    ax.axhline(0, color="k", lw=0.4)
    ax.axvline(0, color="k", lw=0.4)
    ax.set_aspect("equal")
    ax.set_xlabel("Re μ")
    ax.set_ylabel("Im μ")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(
        f"Floquet multipliers over one wingbeat (f = {result['frequency_hz']:.2f} Hz)", fontsize=10
    )
    path = out / "floquet_multipliers.png"
    save_figure(fig, path, dpi=110)
    written.append(path)

    modes = result["modes"]
    states = result["states"]
    fig = Figure(figsize=(10, 1.9 * len(modes) + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(modes), 1, sharex=True, squeeze=False)[:, 0]
    fig.subplots_adjust(left=0.08, right=0.98, top=0.92, bottom=0.06, hspace=0.55)
    x = np.arange(len(states))
    for ax, m in zip(axes, modes, strict=True):
        w = [m["eigenvector_scaled"][s] for s in states]
        colours = ["C3" if s in m["dominant_states"] else "C0" for s in states]
        ax.bar(x, w, color=colours)
        ax.axhline(DOMINANT_FRACTION, color="0.5", lw=0.7, ls="--")
        ax.set_ylim(0, 1.1)
        kind = (
            f"{m['frequency_hz']:.2f} Hz"
            if m["oscillatory"]
            else ("real" if m["multiplier"]["re"] > 0 else "real < 0")
        )
        times = (
            f"t_double {m['t_double']:.2f}"
            if m["t_double"] is not None
            else f"t_half {_fmt(m['t_half'])}"
        )
        ax.set_title(
            f"|μ| = {m['multiplier_abs']:.4f} ({kind}, {times} wingbeats, {m['symmetry_class']})",
            fontsize=9,
        )
        ax.tick_params(labelsize=8)
    axes[-1].set_xticks(x, states)
    fig.suptitle("Eigenvectors: |component| / response scale, normalised", fontsize=10)
    path = out / "floquet_eigenvectors.png"
    save_figure(fig, path, dpi=100)
    written.append(path)
    return written


def markdown_section(f: Mapping[str, Any], figs: Sequence[Path], out_dir: Path) -> list[str]:
    """The REPORT.md section of a Floquet result."""
    md: list[str] = []
    md.append(
        f"`hawkmoth floquet`: monodromy matrix of the hover orbit over one wingbeat "
        f"({f['kinematics']} kinematics, f = {sig(f['frequency_hz'])} Hz, "
        f"{f['steps_per_wingbeat']} RK4 steps per wingbeat), central differences with "
        f"ε = {f['epsilon']:g}, reduced state {' '.join(f['states'])}. Spectral radius "
        f"{sig(f['spectral_radius'], 4)}: the hover orbit is "
        f"**{'stable' if f['stable'] else 'unstable'}**. Frequencies are the principal "
        "aliases in [0, f/2]."
    )
    rows = []
    for k, x in enumerate(f["modes"], 1):
        mu = x["multiplier"]
        rows.append(
            [
                str(k),
                cplx(mu["re"], mu["im"], 4, pair=True),
                sig(x["multiplier_abs"], 4),
                sig(x["frequency_hz"]),
                sig(x["stable"]),
                sig(x["t_half"]),
                sig(x["t_double"]),
                x.get("symmetry_class", ""),
                ", ".join(x["dominant_states"]),
            ]
        )
    md += md_table(
        [
            "mode",
            "multiplier μ",
            "abs μ",
            "frequency (Hz)",
            "stable",
            "t_half (wingbeats)",
            "t_double (wingbeats)",
            "class",
            "dominant states",
        ],
        rows,
        "lrrrcrrll",
    )
    fs = f["full_state"]
    md.append(
        f"- **Neutral states, 12-state check**: with {', '.join(fs['neutral_states'])} added, "
        f"their multipliers equal 1 within {sig(fs['neutral_multipliers_max_error'])}; their "
        f"columns of M are unit vectors within {sig(fs['neutral_columns_body_rows_max_deviation'])}"
        f" in the body rows ({sig(fs['neutral_columns_max_deviation_from_unit'])} in the "
        "position rows: the orbit's drift per wingbeat times the turn)."
    )
    st = f["step_size_study"]
    changes = [*st["max_change_to_next"], None]
    steps = ", ".join(
        f"ε = {e:g}: {sig(c)}" + (" (used)" if e == st["chosen_epsilon"] else "")
        for e, c in zip(st["epsilons"], changes, strict=True)
    )
    md.append(
        "- **Step-size study** (largest change of any multiplier to the next ε): "
        f"{steps}; spread of every multiplier over all ε {sig(st['plateau_spread'])}."
    )
    jac = f.get("jacobian_product")
    if jac:
        prod = ", ".join(sig(math.hypot(z["re"], z["im"]), 4) for z in jac["multipliers"])
        md.append(
            "- **Cross-check**: the product of the orbit's instantaneous Jacobians gives "
            f"|μ| = {prod}."
        )
    md.append("")
    comp = f.get("comparison_with_modes")
    if comp:
        md += [
            "**Against the disturbance responses** (`hawkmoth modes`): for every unstable "
            "Floquet mode, the responses of its symmetry class in the linear range (pulse "
            "× 1e-4, stroboscopic multiplier) and at the study's pulse size (short-window "
            "doubling times of the dominant states, median).",
            "",
        ]
        for c in comp:
            md.append(
                f"*{c['symmetry_class']} mode, |μ| = {sig(c['multiplier_abs'], 4)}, t_double "
                f"{sig(c['t_double'])} wingbeats, {sig(c['frequency_hz'])} Hz, dominant "
                f"{', '.join(c['dominant_states'])}*"
                + (
                    " — masked by a faster mode of its class"
                    if c["masked_by_a_faster_mode"]
                    else ""
                )
                + f"; linear range agrees: **{sig(c['linear_range_agrees'])}**"
            )
            rows = []
            for name, e in c["disturbance_sets"].items():
                lr = e.get("linear_range", {})
                sa = e["study_amplitude"]
                rows.append(
                    [
                        name,
                        sig(lr.get("t_double")),
                        sig(lr.get("frequency_hz")),
                        sig(lr.get("agrees")) if lr else "—",
                        sig(sa.get("t_double_median")),
                        sig(sa.get("t_double_agrees")),
                        sig(sa.get("slow_frequency_median_hz")),
                        sig(e.get("diverged_at_wingbeat")),
                    ]
                )
            md += md_table(
                [
                    "set",
                    "linear: t_double",
                    "linear: f (Hz)",
                    "agrees",
                    "study pulse: t_double",
                    "agrees",
                    "study pulse: slow f (Hz)",
                    "leaves linear range at",
                ],
                rows,
                "lrrcrcrr",
            )
    cyc = f.get("cycle_averaged")
    if cyc:
        md.append(
            "**Floquet against the cycle-averaged model** (`analyses.linear`, the env's "
            "orbit, what the LQR is designed on): Floquet exponents ln μ and averaged "
            "eigenvalues λ, per wingbeat, each symmetry class sorted by growth rate (the two "
            "need not pair one to one; a conjugate pair takes two rows)."
        )
        rows = []
        for x in cyc["side_by_side"]:
            fe = x.get("floquet_exponent_per_wingbeat")
            ae = x.get("averaged_eigenvalue_per_wingbeat")
            rows.append(
                [
                    x["symmetry_class"],
                    "—" if fe is None else cplx(fe["re"], fe["im"]),
                    sig(x.get("floquet_frequency_hz")),
                    sig(x.get("floquet_stable")),
                    "—" if ae is None else cplx(ae["re"], ae["im"]),
                    sig(x.get("averaged_frequency_hz")),
                    sig(x.get("averaged_stable")),
                ]
            )
        md += md_table(
            [
                "class",
                "Floquet ln μ",
                "Floquet f (Hz)",
                "stable",
                "averaged λ",
                "averaged f (Hz)",
                "stable",
            ],
            rows,
            "lrrcrrc",
        )
        uf, ua = cyc["unstable_count_floquet"], cyc["unstable_count_averaged"]
        md += [
            f"Unstable modes (longitudinal / lateral; a pair counts once): Floquet "
            f"{uf['longitudinal']} / {uf['lateral']}, cycle-averaged {ua['longitudinal']} / "
            f"{ua['lateral']}; they agree on stability: **{sig(cyc['agree_on_stability'])}**. "
            f"(A, B) with {len(cyc['action_names'])} actions controllable: "
            f"**{sig(cyc['controllable'])}** (Kalman rank {cyc['controllability_rank']}, "
            f"smallest relative PBH margin {sig(cyc['controllability_pbh_min_relative'])}; "
            f"zero-order hold over half a wingbeat: {sig(cyc['controllable_zoh_half_wingbeat'])}"
            ").",
            "",
        ]
    across = f.get("across_speed")
    if across:
        speeds = [p["values"]["speed"] for p in across["points"]]
        failed = [p["values"]["speed"] for p in across["points"] if p["result"] is None]
        events = across["root_locus"]["events"]
        md.append(
            f"**Across forward speed** ({sig(min(speeds))}–{sig(max(speeds))} m/s, "
            f"{len(speeds)} trims of level flight, docs/analyses.md §8"
            + (f"; no trim at {', '.join(sig(v) for v in failed)} m/s" if failed else "")
            + "): figure `floquet_root_locus_speed.png`. Events:"
        )
        for e in events:
            at = (
                f"at ≈ {sig(e['speed_mps'], 3)} m/s"
                if e["speed_mps"] is not None
                else f"between {sig(e['between_mps'][0])} and {sig(e['between_mps'][1])} m/s"
            )
            md.append(
                f"- a {e['symmetry_class']} mode ({', '.join(e['dominant_states'][:3])}) "
                f"{e['kind']} {at}"
            )
        if not events:
            md.append("- none: no mode crosses the unit circle or changes character")
        md.append("")
    for p in figs:
        md += [figure(out_dir, p, Path(p).stem.replace("_", " ")), ""]
    return md


def config_from_args(args: argparse.Namespace) -> Config:
    return Config(model=model_from_args(args))


STAGE = Stage(
    name="floquet",
    help="linear stability of the hover periodic orbit",
    description="Monodromy matrix over one wingbeat, its multipliers and modes.",
    run=run,
    config=Config,
    config_from_args=config_from_args,
    heading="Floquet stability of the hover orbit",
    needs=("modes",),
)
