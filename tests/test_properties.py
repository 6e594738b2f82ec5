"""Property tests of the Python surface: hypothesis
fuzzes step() actions, configurations, the state setter and seeds/indices. Every outcome
is a valid result or a HawkmothError subclass, and a rejected call changes nothing.

Fixed budget, derandomized (the same examples on every run, no example database), a few
tens of seconds in all.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hawkmoth_gym import (
    ConfigError,
    HawkmothError,
    InvalidActionError,
    InvalidIndexError,
    InvalidStateError,
)
from hawkmoth_gym._core import BatchEnv, Simulator
from hawkmoth_gym.config import build_config
from hawkmoth_gym.env import HawkmothHoverEnv


def budget(n: int):
    return settings(
        max_examples=n,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


#: Any float, the awkward ones included.
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: Mostly sane floats around the action range, sometimes anything.
ACTION_VALUE = st.one_of(st.floats(-3.0, 3.0), ANY_FLOAT)


# --- step() actions ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def env() -> HawkmothHoverEnv:
    e = HawkmothHoverEnv(gust="severe", max_wingbeats=8)
    e.reset(seed=3)
    return e


def _snapshot(env: HawkmothHoverEnv) -> tuple[bytes, float]:
    pose = env.pose()
    return pose["state"].tobytes(), pose["time_s"]


actions = st.one_of(
    hnp.arrays(np.float64, 7, elements=ACTION_VALUE),
    hnp.arrays(np.float32, 7, elements=st.floats(-3.0, 3.0, width=32)),
    hnp.arrays(
        st.sampled_from([np.float64, np.float32]),
        hnp.array_shapes(min_dims=0, max_dims=3, max_side=8),
        elements=st.floats(-2.0, 2.0, width=32),
    ),
    st.lists(ACTION_VALUE, min_size=0, max_size=9),
)


@budget(300)
@given(action=actions)
def test_step_gives_a_valid_result_or_refuses_and_changes_nothing(env, action) -> None:
    before = _snapshot(env)
    try:
        obs, reward, terminated, truncated, info = env.step(action)
    except HawkmothError as e:
        assert isinstance(e, InvalidActionError), e
        assert _snapshot(env) == before
        return
    a = np.asarray(action, dtype=np.float64)
    assert a.shape == (7,) and np.isfinite(a).all()
    assert obs.shape == (23,) and obs.dtype == np.float32 and np.isfinite(obs).all()
    assert 0.0 < reward <= 1.0  # the bounded reward of the default weights
    assert np.isfinite(info["tilt_deg"]) and np.isfinite(info["position_error_r"])
    if terminated or truncated:
        env.reset()


# --- configurations --------------------------------------------------------------------------

#: Keys whose validation lives in the binding's scope (gust rates are another helper's).
CONFIG_KEYS = [
    "reward__alive",
    "reward__position",
    "reward__action_change",
    "reward__bounded",
    "sensor_noise",
    "sensors__position_noise",
    "latency_wingbeats",
    "max_wingbeats",
    "max_tilt_deg",
    "max_position_error_r",
    "blend_fraction",
    "control_period",
    "action_set",
    "action_ranges__frequency_fraction",
    "randomisation__mass_fraction",
    "frequency_hz",
    "steps_per_wingbeat",
    "colour",
]
CONFIG_VALUES = st.one_of(
    ANY_FLOAT,
    st.floats(-2.0, 200.0),
    st.integers(-(2**70), 2**70),
    st.integers(0, 5000),
    st.booleans(),
    st.none(),
    st.sampled_from(["x", "half_stroke", "wingbeat", "symmetric", "default", ""]),
    st.lists(st.integers(0, 3), max_size=3),
    st.dictionaries(st.sampled_from(["steps", "y"]), st.integers(-5, 10**10), max_size=2),
)


@budget(400)
@given(overrides=st.dictionaries(st.sampled_from(CONFIG_KEYS), CONFIG_VALUES, max_size=4))
def test_build_config_accepts_a_valid_config_or_names_the_problem(overrides) -> None:
    try:
        text = build_config(None, **overrides)
    except HawkmothError as e:
        assert isinstance(e, ConfigError), e
        assert e.field or e.reason, e
        return
    # accepted: it is its own normal form (exact floats) and within the documented bounds
    assert BatchEnv.normalise_config(text) == text
    cfg = json.loads(text)
    assert cfg["reward"]["alive"] > 0
    assert all(0 <= cfg["sensors"][k] <= 100 for k in cfg["sensors"] if k.endswith("_noise"))


@budget(40)
@given(
    overrides=st.fixed_dictionaries(
        {},
        optional={
            "reward__alive": st.floats(1e-3, 1e6),
            "reward__action_change": st.floats(0.0, 1e6),
            "reward__velocity": st.floats(0.0, 1e6),
            "sensor_noise": st.floats(0.0, 100.0),
            "blend_fraction": st.floats(0.01, 1.0),
            "control_period": st.integers(1, 60),
            "latency_wingbeats": st.floats(0.0, 3.0),
        },
    ),
    seed=st.integers(0, 2**64 - 1),
)
def test_a_valid_config_gives_finite_observations_and_bounded_rewards(overrides, seed) -> None:
    env = HawkmothHoverEnv(gust="moderate", max_wingbeats=3, **overrides)
    obs, _ = env.reset(seed=seed)
    alive = env.config["reward"]["alive"]
    rng = np.random.default_rng(seed % 2**32)
    for _ in range(4):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 7))
        assert np.isfinite(obs).all()
        assert 0.0 < reward <= alive
        if terminated or truncated:
            break


# --- the state setter ------------------------------------------------------------------------

STATE_VALUE = st.one_of(st.floats(-2.0, 2.0), ANY_FLOAT, st.floats(-1e4, 1e4))


@budget(400)
@given(state=hnp.arrays(np.float64, 13, elements=STATE_VALUE))
def test_the_state_setter_stores_a_sane_state_or_refuses(state) -> None:
    sim = Simulator()
    sim.step(2)
    before = sim.state
    try:
        sim.state = state
    except HawkmothError as e:
        assert isinstance(e, InvalidStateError), e
        assert e.field
        np.testing.assert_array_equal(sim.state, before)
        return
    s = sim.state
    assert np.isfinite(s).all()
    assert np.linalg.norm(s[3:7]) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm(s[7:10]) <= 1e3 and np.linalg.norm(s[10:13]) <= 1e5
    np.testing.assert_array_equal(
        s[[0, 1, 2, 7, 8, 9, 10, 11, 12]], state[[0, 1, 2, 7, 8, 9, 10, 11, 12]]
    )


# --- seeds and indices -----------------------------------------------------------------------

INTEGERS = st.one_of(
    st.integers(-(2**80), 2**80),
    st.integers(0, 3),
    st.sampled_from([2**64 - 1, 2**64, -1]),
    st.floats(allow_nan=True),
    st.text(max_size=2),
    st.none(),
    st.booleans(),
)


@pytest.fixture(scope="module")
def batch() -> BatchEnv:
    cfg = build_config(None, gust="light", max_wingbeats=3)
    return BatchEnv([cfg, cfg], [0, 1], threads=1, autoreset=False)


@budget(300)
@given(seed=INTEGERS, index=INTEGERS)
def test_seeds_and_indices_are_accepted_or_refused_with_a_typed_error(batch, seed, index) -> None:
    valid_seed = isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**64
    valid_index = isinstance(index, int) and not isinstance(index, bool) and 0 <= index < 2
    try:
        batch.reset([0, seed])
        assert valid_seed
    except ConfigError as e:
        assert not valid_seed and e.field == "seeds[1]"
    try:
        obs = batch.reset_one(index, None if seed is None else seed)
        assert valid_index and (seed is None or valid_seed)
        assert np.isfinite(obs).all()
    except InvalidIndexError as e:
        assert not valid_index and e.field == "index"
    except ConfigError as e:
        assert valid_index and not valid_seed and e.field == "seed"
    try:
        pose = batch.pose(index)
        assert valid_index and math.isfinite(pose["time_s"])
    except InvalidIndexError:
        assert not valid_index
