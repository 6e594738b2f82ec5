"""The ``study`` report section: the default model and the ``study`` preset side by side
for trim, damping, modes and Floquet (docs/analyses.md §6).

It runs the four analyses again with ``--preset study`` (trimmed the study's way: a0 of φ
and α only, at 29.46 Hz) and compares them with the default model's results of the same
report (``inputs``; a section run alone computes those too). Its JSON documents are each
analysis's own with a ``_study`` suffix. A report section only, not a subcommand: every
analysis takes ``--preset study`` itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..analyses.conventions import STUDY_TARGETS
from ..analyses.modes import MODE_NAMES
from ..analyses.trim import STUDY_TRIM, STUDY_VARIABLES
from ..markdown import md_table, sig, times_cell
from ..model import ModelSpec
from . import damping, floquet, modes, trim
from .base import Result as StageResult
from .base import Stage

#: The preset compared with the default model.
PRESET = "study"
#: The analyses compared, in order.
ANALYSES = ("trim", "damping", "modes", "floquet")
#: The study's stated results (``hawkmoth calibrate --targets study``), by target name.
_TARGETS = {name: target for name, target, _, _ in STUDY_TARGETS}


@dataclass(frozen=True)
class Config:
    """What the section runs."""

    #: Progress bars of the analyses.
    progress: bool = True


@dataclass
class Result:
    """Both models' results of each analysis (``default``, ``study``: name → result)."""

    default: dict[str, StageResult]
    study: dict[str, StageResult]
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        out = {}
        for name in ANALYSES:
            for stem, text in self.study[name].documents().items():
                out[f"{stem}_study"] = text
        return out

    def table(self) -> str:
        return "\n".join(markdown_section(self._data()))

    def plot(self, out_dir: Path) -> list[Path]:
        return []

    def markdown(self, out_dir: Path) -> list[str]:
        return markdown_section(self._data())

    def exit_code(self) -> int:
        return 0

    def _data(self) -> dict[str, dict[str, Any]]:
        return {
            which: {name: getattr(res[name], "data", None) for name in ANALYSES}
            for which, res in (("default", self.default), ("study", self.study))
        }


def _configs(model: ModelSpec, progress: bool) -> dict[str, Any]:
    return {
        "trim": (
            trim.Config(model=model, variables=STUDY_VARIABLES)
            if model.preset == PRESET
            else trim.Config(model=model)
        ),
        "damping": damping.Config(model=model, figures=False, progress=progress),
        "modes": modes.Config(model=model, figures=False, progress=progress),
        "floquet": floquet.Config(model=model, progress=progress, with_modes=False),
    }


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """The four analyses with the ``study`` preset, beside the default model's (from
    ``inputs`` when the report ran them)."""
    inputs = dict(inputs or {})
    stages = {"trim": trim.STAGE, "damping": damping.STAGE, "modes": modes.STAGE,
              "floquet": floquet.STAGE}  # fmt: skip
    default, study = {}, {}
    for name in ANALYSES:
        default[name] = inputs.get(name) or stages[name].run(
            _configs(ModelSpec(), config.progress)[name], {}
        )
        study[name] = stages[name].run(_configs(ModelSpec(PRESET), config.progress)[name], {})
    return Result(default, study)


def _trim_rows(d: Mapping[str, Any], s: Mapping[str, Any]) -> list[list[str]]:
    def val(r: Mapping[str, Any], k: str) -> str:
        v = r["trim"].get(k)
        return sig(v, 4) if v is not None else f"{sig(r['untrimmed'].get(k), 4)} (fixed)"

    rows = [
        ["trim variables", ", ".join(d["variables"]), ", ".join(s["variables"]), "a0 φ, a0 α"],
        ["converged (residual)", f"{sig(d['converged'])} ({sig(d['residual'], 2)})",
         f"{sig(s['converged'])} ({sig(s['residual'], 2)})", "yes"],
        ["a0 of φ (rad)", val(d, "phi_a0"), val(s, "phi_a0"), sig(STUDY_TRIM["phi_a0"], 4)],
        ["a0 of α (rad)", val(d, "alpha_a0"), val(s, "alpha_a0"), sig(STUDY_TRIM["alpha_a0"], 4)],
        ["f (Hz)", sig(d["frequency_hz"], 4), sig(s["frequency_hz"], 4), "29.46"],
        ["lift / weight at rest, untrimmed", sig(d["lift_to_weight"]), sig(s["lift_to_weight"]),
         "≈ 1"],
    ]  # fmt: skip
    for k, unit in (("u", "U"), ("w", "U"), ("q", "U/c̄"), ("pitch_deg", "°")):
        label = "pitch" if k == "pitch_deg" else k
        rows.append(
            [f"orbit peak-to-peak {label} ({unit})", sig(d["peak_to_peak"][k]),
             sig(s["peak_to_peak"][k]), f"{sig(_TARGETS[f'orbit.{k}'], 4)} (Fig. 6)"]
        )  # fmt: skip
    return rows


def _floquet_rows(d: Mapping[str, Any], s: Mapping[str, Any]) -> list[list[str]]:
    def cell(m: Mapping[str, Any] | None) -> str:
        if m is None:
            return "—"
        kind = "osc." if m["oscillatory"] else "real"
        return (
            f"{sig(m['multiplier_abs'], 4)} ({kind}, {sig(m['frequency_hz'])} Hz, {times_cell(m)})"
        )

    rows = []
    for cls in ("longitudinal", "lateral"):
        dm = [m for m in d["modes"] if m["symmetry_class"] == cls]
        sm = [m for m in s["modes"] if m["symmetry_class"] == cls]
        for k in range(max(len(dm), len(sm))):
            rows.append(
                [f"{cls} {k + 1}", cell(dm[k] if k < len(dm) else None),
                 cell(sm[k] if k < len(sm) else None)]
            )  # fmt: skip
    return rows


def _mode_cell(entry: Mapping[str, Any]) -> str:
    lin = entry.get("linear_range") or {}
    div = entry.get("diverged_at_wingbeat")
    lin_txt = (
        f"{times_cell(lin)}, {sig(lin.get('frequency_hz'))} Hz" if lin.get("t_double") or
        lin.get("t_half") else "—"
    )  # fmt: skip
    return f"{lin_txt}; leaves linear range at {sig(div)}" if div is not None else lin_txt


def markdown_section(data: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The section: one table per analysis, default against ``study``."""
    d, s = data["default"], data["study"]
    md = [
        "The default model (the project's conventions, docs/conventions.md) against the "
        "`study` preset (hawkmoth_gym/data/presets/study.toml: the unstated choices fitted "
        "to the study's stated results by `hawkmoth calibrate --targets study`, its header "
        "says how, the targets are the last column; the trim-only fit is the preset "
        "`study_trim_only`). The `study` preset is "
        "trimmed the study's way, with a0 of φ and α only at 29.46 Hz; each analysis's "
        "JSON for it is `json/<analysis>_study.json`. docs/analyses.md §6 discusses the "
        "differences.",
        "",
        "**Trim**",
    ]
    md += md_table(["", "default", "study preset", "study (its model)"],
                   _trim_rows(d["trim"], s["trim"]), "lrrr")  # fmt: skip
    md.append("**Single-DOF damping**, t_half (wingbeats; sinusoidal kinematics)")
    rows = [
        [k, sig(d["damping"]["t_half"].get(k)), sig(s["damping"]["t_half"].get(k)),
         sig(_TARGETS.get(f"damping.{k}"))]
        for k in d["damping"]["t_half"]
    ]  # fmt: skip
    md += md_table(["DOF", "default", "study preset", "study (Table 6)"], rows)
    md.append(
        "**Disturbance responses**, linear range (pulse × 1e-4): dominant growth and "
        "frequency; the study-size pulse's wingbeat of leaving the linear range"
    )
    rows = [
        [name, _mode_cell(d["modes"]["modes"][name]), _mode_cell(s["modes"]["modes"][name])]
        for name in MODE_NAMES
        if name in d["modes"]["modes"] and name in s["modes"]["modes"]
    ]
    md += md_table(["set", "default", "study preset"], rows, "lll")
    md.append("**Floquet multipliers** of the hover orbit: |μ| (kind, frequency, ½ t_half or ×2 "
              "t_double in wingbeats)")  # fmt: skip
    md += md_table(["mode", "default", "study preset"], _floquet_rows(d["floquet"],
                   s["floquet"]), "lll")  # fmt: skip
    ds, ss = d["floquet"]["spectral_radius"], s["floquet"]["spectral_radius"]
    md.append(f"Spectral radius: default {sig(ds, 4)}, study preset {sig(ss, 4)}.")
    md.append("")
    return md


STAGE = Stage(
    name="study",
    help="the default model and the study preset side by side",
    description="Trim, damping, modes and Floquet of the default model and the study preset.",
    run=run,
    config=Config,
    heading="The study preset side by side",
    command=False,
    needs=ANALYSES,
)

__all__ = ["ANALYSES", "PRESET", "STAGE", "Config", "Result", "markdown_section", "run"]
