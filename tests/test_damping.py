"""The single-DOF passive-damping experiment (hawkmoth_gym.analyses.damping, MODEL.md §7).

Runs at 40 RK4 steps per wingbeat (the analysis default is 160; the half-lives agree to
< 1 %) over 25 wingbeats, enough for the slowest DOF (v, t_half ≈ 18 wingbeats) to halve.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hawkmoth_gym import contract
from hawkmoth_gym._core import Simulator
from hawkmoth_gym.analyses import damping as D
from hawkmoth_gym.stages import damping as damping_stage

STEPS = 40
WINDOW = 25
CONTRACT_T_HALF_KEYS = contract.DAMPING_T_HALF


@pytest.fixture(scope="module")
def config() -> str:
    return D.damping_config(STEPS)


@pytest.fixture(scope="module")
def result() -> dict:
    return D.run_damping(
        steps_per_wingbeat=STEPS, wingbeats=WINDOW, progress=False, keep_traces=True
    )


def test_config_is_the_sinusoidal_set_with_gravity(config: str) -> None:
    assert 'kind = "sinusoidal"' in config
    assert "gravity = true" in config
    sim = Simulator(config)
    assert sim.steps_per_wingbeat == STEPS
    # t = 0: φ = φ_amp sin 0 = 0, θ = 0, α = α0 + α_amp tanh(C sin(−π/2))/tanh(C) = 45°
    phi, theta, alpha = sim.diagnostics()["right_angles_rad"]
    assert phi == pytest.approx(0.0, abs=1e-12)
    assert theta == 0.0
    assert math.degrees(alpha) == pytest.approx(45.0, abs=1e-9)
    with pytest.raises(ValueError, match="even"):
        D.damping_config(41)


def test_every_dof_is_passively_damped(result: dict) -> None:
    """The study found every single DOF passively damped; so does our model: every run's
    envelope halves within the window, and the response ends well below its start."""
    runs = result["runs"]
    assert len(runs) == 36
    assert result["not_halved"] == []
    for run in runs:
        assert run["t_half"] is not None and 0.0 < run["t_half"] < WINDOW, run
        assert run["final_envelope"] < 0.5 * run["envelope_initial"], run
    for key, value in result["t_half"].items():
        assert value is not None and 0.0 < value < WINDOW, key


def test_summary_is_the_mean_over_runs_and_w_splits_by_direction(result: dict) -> None:
    runs = result["runs"]
    for dof in ("u", "v", "p", "q", "r"):
        mine = [r["t_half"] for r in runs if r["dof"] == dof]
        assert len(mine) == 6
        assert result["t_half"][dof] == pytest.approx(np.mean(mine))
    w_runs = [r for r in runs if r["dof"] == "w"]
    # w > 0 is along +z_sp, downward in NED: descending; w < 0 ascending
    assert {r["vertical"] for r in w_runs if r["initial"] < 0} == {"ascending"}
    assert {r["vertical"] for r in w_runs if r["initial"] > 0} == {"descending"}
    for direction in ("ascending", "descending"):
        mine = [r["t_half"] for r in w_runs if r["vertical"] == direction]
        assert len(mine) == 3
        assert result["t_half"][f"w_{direction}"] == pytest.approx(np.mean(mine))


def test_negative_w_moves_the_body_up(config: str) -> None:
    """Pins the ascending sign: a negative w start raises the body (Z decreases, NED)."""
    _, states, axis = D.simulate("w", -0.2, config, 1)
    assert axis[2] > 0.0  # z_sp points down at the hover attitude
    assert states[STEPS // 4, 2] < 0.0
    _, states, _ = D.simulate("w", +0.2, config, 1)
    assert states[STEPS // 4, 2] > 0.0


@pytest.mark.parametrize("dof", D.DOFS)
def test_constrained_dofs_stay_fixed(dof: str, config: str) -> None:
    """Only the free DOF moves: the other five stroke-plane velocities stay zero — exactly
    for the held translations or rotations, to rounding across the free axis."""
    initial = D.initial_velocities(dof)[2]
    _, states, axis = D.simulate(dof, initial, config, 3)
    a = np.asarray(axis)
    if dof in D.TRANSLATIONS:
        held_rates, free = states[:, 10:13], states[:, 7:10]
        # no rotation at all: angular velocity and attitude exactly as at the start
        assert np.all(held_rates == 0.0)
        assert np.all(states[:, 3:7] == states[0, 3:7])
    else:
        held_rates, free = states[:, 7:10], states[:, 10:13]
        # no translation at all: velocity and position exactly as at the start
        assert np.all(held_rates == 0.0)
        assert np.all(states[:, 0:3] == states[0, 0:3])
    along = free @ a
    across = free - np.outer(along, a)
    assert np.max(np.abs(across)) <= 1e-14 * np.max(np.abs(along))
    # body components the free axis does not touch are exactly zero
    for k in np.flatnonzero(a == 0.0):
        assert np.all(free[:, k] == 0.0)
    # and the free DOF does move
    assert np.ptp(along) > 0.1 * abs(along[0])


def test_unperturbed_responses(result: dict, config: str) -> None:
    """By mirror symmetry the lateral DOFs stay at rest without a start velocity, so only
    u, w, q need the unperturbed response subtracted; theirs moves (gravity, mean forces)."""
    units = Simulator(config).units()
    for dof in ("v", "p", "r"):
        _, states, axis = D.simulate(dof, 0.0, config, 3)
        assert np.max(np.abs(D.dof_response(dof, states, axis, units))) < 1e-12
    base = result["traces"]["baselines"]
    assert set(base) == set(D.BASELINE_SUBTRACTED)
    for dof in D.BASELINE_SUBTRACTED:
        assert np.ptp(base[dof]) > 1e-3, dof
    # the subtracted response starts exactly at the initial velocity
    for run, x in zip(result["runs"], result["traces"]["runs"], strict=True):
        assert x[0] == pytest.approx(run["initial"], abs=1e-12)


def test_json_has_the_contract_keys(result: dict) -> None:
    doc = json.loads(D.to_json(result))
    assert doc["units"] == "wingbeats"
    assert set(doc["t_half"]) == CONTRACT_T_HALF_KEYS
    assert "traces" not in doc
    assert len(doc["runs"]) == 36
    for run in doc["runs"]:
        assert {"dof", "initial", "t_half", "main_frequency_over_f"} <= set(run)
        assert run["dof"] in D.DOFS
        assert isinstance(run["t_half"], float)
        f = run["main_frequency_over_f"]
        assert isinstance(f, float) and D.MIN_CYCLES / WINDOW <= f < STEPS / 2
    initials = {d: sorted(r["initial"] for r in doc["runs"] if r["dof"] == d) for d in D.DOFS}
    assert initials["u"] == [-0.3, -0.2, -0.1, 0.1, 0.2, 0.3]
    assert initials["q"] == [-0.15, -0.1, -0.05, 0.05, 0.1, 0.15]
    assert doc["steps_per_wingbeat"] == STEPS and doc["window_wingbeats"] == WINDOW
    assert doc["kinematics"]["kind"] == "sinusoidal"
    assert doc["gravity"] is True


def test_table_and_plots(result: dict, tmp_path) -> None:
    table = damping_stage.format_table(result)
    for label in ("w ascending", "w descending", "u (x_sp)", "r (z_sp)", "U/c̄"):
        assert label in table
    paths = damping_stage.plot_damping(result, tmp_path / "figs")
    assert sorted(p.name for p in paths) == sorted(f"damping_{d}.png" for d in D.DOFS)
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bare = {k: v for k, v in result.items() if k != "traces"}
    with pytest.raises(ValueError, match="keep_traces"):
        damping_stage.plot_damping(bare, tmp_path)


def test_subset_and_a_window_too_short() -> None:
    """One DOF at a time; a run that does not halve in its window reports None (and the
    JSON stays valid)."""
    short = D.run_damping(steps_per_wingbeat=STEPS, wingbeats=3, progress=False, dofs=["v"])
    assert set(short["t_half"]) == {"v"}
    assert short["t_half"]["v"] is None
    assert len(short["not_halved"]) == 6
    json.loads(D.to_json(short))
    with pytest.raises(ValueError, match="unknown DOF"):
        D.run_damping(dofs=["x"], progress=False)


def test_the_stage_prints_and_writes_json() -> None:
    config = damping_stage.Config(
        steps_per_wingbeat=STEPS, wingbeats=WINDOW, figures=False, progress=False
    )
    result = damping_stage.run(config)
    assert result.exit_code() == 0
    assert "mean t_half per DOF" in result.table()
    (name, text), *rest = result.documents().items()
    assert name == "damping" and not rest
    doc = json.loads(text)
    assert set(doc["t_half"]) == CONTRACT_T_HALF_KEYS
