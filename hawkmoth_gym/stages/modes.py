"""The ``modes`` stage: the six free-flight disturbance responses
(:mod:`hawkmoth_gym.analyses.modes`)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..analyses import modes as analysis
from ..markdown import figure, md_table, sig, times_cell
from ..names import STATE_NAMES
from .base import Stage


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth modes`` runs."""

    #: Keep the time histories the figures need (dropped once they are drawn).
    figures: bool = True
    #: A progress bar on stderr.
    progress: bool = True


@dataclass
class Result:
    """A modes result (:func:`hawkmoth_gym.analyses.modes.run_modes`'s dict)."""

    data: dict[str, Any]
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        return {"modes": analysis.to_json(self.data)}

    def table(self) -> str:
        return analysis.format_table(self.data)

    def plot(self, out_dir: Path) -> list[Path]:
        """Draws the figures, then lets the time histories go."""
        self.figures = analysis.plot_modes(self.data, Path(out_dir))
        self.data.pop("_traces", None)
        return self.figures

    def markdown(self, out_dir: Path) -> list[str]:
        return markdown_section(self.data, self.figures, out_dir)

    def exit_code(self) -> int:
        return 0


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """Runs the six responses."""
    return Result(analysis.run_modes(progress=config.progress, keep_traces=config.figures))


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
    return Config(figures=args.plot is not None)


STAGE = Stage(
    name="modes",
    help="the six free-flight disturbance responses",
    description="The six free-flight disturbance responses (MODEL.md sections 6-7).",
    run=run,
    config=Config,
    config_from_args=config_from_args,
    heading="Disturbance modes (free flight)",
)
