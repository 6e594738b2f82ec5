"""Side-by-side timing of the sensitivity computations: the Python path they replaced
(the reference copy in tests/test_sensitivity.py: finite differences through the
``Simulator.state`` setter and ``diagnostics()``) against the core's kernels
(``_core.monodromy``, ``_core.orbit_jacobians``), in one run, on the same orbits.

- **Floquet matrix**: what ``hawkmoth floquet`` builds — the step-size study (the 8-state
  monodromy at the 6 steps of ``floquet.EPSILONS``) and the 12-state monodromy.
- **Averaged model**: ``linear.cycle_averaged_model()`` (env orbit, 40 steps, 7 actions),
  trim memoised beforehand.
- **Orbit Jacobians**: the 160-step Jacobians of Floquet's cross-check.

Each figure is the best of ``--repeat`` runs (default 5). Run:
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


def best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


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
    ap.add_argument("--threads", type=int, default=None, help="pool size (default: CPUs)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    R = _reference()
    ref = hover_reference()
    L.env_hover(None)  # memoise the env trim: both sides time the sensitivities only
    section_old = R.RefSection(ref)
    section_new = F.OrbitSection(ref, threads=args.threads)

    def floquet_old() -> None:
        for eps in F.EPSILONS:
            section_old.monodromy(F.REDUCED_STATES, eps)
        section_old.monodromy(F.FULL_STATES, 1e-6)

    def floquet_new() -> None:
        section_new.monodromies(F.REDUCED_STATES, F.EPSILONS)
        section_new.monodromy(F.FULL_STATES, 1e-6)

    def averaged_new() -> None:
        L.cycle_averaged_model()

    def jac_old() -> None:
        sim = ref.simulator()
        R.ref_orbit_jacobians(sim, ref.steps_per_wingbeat, sim.units())

    def jac_new() -> None:
        L.orbit_jacobians(ref.simulator(), ref.steps_per_wingbeat, threads=args.threads)

    rows = [
        ("Floquet matrix (study: 6 × 8-state, + 12-state)", floquet_old, floquet_new),
        ("averaged model (40 steps, 7 actions)", R.ref_averaged_model, averaged_new),
        ("orbit Jacobians (160 steps, 12 states)", jac_old, jac_new),
    ]
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    threads = args.threads or os.cpu_count()
    print(
        f"{now}, {cpu_model()}, {os.cpu_count()} CPUs, kernel pool {threads} threads, "
        f"best of {args.repeat}"
    )
    print("| computation | Python (before) | core kernels | speed-up |")
    print("|---|---|---|---|")
    for name, old, new in rows:
        old(), new()  # warm-up
        t_old, t_new = best(old, args.repeat), best(new, args.repeat)
        print(f"| {name} | {t_old * 1e3:.1f} ms | {t_new * 1e3:.2f} ms | {t_old / t_new:.0f}× |")


if __name__ == "__main__":
    main()
