"""The ``damping`` stage: the single-DOF passive-damping experiment
(:mod:`hawkmoth_gym.analyses.damping`)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..analyses import damping as analysis
from ..analyses.damping import (
    DEFAULT_STEPS_PER_WINGBEAT,
    DEFAULT_WINGBEATS,
    ROTATION_INITIAL_U_OVER_CBAR,
    TRANSLATION_INITIAL_U,
)
from ..markdown import figure, md_table, sig
from .base import Stage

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


@dataclass
class Result:
    """A damping result (:func:`hawkmoth_gym.analyses.damping.run_damping`'s dict)."""

    data: dict[str, Any]
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        return {"damping": analysis.to_json(self.data)}

    def table(self) -> str:
        return analysis.format_table(self.data)

    def plot(self, out_dir: Path) -> list[Path]:
        self.figures = analysis.plot_damping(self.data, Path(out_dir))
        return self.figures

    def markdown(self, out_dir: Path) -> list[str]:
        return markdown_section(self.data, self.figures, out_dir)

    def exit_code(self) -> int:
        return 0


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """Runs the experiment of ``config``."""
    return Result(
        analysis.run_damping(
            steps_per_wingbeat=config.steps_per_wingbeat,
            wingbeats=config.wingbeats,
            progress=config.progress,
            keep_traces=config.figures,
        )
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
    for key, th in d["t_half"].items():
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
                "—" if th_s is None else sig(1e3 * th_s),
                str(len(runs)),
                freqs,
            ]
        )
    md += md_table(
        ["DOF", "mean t_half (wingbeats)", "t_half (ms)", "runs", "main frequency (× f)"], rows
    )
    if d.get("not_halved"):
        md.append(
            "Did not halve within the window: "
            + ", ".join(f"{x['dof']} {x['initial']:+.2f}" for x in d["not_halved"])
            + "."
        )
        md.append("")
    run_rows = []
    for x in d["runs"]:
        label = x["dof"]
        if x["dof"] == "w":
            label += " ↑" if x.get("vertical") == "ascending" else " ↓"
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


def config_from_args(args: argparse.Namespace) -> Config:
    return Config(figures=args.plot is not None)


STAGE = Stage(
    name="damping",
    help="single-DOF passive-damping experiment",
    description="The single-DOF passive-damping experiment (MODEL.md section 7).",
    run=run,
    config=Config,
    config_from_args=config_from_args,
    heading="Passive damping (single DOF)",
)
