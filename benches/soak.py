"""Soak benchmark (``make soak``, not part of ``make test``): the native vector env at
severe gusts with uniform random actions for a fixed wall-clock time, sampling the
process's resident memory (RSS) at regular intervals and checking every observation and
reward for non-finite values.

    python benches/soak.py [--minutes 2] [--envs 64] [--threads N] [--interval 10]
                           [--json results/soak.json]

Prints one line per sample (elapsed s, env steps, episodes, RSS MiB) and a summary: RSS
after the warm-up sample and at the end, its growth, env-steps/s and the non-finite count.
Exits 1 if any value was non-finite or RSS grew by more than ``--max-growth-mib`` after
the warm-up (bounded memory per env is a guarantee: docs/reliability.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from hawkmoth_gym import __version__
from hawkmoth_gym.atomic import write_text
from hawkmoth_gym.vector import HawkmothVectorEnv, default_threads


def rss_mib() -> float:
    """Resident set size of this process in MiB (Linux ``/proc``; else the peak RSS)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0)


def soak(minutes: float, envs: int, threads: int, interval_s: float, seed: int, gust: str) -> dict:
    env = HawkmothVectorEnv(envs, gust=gust, num_threads=threads)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    adim = env.single_action_space.shape[0]
    samples: list[dict] = []
    steps = episodes = nonfinite = 0
    start = time.perf_counter()
    end = start + 60.0 * minutes
    next_sample = start
    while True:
        now = time.perf_counter()
        if now >= next_sample or now >= end:
            samples.append(
                {
                    "elapsed_s": round(now - start, 2),
                    "env_steps": steps,
                    "episodes": episodes,
                    "rss_mib": round(rss_mib(), 2),
                }
            )
            s = samples[-1]
            print(
                f"{s['elapsed_s']:8.1f} s  {steps:>12,} steps  {episodes:>9,} episodes  "
                f"RSS {s['rss_mib']:8.1f} MiB",
                flush=True,
            )
            next_sample += interval_s
            if now >= end:
                break
        actions = rng.uniform(-1.0, 1.0, (envs, adim)).astype(np.float32)
        obs, reward, terminated, truncated, _ = env.step(actions)
        bad = int(np.count_nonzero(~np.isfinite(obs))) + int(np.count_nonzero(~np.isfinite(reward)))
        if bad:
            nonfinite += bad
        steps += envs
        episodes += int(np.count_nonzero(terminated | truncated))
    wall = time.perf_counter() - start
    env.close()
    warm = samples[1] if len(samples) > 2 else samples[0]
    return {
        "version": __version__,
        "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        },
        "envs": envs,
        "threads": threads,
        "gust": gust,
        "seed": seed,
        "minutes": minutes,
        "wall_s": wall,
        "env_steps": steps,
        "episodes": episodes,
        "env_steps_per_s": steps / wall if wall else 0.0,
        "nonfinite_values": nonfinite,
        "rss_warm_mib": warm["rss_mib"],
        "rss_end_mib": samples[-1]["rss_mib"],
        "rss_growth_after_warmup_mib": samples[-1]["rss_mib"] - warm["rss_mib"],
        "rss_max_mib": max(s["rss_mib"] for s in samples),
        "samples": samples,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="soak.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=2.0, help="duration (default: 2)")
    p.add_argument("--envs", type=int, default=64, help="environments in the batch")
    p.add_argument("--threads", type=int, default=None, help="pool threads (default: CPUs)")
    p.add_argument("--interval", type=float, default=10.0, help="seconds between samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gust", default="severe", help="gust level (default: severe)")
    p.add_argument(
        "--max-growth-mib",
        type=float,
        default=32.0,
        help="RSS growth after the warm-up sample that counts as a leak (default: 32)",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the result here")
    a = p.parse_args(argv)
    if a.minutes <= 0 or a.envs < 1 or a.interval <= 0:
        p.error("--minutes and --interval must be positive, --envs at least 1")
    threads = a.threads or default_threads()
    print(
        f"soak: {a.envs} envs, gust {a.gust}, {threads} threads, {a.minutes:g} min, "
        f"random actions (seed {a.seed})",
        flush=True,
    )
    r = soak(a.minutes, a.envs, threads, a.interval, a.seed, a.gust)
    print(
        f"{r['env_steps']:,} env steps, {r['episodes']:,} episodes in {r['wall_s']:.0f} s "
        f"({r['env_steps_per_s']:,.0f} steps/s); RSS {r['rss_warm_mib']:.1f} MiB after "
        f"warm-up -> {r['rss_end_mib']:.1f} MiB at the end "
        f"({r['rss_growth_after_warmup_mib']:+.1f} MiB), max {r['rss_max_mib']:.1f} MiB; "
        f"non-finite values: {r['nonfinite_values']}"
    )
    if a.json is not None:
        write_text(a.json, json.dumps(r, indent=2) + "\n")
        print(f"wrote {a.json}")
    ok = r["nonfinite_values"] == 0 and r["rss_growth_after_warmup_mib"] <= a.max_growth_mib
    if not ok:
        print("soak: FAILED (non-finite values or memory growth)", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
