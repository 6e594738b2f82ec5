"""Single-environment figures of two (or more) installed wheels, side by side in one run.

Usage (each PYTHON is the interpreter of a venv with a hawkmoth-gym wheel installed)::

    python benches/single_ab.py --rounds 20 LABEL=PYTHON LABEL=PYTHON ...

``--procs`` worker processes per wheel are started once (each builds a ``Simulator`` and a
``HawkmothHoverEnv``, as ``hawkmoth bench`` does); then, round after round, the workers
measure in turn (the order alternating from round to round) one short window of
``--window`` s each of ``Simulator.step(2000)`` (RK4 steps/s, the default model, Rust loop)
and of the env stepped from Python with zero actions (control steps/s): the figures of
``hawkmoth bench``'s ``rk4_steps_per_s_single`` and ``env_steps_per_s_single``. Each window
reports its rate per wall-clock second and per CPU second of the worker (``process_time``:
what other jobs' preemption does not inflate). Printed: the best rate of each wheel, and the
median over the rounds of each wheel's ratio to the first within a round (paired), with the
load average at the start and the end. Run it from a directory without a ``hawkmoth_gym``
folder (the workers must import the installed wheels).
"""

from __future__ import annotations

import argparse
import os
import statistics

from ab import Workers, environment, load_line  # benches/ is the script's folder

WORKER = r"""
import numpy as np
from hawkmoth_gym._core import Simulator
from hawkmoth_gym.env import HawkmothHoverEnv

sim = Simulator()
sim.step(200)
env = HawkmothHoverEnv()
env.reset(seed=0)
action = np.zeros(env.action_space.shape, dtype=np.float32)

def rk4():
    sim.step(2000)
    return 2000

def single():
    for _ in range(50):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return 50

work = {"rk4": rk4, "env": single}
"""

KEYS = ("rk4", "env")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("wheels", nargs="+", help="LABEL=PYTHON")
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--window", type=float, default=0.3, help="seconds per measurement")
    p.add_argument(
        "--procs",
        type=int,
        default=1,
        help="worker processes per wheel (a round's rate is their mean: a process's memory "
        "layout alone moves its rate by ~2 %%)",
    )
    args = p.parse_args()
    wheels = [w.split("=", 1) for w in args.wheels]
    labels = [w[0] for w in wheels]
    workers = Workers(
        {label: [(python, WORKER, environment())] * args.procs for label, python in wheels}
    )
    load0 = os.getloadavg()
    try:
        rates = workers.alternate(KEYS, args.rounds, args.window)
    finally:
        workers.close(timeout=30)
    load1 = os.getloadavg()
    print(
        f"{args.rounds} rounds of {args.window} s windows, {args.procs} process(es) per wheel; "
        + load_line(load0, load1)
    )
    for key in KEYS:
        for lb in labels:
            wall = max(x[0] for x in rates[lb][key])
            cpu = max(x[1] for x in rates[lb][key])
            print(f"  {key} {lb}: best round {wall:,.0f}/s wall, {cpu:,.0f}/s CPU")
    base = labels[0]
    for lb in labels[1:]:
        for key in KEYS:
            for i, kind in enumerate(("wall", "CPU")):
                ratios = sorted(
                    a[i] / b[i] for a, b in zip(rates[lb][key], rates[base][key], strict=True)
                )
                q = len(ratios) // 4
                print(
                    f"  {lb}/{base} {key} ({kind}): paired median {statistics.median(ratios):.3f}, "
                    f"quartiles {ratios[q]:.3f}-{ratios[-1 - q]:.3f}"
                )


if __name__ == "__main__":
    main()
