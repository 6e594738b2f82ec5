"""``hawkmoth grid trim|floquet|damping|modes --param KEY=START:STOP:STEP …``: an analysis
over a grid of model overrides (a parametric study, e.g. a stability map).

Every grid point is the analysis's own stage run with ``--set KEY=VALUE`` for each
parameter (on top of the command's ``--preset`` / ``--set``); its result is the analysis's
own JSON without its wall time (``elapsed_s``, which differs from run to run), so the same
grid gives the same document in-process and on Ray. Floquet points leave out the
disturbance-response comparison (``with_modes=False``: the slow part of ``hawkmoth
floquet``).

``speed`` is not a model key but the forward speed of the trimmed orbit (m/s, the stage's
``speed_mps``) of ``trim`` and ``floquet``, ``climb`` the climb rate (m/s up, ``climb_mps``)
of ``trim`` and ``floquet``: ``hawkmoth grid floquet --param speed=0:5:0.5`` is the
stability map across forward flight, ``--param climb=-1:1:0.25`` across climb rate, each
drawn as a root locus (:func:`plot_root_locus`) when it is the grid's only axis.
A point whose analysis fails (a trim that does not converge) records
``"result": null`` and ``"error"``; the command then exits 1 (a computation failed).

Without ``--address`` the points run one after the other in this process (a tqdm bar);
with ``--address`` each point is a Ray task of one CPU (:mod:`.cluster`). Either way a
point's BLAS/OpenMP threads are limited to one (:mod:`.blas`: its parallel work is the
core's rayon pool; in-process this needs ``threadpoolctl``, which ``hawkmoth-gym[ray]``
installs).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .._core import ConfigError, HawkmothError
from ..analyses.floquet import plot_root_locus, root_locus
from ..atomic import save_figure
from ..errors import config_error as _error
from ..model import DEFAULT_MODEL, ModelSpec, add_model_options, model_from_args
from ..stages import stage as get_stage
from ..stages.base import write_outputs
from .blas import point_threads, task_env

#: The analyses a grid runs.
ANALYSES = ("trim", "floquet", "damping", "modes")
#: Keys of a point's result left out (wall times).
VOLATILE = ("elapsed_s", "wall_time_s")
#: At most this many points in one grid (a typo in STEP should not start a month's run).
MAX_POINTS = 10_000
#: Grid keys that are a field of the analysis's stage ``Config`` rather than a model
#: override: key → (field, the analyses that have it).
STAGE_PARAMS: dict[str, tuple[str, tuple[str, ...]]] = {
    "speed": ("speed_mps", ("trim", "floquet")),
    "climb": ("climb_mps", ("trim", "floquet")),
}


@dataclass(frozen=True)
class Param:
    """One grid axis: a dotted ``ModelConfig`` path and its values."""

    key: str
    values: tuple[float, ...]


def parse_param(text: str) -> Param:
    """``KEY=START:STOP:STEP`` (STOP included when the steps land on it, to 1e-9 of a
    step) or ``KEY=V1,V2,…`` → :class:`Param`; a :class:`ConfigError` (field ``param``)
    otherwise."""
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep or not key or not all(key.split(".")):
        raise _error("param", f"expected KEY=START:STOP:STEP, got {text!r}")
    try:
        if ":" in spec:
            parts = [float(x) for x in spec.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if not all(math.isfinite(x) for x in parts) or step <= 0 or stop < start:
                raise _error(
                    "param", f"{key}: need finite START <= STOP and STEP > 0, got {spec!r}"
                )
            n = math.floor((stop - start) / step + 1e-9) + 1
            if n > MAX_POINTS:
                raise _error("param", f"{key}: {n} values, more than {MAX_POINTS}")
            # rounded so that 0.1 steps print as 0.3, not 0.30000000000000004
            values = tuple(round(start + i * step, 12) for i in range(n))
        else:
            values = tuple(float(x) for x in spec.split(","))
            if not values or not all(math.isfinite(v) for v in values):
                raise ValueError
    except ValueError:
        raise _error("param", f"{key}: expected START:STOP:STEP or V1,V2,…, got {spec!r}") from None
    return Param(key, values)


def grid_points(params: Sequence[Param]) -> list[dict[str, float]]:
    """Every combination of the parameters' values, the last parameter fastest."""
    keys = [p.key for p in params]
    if len(set(keys)) != len(keys):
        raise _error("param", f"a parameter is given twice: {keys}")
    n = math.prod(len(p.values) for p in params)
    if n > MAX_POINTS:
        raise _error("param", f"{n} grid points, more than {MAX_POINTS}")
    return [
        dict(zip(keys, combo, strict=True))
        for combo in itertools.product(*(p.values for p in params))
    ]


def split_values(
    analysis: str, values: Mapping[str, float]
) -> tuple[dict[str, float], dict[str, float]]:
    """``values`` split into (model overrides, stage ``Config`` fields) by
    :data:`STAGE_PARAMS`; a :class:`ConfigError` (field ``param``) for a stage key the
    analysis does not have."""
    overrides: dict[str, float] = {}
    fields: dict[str, float] = {}
    for key, value in values.items():
        if key in STAGE_PARAMS:
            name, analyses = STAGE_PARAMS[key]
            if analysis not in analyses:
                raise _error(
                    "param", f"{key} is a parameter of {' and '.join(analyses)}, not {analysis}"
                )
            fields[name] = float(value)
        else:
            overrides[key] = value
    return overrides, fields


def point_config(analysis: str, model: ModelSpec, fields: Mapping[str, float] | None = None) -> Any:
    """The stage ``Config`` of one grid point: no progress bar, no figures, ``fields``
    (:data:`STAGE_PARAMS`) set."""
    config_type = get_stage(analysis).config
    config = config_type(model=model)
    for name in ("progress", "figures", "with_modes"):
        if hasattr(config, name):
            config = replace(config, **{name: False})
    if fields:
        config = replace(config, **dict(fields))
    return config


def run_point(analysis: str, model: ModelSpec, values: Mapping[str, float]) -> dict[str, Any]:
    """One grid point: ``{"values": …, "result": …}`` (or ``"result": None`` and
    ``"error"`` when the analysis fails with a :class:`HawkmothError`)."""
    overrides, fields = split_values(analysis, values)
    spec = model.with_overrides(overrides.items())
    stage = get_stage(analysis)
    try:
        result = stage.run(point_config(analysis, spec, fields), {})
        data = json.loads(next(iter(result.documents().values())))
    except ConfigError:
        raise
    except HawkmothError as err:
        return {"values": dict(values), "result": None, "error": f"{type(err).__name__}: {err}"}
    for key in VOLATILE:
        data.pop(key, None)
    return {"values": dict(values), "result": data}


#: CPUs of a grid point's Ray task.
POINT_CPUS = 1


def _in_task(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` in a Ray worker as a grid point runs there: the rayon pool sized to
    the task's CPUs, every BLAS/OpenMP pool limited (:mod:`.blas`)."""
    import ray

    from .cluster import worker_threads

    worker_threads(ray)
    with point_threads():
        return fn(*args)


def point_task(ray: Any) -> Any:
    """The Ray remote function the points run in (``.remote(fn, *args)`` runs
    ``fn(*args)``): :data:`POINT_CPUS` CPU, its worker process started with the thread
    variables of :func:`.blas.task_env` (before it imports numpy)."""
    return ray.remote(num_cpus=POINT_CPUS, runtime_env={"env_vars": task_env(POINT_CPUS)})(_in_task)


def run_grid(
    analysis: str,
    params: Sequence[Param],
    model: ModelSpec = DEFAULT_MODEL,
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """The grid study (CLI.md "Additions", ``hawkmoth grid``)."""
    from tqdm import tqdm

    if analysis not in ANALYSES:
        raise _error("analysis", f"expected one of {ANALYSES}, got {analysis!r}")
    if not params:
        raise _error("param", "at least one --param KEY=START:STOP:STEP")
    points = grid_points(params)
    # an unknown key fails here, before any point runs (and before Ray starts)
    overrides, _ = split_values(analysis, points[0])
    model.with_overrides(overrides.items()).apply("")
    bar = tqdm(total=len(points), desc=f"grid {analysis}", unit="point", disable=not progress)
    results: list[dict[str, Any]]
    with bar:
        if address is None:
            results = []
            for values in points:
                with point_threads():
                    results.append(run_point(analysis, model, values))
                bar.update()
        else:
            from .cluster import connect

            with connect(address) as ray:
                task = point_task(ray)
                refs = [task.remote(run_point, analysis, model, values) for values in points]
                pending = list(refs)
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    bar.update(len(done))
                results = ray.get(refs)
    out: dict[str, Any] = {
        "analysis": analysis,
        "params": [p.key for p in params],
        "model": model.describe(),
        "address": address,
        "points": results,
    }
    if analysis == "floquet" and out["params"] in (["speed"], ["climb"]):
        out["root_locus"] = root_locus(out, out["params"][0])
    return out


# --- what a point's result says (table and figures) -----------------------------------


def _floquet_metrics(r: Mapping[str, Any]) -> dict[str, float | None]:
    doubling = [m["t_double"] for m in r["modes"] if m.get("t_double") is not None]
    return {
        "largest |multiplier|": r["spectral_radius"],
        "fastest doubling time (wingbeats)": min(doubling) if doubling else None,
    }


def _trim_metrics(r: Mapping[str, Any]) -> dict[str, float | None]:
    out: dict[str, float | None] = {f"trim {k}": v for k, v in r["trim"].items()}
    out["residual"] = r["residual"]
    for key, label in (
        ("mean_lift_coefficient", "mean lift coefficient"),
        ("aerodynamic_power_W", "aerodynamic power (W)"),
        ("body_angle_deg", "body angle (deg)"),
    ):
        if key in r:
            out[label] = r[key]
    return out


def _damping_metrics(r: Mapping[str, Any]) -> dict[str, float | None]:
    return {f"t_half {k} (wingbeats)": v for k, v in r["t_half"].items()}


def _modes_metrics(r: Mapping[str, Any]) -> dict[str, float | None]:
    return {
        f"{name} diverged at (wingbeat)": m.get("diverged_at_wingbeat")
        for name, m in r["modes"].items()
    }


#: Per analysis: a point's result → the numbers its table and figures show.
METRICS: dict[str, Callable[[Mapping[str, Any]], dict[str, float | None]]] = {
    "floquet": _floquet_metrics,
    "trim": _trim_metrics,
    "damping": _damping_metrics,
    "modes": _modes_metrics,
}


def metrics(grid: Mapping[str, Any]) -> list[dict[str, float | None]]:
    """The metrics of every point (``{}`` for a failed point)."""
    f = METRICS[grid["analysis"]]
    return [f(p["result"]) if p["result"] is not None else {} for p in grid["points"]]


def _fmt(x: Any) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.5g}"
    return str(x)


def format_table(grid: Mapping[str, Any]) -> str:
    """One line per point: the parameters' values and the analysis's metrics."""
    rows = metrics(grid)
    names: list[str] = []
    for m in rows:
        names += [k for k in m if k not in names]
    head = [*grid["params"], *names]
    where = "in-process" if grid["address"] is None else f"Ray {grid['address']}"
    lines = [
        f"Grid of {grid['analysis']}: {len(grid['points'])} point(s) over "
        f"{', '.join(grid['params'])} ({where})",
        "  " + " | ".join(head),
    ]
    for p, m in zip(grid["points"], rows, strict=True):
        cells = [_fmt(p["values"][k]) for k in grid["params"]]
        cells += [_fmt(m.get(k)) for k in names] if p["result"] is not None else [p["error"]]
        lines.append("  " + " | ".join(cells))
    return "\n".join(lines)


def plot_grid(grid: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """One figure per metric: a line over one parameter, a map over two (the first two
    parameters; with more, one map per combination of the others is not drawn — the JSON
    has every point)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out_dir.mkdir(parents=True, exist_ok=True)
    params = grid["params"]
    paths: list[Path] = []
    rows = metrics(grid)
    names: list[str] = []
    for m in rows:
        names += [k for k in m if k not in names]
    if len(params) > 2:
        return []
    if grid["analysis"] == "floquet" and params == ["speed"]:
        paths += plot_root_locus(grid, out_dir)
    elif grid["analysis"] == "floquet" and params == ["climb"]:
        paths += plot_root_locus(grid, out_dir, "grid_floquet_root_locus_climb.png", "climb")
    axes_values = [sorted({p["values"][k] for p in grid["points"]}) for k in params]
    for i, name in enumerate(names):
        fig, ax = plt.subplots(figsize=(6, 4.5))
        if len(params) == 1:
            xs = [p["values"][params[0]] for p in grid["points"]]
            ys = [np.nan if (v := m.get(name)) is None else float(v) for m in rows]
            ax.plot(xs, ys, "o-")
            ax.set_xlabel(params[0])
            ax.set_ylabel(name)
            if name == "largest |multiplier|":
                ax.axhline(1.0, color="0.5", ls="--", lw=0.8)
            ax.grid(alpha=0.3)
        else:
            xv, yv = axes_values
            z = np.full((len(yv), len(xv)), np.nan)
            for p, m in zip(grid["points"], rows, strict=True):
                if m.get(name) is not None:
                    z[yv.index(p["values"][params[1]]), xv.index(p["values"][params[0]])] = m[name]
            mesh = ax.pcolormesh(xv, yv, z, shading="nearest", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label=name)
            if name == "largest |multiplier|" and np.isfinite(z).any():
                zmin, zmax = np.nanmin(z), np.nanmax(z)
                if zmin < 1.0 < zmax and len(xv) > 1 and len(yv) > 1:
                    ax.contour(xv, yv, z, levels=[1.0], colors="w", linewidths=1.2)
            ax.set_xlabel(params[0])
            ax.set_ylabel(params[1])
        ax.set_title(f"{grid['analysis']}: {name}", fontsize=10)
        fig.tight_layout()
        path = out_dir / f"grid_{grid['analysis']}_{i}.png"
        save_figure(fig, path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# --- command line ---------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``hawkmoth grid``."""
    parser.add_argument("analysis", choices=ANALYSES, help="the analysis run at every point")
    parser.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="KEY=START:STOP:STEP",
        help="a grid axis: a dotted ModelConfig path and its values (STOP included; "
        "or KEY=V1,V2,…); repeatable, the grid is every combination",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="run the points as Ray tasks: local (a private Ray), auto (the cluster of "
        "`ray start`) or ray://HOST:PORT (default: in this process, no Ray)",
    )
    add_model_options(parser)
    parser.add_argument("--json", metavar="PATH", type=Path, help="write the grid JSON to PATH")
    parser.add_argument("--plot", metavar="DIR", type=Path, help="write the figures into DIR")


def main(args: argparse.Namespace) -> int:
    """``hawkmoth grid``: its exit code (1 when a point failed)."""
    from .cluster import check_address

    params = [parse_param(p) for p in args.param]
    if args.address is not None:
        check_address(args.address)
    grid = run_grid(args.analysis, params, model_from_args(args), args.address, progress=True)
    print(format_table(grid))
    write_outputs(
        args.json,
        lambda: json.dumps(grid, indent=2, allow_nan=False),
        args.plot,
        lambda out: plot_grid(grid, out),
    )
    failed = sum(p["result"] is None for p in grid["points"])
    if failed:
        print(f"hawkmoth grid: {failed} point(s) failed", file=sys.stderr)
        return 1
    return 0


__all__ = [
    "ANALYSES",
    "Param",
    "format_table",
    "grid_points",
    "main",
    "parse_param",
    "plot_grid",
    "plot_root_locus",
    "point_task",
    "root_locus",
    "run_grid",
    "run_point",
]
