"""Side-by-side timing of the sensitivity computations: the Python path they replaced
(the reference copy in tests/test_sensitivity.py: finite differences through the
``Simulator.state`` setter and ``diagnostics()``) against the core's kernels
(``_core.monodromy``, ``_core.orbit_jacobians``), in one run, on the same orbits.

- **Floquet matrix**: what ``hawkmoth floquet`` builds — the step-size study (the 8-state
  monodromy at the 6 steps of ``floquet.EPSILONS``) and the 12-state monodromy.
- **Averaged model**: ``linear.cycle_averaged_model()`` (env orbit, 40 steps, 7 actions),
  trim memoised beforehand.
- **Orbit Jacobians**: the 160-step Jacobians of Floquet's cross-check.

Each figure is the best of ``--repeat`` runs (default 7), as wall time and as CPU time of
all the process's threads (on a shared machine the CPU time of the single-thread runs is the
figure that preemption does not inflate). Run:
``.venv/bin/python benches/sensitivity.py [--threads N] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

from hawkmoth_gym.analyses import floquet as F
from hawkmoth_gym.analyses import linear as L
from hawkmoth_gym.analyses.trim import hover_reference

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "test_sensitivity.py"


def _reference():
    spec = importlib.util.spec_from_file_location("sensitivity_reference", REFERENCE)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def best(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Best wall time and best CPU time (all threads of the process) of ``repeat`` runs, s."""
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=os.cpu_count(), help="pool size")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    R = _reference()
    ref = hover_reference()
    L.env_hover(None)  # memoise the env trim: both sides time the sensitivities only
    old_section = R.RefSection(ref)

    def floquet_old() -> None:
        for eps in F.EPSILONS:
            old_section.monodromy(F.REDUCED_STATES, eps)
        old_section.monodromy(F.FULL_STATES, 1e-6)

    def floquet_new(threads: int) -> Callable[[], None]:
        def run() -> None:
            section = F.OrbitSection(ref, threads=threads)
            section.monodromies(F.REDUCED_STATES, F.EPSILONS)
            section.monodromy(F.FULL_STATES, 1e-6)

        return run

    def averaged_new(threads: int) -> Callable[[], None]:
        return lambda: L.cycle_averaged_model(threads=threads)

    def jac_old() -> None:
        sim = ref.simulator()
        R.ref_orbit_jacobians(sim, ref.steps_per_wingbeat, sim.units())

    def jac_new(threads: int) -> Callable[[], None]:
        return lambda: L.orbit_jacobians(ref.simulator(), ref.steps_per_wingbeat, threads=threads)

    rows = [
        ("Floquet matrix (study 6 × 8 states + 12 states)", floquet_old, floquet_new),
        ("averaged model (40 steps, 7 actions)", R.ref_averaged_model, averaged_new),
        ("orbit Jacobians (160 steps, 12 states)", jac_old, jac_new),
    ]
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{now}, {cpu_model()}, {os.cpu_count()} CPUs (load average {load:.1f}), "
        f"best of {args.repeat}; wall time, CPU time of all threads in brackets"
    )
    print(
        f"| computation | Python (before) | core, 1 thread | core, {args.threads} threads "
        "| speed-up: CPU time, 1 thread | speed-up: wall, pool |"
    )
    print("|---|---|---|---|---|---|")
    for name, old, new in rows:
        one, pool = new(1), new(args.threads)
        for fn in (old, one, pool):
            fn()  # warm-up
        (w0, c0), (w1, c1), (wp, cp) = (best(fn, args.repeat) for fn in (old, one, pool))
        print(
            f"| {name} | {w0 * 1e3:.1f} ms ({c0 * 1e3:.1f}) | {w1 * 1e3:.2f} ms ({c1 * 1e3:.2f}) "
            f"| {wp * 1e3:.2f} ms ({cp * 1e3:.2f}) | {c0 / c1:.1f}× | {w0 / wp:.1f}× |"
        )


if __name__ == "__main__":
    main()
