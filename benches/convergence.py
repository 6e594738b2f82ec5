"""Convergence study of the fixed-step RK4 integrator (the table in BENCHMARKS.md).

Free flight of the default model (measured kinematics, aerodynamics, gravity) from the
hover reference start with a small forward velocity and pitch rate, integrated for
`WINGBEATS` wingbeats at several steps per wingbeat, compared with a run at 2560 steps per
wingbeat (whose own error is below 1e-11). Errors are the largest state difference in
table N units (velocities in U, angular velocities in U/c̄, positions in R, quaternion
components as they are). Run: `.venv/bin/python benches/convergence.py`.
"""

from __future__ import annotations

import numpy as np

from hawkmoth_gym._core import Simulator

WINGBEATS = 4
STEPS = (20, 24, 32, 40, 48, 64, 80, 160, 320)
REFERENCE = 2560


def start(steps_per_wingbeat: int, air: str = "") -> Simulator:
    """The default model (with the TOML ``air``'s wind) at ``steps_per_wingbeat`` uniform
    RK4 steps, at the hover reference start with u = 0.1 m/s and q = 5 rad/s."""
    sim = Simulator(f"{air}[integration]\nsteps_per_wingbeat = {steps_per_wingbeat}\n")
    y = sim.state
    y[7] = 0.1
    y[11] = 5.0
    sim.state = y
    return sim


def run(steps_per_wingbeat: int) -> np.ndarray:
    sim = start(steps_per_wingbeat)
    sim.step(WINGBEATS * steps_per_wingbeat)
    return sim.state


def state_scale() -> np.ndarray:
    """The simulator state's table-N units, element by element (positions in R, quaternion
    components as they are, velocities in U, angular velocities in U/c̄)."""
    units = Simulator().units()
    return np.array(
        [units["length_m"]] * 3
        + [1.0] * 4
        + [units["velocity_mps"]] * 3
        + [units["angular_velocity_radps"]] * 3
    )


def main() -> None:
    scale = state_scale()
    ref = run(REFERENCE)
    print(f"RK4 error after {WINGBEATS} wingbeats (max over the state, table N units)")
    print(f"{'steps/wingbeat':>15} {'error':>10} {'ratio':>7}")
    prev = None
    for n in STEPS:
        err = float(np.max(np.abs(run(n) - ref) / scale))
        ratio = "" if prev is None else f"{prev / err:7.1f}"
        print(f"{n:>15} {err:10.2e} {ratio}")
        prev = err


if __name__ == "__main__":
    main()
