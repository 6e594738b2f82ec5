"""The step grid of the env's integrator: ``model.integration.grid = "uniform" | "reversal"``.

The environments step on the reversal-clustered grid by default (36 steps per wingbeat,
BENCHMARKS.md "Work-precision of the env's integrator"); a model on its own (the
``Simulator`` the analyses use) steps on the uniform grid at 40, and ``grid = "uniform"``
gives the environments their integrator before the reversal grid.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from hawkmoth_gym import ConfigError
from hawkmoth_gym._core import Simulator
from hawkmoth_gym.config import build_config, default_config
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

UNIFORM = {"model__integration__grid": "uniform"}
REVERSAL = {"model__integration__grid": "reversal"}
SHORT = {"gust": "moderate", "max_wingbeats": 6.0}


def integration(**overrides: object) -> dict:
    return json.loads(build_config(None, **overrides))["model"]["integration"]


def test_the_grids_and_their_default_steps() -> None:
    assert default_config()["model"]["integration"] == {
        "grid": "reversal",
        "steps_per_wingbeat": 36,
    }
    assert integration() == {"grid": "reversal", "steps_per_wingbeat": 36}
    assert integration(**UNIFORM) == {"grid": "uniform", "steps_per_wingbeat": 40}
    assert integration(**REVERSAL) == {"grid": "reversal", "steps_per_wingbeat": 36}
    assert integration(**REVERSAL, steps_per_wingbeat=32) == {
        "grid": "reversal",
        "steps_per_wingbeat": 32,
    }
    sim = Simulator()
    assert sim.steps_per_wingbeat == 40
    assert json.loads(sim.config_json())["integration"]["grid"] == "uniform"
    assert Simulator({"integration": {"grid": "reversal"}}).steps_per_wingbeat == 36


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"model__integration__grid": "staggered"}, "model.integration.grid"),
        ({"model__integration__grid": 1}, "model.integration.grid"),
        ({"model__integration__clustering": 0.5}, "model.integration.clustering"),
        ({"steps_per_wingbeat": 27, **REVERSAL}, "model.integration.steps_per_wingbeat"),
        ({"steps_per_wingbeat": 2, **REVERSAL}, "model.integration.steps_per_wingbeat"),
    ],
)
def test_bad_grid_settings_name_their_field(overrides: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_config(None, **overrides)
    assert info.value.field == field


def test_a_control_step_of_any_count_spans_the_grids_next_steps() -> None:
    """Any step count is a valid control period on the reversal grid: five grid steps last
    a different time at each phase (their sum is the grid's, not 5 × the mean step), whole
    half-strokes (18 steps) exactly half a wingbeat."""
    env = HawkmothHoverEnv(gust="none", control_period=5, **REVERSAL)
    env.reset(seed=0)
    env.step(np.zeros(7, dtype=np.float32))
    sim = Simulator({"integration": {"grid": "reversal"}})
    t = sim.trajectory(36, record=["time"])["time"]
    five = np.diff(t[::5])
    assert five.max() / five.min() > 1.2
    assert t[18] == pytest.approx(18 * sim.dt, rel=1e-14, abs=0.0)


def test_a_half_stroke_of_the_reversal_grid_lasts_half_a_wingbeat() -> None:
    sim = Simulator({"integration": {"grid": "reversal"}})
    period = 36 * sim.dt
    out = sim.trajectory(18, record=["time"])
    steps = np.diff(out["time"])
    assert out["time"][-1] == pytest.approx(0.5 * period, rel=1e-14, abs=0.0)
    # clustered: the shortest step (at the reversal) is (1 - a) / (1 + a) = 0.274 of the
    # longest (mid-stroke) with a = 0.57, within the 18-point sampling
    assert 0.27 < steps.min() / steps.max() < 0.32
    assert steps.sum() == pytest.approx(0.5 * period, rel=1e-14, abs=0.0)


@pytest.mark.parametrize("grid", [REVERSAL, {}], ids=["reversal", "uniform"])
def test_single_equals_batched_equals_lanes(grid: dict, against_singles) -> None:
    """The native vector env (groups of four on the lane kernels, one leftover env on the
    scalar path) equals single envs bit for bit, on both grids, across resets."""
    n, seed = 5, 11
    kwargs = {**SHORT, **grid}
    vec = HawkmothVectorEnv(
        num_envs=n, num_threads=2, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs
    )
    singles = [HawkmothHoverEnv(**kwargs) for _ in range(n)]
    rng = np.random.default_rng(5)
    dim = vec.single_action_space.shape[0]
    actions = (rng.uniform(-1, 1, (n, dim)).astype(np.float32) for _ in range(16))
    ends = against_singles(vec, singles, seed, actions)
    assert ends["terminated"] + ends["truncated"] > 0
    vec.close()


def test_the_reversal_grid_is_deterministic() -> None:
    def run() -> list[np.ndarray]:
        env = HawkmothHoverEnv(gust="severe", **REVERSAL)
        out = [env.reset(seed=3)[0]]
        for k in range(6):
            out.append(env.step(np.full(7, 0.1 * k - 0.3, dtype=np.float32))[0])
        return out

    for a, b in zip(run(), run(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_grids_agree_to_the_integrators_accuracy() -> None:
    """The same episode on both grids: the observations differ by the integrators' error
    (both within ~6e-4 U after four wingbeats, BENCHMARKS.md), not by a different model.
    Zero actions, calm air: the hover orbit of each grid's own trim."""
    a = HawkmothHoverEnv(gust="none", **REVERSAL)
    b = HawkmothHoverEnv(gust="none", **UNIFORM)
    oa, ob = a.reset(seed=0)[0], b.reset(seed=0)[0]
    zero = np.zeros(7, dtype=np.float32)
    for _ in range(8):
        oa, ob = a.step(zero)[0], b.step(zero)[0]
    # velocities and rates (entries 0..6) in U and U/c: 1e-3 is ~2x the integrators' error
    assert np.abs(oa[:6] - ob[:6]).max() < 1e-3
