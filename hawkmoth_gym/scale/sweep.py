"""``hawkmoth sweep --config C --grid KEY=V1,V2,… [--samples N] [--address …]``: the
project's SB3 training (:func:`hawkmoth_gym.training_sb3.train`) over a grid of training-config
settings, one trial per setting and sample.

- ``KEY`` is a dotted path of the training config (``seed``, ``ppo.learning_rate``,
  ``total_timesteps``); the values are TOML scalars. Several ``--grid`` give every
  combination, ``--samples N`` repeats each N times; sample ``k`` trains with ``seed + k``
  (unless ``seed`` is itself a grid key), so repeats are independent runs, not copies.
- Every trial trains into ``STORAGE/EXPERIMENT/trials/TRIAL_ID`` — keyed by the experiment
  (``--name``, default ``sweep-<config>-<UTC time>``) and the trial id, never by the
  parameters alone, so a new sweep never picks up an earlier sweep's checkpoints. A retried
  trial (``--max-failures``) resumes from its own latest checkpoint in that directory.
- Without ``--address`` the trials run one after the other in this process; with it, as a
  Ray Tune experiment (one CPU per trial, Tune's own records under ``STORAGE/EXPERIMENT``):
  each trial reports every evaluation to Tune as it happens (its scores and the env steps
  so far, one Tune iteration each) together with the checkpoint taken since the previous
  report, which Tune keeps in its storage (the latest :data:`TUNE_CHECKPOINTS_KEPT`). A
  retry resumes from the later of Tune's checkpoint and the trial directory's own, and
  the resumed run ends bit for bit as the uninterrupted one (tests/test_ray_faults.py).
  The trials' results are the same either way.

The result (``--json``): ``{"address", "experiment", "storage", "trials": [{"trial_id",
"params", "status", "final": {"survival_rate", "mean_return"}, "checkpoint"}]}`` (on Ray
also ``"tune_checkpoint"``, the trial's latest checkpoint in Tune's storage); the
final metrics are those of the trial's last evaluation (``training_log.json`` holds every
evaluation, the learning-curve figure draws them).
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import os
import sys
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..atomic import check_output_dir, save_figure
from ..errors import config_error as _error
from ..model import parse_value
from ..stages.base import write_outputs

#: The metrics of a trial's ``final`` (CLI.md "Additions").
FINAL_METRICS = ("survival_rate", "mean_return")
#: Checkpoints Tune keeps per trial in its storage (the latest ones).
TUNE_CHECKPOINTS_KEPT = 2


def parse_grid(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,…`` → ``(KEY, [values])`` (TOML scalars)."""
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep or not key or not all(key.split(".")) or not spec.strip():
        raise _error("grid", f"expected KEY=V1,V2,… with a dotted config path, got {text!r}")
    return key, [parse_value(v.strip()) for v in spec.split(",")]


def trial_settings(
    grid: Sequence[tuple[str, Sequence[Any]]], samples: int = 1
) -> list[dict[str, Any]]:
    """Every trial's parameters: each combination of the grid, ``samples`` times (the
    key ``sample`` numbers the repeats when ``samples > 1``)."""
    if samples < 1:
        raise _error("samples", f"must be >= 1, got {samples}")
    keys = [k for k, _ in grid]
    if len(set(keys)) != len(keys):
        raise _error("grid", f"a key is given twice: {keys}")
    combos = [dict(zip(keys, c, strict=True)) for c in itertools.product(*(v for _, v in grid))]
    if samples == 1:
        return combos
    return [{**c, "sample": k} for c in combos for k in range(samples)]


def _nested(params: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted keys → the nested tables ``load_config`` merges (``sample`` left out)."""
    tree: dict[str, Any] = {}
    for key, value in params.items():
        if key == "sample":
            continue
        node = tree
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def trial_config(config_path: str | Path, params: Mapping[str, Any]) -> dict[str, Any]:
    """The loaded training config of one trial (unknown keys fail here, with the key)."""
    from ..training_config import TrainingConfigError, load_config

    tree = _nested(params)
    base = load_config(config_path)
    merged = copy.deepcopy(base)

    def merge(dst: dict[str, Any], src: Mapping[str, Any], prefix: str) -> None:
        for k, v in src.items():
            path = f"{prefix}{k}"
            if k not in dst:
                raise _error(path, "not a key of the training config")
            if isinstance(v, Mapping):
                if not isinstance(dst[k], dict):
                    raise _error(path, "not a table of the training config")
                merge(dst[k], v, f"{path}.")
            else:
                dst[k] = v

    merge(merged, tree, "")
    if "sample" in params and "seed" not in params:
        merged["seed"] = int(base["seed"]) + int(params["sample"])
    try:
        # validated as the file would be
        return load_config(None, **merged)
    except TrainingConfigError as err:
        raise _error("grid", str(err)) from err


def _latest_checkpoint(out: Path) -> Path | None:
    """The trial's latest complete checkpoint (one a kill cut short is passed over)."""
    from ..atomic import CorruptFileError
    from ..checkpoint import check_pair

    for ckpt in sorted((out / "checkpoints").glob("step_*"), reverse=True):
        try:
            check_pair(ckpt)
        except (CorruptFileError, FileNotFoundError):
            continue
        return ckpt
    return None


def _checkpoint_step(ckpt: Path) -> int:
    from ..atomic import read_json

    try:
        return int(read_json(ckpt / "state.json")["num_timesteps"])
    except (OSError, KeyError, TypeError, ValueError):
        return -1


def run_trial(
    config_path: str,
    params: Mapping[str, Any],
    out_dir: str,
    *,
    resume: str | Path | None = None,
    on_report: Any = None,
) -> dict[str, Any]:
    """Trains one trial into ``out_dir``, resuming from the later of ``resume`` (a copy of
    one of its checkpoints, e.g. Tune's) and its own latest checkpoint in ``out_dir`` (a
    previous attempt's); its ``final`` metrics and model path. ``on_report``: see
    :func:`hawkmoth_gym.training_sb3.train`."""
    from ..training_sb3 import train

    cfg = trial_config(config_path, params)
    cfg["progress_bar"] = False
    out = Path(out_dir)
    start = _latest_checkpoint(out)
    if resume is not None and (
        start is None or _checkpoint_step(Path(resume)) > _checkpoint_step(start)
    ):
        start = Path(resume)
    meta = train(
        cfg,
        out,
        start,
        config_path=config_path,
        command=["hawkmoth", "sweep"],
        on_report=on_report,
    )
    fe = meta.get("final_evaluation") or {}
    return {
        "final": {k: fe.get(k) for k in FINAL_METRICS},
        "checkpoint": str(out / "model.zip"),
        "resumed_from": None if start is None else str(start),
    }


def _tune_trainable(config: Mapping[str, Any]) -> None:
    """The Tune function trainable: one trial; a Tune report per evaluation (its scores,
    the env steps so far) with the checkpoint taken since the last report, which Tune
    keeps in its storage (``STORAGE/EXPERIMENT/<Tune's trial dir>/checkpoint_*``). A retry
    resumes from the latest of Tune's checkpoint and the trial directory's own."""
    import ray
    from ray import tune

    from .cluster import worker_threads

    worker_threads(ray)
    ctx = tune.get_context()
    out = Path(config["trials_dir"]) / ctx.get_trial_id()

    def report(metrics: dict[str, Any], checkpoint: Path | None) -> None:
        metrics = {**metrics, "trial_dir": str(out)}
        if metrics.get("last_report"):
            metrics["checkpoint_path"] = str(out / "model.zip")
        tune.report(
            metrics,
            checkpoint=None if checkpoint is None else tune.Checkpoint.from_directory(checkpoint),
        )

    stored = tune.get_checkpoint()
    if stored is None:
        run_trial(config["config_path"], config["params"], str(out), on_report=report)
        return
    with stored.as_directory() as resume:
        run_trial(
            config["config_path"], config["params"], str(out), resume=resume, on_report=report
        )


def default_experiment(config_path: str | Path) -> str:
    """``sweep-<config stem>-<UTC time>``: a new name for every sweep."""
    now = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return f"sweep-{Path(config_path).stem}-{now}"


def check_experiment_name(name: str) -> str:
    """``name`` if it is one plain directory name (the experiment's directory stays inside
    the storage folder): no path separator, not empty, not ``.`` or ``..``; else a
    :class:`~hawkmoth_gym.ConfigError` naming ``name``."""
    seps = {"/", "\\", os.sep, os.altsep or "/"}
    if name in ("", ".", "..") or any(sep in name for sep in seps) or "\0" in name:
        raise _error("name", f"must be a plain directory name inside --storage, got {name!r}")
    return name


def run_sweep(
    config_path: str | Path,
    grid: Sequence[tuple[str, Sequence[Any]]],
    samples: int = 1,
    address: str | None = None,
    storage: str | Path = "runs/sweeps",
    max_failures: int = 0,
    experiment: str | None = None,
    trial_resources: Mapping[str, float] | None = None,
    time_budget_s: float | None = None,
    callbacks: Sequence[Any] = (),
) -> dict[str, Any]:
    """The sweep (see the module docstring); its JSON-ready result. On Ray:
    ``trial_resources`` is what each trial asks for (default one CPU; custom node
    resources too, e.g. ``{"cpu": 1, "big_memory": 1}``); after ``time_budget_s`` Tune
    stops every trial still running (status ``INCOMPLETE``); ``callbacks`` are
    ``ray.tune.Callback`` objects Tune's driver calls (progress, or a test's hook at a
    known point of a trial)."""
    config_path = str(Path(config_path).resolve())
    settings = trial_settings(grid, samples)
    for params in settings:  # every trial's config is valid before any trains
        trial_config(config_path, params)
    if max_failures < 0:
        raise _error("max_failures", f"must be >= 0, got {max_failures}")
    experiment = default_experiment(config_path) if experiment is None else experiment
    check_experiment_name(experiment)
    # the storage is written only after every trial: a folder that cannot be written is
    # refused before the first one trains
    root = check_output_dir(Path(storage), "--storage").resolve() / experiment
    trials_dir = root / "trials"
    trials: list[dict[str, Any]] = []
    if address is None:
        from tqdm import tqdm

        for i, params in enumerate(tqdm(settings, desc="sweep", unit="trial")):
            trial_id = f"trial_{i:05d}"
            row: dict[str, Any] = {"trial_id": trial_id, "params": dict(params)}
            try:
                r = run_trial(config_path, params, str(trials_dir / trial_id))
            except Exception as err:  # a failed trial is reported, the sweep goes on
                row.update(status="ERROR", final=None, checkpoint=None, error=repr(err))
            else:
                row.update(status="TERMINATED", final=r["final"], checkpoint=r["checkpoint"])
            trials.append(row)
    else:
        from .cluster import connect

        with connect(address):
            from ray import tune

            tuner = tune.Tuner(
                tune.with_resources(_tune_trainable, dict(trial_resources or {"cpu": 1})),
                param_space={
                    "config_path": config_path,
                    "trials_dir": str(trials_dir),
                    "params": tune.grid_search([dict(p) for p in settings]),
                },
                # reuse_actors: a trial after the first on a CPU runs in the same worker
                # process (torch and SB3 imported once; every random stream is seeded by
                # the trial itself, as in the in-process sweep)
                tune_config=tune.TuneConfig(
                    num_samples=1, time_budget_s=time_budget_s, reuse_actors=True
                ),
                run_config=tune.RunConfig(
                    name=experiment,
                    storage_path=str(root.parent),
                    failure_config=tune.FailureConfig(max_failures=max_failures),
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=TUNE_CHECKPOINTS_KEPT),
                    callbacks=list(callbacks) or None,
                    verbose=0,
                ),
            )
            results = tuner.fit()
            by_params: dict[str, Any] = {}
            for i in range(len(results)):
                res = results[i]
                by_params[json.dumps((res.config or {})["params"], sort_keys=True)] = res
            for params in settings:
                res = by_params[json.dumps(dict(params), sort_keys=True)]
                metrics = res.metrics or {}
                row = {"trial_id": metrics.get("trial_id"), "params": dict(params)}
                if res.error is None:
                    row.update(
                        # a trial Tune stopped (time budget) never sent its last report
                        status="TERMINATED" if metrics.get("last_report") else "INCOMPLETE",
                        final={k: metrics.get(k) for k in FINAL_METRICS},
                        checkpoint=metrics.get("checkpoint_path"),
                        tune_checkpoint=None if res.checkpoint is None else res.checkpoint.path,
                    )
                else:
                    row.update(status="ERROR", final=None, checkpoint=None, error=repr(res.error))
                trials.append(row)
    return {
        "address": address,
        "experiment": experiment,
        "storage": str(root.parent),
        "config": config_path,
        "trials": trials,
    }


def format_table(sweep: Mapping[str, Any]) -> str:
    """The summary: one line per trial."""
    keys: list[str] = []
    for t in sweep["trials"]:
        keys += [k for k in t["params"] if k not in keys]
    head = ["trial", *keys, "status", "survival", "mean return"]
    lines = [
        f"Sweep {sweep['experiment']}: {len(sweep['trials'])} trial(s) "
        f"({'in-process' if sweep['address'] is None else 'Ray ' + sweep['address']})",
        "  " + " | ".join(head),
    ]
    for t in sweep["trials"]:
        f = t["final"] or {}
        surv = f.get("survival_rate")
        ret = f.get("mean_return")
        cells = [str(t["trial_id"]), *(str(t["params"].get(k, "")) for k in keys), t["status"]]
        cells += [
            "—" if surv is None else f"{100 * surv:.0f} %",
            "—" if ret is None else f"{ret:.2f}",
        ]
        lines.append("  " + " | ".join(cells))
    return "\n".join(lines)


def plot_sweep(sweep: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """Learning curves (mean evaluation return over env steps) per trial, and the final
    survival rate per trial."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for t in sweep["trials"]:
        if not t["checkpoint"]:
            continue
        log = Path(t["checkpoint"]).parent / "training_log.json"
        evals = json.loads(log.read_text())["evaluations"] if log.is_file() else []
        label = ", ".join(f"{k}={v}" for k, v in t["params"].items())
        ax.plot([e["step"] for e in evals], [e["mean_return"] for e in evals], "o-", label=label)
    ax.set_xlabel("env steps")
    ax.set_ylabel("mean evaluation return")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    curves = out_dir / "sweep_learning_curves.png"
    save_figure(fig, curves, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    labels = [", ".join(f"{k}={v}" for k, v in t["params"].items()) for t in sweep["trials"]]
    values = [((t["final"] or {}).get("survival_rate") or 0.0) * 100 for t in sweep["trials"]]
    ax.bar(range(len(values)), values)
    ax.set_xticks(range(len(values)), labels, rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("final survival (%)")
    ax.set_ylim(0, 100)
    fig.tight_layout()
    survival = out_dir / "sweep_final_survival.png"
    save_figure(fig, survival, dpi=110)
    plt.close(fig)
    return [curves, survival]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``hawkmoth sweep``."""
    parser.add_argument("--config", type=Path, required=True, metavar="PATH", help="training TOML")
    parser.add_argument(
        "--grid",
        action="append",
        required=True,
        metavar="KEY=V1,V2,…",
        help="a dotted training-config key and its values (repeatable: every combination)",
    )
    parser.add_argument("--samples", type=int, default=1, help="trials per setting (seed + k)")
    parser.add_argument(
        "--address",
        default=None,
        help="run as a Ray Tune experiment: local, auto or ray://HOST:PORT "
        "(default: the trials one after the other in this process)",
    )
    parser.add_argument(
        "--storage",
        type=Path,
        default=Path("runs/sweeps"),
        help="where the experiment's directory goes (shared storage on a cluster; "
        "default: %(default)s)",
    )
    parser.add_argument(
        "--max-failures", type=int, default=0, help="retries of a failed trial (Ray only)"
    )
    parser.add_argument("--name", default=None, help="experiment name (default: new per sweep)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the sweep JSON to PATH")
    parser.add_argument("--plot", type=Path, metavar="DIR", help="write the figures into DIR")


def main(args: argparse.Namespace) -> int:
    """``hawkmoth sweep``: 0 when every trial terminated, 1 otherwise."""
    from .cluster import check_address

    if args.address is not None:
        check_address(args.address)
    grid = [parse_grid(g) for g in args.grid]
    sweep = run_sweep(
        args.config,
        grid,
        samples=args.samples,
        address=args.address,
        storage=args.storage,
        max_failures=args.max_failures,
        experiment=args.name,
    )
    print(format_table(sweep))
    write_outputs(
        args.json,
        lambda: json.dumps(sweep, indent=2),
        args.plot,
        lambda out: plot_sweep(sweep, out),
    )
    failed = [t for t in sweep["trials"] if t["status"] != "TERMINATED"]
    if failed:
        print(f"hawkmoth sweep: {len(failed)} trial(s) failed", file=sys.stderr)
        return 1
    return 0


__all__ = [
    "format_table",
    "main",
    "parse_grid",
    "plot_sweep",
    "run_sweep",
    "run_trial",
    "trial_config",
    "trial_settings",
]
