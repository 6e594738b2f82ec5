"""First flight: the hawkmoth at its (untrimmed) measured hover kinematics, open loop, with
and without the study's `longitudinal_1` disturbance (F_x = 2 W, M_y = 0.1 W c̄ for one
wingbeat). Writes results/first_flight.png and results/first_flight.json.

Run: `.venv/bin/python examples/first_flight.py` (part of `make demo`).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hawkmoth_gym._core import Simulator
from hawkmoth_gym.atomic import save_figure, write_text

OUT = Path("results")
WINGBEATS = 10


def fly(disturbance: str | None) -> dict[str, np.ndarray]:
    sim = Simulator()
    u = sim.units()
    if disturbance:
        sim.add_study_disturbance(disturbance, 0.0)
    n = sim.steps_per_wingbeat * WINGBEATS
    rows = []
    for _ in range(n):
        d = sim.diagnostics()
        y = sim.state
        rows.append(
            [
                d["time_s"] / u["time_s"],
                y[7] / u["velocity_mps"],
                y[9] / u["velocity_mps"],
                y[11] / u["angular_velocity_radps"],
                np.degrees(d["euler_321_rad"][1]),
                y[0] / u["length_m"],
                y[2] / u["length_m"],
                -d["aero_force_body_n"][2] / u["force_n"],
            ]
        )
        sim.step()
    a = np.array(rows)
    keys = ["wingbeats", "u", "w", "q", "pitch_deg", "X", "Z", "lift_over_weight"]
    return {k: a[:, i] for i, k in enumerate(keys)}


def main() -> None:
    OUT.mkdir(exist_ok=True)
    calm, pushed = fly(None), fly("longitudinal_1")
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    panels = [
        ("u", "u (U)"),
        ("w", "w (U)"),
        ("q", "q (U/c̄)"),
        ("pitch_deg", "pitch (°)"),
        ("X", "X (R)"),
        ("Z", "Z (R, down)"),
    ]
    for ax, (key, label) in zip(axes.flat, panels, strict=True):
        ax.plot(calm["wingbeats"], calm[key], label="undisturbed")
        ax.plot(pushed["wingbeats"], pushed[key], label="longitudinal_1 pulse")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (wingbeats)")
    axes[0, 0].legend()
    fig.suptitle("Open-loop flight at the measured (untrimmed) kinematics")
    fig.tight_layout()
    save_figure(fig, OUT / "first_flight.png", dpi=110)
    summary = {
        "wingbeats": WINGBEATS,
        "mean_lift_over_weight_first_wingbeat": float(
            np.mean(calm["lift_over_weight"][calm["wingbeats"] < 1.0])
        ),
        "undisturbed_final": {k: float(calm[k][-1]) for k in ("u", "w", "q", "pitch_deg")},
        "disturbed_final": {k: float(pushed[k][-1]) for k in ("u", "w", "q", "pitch_deg")},
    }
    write_text(OUT / "first_flight.json", json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
