"""Work-precision of the env's integrator (the diagram and table in BENCHMARKS.md).

Free flight of the default model (measured kinematics, aerodynamics, gravity) from the hover
reference start with u = 0.1 m/s and q = 5 rad/s — the state the env's episodes start
near — integrated by the fixed-step RK4 of the env at each number of steps per wingbeat,
in calm air and in the `severe` gust level's turbulence (σ = 0.2 m/s, L = 1 m, a 1 m/s
steady wind along X), and compared with a run at `REFERENCE` steps per wingbeat (whose own
error is below 1e-10). The error is the largest state difference in table N units
(velocities in U, angular velocities in U/c̄, positions in R, quaternion components as they
are) after one control step (half a wingbeat, the env's default control period) and after
four wingbeats. Work is derivative evaluations per wingbeat (4 per RK4 step).

The other schemes (RK4 on a step grid clustered at the stroke reversals, Kutta's RK3, the
fixed-step fifth-order Dormand–Prince solution) are integrated in Rust through the same
right-hand side by `examples/work_precision.rs`, whose uniform RK4 reproduces this script's
errors to the printed digits; `--rust FILE` adds its output to the diagram.

Run::

    cargo run --release --locked --example work_precision > results/work_precision.txt
    .venv/bin/python benches/work_precision.py --rust results/work_precision.txt \
        --png docs/figures/work_precision.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from convergence import start, state_scale  # benches/ is the script's folder

from hawkmoth_gym.atomic import save_figure

STEPS = (10, 12, 16, 20, 24, 28, 32, 40, 48, 56, 64, 80)
REFERENCE = 2560
WINGBEATS = 4
AIR = {
    "calm": "",
    "severe turbulence": (
        "[wind]\nsteady_mps = [1.0, 0.0, 0.0]\n"
        "[wind.turbulence]\nintensity_mps = [0.2, 0.2, 0.2]\nlength_scale_m = [1.0, 1.0, 1.0]\n"
        "seed = 3\n"
    ),
}


def run(steps_per_wingbeat: int, air: str) -> tuple[np.ndarray, np.ndarray]:
    """The state after one control step (half a wingbeat) and after `WINGBEATS`."""
    sim = start(steps_per_wingbeat, air)
    sim.step(steps_per_wingbeat // 2)
    first = sim.state
    sim.step(WINGBEATS * steps_per_wingbeat - steps_per_wingbeat // 2)
    return first, sim.state


def table() -> dict[str, list[tuple[int, float, float]]]:
    """Per air: (steps per wingbeat, error after one control step, after 4 wingbeats)."""
    scale = state_scale()
    out: dict[str, list[tuple[int, float, float]]] = {}
    for name, air in AIR.items():
        ref1, ref4 = run(REFERENCE, air)
        rows = []
        for n in STEPS:
            a, b = run(n, air)
            rows.append(
                (
                    n,
                    float(np.max(np.abs(a - ref1) / scale)),
                    float(np.max(np.abs(b - ref4) / scale)),
                )
            )
        out[name] = rows
    return out


def read_rust(path: Path) -> dict[tuple[str, str], list[tuple[int, float, float]]]:
    """`examples/work_precision.rs`' lines by (scheme, air): (evaluations per wingbeat,
    error after one control step, after four wingbeats)."""
    out: dict[tuple[str, str], list[tuple[int, float, float]]] = {}
    for line in path.read_text().splitlines():
        scheme, air, _steps, evals, e1, e4, *_ = line.split()
        out.setdefault((scheme, air), []).append((int(evals), float(e1), float(e4)))
    return out


def plot(
    result: dict[str, list[tuple[int, float, float]]],
    path: Path,
    rust: dict[tuple[str, str], list[tuple[int, float, float]]] | None = None,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True)
    for ax, (name, rows), key in zip(axes, result.items(), ("calm", "severe"), strict=True):
        evals = [4 * n for n, _, _ in rows]
        ax.loglog(
            evals, [e4 for _, _, e4 in rows], "o-", color="C0", label="RK4 uniform, 4 wingbeats"
        )
        ax.loglog(
            evals,
            [e1 for _, e1, _ in rows],
            "o--",
            color="C0",
            alpha=0.5,
            label="RK4 uniform, 1 control step",
        )
        styles = {"rk4-reversal": "C3", "rk3": "C2", "rk5": "C4"}  # reversal: a = 0.57
        for scheme, color in styles.items():
            got = (rust or {}).get((scheme, key))
            if not got:
                continue
            ev = [e for e, _, _ in got]
            ax.loglog(
                ev, [e4 for _, _, e4 in got], "s-", color=color, label=f"{scheme}, 4 wingbeats"
            )
            ax.loglog(
                ev,
                [e1 for _, e1, _ in got],
                "s--",
                color=color,
                alpha=0.5,
                label=f"{scheme}, 1 control step",
            )
        ax.axhline(5.9e-4, color="k", lw=0.8, ls=":", label="uniform RK4, 40 steps, 4 wingbeats")
        ax.axvline(144, color="C3", lw=0.5, ls=":")
        ax.axvline(160, color="k", lw=0.5, ls=":")
        ax.set_xlabel("derivative evaluations per wingbeat")
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max state error (table N units)")
    axes[1].legend(fontsize=6.5, loc="lower left")
    fig.suptitle("Work-precision of the env's integrator")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--png", type=Path, default=None, help="write the diagram here")
    parser.add_argument(
        "--rust", type=Path, default=None, help="output of examples/work_precision.rs to add"
    )
    args = parser.parse_args()
    result = table()
    for name, rows in result.items():
        print(f"{name}: steps/wingbeat, evals/wingbeat, error 1 control step, 4 wingbeats")
        for n, e1, e4 in rows:
            print(f"  {n:4d} {4 * n:5d} {e1:10.2e} {e4:10.2e}")
    if args.png is not None:
        plot(result, args.png, read_rust(args.rust) if args.rust else None)


if __name__ == "__main__":
    main()
