"""``hawkmoth report``: every analysis and the controller evaluation in one report.

Runs, in order and with a stage line (and the analyses' own progress bars) on the way:

1. the hover trim (:mod:`.analyses.trim`),
2. the single-DOF passive-damping experiment (:mod:`.analyses.damping`),
3. the six free-flight disturbance responses (:mod:`.analyses.modes`),
4. the Floquet stability of the hover orbit with the cycle-averaged model
   (:mod:`.analyses.floquet`, :mod:`.analyses.linear`),
5. open loop against LQR against the PPO policy on one seeded scenario set
   (:func:`hawkmoth_gym.evaluate.compare`),

and writes into ``OUT``:

- ``REPORT.md`` — machine header, throughput (from ``OUT/bench.json`` if
  ``hawkmoth bench --json`` wrote it), one section per analysis with its tables and
  figures, the controller comparison and the run time of every stage;
- ``figures/*.png`` — the figures of each analysis (what its ``--plot DIR`` writes) and
  of the comparison;
- ``json/<analysis>.json`` — what each subcommand's ``--json`` writes (the CLI contract of
  shared/spec/CLI.md; ``evaluate_<controller>.json`` per controller), plus
  ``json/linear.json`` (the cycle-averaged model) and ``json/report.json`` (this run:
  machine, seed, stage times, files).

The PPO policy is ``--policy`` or the shipped ``training/policies/ppo_hover/model.zip``
(looked up beside the package, then in the current directory); if it is missing, or the
training stack (stable-baselines3) is not installed, the report says so and compares open
loop and LQR only. A stage that fails is reported in its section (traceback on stderr)
and the exit code is 1; the other sections are still written.

:func:`headline` gives the markdown comparison table at one gust level (README material).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from . import __version__
from .atomic import write_text

#: The shipped PPO policy, relative to the repository root.
DEFAULT_POLICY = Path("training") / "policies" / "ppo_hover" / "model.zip"
#: The stages that can be run (``sections`` of :func:`main`), in order.
SECTIONS: tuple[str, ...] = ("trim", "damping", "modes", "floquet", "controllers")
#: The level-2 headings of REPORT.md, in order.
HEADINGS: tuple[str, ...] = (
    "Throughput",
    "Hover trim",
    "Passive damping (single DOF)",
    "Disturbance modes (free flight)",
    "Floquet stability of the hover orbit",
    "Controllers: open loop vs LQR vs PPO",
    "Run time",
)
#: Random-gust episodes per gust level of the evaluation (``quick``: :data:`QUICK_EPISODES`).
EPISODES_PER_LEVEL = 20
QUICK_EPISODES = 2
#: Gust level of the headline comparison.
HEADLINE_LEVEL = "moderate"
#: Damping figures embedded in the report (all six are linked).
DAMPING_EMBEDDED: tuple[str, ...] = ("u", "w", "p")
#: Comparison figures embedded in the report (all are linked).
COMPARE_EMBEDDED: tuple[str, ...] = (
    "survival_vs_gust.png",
    "response_longitudinal_1.png",
    "response_lateral_1.png",
    "trajectories.png",
)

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
_RESPONSE_STATES = ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw")


# --------------------------------------------------------------------------------------
# number and markdown formatting


def sig(x: Any, n: int = 3) -> str:
    """``x`` to ``n`` significant figures, plain (scientific below 1e-3), thousands
    separated from 1e4; ``None`` → "—", booleans → yes/no."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0.0:
        return "0"
    r = float(f"{x:.{n - 1}e}")
    a = abs(r)
    if a < 1e-3:
        return f"{r:.{n - 1}e}"
    decimals = max(n - 1 - math.floor(math.log10(a)), 0)
    return f"{r:,.{decimals}f}" if a >= 1e4 else f"{r:.{decimals}f}"


def count(x: Any) -> str:
    """A whole number, thousands separated."""
    return "—" if x is None else f"{int(x):,}"


def pct(x: float | None) -> str:
    """A fraction as a whole percentage."""
    return "—" if x is None else f"{100.0 * float(x):.0f}%"


def cplx(re: float, im: float, n: int = 3, pair: bool = False) -> str:
    """``re ± im i`` (``pair``: a conjugate pair) or ``re + im i``; a real number alone."""
    if abs(im) < 1e-12:
        return sig(re, n)
    sign = "±" if pair else ("+" if im >= 0 else "−")
    return f"{sig(re, n)} {sign} {sig(abs(im), n)}i"


def times_cell(entry: Mapping[str, Any] | None) -> str:
    """``½ t_half`` or ``×2 t_double`` (wingbeats) of a ``{t_half, t_double}`` entry."""
    if not entry:
        return "—"
    if entry.get("t_half") is not None:
        return f"½ {sig(entry['t_half'])}"
    if entry.get("t_double") is not None:
        return f"×2 {sig(entry['t_double'])}"
    return "–"


def _cell(value: Any) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def md_table(
    header: Sequence[str], rows: Sequence[Sequence[Any]], align: str | None = None
) -> list[str]:
    """A GitHub-markdown table (``align``: one of l r c per column; default first column
    left, the others right), with a blank line before and after."""
    align = align or "l" + "r" * (len(header) - 1)
    if len(align) != len(header):
        raise ValueError("align needs one letter per column")
    marks = {"l": ":---", "r": "---:", "c": ":---:"}
    lines = ["", "| " + " | ".join(_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join(marks[a] for a in align) + "|")
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"row {row!r} has {len(row)} cells, the header {len(header)}")
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    lines.append("")
    return lines


def _forces(disturbance: Mapping[str, float]) -> str:
    parts = []
    for k, v in disturbance.items():
        unit = "W" if k.startswith("F") else "W c̄"
        parts.append(f"{k[0]}<sub>{k[1:]}</sub> = {v:+g} {unit}")
    return ", ".join(parts)


# --------------------------------------------------------------------------------------
# the machine, the repository, the policy


def machine_info() -> dict[str, Any]:
    """CPU model (``/proc/cpuinfo``), logical cores, usable cores, Python and platform."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def _repo_root() -> Path:
    """The repository the package lives in (source checkout or editable install), else
    the current directory."""
    here = Path(__file__).resolve().parent.parent
    return here if (here / ".git").exists() or (here / "training").is_dir() else Path.cwd()


def git_info(root: Path | None = None) -> dict[str, Any]:
    """``{"commit", "dirty"}`` of the repository at ``root`` (None where unknown)."""
    root = root or _repo_root()

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(
                ["git", "-C", str(root), *args],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip()

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit or None, "dirty": None if status is None else bool(status)}


def default_policy_path() -> Path:
    """The shipped policy: beside the package (a source checkout) if it is there, else
    relative to the current directory (which may not exist either)."""
    beside = Path(__file__).resolve().parent.parent / DEFAULT_POLICY
    return beside if beside.is_file() else Path.cwd() / DEFAULT_POLICY


def _shown(path: Path) -> str:
    """``path`` relative to the current directory when inside it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _find_meta(policy: Path) -> Path | None:
    for d in (policy.parent, policy.parent.parent):
        if (d / "meta.json").is_file():
            return d / "meta.json"
    return None


# --------------------------------------------------------------------------------------
# stages


class _Stages:
    """Stage lines with timing; a failing stage is recorded, not raised."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        self.times: dict[str, float] = {}
        self.errors: dict[str, str] = {}

    @contextlib.contextmanager
    def run(self, name: str) -> Iterator[None]:
        k = self.names.index(name) + 1
        label = f"[report {k}/{len(self.names)}] {name}"
        print(f"{label} …", flush=True)
        start = time.perf_counter()
        try:
            yield
        except Exception as err:
            self.errors[name] = f"{type(err).__name__}: {err}"
            traceback.print_exc()
            print(f"{label}: FAILED ({self.errors[name]})", file=sys.stderr, flush=True)
        finally:
            self.times[name] = time.perf_counter() - start
            print(f"{label}: {self.times[name]:.1f} s", flush=True)


def _write_json(path: Path, text: str) -> Path:
    return write_text(path, text.rstrip("\n") + "\n")


# --------------------------------------------------------------------------------------
# sections


def _figure(out_dir: Path, path: Path | str, alt: str, embed: bool = True) -> str:
    rel = Path(path).resolve().relative_to(out_dir.resolve()).as_posix()
    return f"![{alt}]({rel})" if embed else f"[{alt}]({rel})"


def _failed(stages: _Stages, name: str) -> list[str]:
    if name in stages.errors:
        return [f"**This stage failed**: `{stages.errors[name]}` (traceback on stderr).", ""]
    return []


def _not_run(name: str) -> list[str]:
    return [f"*Not run in this report (`{name}` not among the selected sections).*", ""]


def throughput_section(out_dir: Path) -> list[str]:
    """The table of ``OUT/bench.json`` (``hawkmoth bench --json``), or a note."""
    md = [f"## {HEADINGS[0]}", ""]
    path = out_dir / "bench.json"
    if not path.is_file():
        return [
            *md,
            f"No `{path.name}` in the output directory: run `hawkmoth bench --json "
            f"{_shown(path)}` before `hawkmoth report` (as `make demo` does) to include the "
            "throughput of this machine.",
            "",
        ]
    try:
        b = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        return [*md, f"`{path.name}` could not be read: {err}.", ""]
    rows = [
        [
            "RK4 step, one thread (Rust)",
            f"{sig(b.get('rk4_steps_per_s_single'))} steps/s",
            f"{sig(b.get('rk4_step_us'))} µs per step",
        ],
        ["single env through Python", f"{sig(b.get('env_steps_per_s_single'))} steps/s", ""],
    ]
    for n, rate in (b.get("vec_env_steps_per_s") or {}).items():
        rows.append(
            [
                f"native vector env, N = {n}",
                f"{sig(rate)} env-steps/s",
                f"{b.get('threads')} threads",
            ]
        )
    for n, rate in (b.get("sync_vector_env_steps_per_s") or {}).items():
        note = ""
        if b.get("native_over_sync") is not None:
            note = f"native / sync = {sig(b['native_over_sync'])}×"
        rows.append([f"gymnasium SyncVectorEnv, N = {n}", f"{sig(rate)} env-steps/s", note])
    machine = b.get("machine", {})
    md.append(
        f"`hawkmoth bench` ({b.get('date', 'date unknown')}, {machine.get('cpu', 'CPU unknown')}"
        f", gusts `{b.get('gust', 'none')}`); one env step = "
        f"{b.get('rk4_steps_per_env_step', '?')} RK4 steps (a half-stroke). "
        "BENCHMARKS.md says what each figure means."
    )
    md += md_table(["what", "rate", "note"], rows, "lrl")
    return md


def trim_section(r: Mapping[str, Any] | None, figs: list[Path], out_dir: Path) -> list[str]:
    md: list[str] = []
    if r is None:
        return md
    from .analyses.trim import STUDY_TRIM

    md.append(
        f"`hawkmoth trim`: {r['kinematics']} kinematics, {r['steps_per_wingbeat']} RK4 steps "
        f"per wingbeat, trim variables {', '.join(f'`{v}`' for v in r['variables'])}"
        f"{' with the pitch free' if r.get('free_pitch') else ''}. Converged: "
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
        md += [_figure(out_dir, f, "hover orbit over one wingbeat"), ""]
    first = out_dir / "figures" / "first_flight.png"
    if first.is_file():
        md += [
            "For contrast, the *untrimmed* measured kinematics, open loop "
            "(`examples/first_flight.py`): "
            + _figure(out_dir, first, "first flight, untrimmed", embed=False)
            + ".",
            "",
        ]
    return md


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


def damping_section(d: Mapping[str, Any] | None, figs: list[Path], out_dir: Path) -> list[str]:
    md: list[str] = []
    if d is None:
        return md
    from .analyses.damping import ROTATION_INITIAL_U_OVER_CBAR, TRANSLATION_INITIAL_U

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
            + ", ".join(_figure(out_dir, f, dof, embed=False) for dof, f in by_dof.items())
            + "."
        )
        md.append("")
        for dof in DAMPING_EMBEDDED:
            if dof in by_dof:
                md += [_figure(out_dir, by_dof[dof], f"damping of {dof}"), ""]
    return md


def modes_section(m: Mapping[str, Any] | None, figs: list[Path], out_dir: Path) -> list[str]:
    md: list[str] = []
    if m is None:
        return md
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
                _forces(x["disturbance"]),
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
        md += [f"### {name}", "", f"Pulse {_forces(x['disturbance'])} over the first wingbeat."]
        rows = []
        states = list(dict.fromkeys([*x["short_window"], *x["main_frequencies_hz"]]))
        order = ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw", "X", "Y", "Z")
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
            md += [_figure(out_dir, by_name[name], f"{name} response"), ""]
    return md


def floquet_section(f: Mapping[str, Any] | None, figs: list[Path], out_dir: Path) -> list[str]:
    md: list[str] = []
    if f is None:
        return md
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
    for p in figs:
        md += [_figure(out_dir, p, Path(p).stem.replace("_", " ")), ""]
    return md


def _summary(ev: Any) -> dict[str, Any]:
    return ev.summary() if hasattr(ev, "summary") else dict(ev["summary"])


def _display(name: str) -> str:
    from .evaluate import display_name

    return display_name(name)


def headline(evaluations: Mapping[str, Any], level: str = HEADLINE_LEVEL) -> str:
    """The markdown comparison table of the controllers at one gust level (default
    ``moderate``): survival and mean survived wingbeats, RMS distance from the target and
    mean largest tilt over the level's seeded episodes, then the six study disturbance sets
    survived and the survival over every scenario.

    ``evaluations``: ``{name: Evaluation}`` (``compare(...)["evaluations"]``) or ``{name:
    JSON result}`` (``hawkmoth evaluate --json``)."""
    rows = []
    episodes = None
    for name, ev in evaluations.items():
        s = _summary(ev)
        g = s.get("per_gust_level", {}).get(level)
        d = s.get("disturbance_sets", {})
        episodes = episodes or (g or {}).get("episodes")
        n_dist = int(d.get("episodes", 0))
        survived = round(d.get("survival_rate", 0.0) * n_dist)
        rows.append(
            [
                f"**{_display(name)}**",
                pct(g and g["survival_rate"]),
                sig(g and g["mean_survived_wingbeats"]),
                sig(g and g["mean_rms_position_R"]),
                sig(g and g.get("mean_max_tilt_deg")),
                f"{survived}/{n_dist}" if n_dist else "—",
                pct(s.get("survival_rate")),
            ]
        )
    n = f", {episodes} episodes" if episodes else ""
    header = [
        "controller",
        f"survival, {level} gusts{n}",
        "mean survived (wingbeats)",
        "RMS distance from target (R)",
        "mean max tilt (°)",
        "study disturbances survived",
        "all scenarios survived",
    ]
    return "\n".join(md_table(header, rows)).strip("\n")


def controllers_section(
    comparison: Mapping[str, Any] | None,
    notes: list[str],
    modes_result: Mapping[str, Any] | None,
    meta: Mapping[str, Any] | None,
    meta_path: Path | None,
    out_dir: Path,
) -> list[str]:
    md: list[str] = []
    md += [*notes, ""] if notes else []
    if comparison is None:
        return md
    evals = comparison["evaluations"]
    names = list(evals)
    first = next(iter(evals.values()))
    settings = first.settings
    md.append(
        f"`hawkmoth_gym.evaluate.compare`: every controller on the same seeded scenarios "
        f"(seed {settings['seed']}): the six study disturbance sets from the hover orbit in "
        f"calm air, and {settings['episodes_per_level']} random-gust episodes per gust level; "
        f"{settings['max_wingbeats']:g} wingbeats at most, control every "
        f"{settings['control_period_wingbeats']:g} wingbeat. An episode ends early when "
        "the body tilts or drifts past the env's termination limits."
    )
    md += ["", f"### Headline: `{HEADLINE_LEVEL}` gusts", "", headline(evals), ""]

    md += ["### Per gust level"]
    summaries = {n: evals[n].summary() for n in names}
    from .evaluate import GUST_LEVELS

    rows = []
    for level in GUST_LEVELS:
        if not any(level in summaries[n]["per_gust_level"] for n in names):
            continue
        row = [level]
        for n in names:
            g = summaries[n]["per_gust_level"].get(level)
            row += [
                pct(g and g["survival_rate"]),
                sig(g and g["mean_survived_wingbeats"]),
                sig(g and g["mean_rms_position_R"]),
            ]
        rows.append(row)
    header = ["gust level"]
    for n in names:
        d = _display(n)
        header += [f"{d}: survival", f"{d}: survived (wingbeats)", f"{d}: RMS position (R)"]
    md += md_table(header, rows)

    md += ["### The six disturbance sets"]
    rows = []
    dist = [r.scenario.name for r in first.results if r.scenario.kind == "disturbance"]
    for dname in dist:
        for n in names:
            try:
                r = evals[n].by_name(dname)
            except KeyError:
                continue
            rows.append(
                [
                    dname,
                    _display(n),
                    sig(r.survived),
                    sig(r.survived_wingbeats),
                    sig(r.rms_position_R),
                    sig(r.max_tilt_deg),
                    r.ended_by or "—",
                ]
            )
    md += md_table(
        [
            "set",
            "controller",
            "survived",
            "survived (wingbeats)",
            "RMS position (R)",
            "max tilt (°)",
            "ended by",
        ],
        rows,
        "llcrrrl",
    )
    from .analyses.trim import ANALYSIS_STEPS_PER_WINGBEAT
    from .evaluate import SHORT_WINDOW_WINGBEATS

    md.append(
        "Half (½) and doubling (×2) times, in wingbeats, of the states each pulse moves, "
        f"over the {SHORT_WINDOW_WINGBEATS:g} wingbeats after the pulse: the response minus "
        "the undisturbed run of the same controller. *Open loop (modes)* is the free-flight "
        f"analysis above ({ANALYSIS_STEPS_PER_WINGBEAT} steps per wingbeat); the other "
        "columns come from the evaluation in the env "
        "(closed loop, or the open loop in the env for comparison). — : the state does not "
        "move noticeably."
    )
    rows = []
    for dname in dist:
        modes_sw = {}
        if modes_result is not None and dname in modes_result["modes"]:
            modes_sw = modes_result["modes"][dname]["short_window"]
        sw = {}
        for n in names:
            try:
                sw[n] = evals[n].by_name(dname).short_window or {}
            except KeyError:
                sw[n] = {}
        moved = {s for s in modes_sw if s in _RESPONSE_STATES}
        for n in names:
            moved |= set(sw[n])
        for s in (s for s in _RESPONSE_STATES if s in moved):
            row = [dname, s]
            if modes_result is not None:
                row.append(times_cell(modes_sw.get(s)))
            row += [times_cell(sw[n].get(s)) for n in names]
            rows.append(row)
    header = ["set", "state"]
    if modes_result is not None:
        header.append("open loop (modes)")
    header += [_display(n) for n in names]
    md += md_table(header, rows, "ll" + "r" * (len(header) - 2))

    figs = [Path(p) for p in comparison.get("figures", [])]
    if figs:
        md += ["### Figures", ""]
        md.append(
            "All: "
            + ", ".join(_figure(out_dir, p, p.stem.replace("_", " "), embed=False) for p in figs)
            + "."
        )
        md.append("")
        for p in figs:
            if p.name in COMPARE_EMBEDDED:
                md += [_figure(out_dir, p, p.stem.replace("_", " ")), ""]
    if meta is not None:
        md += training_record(meta, meta_path)
    return md


def training_record(meta: Mapping[str, Any], meta_path: Path | None) -> list[str]:
    """The shipped policy's training record (``meta.json`` of ``hawkmoth train``)."""
    md = ["### Training record of the PPO policy", ""]
    where = f" (`{_shown(meta_path)}`)" if meta_path else ""
    cmd = meta.get("command")
    cmd_txt = " ".join(str(c) for c in cmd) if isinstance(cmd, list) else str(cmd or "—")
    t = meta.get("timing") or {}
    share = t.get("share") or {}
    cfg = meta.get("config") or {}
    versions = meta.get("versions") or {}
    git = meta.get("git") or {}
    md += [
        f"From the policy's `meta.json`{where}:",
        "",
        f"- command: `{cmd_txt}`",
        f"- seed {meta.get('seed', cfg.get('seed', '—'))}, "
        f"{count(meta.get('env_steps_this_run'))} env steps this run "
        f"(total {count(meta.get('total_env_steps'))}"
        + (f", resumed from {meta['resumed_from']}" if meta.get("resumed_from") else "")
        + f"), started {meta.get('started_utc', '—')}, finished {meta.get('finished_utc', '—')}",
        f"- wall-clock {sig(t.get('wall_clock_s'))} s: {sig(t.get('env_steps_per_s_overall'))} "
        f"env steps/s overall, {sig(t.get('env_steps_per_s_in_env'))} inside the env",
    ]
    if git.get("commit"):
        md.append(f"- commit `{git['commit']}`{' (dirty)' if git.get('dirty') else ''}")
    if versions:
        md.append("- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    best = meta.get("best")
    if best:
        md.append(
            f"- best model at step {count(best.get('step'))}: {best.get('metric')} "
            f"{sig(best.get('score'))}"
        )
    fe = meta.get("final_evaluation") or {}
    if fe:
        md.append(
            f"- training's own final evaluation: survival {pct(fe.get('survival_rate'))} over "
            f"{fe.get('episodes', '—')} episodes, mean RMS position "
            f"{sig(fe.get('mean_rms_position_R'))} R"
        )
    rows = []
    parts = (
        ("env stepping (Rust)", "env_step_s", "env_step"),
        (
            "policy inference and rollout overhead",
            "policy_and_rollout_overhead_s",
            "policy_and_rollout_overhead",
        ),
        ("gradient updates (learning)", "gradient_update_s", "gradient_update"),
        ("periodic evaluation", "evaluation_s", "evaluation"),
        ("setup", "setup_s", None),
        ("final evaluation and save", "final_evaluation_and_save_s", None),
        ("checkpoints", "checkpoint_s", None),
        ("other", "other_s", None),
    )
    wall = t.get("wall_clock_s")
    for label, key, share_key in parts:
        if t.get(key) is None:
            continue
        frac = share.get(share_key) if share_key else None
        if frac is None and wall:
            frac = t[key] / wall
        rows.append([label, sig(t[key]), pct(frac)])
    if rows:
        md += ["", "Where the training time went (env against learning):"]
        md += md_table(["part", "time (s)", "share"], rows)
    else:
        md.append("")
    return md


# --------------------------------------------------------------------------------------
# the report


def _header(
    machine: Mapping[str, Any], git: Mapping[str, Any], seed: int, quick: bool
) -> list[str]:
    commit = git.get("commit")
    commit_txt = "unknown (not a git checkout)" if not commit else f"`{commit[:12]}`"
    if commit and git.get("dirty"):
        commit_txt += " (with uncommitted changes)"
    cores = f"{machine['cores']} logical cores"
    if machine.get("usable_cores") not in (None, machine["cores"]):
        cores += f" ({machine['usable_cores']} usable)"
    return [
        "# hawkmoth-gym report",
        "",
        "Written by `hawkmoth report` (part of `make demo`). Units of MODEL.md table N: "
        "velocities in U, angular velocities in U/c̄, positions in R (wing length), times in "
        "wingbeats, frequencies in Hz. Each section's JSON is under `json/`, its figures "
        "under `figures/`.",
        "",
        f"- date: {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- machine: {machine['cpu']}, {cores}; Python {machine['python']}, {machine['platform']}",
        f"- hawkmoth-gym {__version__}, commit {commit_txt}",
        f"- seed of the evaluation scenarios: {seed}"
        + (" (quick run: reduced evaluation)" if quick else ""),
        "",
    ]


def _stage_list(sections: Collection[str]) -> list[str]:
    return [s for s in SECTIONS if s in sections]


def main(
    out_dir: Path | str = Path("results"),
    policy: Path | str | None = None,
    seed: int = 0,
    *,
    quick: bool = False,
    episodes_per_level: int | None = None,
    sections: Collection[str] | None = None,
    progress: bool = True,
) -> int:
    """``hawkmoth report``: runs the analyses and the evaluation, writes
    ``OUT/REPORT.md``, ``OUT/figures/`` and ``OUT/json/`` (see the module docstring).

    Args:
        out_dir: the output directory (created).
        policy: the PPO policy ``model.zip`` (default: :func:`default_policy_path`).
        seed: seed of the evaluation scenario set.
        quick: a reduced run for tests: :data:`QUICK_EPISODES` gust episodes per level.
        episodes_per_level: gust episodes per level (overrides ``quick``).
        sections: a subset of :data:`SECTIONS` to run (default all; the others are
            marked as not run).
        progress: the analyses' progress bars (stage lines are always printed).

    Returns:
        0, or 1 if a stage failed (the report is written either way).
    """
    started = time.perf_counter()
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    json_dir = out_dir / "json"
    fig_dir.mkdir(parents=True, exist_ok=True)
    json_dir.mkdir(parents=True, exist_ok=True)
    chosen = set(SECTIONS if sections is None else sections)
    unknown = chosen - set(SECTIONS)
    if unknown:
        raise ValueError(f"unknown section(s) {sorted(unknown)}; expected among {SECTIONS}")
    if episodes_per_level is None:
        episodes_per_level = QUICK_EPISODES if quick else EPISODES_PER_LEVEL
    stages = _Stages([*_stage_list(chosen), "report"])
    machine, git = machine_info(), git_info()
    files: dict[str, str] = {}

    def wrote_json(key: str, path: Path) -> None:
        files[key] = path.relative_to(out_dir).as_posix()

    # examples/first_flight.py (make demo) writes OUT/first_flight.png: keep it with the rest
    first_flight = out_dir / "first_flight.png"
    if "trim" in chosen and first_flight.is_file():
        shutil.copyfile(first_flight, fig_dir / "first_flight.png")

    trim_r = damping_r = modes_r = floquet_r = None
    linear_model = None  # built by the Floquet stage, reused by the LQR design
    trim_figs: list[Path] = []
    damping_figs: list[Path] = []
    modes_figs: list[Path] = []
    floquet_figs: list[Path] = []

    if "trim" in chosen:
        with stages.run("trim"):
            from .analyses import trim as trim_mod

            trim_r = trim_mod.run_trim()
            trim_figs = trim_mod.plot_trim(trim_r, fig_dir)
            text = json.dumps(trim_mod.public(trim_r), indent=2)
            wrote_json("trim", _write_json(json_dir / "trim.json", text))

    if "damping" in chosen:
        with stages.run("damping"):
            from .analyses import damping as damping_mod

            damping_r = damping_mod.run_damping(progress=progress, keep_traces=True)
            damping_figs = damping_mod.plot_damping(damping_r, fig_dir)
            wrote_json(
                "damping", _write_json(json_dir / "damping.json", damping_mod.to_json(damping_r))
            )

    if "modes" in chosen:
        with stages.run("modes"):
            from .analyses import modes as modes_mod

            modes_r = modes_mod.run_modes(progress=progress, keep_traces=True)
            modes_figs = modes_mod.plot_modes(modes_r, fig_dir)
            modes_r.pop("_traces", None)
            wrote_json("modes", _write_json(json_dir / "modes.json", modes_mod.to_json(modes_r)))

    if "floquet" in chosen:
        with stages.run("floquet"):
            from .analyses import floquet as floquet_mod
            from .analyses import linear as linear_mod

            model = linear_model = linear_mod.cycle_averaged_model()
            text = json.dumps(model.to_dict(), indent=2, ensure_ascii=False, allow_nan=False)
            wrote_json("linear", _write_json(json_dir / "linear.json", text))
            # the responses of the modes stage are reused, not integrated a second time
            floquet_r = floquet_mod.run_floquet(
                progress=progress, linear_model=model, modes_result=modes_r
            )
            floquet_figs = floquet_mod.plot_floquet(floquet_r, fig_dir)
            wrote_json(
                "floquet", _write_json(json_dir / "floquet.json", floquet_mod.to_json(floquet_r))
            )

    comparison = None
    notes: list[str] = []
    meta = meta_path = None
    policy_used: str | None = None
    if "controllers" in chosen:
        with stages.run("controllers"):
            from .controllers import LQRController, OpenLoopController, PPOController
            from .evaluate import compare

            controllers: dict[str, Any] = {"open-loop": OpenLoopController()}
            notes.append(
                "- **open-loop**: zero actions, the trimmed hover kinematics without feedback."
            )
            try:
                lqr = LQRController.from_env_config(linear_model=linear_model)
            except Exception as err:
                notes.append(f"- LQR left out: its design failed (`{type(err).__name__}: {err}`).")
            else:
                controllers["lqr"] = lqr
                info = lqr.design_info
                notes.append(
                    "- **lqr**: discrete LQR on the cycle-averaged linear model "
                    f"(`LQRController.from_env_config()`), zero-order hold over "
                    f"{info.get('dt_wingbeats', 0.5):g} wingbeat, Bryson's-rule weights; "
                    f"closed-loop spectral radius of the design model "
                    f"{sig(info.get('spectral_radius'), 4)}."
                )
            path = Path(policy) if policy is not None else default_policy_path()
            if not path.is_file():
                what = "the given policy" if policy is not None else "the shipped policy"
                notes.append(
                    f"- **ppo**: left out — {what} `{_shown(path)}` does not exist "
                    "(`make train` then `make ship-policy` create it)."
                )
            else:
                try:
                    ppo = PPOController.load(path)
                except ImportError as err:
                    notes.append(
                        f"- **ppo**: left out — the policy `{_shown(path)}` needs the training "
                        f"stack (stable-baselines3, torch: `make TRAIN=1 venv`): {err}."
                    )
                except Exception as err:
                    notes.append(
                        f"- **ppo**: left out — `{_shown(path)}` could not be loaded "
                        f"(`{type(err).__name__}: {err}`)."
                    )
                else:
                    if "torch" in sys.modules:  # a small MLP: one thread is fastest
                        sys.modules["torch"].set_num_threads(1)
                    controllers["ppo"] = ppo
                    policy_used = str(path)
                    notes.append(
                        f"- **ppo**: the stable-baselines3 policy `{_shown(path)}` with its "
                        "saved observation normalisation, deterministic actions."
                    )
                    meta_path = _find_meta(path)
                    if meta_path is not None:
                        try:
                            meta = json.loads(meta_path.read_text())
                        except (OSError, ValueError) as err:
                            notes.append(f"- its `meta.json` could not be read: {err}.")
                            meta, meta_path = None, None
                    else:
                        notes.append("- no `meta.json` beside the policy: no training record.")
            comparison = compare(
                controllers,
                episodes_per_level=episodes_per_level,
                seed=seed,
                plot_dir=fig_dir,
                progress=progress,
            )
            for name, ev in comparison["evaluations"].items():
                result = ev.to_json()
                if name == "ppo" and policy_used:
                    result["policy"] = policy_used
                text = json.dumps(result, indent=2)
                wrote_json(
                    f"evaluate_{name}", _write_json(json_dir / f"evaluate_{name}.json", text)
                )

    with stages.run("report"):
        md = _header(machine, git, seed, quick)
        md += throughput_section(out_dir)

        def section(k: int, name: str, render: Callable[[], list[str]]) -> None:
            md.extend([f"## {HEADINGS[k]}", ""])
            if name not in chosen:
                md.extend(_not_run(name))
                return
            md.extend(_failed(stages, name))
            try:
                md.extend(render())
            except Exception as err:  # the data came in an unexpected shape: say so
                traceback.print_exc()
                stages.errors[f"{name} (writing)"] = f"{type(err).__name__}: {err}"
                md.extend(
                    [f"**This section could not be written**: `{type(err).__name__}: {err}`.", ""]
                )

        section(1, "trim", lambda: trim_section(trim_r, trim_figs, out_dir))
        section(2, "damping", lambda: damping_section(damping_r, damping_figs, out_dir))
        section(3, "modes", lambda: modes_section(modes_r, modes_figs, out_dir))
        section(4, "floquet", lambda: floquet_section(floquet_r, floquet_figs, out_dir))
        section(
            5,
            "controllers",
            lambda: controllers_section(comparison, notes, modes_r, meta, meta_path, out_dir),
        )
        total = time.perf_counter() - started
        md += [f"## {HEADINGS[6]}", ""]
        rows = [[name, sig(t)] for name, t in stages.times.items()]
        rows.append(["**total**", f"**{sig(total)}**"])
        md += md_table(["stage", "time (s)"], rows)
        md.append(
            "(The report stage is only the tables; figures and JSON count in their "
            "analysis's stage.)"
        )
        md.append("")
        write_text(out_dir / "REPORT.md", "\n".join(_squeeze(md)))

    report_json = {
        "version": __version__,
        "seed": seed,
        "quick": quick,
        "episodes_per_level": episodes_per_level,
        "sections": _stage_list(chosen),
        "machine": machine,
        "git": git,
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "policy": policy_used,
        "stage_times_s": dict(stages.times),
        "total_s": time.perf_counter() - started,
        "errors": dict(stages.errors),
        "files": files,
    }
    _write_json(json_dir / "report.json", json.dumps(report_json, indent=2))
    print(f"wrote {out_dir / 'REPORT.md'} ({report_json['total_s']:.1f} s)", flush=True)
    return 1 if stages.errors else 0


def _squeeze(lines: list[str]) -> list[str]:
    """No runs of blank lines; one trailing newline."""
    out: list[str] = []
    for line in lines:
        if line == "" and (not out or out[-1] == ""):
            continue
        out.append(line)
    if out and out[-1] != "":
        out.append("")
    return out


__all__ = [
    "DEFAULT_POLICY",
    "HEADINGS",
    "SECTIONS",
    "default_policy_path",
    "git_info",
    "headline",
    "machine_info",
    "main",
    "md_table",
    "sig",
]
