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
import os
import subprocess
import sys

import numpy as np

WORKER = r"""
import json, os, sys, time
import numpy as np
from gymnasium.vector import AutoresetMode
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

class Mix:
    def __init__(self, n, seed):
        self.rng = np.random.default_rng(seed)
        self.left = self.draw(n)
    def draw(self, n):
        lengths = self.rng.integers(10, 41, size=n)
        early = self.rng.random(n) < 0.8
        return np.where(early, lengths, np.iinfo(np.int64).max // 2)
    def tick(self, ended):
        self.left -= 1
        reset = ended | (self.left <= 0)
        if reset.any():
            self.left[reset] = self.draw(int(reset.sum()))
        return reset

work = {}
kw = json.loads(os.environ.get("GUST_AB_KWARGS", "{}"))
for gust in ("none", "moderate", "severe"):
    venv = HawkmothVectorEnv(num_envs=64, gust=gust, autoreset_mode=AutoresetMode.DISABLED, **kw)
    venv.reset(seed=0)
    acts = np.zeros((64, len(venv.action_names)), dtype=np.float32)
    mix = Mix(64, 1)
    def vec(venv=venv, acts=acts, mix=mix):
        for _ in range(5):
            _, _, te, tr, _ = venv.step(acts)
            reset = mix.tick(te | tr)
            if reset.any():
                venv.reset(options={"reset_mask": reset})
        return 5 * 64
    env = HawkmothHoverEnv(gust=gust, **kw)
    env.reset(seed=0)
    act = np.zeros(env.action_space.shape, dtype=np.float32)
    smix = Mix(1, 2)
    def single(env=env, act=act, mix=smix):
        for _ in range(20):
            _, _, te, tr, _ = env.step(act)
            if mix.tick(np.array([te or tr]))[0]:
                env.reset()
        return 20
    work[f"vec64/{gust}"] = vec
    work[f"single/{gust}"] = single
for fn in work.values():
    fn()
print("ready", flush=True)
for line in sys.stdin:
    key, window = line.split()
    fn, window = work[key], float(window)
    done, w0 = 0, time.perf_counter()
    while True:
        done += fn()
        wall = time.perf_counter() - w0
        if wall >= window:
            break
    print(done / wall, flush=True)
"""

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
    pool = {}
    for label, site in wheels:
        env = dict(os.environ, PYTHONPATH=site, GUST_AB_KWARGS=kwargs.get(label, "{}"))
        pool[label] = subprocess.Popen(
            [sys.executable, "-c", WORKER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
    for w in pool.values():
        assert w.stdout is not None and w.stdout.readline().strip() == "ready"
    load0 = os.getloadavg()
    rates: dict[str, dict[str, list[float]]] = {lb: {k: [] for k in KEYS} for lb in labels}
    try:
        for r in range(args.rounds):
            order = labels if r % 2 == 0 else labels[::-1]
            for key in KEYS:
                for lb in order:
                    w = pool[lb]
                    assert w.stdin is not None and w.stdout is not None
                    w.stdin.write(f"{key} {args.window}\n")
                    w.stdin.flush()
                    rates[lb][key].append(float(w.stdout.readline()))
    finally:
        for w in pool.values():
            if w.stdin is not None:
                w.stdin.close()
            w.wait(timeout=60)
    load1 = os.getloadavg()
    print(
        f"{args.rounds} rounds of {args.window} s windows; load average "
        f"{load0[0]:.2f} / {load0[1]:.2f} at the start, {load1[0]:.2f} / {load1[1]:.2f} at the end"
    )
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
