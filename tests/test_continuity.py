"""Continuity of the one-wingbeat map across the mirror-symmetric state (docs/continuity.md).

With the effective-angle rate of the rotational force (``aero.rotational_rate =
effective_angle``, the ``study`` preset's reading), ``V α̇`` has a direction-dependent limit
at zero inflow. The held single-DOF experiment (sinusoidal set, body at rest, one DOF free)
brings every strip to zero inflow at each stroke reversal, an instant the RK4 grid
samples, so its roll-rate map jumps at p = 0 by an amount set by the step, not by the
perturbation. The free-flight hover orbit, whose finite differences the Floquet analysis
takes, never reaches zero inflow and stays smooth.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hawkmoth_gym import _core
from hawkmoth_gym.analyses import damping
from hawkmoth_gym.analyses.trim import hover_reference
from hawkmoth_gym.model import ModelSpec


def _held_roll_rate_map(config: str, p0: float) -> float:
    """The roll rate (rad/s, about the p DOF's axis) one wingbeat after a held start at rest
    with roll rate ``p0`` (rad/s)."""
    sim = _core.Simulator(config)
    sim.set_constraint("p")
    axis = np.asarray(sim.dof_axis("p"))
    state = sim.state
    state[10:13] = p0 * axis
    sim.state = state
    sim.step(sim.steps_per_wingbeat)
    return float(sim.state[10:13] @ axis)


def _held_jump(model: ModelSpec, eps: float, steps: int = 160) -> float:
    """``f(+ε) − f(−ε)`` of the held roll-rate map (rad/s)."""
    config = damping.damping_config(steps, model)
    return _held_roll_rate_map(config, eps) - _held_roll_rate_map(config, -eps)


def test_held_roll_map_jumps_by_the_step_with_the_effective_angle_rate() -> None:
    study = ModelSpec.of("study")
    small, tiny = _held_jump(study, 1e-6), _held_jump(study, 1e-8)
    # a jump: 0.155 rad/s at 160 steps whatever ε (a smooth map's difference would be
    # ~2 · 0.9 ε, the wing-spin slope); ε = 1e-6 and 1e-8 agree to the map's
    # linear part, ~1e-5 of it
    assert small > 0.1
    assert tiny == pytest.approx(small, rel=1e-4)
    # O(step): 0.0406 rad/s at 640 steps, 0.261 of the 160-step jump (0.25 for a
    # strictly linear dependence; the logarithm of the near-zero passage adds the rest)
    ratio = _held_jump(study, 1e-8, steps=640) / tiny
    assert 0.2 < ratio < 0.35


@pytest.mark.parametrize("preset", ["study", "default"])
def test_held_roll_map_is_smooth_with_the_wing_spin(preset: str) -> None:
    model = ModelSpec.of(preset, {"aero.rotational_rate": "wing_spin"})
    small, tiny = _held_jump(model, 1e-6), _held_jump(model, 1e-8)
    # linear through zero: the difference scales with ε (measured to 1e-8 relative; the
    # bound leaves room for the rounding of a 1e-8 difference, ~1e-7 of it)
    assert 0.0 < small < 1e-4
    assert small / tiny == pytest.approx(100.0, rel=1e-5)


@pytest.mark.parametrize("preset", ["study", "default"])
def test_hover_orbit_map_is_smooth_across_zero_roll(preset: str) -> None:
    """The Floquet map of the free-flight hover orbit (measured set): its central
    differences in the lateral states converge as ε², with no jump at zero."""
    ref = hover_reference(model=ModelSpec.of(preset))
    mats = _core.monodromy(
        ref.simulator(),
        ["roll", "v", "p", "r"],
        [1e-3, 1e-4, 1e-5, 1e-6],
        steps=ref.steps_per_wingbeat,
    )
    scale = np.abs(mats[2]).max()
    change = [np.abs(a - b).max() / scale for a, b in itertools.pairwise(mats)]
    # second order: each tenth of the step cuts the change a hundredfold (measured 101 for
    # both presets; the study preset's ε² term is 8e-3 of the matrix at ε = 1e-3, the
    # default's 1.4e-7); a jump J would instead make the change grow as J/ε
    assert 50.0 < change[0] / change[1] < 200.0
    assert 50.0 < change[1] / change[2] < 200.0
    assert change[2] < 1e-5
