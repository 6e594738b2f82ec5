"""Does a change move `hawkmoth evaluate` more than the scenario seed does?

Usage: run ``hawkmoth evaluate --controller C --seed S --json DIR/{label}_{C}_{S}.json`` with
two wheels (labels ``before`` and ``after``, e.g. through ``PYTHONPATH``) for several seeds,
then ``python benches/eval_spread.py DIR --before main --after after --seeds 0 1 2 3 4``.

Printed per controller and figure (survival rate, mean RMS position error in R and mean
largest tilt per gust level; mean RMS of the six disturbance sets): the spread across
seeds of the ``before`` wheel (max − min over the seeds), and the change (``after`` −
``before`` at the same seed: median of |change| and the largest |change|).

Seed s runs the gust episodes ``s + 1000·level + k``, k < episodes per level (20): seeds
closer than that share episodes (0 and 1 share 19 of 20), and their spread understates
the scenario sets' — use seeds at least ``--episodes`` apart (0 20 40 …; refused
otherwise). The disturbance sets and calm air are one scenario each, whatever the seed:
their rows say ``unseeded`` (no spread to compare with).
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

CONTROLLERS = ("open-loop", "lqr", "ppo")


def figures(doc: dict) -> dict[str, float]:
    s = doc["summary"]
    out = {"disturbance sets rms R": s["disturbance_sets"]["mean_rms_position_R"]}
    for level, v in s["per_gust_level"].items():
        out[f"{level} survival"] = v["survival_rate"]
        out[f"{level} rms R"] = v["mean_rms_position_R"]
        out[f"{level} tilt deg"] = v["mean_max_tilt_deg"]
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("dir", type=pathlib.Path)
    p.add_argument("--before", default="main")
    p.add_argument("--after", default="after")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 20, 40, 60, 80])
    p.add_argument("--episodes", type=int, default=20, help="gust episodes per level")
    a = p.parse_args()
    gaps = np.diff(sorted(a.seeds))
    if len(gaps) and gaps.min() < a.episodes:
        p.error(f"seeds closer than {a.episodes} share gust episodes: {a.seeds}")
    print(
        "| controller | figure | before, seeds min–max | spread across seeds | "
        "after − before, median abs (largest) | within the spread |"
    )
    print("|---|---|---|---|---|---|")
    for c in CONTROLLERS:
        runs = {
            w: [figures(json.loads((a.dir / f"{w}_{c}_{s}.json").read_text())) for s in a.seeds]
            for w in (a.before, a.after)
        }
        for key in runs[a.before][0]:
            b = np.array([r[key] for r in runs[a.before]])
            d = np.array([r[key] for r in runs[a.after]]) - b
            spread = b.max() - b.min()
            big = np.abs(d).max()
            unseeded = key.startswith(("disturbance", "none "))
            ok = "unseeded" if unseeded else ("yes" if big <= spread or big == 0 else "no")
            print(
                f"| {c} | {key} | {b.min():.3g}–{b.max():.3g} | {spread:.3g} | "
                f"{np.median(np.abs(d)):.3g} ({big:.3g}) | {ok} |"
            )


if __name__ == "__main__":
    main()
