"""What both training engines share (:mod:`hawkmoth_gym.training_sb3`, the default, and
:mod:`hawkmoth_gym.scale.rllib`): the run's start, the fixed evaluation and its scores, the
competence criterion, the learning curve, the scalar report of an evaluation and the
command-line helpers.

**The evaluation** (:func:`run_evaluation`) flies the policy being trained (its mean action,
observations normalised with the training statistics without updating them) on the config's
fixed, seeded scenario set (:func:`eval_scenarios`): the six study pulses in calm air and
``eval.episodes`` random-gust episodes per level of ``eval.gust``; a config with
``eval.seed = 0``, 20 episodes and all four levels in order evaluates on the report's 86
scenarios (those of ``hawkmoth evaluate``, :func:`hawkmoth_gym.evaluate.scenario_set`).

**Competence** (``[competence]`` of the config, :func:`competence`): an evaluation is
competent when every ``min_survival`` level survives at least its share, every
``max_rms_R`` level's mean RMS position error (R) is at most its bound and, with
``disturbances``, every study pulse was survived. The default -- 100 % survival at severe
gusts, moderate RMS ≤ 0.1 R, all six pulses -- is the bar of a useful hover controller.
With ``stop`` the run ends at the first competent evaluation; its wall-clock time since the
start of the run is ``time_to_competence_s`` in the record (``None`` when never met).

**The learning curve** (:func:`curve_point`, :func:`write_learning_curve`): one point per
evaluation -- wall-clock and process CPU seconds since the start, env steps, survival and
RMS per gust level, pulses survived, competent or not -- as ``learning_curve.json`` and
``learning_curve.png`` beside the model.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from . import provenance
from ._core import HawkmothError
from .atomic import save_figure
from .atomic import write_json as _atomic_write_json
from .evaluate import GUST_LEVELS, STUDY_DISTURBANCES, Scenario, run_scenarios
from .training_config import task_config

#: File names of the learning curve, beside the model.
CURVE_JSON = "learning_curve.json"
CURVE_PNG = "learning_curve.png"

# --------------------------------------------------------------------------------------
# run metadata and files


def provenance_record(config_path: str | Path | None) -> dict[str, Any]:
    """Machine, versions and the git commit of the config's repository (else of the
    package's checkout; :mod:`hawkmoth_gym.provenance`)."""
    record = provenance.record()
    if config_path is not None:
        info = provenance.git(Path(config_path).resolve().parent)
        if info["commit"]:
            record["git"] = info
    return record


def write_json(path: Path, data: Any) -> None:
    """``data`` as JSON at ``path``, atomically (:func:`hawkmoth_gym.atomic.write_json`)."""
    _atomic_write_json(path, data)


def start_run(
    cfg: Mapping[str, Any], out_dir: str | Path
) -> tuple[float, datetime, dict[str, Any], Path]:
    """The start of a training run, for either engine: the wall clock (``perf_counter``, s)
    and UTC time, a private copy of ``cfg``, the created ``out_dir``; torch's intra-op
    threads set from ``cfg["threads"]["torch"]``."""
    import torch

    t_start = time.perf_counter()
    started = datetime.now(timezone.utc)
    own = copy.deepcopy(dict(cfg))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(own["threads"]["torch"]))
    return t_start, started, own, out


def default_out_dir(config_path: str | Path | None, resume: str | Path | None) -> Path:
    """``--out`` default: the run directory of a resumed checkpoint, else
    ``runs/<config name>``."""
    if resume is not None:
        p = Path(resume)
        p = p.parent if p.suffix == ".zip" else p
        if p.parent.name == "checkpoints":
            return p.parent.parent
        return p
    stem = Path(config_path).stem if config_path else "default"
    return Path("runs") / stem


def one_line(err: BaseException) -> str:
    """An error as one line (a :class:`HawkmothError` with its type name)."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if isinstance(err, HawkmothError) else text


# --------------------------------------------------------------------------------------
# evaluation


class LivePolicy:
    """A model being trained as a controller: anything with SB3's ``predict(obs,
    deterministic=True)``, observations normalised by ``vecnorm`` (a VecNormalize, or
    ``None``) without updating it."""

    name = "ppo (training)"

    def __init__(self, model: Any, vecnorm: Any) -> None:
        self.model, self.vecnorm = model, vecnorm

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        if self.vecnorm is not None:
            o = self.vecnorm.normalize_obs(o)
        a, _ = self.model.predict(o, deterministic=True)
        return np.clip(a, -1.0, 1.0)

    def reset(self) -> None:
        pass


def eval_scenarios(cfg: Mapping[str, Any]) -> list[Scenario]:
    """The fixed scenario set of the periodic evaluations: the study pulses (with
    ``eval.disturbances``), then ``eval.episodes`` gust episodes per level of ``eval.gust``
    seeded ``eval.seed + 1000·i + k`` with ``i`` the level's index in ``eval.gust`` (with
    all four levels in order, :func:`hawkmoth_gym.evaluate.scenario_set`'s seeds)."""
    ev = cfg["eval"]
    out = []
    if ev["disturbances"]:
        out += [Scenario(d, "none", ev["seed"], d) for d in STUDY_DISTURBANCES]
    for li, level in enumerate(ev["gust"]):
        for k in range(ev["episodes"]):
            out.append(Scenario(f"gust_{level}_{k:02d}", level, ev["seed"] + 1000 * li + k))
    return out


def run_evaluation(model: Any, vecnorm: Any, cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Evaluates the policy on :func:`eval_scenarios` of the config's task. Returns the
    scores: ``mean_return``, ``survival_rate``, ``mean_survived_wingbeats``,
    ``mean_rms_position_R`` over all scenarios; ``survival_rate_<gust>`` and
    ``mean_rms_position_R_<gust>`` per gust level; ``disturbances_survived`` of
    ``disturbances``; ``per_scenario`` for the pulses; ``competent`` (:func:`competence`).
    On the flower task the position error is the tracking error (against the moving
    flower)."""
    env_opts = {k: v for k, v in cfg["env"].items() if k != "gust"}
    res = run_scenarios(
        LivePolicy(model, vecnorm),
        eval_scenarios(cfg),
        config=task_config(cfg),
        env_overrides=env_opts,
        max_wingbeats=cfg["eval"]["max_wingbeats"],
        threads=cfg["threads"]["env"],
    )
    ret = [r.episode_return for r in res]
    pulses = [r for r in res if r.scenario.kind == "disturbance"]
    out: dict[str, Any] = {
        "mean_return": float(np.mean(ret)),
        "mean_survived_wingbeats": float(np.mean([r.survived_wingbeats for r in res])),
        "survival_rate": float(np.mean([r.survived for r in res])),
        "mean_rms_position_R": float(np.mean([r.rms_position_R for r in res])),
        "episodes": len(res),
        "disturbances": len(pulses),
        "disturbances_survived": int(sum(r.survived for r in pulses)),
        "per_scenario": {
            r.scenario.name: {
                "survived": bool(r.survived),
                "survived_wingbeats": r.survived_wingbeats,
                "return": r.episode_return,
                "rms_position_R": r.rms_position_R,
                "ended_by": r.ended_by,
            }
            for r in pulses
        },
    }
    for level in cfg["eval"]["gust"]:
        g = [r for r in res if r.scenario.kind == "gust" and r.scenario.gust == level]
        if g:
            out[f"survival_rate_{level}"] = float(np.mean([r.survived for r in g]))
            out[f"mean_rms_position_R_{level}"] = float(np.mean([r.rms_position_R for r in g]))
    out["task"] = cfg.get("task", "hover")
    out["competent"] = competence(out, cfg["competence"])["met"]
    return out


# --------------------------------------------------------------------------------------
# competence


def competence(scores: Mapping[str, Any], criterion: Mapping[str, Any]) -> dict[str, Any]:
    """Whether the evaluation ``scores`` (:func:`run_evaluation`) meet ``criterion`` (the
    config's ``[competence]`` table). Returns ``{"met": bool, "checks": [...]}``, one
    check per condition: ``{"name", "value", "bound", "ok"}``; ``met`` is false when the
    criterion is disabled or a score it needs is missing (the check's value is then
    ``None``)."""
    checks: list[dict[str, Any]] = []
    for level, bound in criterion["min_survival"].items():
        v = scores.get(f"survival_rate_{level}")
        ok = v is not None and float(v) >= float(bound)
        checks.append({"name": f"survival_{level}", "value": v, "bound": bound, "ok": ok})
    for level, bound in criterion["max_rms_R"].items():
        v = scores.get(f"mean_rms_position_R_{level}")
        ok = v is not None and float(v) <= float(bound)
        checks.append({"name": f"rms_R_{level}", "value": v, "bound": bound, "ok": ok})
    if criterion["disturbances"]:
        n, k = scores.get("disturbances"), scores.get("disturbances_survived")
        ok = bool(n) and k == n
        checks.append({"name": "disturbances_survived", "value": k, "bound": n, "ok": ok})
    met = bool(criterion["enabled"]) and bool(checks) and all(c["ok"] for c in checks)
    return {"met": met, "checks": checks}


def time_to_competence(curve: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The first competent point of a learning curve: ``time_to_competence_s`` (wall
    clock), ``cpu_s_to_competence`` and ``env_steps_to_competence``; all ``None`` when
    no evaluation was competent."""
    for p in curve:
        if p.get("competent"):
            return {
                "time_to_competence_s": p["wall_s"],
                "cpu_s_to_competence": p.get("cpu_s"),
                "env_steps_to_competence": p["env_steps"],
            }
    return {
        "time_to_competence_s": None,
        "cpu_s_to_competence": None,
        "env_steps_to_competence": None,
    }


# --------------------------------------------------------------------------------------
# learning curve


def curve_point(scores: Mapping[str, Any], wall_s: float, cpu_s: float, env_steps: int) -> dict:
    """One point of the learning curve from an evaluation's ``scores``: ``wall_s`` and
    ``cpu_s`` (s since the start of the run, resumed runs included), ``env_steps``,
    ``survival`` and ``rms_R`` per gust level, ``disturbances_survived``, ``competent``."""
    levels = [g for g in GUST_LEVELS if f"survival_rate_{g}" in scores]
    levels += [
        k.removeprefix("survival_rate_")
        for k in scores
        if k.startswith("survival_rate_") and k.removeprefix("survival_rate_") not in levels
    ]
    return {
        "wall_s": float(wall_s),
        "cpu_s": float(cpu_s),
        "env_steps": int(env_steps),
        "survival": {g: scores[f"survival_rate_{g}"] for g in levels},
        "rms_R": {
            g: scores[f"mean_rms_position_R_{g}"]
            for g in levels
            if f"mean_rms_position_R_{g}" in scores
        },
        "disturbances_survived": scores.get("disturbances_survived"),
        "disturbances": scores.get("disturbances"),
        "competent": bool(scores.get("competent", False)),
    }


def write_learning_curve(
    out: Path, curve: Sequence[Mapping[str, Any]], criterion: Mapping[str, Any] | None = None
) -> tuple[Path, Path]:
    """Writes ``out/learning_curve.json`` (the points) and ``out/learning_curve.png``
    (survival per gust level and RMS position per level against wall-clock seconds and
    env steps; the criterion's bounds dashed, the first competent point marked)."""
    out = Path(out)
    write_json(out / CURVE_JSON, list(curve))
    from .evaluate import _plt

    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex="col", constrained_layout=True)
    levels: list[str] = []
    for p in curve:
        levels += [g for g in p["survival"] if g not in levels]
    colors = {"none": "C2", "light": "C0", "moderate": "C1", "severe": "C3"}
    first = next((p for p in curve if p.get("competent")), None)
    for col, (key, label) in enumerate((("wall_s", "wall-clock (s)"), ("env_steps", "env steps"))):
        ax_s, ax_r = axes[0, col], axes[1, col]
        for g in levels:
            pts = [p for p in curve if g in p["survival"]]
            x = [p[key] for p in pts]
            c = colors.get(g)
            ax_s.plot(x, [100 * p["survival"][g] for p in pts], "o-", ms=3, color=c, label=g)
            rp = [p for p in pts if g in p["rms_R"]]
            ax_r.plot([p[key] for p in rp], [p["rms_R"][g] for p in rp], "o-", ms=3, color=c)
        if criterion is not None and criterion.get("enabled"):
            for g, b in criterion["max_rms_R"].items():
                ax_r.axhline(float(b), ls="--", lw=0.8, color=colors.get(g, "k"))
            for g, b in criterion["min_survival"].items():
                ax_s.axhline(100 * float(b), ls="--", lw=0.8, color=colors.get(g, "k"))
        if first is not None:
            for ax in (ax_s, ax_r):
                ax.axvline(first[key], color="k", lw=0.8, ls=":")
        ax_s.set_ylabel("survival (%)")
        ax_s.set_ylim(-3, 103)
        ax_r.set_ylabel("mean RMS position (R)")
        ax_r.set_yscale("log")
        ax_r.set_xlabel(label)
    axes[0, 0].legend(title="gust", fontsize=8)
    title = "learning curve"
    if first is not None:
        title += f" — competent at {first['wall_s']:.0f} s, {first['env_steps']:,} env steps"
    fig.suptitle(title)
    png = save_figure(fig, out / CURVE_PNG, dpi=110)
    plt.close(fig)
    return out / CURVE_JSON, png


# --------------------------------------------------------------------------------------
# reports (hawkmoth sweep)

#: The evaluation scores :func:`report_metrics` hands over (scalars only).
REPORT_KEYS = (
    "mean_return",
    "survival_rate",
    "mean_survived_wingbeats",
    "mean_rms_position_R",
    "episodes",
    "stage",
    "competent",
)


def report_metrics(scores: Mapping[str, Any], env_steps: int) -> dict[str, Any]:
    """An evaluation's scalar scores (:data:`REPORT_KEYS`, ``survival_rate_<gust>``), the
    step it was taken at (``eval_step``) and the env steps trained so far."""
    out: dict[str, Any] = {"env_steps": int(env_steps)}
    if "step" in scores:
        out["eval_step"] = int(scores["step"])
    for k, v in scores.items():
        if k in REPORT_KEYS or k.startswith("survival_rate_"):
            out[k] = v
    return out


__all__ = [
    "CURVE_JSON",
    "CURVE_PNG",
    "REPORT_KEYS",
    "LivePolicy",
    "competence",
    "curve_point",
    "default_out_dir",
    "eval_scenarios",
    "one_line",
    "provenance_record",
    "report_metrics",
    "run_evaluation",
    "start_run",
    "time_to_competence",
    "write_json",
    "write_learning_curve",
]
