"""The ``trim`` stage: the hover reference (:mod:`hawkmoth_gym.analyses.trim`)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses import trim as analysis
from ..analyses.trim import DEFAULT_VARIABLES, STUDY_TRIM
from ..atomic import save_figure
from ..markdown import figure, md_table, sig
from ..model import DEFAULT_MODEL, ModelSpec, model_from_args
from .base import AnalysisResult, Renderers, Stage

_TRIM_LABELS = {
    "phi_a0": "a0 of φ (rad)",
    "alpha_a0": "a0 of α (rad)",
    "theta_a0": "a0 of θ (rad)",
    "frequency_hz": "wingbeat frequency f (Hz)",
    "stroke_scale": "stroke-amplitude scale (–)",
}
_STATE_UNITS = {
    **dict.fromkeys(("u", "v", "w"), "U"),
    **dict.fromkeys(("p", "q", "r"), "U/c̄"),
    **dict.fromkeys(("roll", "pitch", "yaw"), "rad"),
    **dict.fromkeys(("X", "Y", "Z"), "R"),
    "pitch_deg": "°",
}


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth trim`` solves."""

    #: ``measured`` or ``sinusoidal`` wing kinematics.
    kinematics: str = "measured"
    #: The trim variables (see :data:`hawkmoth_gym.analyses.trim.DEFAULT_VARIABLES`).
    variables: tuple[str, ...] = DEFAULT_VARIABLES
    #: Also solve for the initial pitch angle.
    free_pitch: bool = False
    #: The model's preset and ``--set`` overrides (:mod:`hawkmoth_gym.model`).
    model: ModelSpec = DEFAULT_MODEL
    #: Commanded mean forward speed in still air, m/s (0: hover).
    speed_mps: float = 0.0
    #: Commanded mean climb rate in still air, m/s, positive up (0: level).
    climb_mps: float = 0.0


#: A trim result is :func:`hawkmoth_gym.analyses.trim.run_trim`'s dict; its exit code is
#: 0 when converged, 2 otherwise.
Result = AnalysisResult


def format_table(result: dict[str, Any]) -> str:
    """A readable summary of :func:`~hawkmoth_gym.analyses.trim.run_trim`'s result."""
    speed = result.get("speed_mps", 0.0)
    climb = result.get("climb_mps", 0.0)
    parts = [f"{speed:g} m/s forward"] if speed else []
    parts += [f"{climb:g} m/s climb"] if climb else []
    what = f"Trim at {', '.join(parts)}" if parts else "Hover trim"
    lines = [
        f"{what} — {result['kinematics']} kinematics, "
        f"{result['steps_per_wingbeat']} RK4 steps/wingbeat",
        f"  converged: {result['converged']}  (residual {result['residual']:.2e}, "
        f"{result['iterations']} Newton iterations)",
        "",
        f"  {'variable':<14}{'hover trim' if 'held' in result else 'untrimmed':>12}{'trimmed':>12}",
    ]
    for name, value in result["trim"].items():
        lines.append(f"  {name:<14}{result['untrimmed'][name]:>12.5f}{value:>12.5f}")
    s0 = result["initial_state"]
    lines += [
        "",
        f"  orbit start: u = {s0['u']:+.4f} U, w = {s0['w']:+.4f} U, "
        f"q = {s0['q']:+.4f} U/c̄, pitch = {s0['pitch_deg']:+.2f}°",
        "",
        f"  {'state':<10}{'mean':>12}{'peak-to-peak':>14}",
    ]
    p2p = result["peak_to_peak"]
    for name, mean in result["mean_velocity"].items():
        lines.append(f"  {name:<10}{mean:>12.2e}{p2p[name]:>14.4f}")
    for name in ("X", "Y", "Z", "pitch_deg"):
        lines.append(f"  {name:<10}{'':>12}{p2p[name]:>14.4f}")
    lines += [
        "",
        f"  1 % rule met: {result['meets_one_percent_rule']}",
        f"  lift/weight, untrimmed measured kinematics, body at rest: "
        f"{result['lift_to_weight']:.4f}",
        f"  lift/weight along the trimmed orbit: {result['orbit_lift_to_weight']:.5f}",
        f"  mean lift coefficient: {result['mean_lift_coefficient']:.4f}, aerodynamic power: "
        f"{1e3 * result['aerodynamic_power_W']:.3f} mW, body angle: "
        f"{result['body_angle_deg']:.2f}°",
    ]
    study = result.get("study_variables_in_our_model")
    if study:
        lines.append(
            f"  study's variables (a0 φ, a0 α, pitch free) in our model: converged "
            f"{study['converged']}, residual {study['residual']:.2e}, mean w "
            f"{study['mean_velocity']['w']:+.4f} U"
        )
    return "\n".join(lines)


def plot_trim(result: dict[str, Any], out_dir: Path) -> list[Path]:
    """Figures of the orbit: body states and position over one wingbeat."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    orbit = result["_orbit"]
    t = np.asarray(orbit["times_s"]) * result["frequency_hz"]
    y = np.asarray(orbit["states"])
    un = orbit["units"]
    pitch = np.degrees(2.0 * np.arctan2(y[:, 5], y[:, 3]))
    panels = [
        ("u (U)", y[:, 7] / un["velocity_mps"]),
        ("w (U)", y[:, 9] / un["velocity_mps"]),
        ("q (U/c̄)", y[:, 11] / un["angular_velocity_radps"]),
        ("pitch (°)", pitch),
        ("X (R)", y[:, 0] / un["length_m"]),
        ("Z (R, down)", y[:, 2] / un["length_m"]),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    for ax, (label, values) in zip(axes.flat, panels, strict=True):
        ax.plot(t, values, color="C0")
        ax.axhline(float(np.mean(values[:-1])), color="0.5", lw=0.8, ls="--")
        ax.set_ylabel(label)
        ax.axvspan(0.0, 0.5, color="C1", alpha=0.08)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t / T (shaded: downstroke)")
    trim = ", ".join(f"{k} = {v:.4f}" for k, v in result["trim"].items())
    fig.suptitle(f"Hover orbit, {result['kinematics']} kinematics ({trim})", fontsize=10)
    fig.tight_layout()
    path = out_dir / f"trim_orbit_{result['kinematics']}.png"
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return [path]


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """Solves the trim of ``config``."""
    data = analysis.run_trim(
        config.kinematics,
        config.variables,
        config.free_pitch,
        model=config.model,
        speed_mps=config.speed_mps,
        climb_mps=config.climb_mps,
    )
    return AnalysisResult(data, RENDERERS)


def markdown_section(r: Mapping[str, Any], figs: Sequence[Path], out_dir: Path) -> list[str]:
    """The REPORT.md section of a trim result."""
    md: list[str] = []
    speed = r.get("speed_mps", 0.0)
    at_speed = f", forward speed {sig(speed)} m/s" if speed else ""
    climb = r.get("climb_mps", 0.0)
    at_speed += f", climb rate {sig(climb)} m/s" if climb else ""
    md.append(
        f"`hawkmoth trim`: {r['kinematics']} kinematics, {r['steps_per_wingbeat']} RK4 steps "
        f"per wingbeat, trim variables {', '.join(f'`{v}`' for v in r['variables'])}"
        f"{' with the pitch free' if r.get('free_pitch') else ''}{at_speed}. Converged: "
        f"**{sig(r['converged'])}** (residual {sig(r['residual'])}, {r['iterations']} Newton "
        "iterations)."
    )
    rows = []
    for name, value in r["trim"].items():
        study = STUDY_TRIM.get(name)
        if study is None:
            study_txt = f"{sig(r['untrimmed'].get(name), 4)} (not trimmed)"
        else:
            study_txt = sig(study, 4)
        rows.append(
            [
                _TRIM_LABELS.get(name, name),
                sig(r["untrimmed"].get(name), 4),
                f"**{sig(value, 4)}**",
                study_txt,
            ]
        )
    md += md_table(
        ["trim variable", "untrimmed", "trimmed (ours)", "study's trim (its model)"], rows
    )
    s0 = r["initial_state"]
    md.append(
        f"Orbit start (t = 0, start of a downstroke): u = {sig(s0['u'])} U, "
        f"w = {sig(s0['w'])} U, q = {sig(s0['q'])} U/c̄, pitch = {sig(s0['pitch_deg'])}°."
    )
    p2p = r["peak_to_peak"]
    rows = []
    for name, mean in r["mean_velocity"].items():
        rows.append([name, _STATE_UNITS[name], sig(mean), sig(p2p.get(name))])
    for name in ("X", "Y", "Z", "pitch_deg"):
        if name in p2p:
            label = "pitch" if name == "pitch_deg" else name
            rows.append([label, _STATE_UNITS[name], "", sig(p2p[name])])
    md += md_table(["state", "unit", "wingbeat mean", "peak-to-peak"], rows, "llrr")
    md += [
        f"- **1 % rule** (every mean velocity within 1 % of its peak-to-peak): "
        f"**{sig(r['meets_one_percent_rule'])}**.",
        f"- **Lift / weight**: {sig(r['lift_to_weight'])} at the untrimmed measured "
        f"kinematics with the body held at the hover attitude (`lift_to_weight`), "
        f"{sig(r['lift_to_weight_trimmed_at_rest'])} at the trimmed kinematics held at rest, "
        f"{sig(r['orbit_lift_to_weight'], 5)} along the trimmed orbit.",
        f"- **Forward-flight measures**: mean lift coefficient "
        f"{sig(r['mean_lift_coefficient'], 3)}, aerodynamic power "
        f"{sig(1e3 * r['aerodynamic_power_W'], 3)} mW, mean body angle "
        f"{sig(r['body_angle_deg'], 3)}° (definitions in docs/analyses.md).",
    ]
    study = r.get("study_variables_in_our_model")
    if study:
        mv = study["mean_velocity"]
        vals = ", ".join(
            f"{_TRIM_LABELS.get(k, k).split(' (')[0]} = {sig(v, 4)}"
            for k, v in study["trim"].items()
        )
        md.append(
            f"- **The study's trim variables** ({', '.join(study['variables'])}, pitch "
            f"free) in our model: converged **{sig(study['converged'])}**, residual "
            f"{sig(study['residual'])} at {vals}; mean u = {sig(mv['u'])} U, "
            f"w = {sig(mv['w'])} U, q = {sig(mv['q'])} U/c̄ (the body still moves), lift / "
            f"weight along the orbit {sig(study['orbit_lift_to_weight'])}."
            + (
                ""
                if study["converged"]
                else " Our model cannot balance the weight with those two variables, hence "
                "the frequency as a third (docs/analyses.md)."
            )
        )
    md.append("")
    for f in figs:
        md += [figure(out_dir, f, "hover orbit over one wingbeat"), ""]
    first = out_dir / "figures" / "first_flight.png"
    if first.is_file():
        md += [
            "For contrast, the *untrimmed* measured kinematics, open loop "
            "(`examples/first_flight.py`): "
            + figure(out_dir, first, "first flight, untrimmed", embed=False)
            + ".",
            "",
        ]
    return md


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--kinematics",
        choices=("measured", "sinusoidal"),
        default="measured",
        help="wing kinematics to trim (default: %(default)s)",
    )
    parser.add_argument(
        "--variables",
        default=",".join(DEFAULT_VARIABLES),
        help=(
            "comma-separated trim variables among phi_a0, alpha_a0, theta_a0, frequency_hz, "
            "stroke_scale (default: %(default)s; the study's pair phi_a0,alpha_a0 cannot "
            "lift the weight in the default model, but trims --preset study at 29.46 Hz; "
            "see docs/analyses.md §6)"
        ),
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=0.0,
        metavar="V",
        help="commanded mean forward speed in still air, m/s (default: 0, hover; |V| <= 10)",
    )
    parser.add_argument(
        "--climb",
        type=float,
        default=0.0,
        metavar="W",
        help=(
            "commanded mean climb rate in still air, m/s, positive up (default: 0; |W| <= 5; "
            "combines with --speed)"
        ),
    )
    parser.add_argument(
        "--free-pitch",
        action="store_true",
        help="also solve for the initial pitch angle (default: body at the reference attitude)",
    )


def config_from_args(args: argparse.Namespace) -> Config:
    variables = tuple(v.strip() for v in args.variables.split(",") if v.strip())
    return Config(
        kinematics=args.kinematics,
        variables=variables,
        free_pitch=args.free_pitch,
        model=model_from_args(args),
        speed_mps=args.speed,
        climb_mps=args.climb,
    )


def _exit_code(data: Mapping[str, Any]) -> int:
    """0 when converged, 2 otherwise."""
    return 0 if data["converged"] else 2


RENDERERS = Renderers(
    document="trim",
    to_json=lambda data: json.dumps(analysis.public(data), indent=2),
    table=format_table,
    plot=plot_trim,
    markdown=markdown_section,
    exit_code=_exit_code,
)

STAGE = Stage(
    name="trim",
    help="find the hover reference (periodic motion with zero mean body velocities)",
    description="Find the hover reference by adjusting the trim variables.",
    run=run,
    config=Config,
    add_arguments=add_arguments,
    config_from_args=config_from_args,
    heading="Hover trim",
)
