"""The training configuration's throughput of two (or more) wheels, side by side in one run.

Usage (each SITE a directory holding an unpacked hawkmoth-gym wheel, put first on the
workers' ``PYTHONPATH``; run from a directory without a ``hawkmoth_gym`` folder)::

    python benches/gust_ab.py --rounds 8 before=/tmp/before/site after=/tmp/after/site

``--kwargs LABEL='{"model__integration__grid": "reversal"}'`` builds that label's envs
with extra keyword arguments (the same site may appear under two labels).

One worker process per wheel builds, for each gust level ``none``, ``moderate`` and
``severe``, the native vector env at N = 64 (``DISABLED`` autoreset, ended envs reset
through ``reset_mask``) and the single env, both with ``hawkmoth bench``'s episode mix
(80 % of the episodes cut at a seeded uniform 10–40 control steps, the rest running to the
env's own end; zero actions). Then, round after round, the workers measure in turn (the
order alternating) one window of ``--window`` s of each figure. Printed: each wheel's median
and quartiles over the rounds, and each wheel's paired ratio to the first (median and
quartiles of the ratios within a round), with the load average at the start and the end.
"""

from __future__ import annotations

import argparse
import inspect
import os

import numpy as np
from ab import PYTHON, Workers, environment, load_line  # benches/ is the script's folder

from hawkmoth_gym import bench

# The runs of `hawkmoth bench`'s training configuration, as this checkout writes them
# (bench._training_runs, bench._EpisodeMix), executed by every worker under its own wheel.
WORKER = (
    "import json, os\n"
    "import numpy as np\n"
    "from typing import Any, Callable\n"
    "from hawkmoth_gym.env import HawkmothHoverEnv\n"
    "from hawkmoth_gym.vector import HawkmothVectorEnv\n"
    f"EARLY_END_SHARE = {bench.EARLY_END_SHARE!r}\n"
    f"EARLY_END_STEPS = {bench.EARLY_END_STEPS!r}\n"
    + inspect.getsource(bench._EpisodeMix)
    + inspect.getsource(bench._training_runs)
    + """
work = {}
kw = json.loads(os.environ.get("GUST_AB_KWARGS", "{}"))
for gust in ("none", "moderate", "severe"):
    runs = _training_runs(gust, 64, {}, kw)
    work[f"vec64/{gust}"] = runs["vec"]
    work[f"single/{gust}"] = runs["single"]
"""
)

KEYS = tuple(f"{kind}/{g}" for g in ("none", "moderate", "severe") for kind in ("vec64", "single"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("wheels", nargs="+", help="LABEL=SITE")
    p.add_argument(
        "--kwargs",
        action="append",
        default=[],
        metavar="LABEL=JSON",
        help="env keyword arguments of that wheel's envs (e.g. a step grid), repeatable",
    )
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--window", type=float, default=0.5, help="seconds per measurement")
    args = p.parse_args()
    wheels = [w.split("=", 1) for w in args.wheels]
    labels = [w[0] for w in wheels]
    kwargs = dict(k.split("=", 1) for k in args.kwargs)
    workers = Workers(
        {
            label: [
                (
                    PYTHON,
                    WORKER,
                    environment(PYTHONPATH=site, GUST_AB_KWARGS=kwargs.get(label, "{}")),
                )
            ]
            for label, site in wheels
        }
    )
    load0 = os.getloadavg()
    try:
        both = workers.alternate(KEYS, args.rounds, args.window)
    finally:
        workers.close()
    load1 = os.getloadavg()
    rates = {lb: {k: [wall for wall, _ in v] for k, v in r.items()} for lb, r in both.items()}
    print(f"{args.rounds} rounds of {args.window} s windows; {load_line(load0, load1)}")
    for key in KEYS:
        for lb in labels:
            q1, med, q3 = np.quantile(rates[lb][key], [0.25, 0.5, 0.75])
            print(f"  {key} {lb}: median {med:,.0f}/s (quartiles {q1:,.0f}-{q3:,.0f})")
    base = labels[0]
    for lb in labels[1:]:
        for key in KEYS:
            ratios = [a / b for a, b in zip(rates[lb][key], rates[base][key], strict=True)]
            q1, med, q3 = np.quantile(ratios, [0.25, 0.5, 0.75])
            print(f"  {lb}/{base} {key}: paired median {med:.3f}, quartiles {q1:.3f}-{q3:.3f}")


if __name__ == "__main__":
    main()
