"""``HawkmothHover-v0`` (hawkmoth_gym/env.py over the Rust task of rust/env/): registration,
configuration, the Gymnasium API contract, seeding, input validation, the physics seen
through observations and rewards, termination, copying and rendering."""

from __future__ import annotations

import copy
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hawkmoth_gym
from hawkmoth_gym import ConfigError, InvalidActionError, _core
from hawkmoth_gym.env import HawkmothHoverEnv

ENV_ID = "HawkmothHover-v0"
# rust/env/reward.rs RewardWeights::default()
DEFAULT_WEIGHTS = {
    "alive": 1.0,
    "position": 1.0,
    "attitude": 1.0,
    "velocity": 1.0,
    "angular_velocity": 1.0,
    "action": 0.01,
    "action_change": 0.05,
    "bounded": True,
}
# Wide termination limits: long episodes whatever the moth does.
LOOSE = {"max_tilt_deg": 180.0, "max_position_error_r": 1e6}
LATERAL = ["v", "p", "r", "gravity_y", "sin_heading", "error_y"]
LONGITUDINAL = ["u", "w", "q", "gravity_x", "gravity_z", "error_x", "error_z"]


def idx(env: HawkmothHoverEnv, *names: str) -> list[int]:
    return [env.obs_names.index(n) for n in names]


def rollout(
    env: HawkmothHoverEnv, actions: np.ndarray, seed: int | None = None
) -> list[tuple[Any, ...]]:
    """Resets (with ``seed``) and steps through ``actions``; stops when the episode ends."""
    out = [env.reset(seed=seed)]
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def same_info(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Two step infos are equal (the true-state arrays element by element)."""
    a, b = dict(a), dict(b)
    return bool(np.array_equal(a.pop("state", None), b.pop("state", None))) and a == b


def assert_same_trajectory(a: list[tuple[Any, ...]], b: list[tuple[Any, ...]]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        if len(x) == 5:
            assert x[1:4] == y[1:4]
            assert same_info(x[4], y[4])


# --- registration and configuration -------------------------------------------------------


def test_make_creates_the_hover_env() -> None:
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, HawkmothHoverEnv)
    assert env.spec is not None and env.spec.id == ENV_ID == hawkmoth_gym.ENV_ID
    assert env.observation_space.shape == (23,)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (7,)
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert info == {}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs.dtype == np.float32 and obs.shape == (23,)
    assert isinstance(reward, float)
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert set(info) == {
        "reward_terms",
        "tilt_deg",
        "position_error_r",
        "wingbeats",
        "diverged",
        "termination_reason",
        "state",
    }
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "path", "value"),
    [
        ({"frequency_hz": 27.0}, ("model", "kinematics", "frequency_hz"), 27.0),
        ({"gust": "severe"}, ("gust",), "severe"),
        ({"reward__position": 2.0}, ("reward", "position"), 2.0),
        ({"control_period": "wingbeat"}, ("control_period",), "wingbeat"),
        ({"control_period": 10}, ("control_period",), {"steps": 10}),
        ({"action_set": "symmetric"}, ("action_set",), "symmetric"),
        ({"max_wingbeats": 3}, ("termination", "max_wingbeats"), 3.0),
        ({"model__wing__mass_mg": 50.0}, ("model", "wing", "mass_mg"), 50.0),
        ({"latency_wingbeats": 0.5}, ("sensors", "latency_wingbeats"), 0.5),
        ({"config": {"blend_fraction": 0.25}}, ("blend_fraction",), 0.25),
    ],
)
def test_keyword_overrides_reach_the_config(kwargs: dict, path: tuple, value: Any) -> None:
    for env in (gym.make(ENV_ID, **kwargs).unwrapped, HawkmothHoverEnv(**kwargs)):
        node = env.config
        for key in path:
            node = node[key]
        assert node == value
        # everything else keeps its default
        assert env.config["blend_fraction"] == (0.25 if "config" in kwargs else 0.5)


def test_control_period_wingbeat_doubles_the_wingbeats_per_step() -> None:
    half = HawkmothHoverEnv(gust="none")
    full = gym.make(ENV_ID, gust="none", control_period="wingbeat").unwrapped
    # 10 steps of the uniform 40-step grid (on the reversal grid 10 steps last a time that
    # depends on the phase)
    steps = HawkmothHoverEnv(gust="none", control_period=10, model__integration__grid="uniform")
    wingbeats = []
    for env in (half, full, steps):
        env.reset(seed=0)
        info = [env.step(np.zeros(7))[4] for _ in range(2)]
        wingbeats.append([i["wingbeats"] for i in info])
    np.testing.assert_allclose(wingbeats[0], [0.5, 1.0])
    np.testing.assert_allclose(wingbeats[1], [1.0, 2.0])
    np.testing.assert_allclose(wingbeats[2], [0.25, 0.5])
    # the wingbeat phase after a half-stroke / a whole stroke: cos ϕ = −1 / +1
    for env, cos_phase in ((half, -1.0), (full, 1.0)):
        env.reset(seed=0)
        obs = env.step(np.zeros(7))[0]
        assert obs[env.obs_names.index("cos_phase")] == pytest.approx(cos_phase, abs=1e-6)


def test_frequency_override_changes_the_wingbeat_period() -> None:
    # the frequency is a trim variable: it holds as given only with the trim off
    env = gym.make(ENV_ID, frequency_hz=27.0, gust="none", hover__trim=False).unwrapped
    env.reset(seed=0)
    env.step(np.zeros(7))
    assert env.pose()["time_s"] == pytest.approx(0.5 / 27.0, rel=1e-9)
    default = HawkmothHoverEnv(gust="none")
    default.reset(seed=0)
    default.step(np.zeros(7))
    f_trim = _core.trim(steps_per_wingbeat=40)["frequency_hz"]
    assert f_trim != pytest.approx(29.46, abs=0.1)
    # the env trims on its own (reversal) grid: 5e-5 of the uniform 40-step trim away
    assert default.pose()["time_s"] == pytest.approx(0.5 / f_trim, rel=1e-4)


def test_gust_override_changes_the_flight() -> None:
    a = np.zeros((4, 7))
    calm = rollout(HawkmothHoverEnv(gust="none", **LOOSE), a, seed=3)
    gusty = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), a, seed=3)
    env = HawkmothHoverEnv()
    lateral = idx(env, *LATERAL)
    assert np.abs(calm[-1][0][lateral]).max() < 1e-6
    assert np.abs(gusty[-1][0][lateral]).max() > 1e-4


def test_action_sets() -> None:
    sym = gym.make(ENV_ID, action_set="symmetric").unwrapped
    assert sym.action_space.shape == (4,)
    assert sym.observation_space.shape == (20,)
    assert sym.action_names == ["frequency", "stroke_amplitude", "stroke_mean", "feathering_mean"]
    assert sym.obs_names[16:] == [f"previous_{n}" for n in sym.action_names]
    ext = HawkmothHoverEnv(action_set="extended")
    assert ext.action_space.shape == (9,) and ext.observation_space.shape == (25,)
    assert ext.action_names[-2:] == ["right_deviation_mean", "left_deviation_mean"]
    # the symmetric set moves both wings alike: a calm flight stays mirror-symmetric
    sym = HawkmothHoverEnv(action_set="symmetric", gust="none", **LOOSE)
    traj = rollout(sym, np.tile([0.3, 0.5, -0.4, 0.2], (5, 1)), seed=0)
    lateral = idx(sym, *LATERAL)
    for step in traj[1:]:
        assert np.abs(step[0][lateral]).max() < 1e-6


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"model__wing__mass_mg": -1}, "model.wing.mass_mg"),
        ({"frequency_hz": 0}, "model.kinematics.frequency_hz"),
        ({"frequency_hz": -5.0}, "model.kinematics.frequency_hz"),
        ({"max_wingbeats": 0}, "termination.max_wingbeats"),
        ({"blend_fraction": 0.0}, "blend_fraction"),
        ({"control_period": 0}, "control_period"),
        ({"sensor_noise": -0.1}, "sensors.velocity_noise"),
        ({"steps_per_wingbeat": 3}, "model.integration.steps_per_wingbeat"),
    ],
)
def test_invalid_values_raise_config_error_naming_the_field(kwargs: dict, field: str) -> None:
    for make in (lambda: gym.make(ENV_ID, **kwargs), lambda: HawkmothHoverEnv(**kwargs)):
        with pytest.raises(ConfigError) as info:
            make()
        assert isinstance(info.value, ValueError)
        assert info.value.field == field
        assert field in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"colour": 3}, "colour"), ({"model__wing__colour": 1}, "colour"), ({"gust": "gale"}, "gale")],
)
def test_unknown_keys_and_values_raise_config_error_naming_them(kwargs: dict, name: str) -> None:
    with pytest.raises(ConfigError, match=name):
        gym.make(ENV_ID, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"frequency_hz": math.nan}, "frequency_hz"),
        ({"reward__position": math.nan}, "reward.position"),
        ({"model__wing__mass_mg": math.inf}, "model.wing.mass_mg"),
    ],
)
def test_non_finite_values_raise_config_error_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        gym.make(ENV_ID, **kwargs)
    assert field in str(info.value)


# --- the Gymnasium API contract ---------------------------------------------------------


def test_gymnasium_env_checker_passes() -> None:
    env = gym.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    messages = [str(w.message) for w in caught]
    # the unbounded observation Box is deliberate; nothing else may be flagged
    unexpected = [m for m in messages if "infinity" not in m]
    assert unexpected == []
    env.close()


def test_observations_and_infos_are_fresh_objects() -> None:
    env = HawkmothHoverEnv(**LOOSE)
    first, _ = env.reset(seed=0)
    kept = first.copy()
    seen = [first]
    infos = []
    for _ in range(3):
        obs, _, _, _, info = env.step(np.zeros(7))
        seen.append(obs)
        infos.append(info)
    seen.append(env.reset(seed=0)[0])
    for i, a in enumerate(seen):
        for b in seen[i + 1 :]:
            assert a is not b
            assert not np.shares_memory(a, b)
    assert infos[0]["reward_terms"] is not infos[1]["reward_terms"]
    # the first observation was not overwritten by later calls
    np.testing.assert_array_equal(first, kept)
    assert not np.array_equal(seen[1], seen[2])


def test_reset_observation_is_the_hover_reference() -> None:
    env = HawkmothHoverEnv(gust="severe")
    # on the trimmed orbit (level, moving with it), on target, heading north, at the start
    # of a downstroke, no action yet
    expected = np.zeros(23, np.float32)
    expected[idx(env, "gravity_z", "cos_heading", "cos_phase")] = 1.0
    # the trim on the env's own step grid (the reversal grid at 36 steps per wingbeat)
    orbit = _core.trim('[integration]\ngrid = "reversal"\n', steps_per_wingbeat=36)
    y0, units = orbit["initial_state"], _core.Simulator(orbit["config"]).units()
    expected[idx(env, "u", "w")] = y0[[7, 9]] / units["velocity_mps"]
    expected[idx(env, "q")] = y0[11] / units["angular_velocity_radps"]
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_allclose(obs, expected, atol=1e-7)
        env.step(np.ones(7))  # the next reset starts over from the same reference


def test_observation_components_are_consistent(rng: np.random.Generator) -> None:
    env = HawkmothHoverEnv(gust="severe", **LOOSE)
    env.reset(seed=5)
    i = {n: k for k, n in enumerate(env.obs_names)}
    for _ in range(12):
        a = rng.uniform(-1.2, 1.2, 7)
        obs, *_ = env.step(a)
        g = obs[[i["gravity_x"], i["gravity_y"], i["gravity_z"]]]
        assert np.linalg.norm(g) == pytest.approx(1.0, abs=1e-6)
        assert obs[i["sin_heading"]] ** 2 + obs[i["cos_heading"]] ** 2 == pytest.approx(1, abs=1e-6)
        assert obs[i["sin_phase"]] ** 2 + obs[i["cos_phase"]] ** 2 == pytest.approx(1, abs=1e-6)
        np.testing.assert_allclose(obs[16:], np.clip(a, -1, 1), rtol=1e-6)
        pose = env.pose()["state"]
        # the gravity direction is the third row of the body→inertial rotation
        w, x, y, z = pose[3:7]
        assert g[2] == pytest.approx(1 - 2 * (x * x + y * y), abs=1e-6)
        assert g[0] == pytest.approx(2 * (x * z - w * y), abs=1e-6)


# --- seeding and determinism --------------------------------------------------------------


def test_same_seed_same_trajectory_different_seed_different_gusts(
    rng: np.random.Generator,
) -> None:
    actions = rng.uniform(-1, 1, (30, 7)).astype(np.float32)
    a = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), actions, seed=11)
    b = rollout(gym.make(ENV_ID, gust="severe", **LOOSE).unwrapped, actions, seed=11)
    assert len(a) == 31
    assert_same_trajectory(a, b)
    c = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), actions, seed=12)
    diff = [np.abs(x[0] - y[0]).max() for x, y in zip(a[1:], c[1:], strict=True)]
    assert diff[0] > 0.0  # the steady wind differs from the first step on
    assert max(diff) > 1e-2


def test_reset_without_seed_continues_the_random_stream(rng: np.random.Generator) -> None:
    actions = rng.uniform(-1, 1, (8, 7))
    env, twin = HawkmothHoverEnv(gust="severe", **LOOSE), HawkmothHoverEnv(gust="severe", **LOOSE)
    first = rollout(env, actions, seed=4)
    rollout(twin, actions, seed=4)
    second = rollout(env, actions)  # reset() without a seed
    assert_same_trajectory(second, rollout(twin, actions))
    # a new episode draws new gusts rather than repeating the first
    assert not np.array_equal(first[-1][0], second[-1][0])
    # a seeded reset restarts the stream
    assert_same_trajectory(rollout(env, actions, seed=4), first)


def test_unseeded_envs_draw_different_episodes() -> None:
    actions = np.zeros((4, 7))
    a = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), actions)
    b = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), actions)
    assert not np.array_equal(a[-1][0], b[-1][0])


# --- bad inputs ---------------------------------------------------------------------------


def _bad_action(kind: str) -> Any:
    a = np.zeros(7, dtype=np.float32)
    if kind in ("nan", "inf", "-inf"):
        a[2] = float(kind)
        return a
    return {
        "short": np.zeros(6, np.float32),
        "long": np.zeros(8, np.float32),
        "batched": np.zeros((1, 7), np.float32),
        "scalar": np.float32(0.0),
        "string": "0000000",
        "complex": np.zeros(7, np.complex64),
    }[kind]


@pytest.mark.parametrize(
    "kind",
    [
        *("nan", "inf", "-inf"),
        *("short", "long", "batched", "scalar"),
        *("string", "complex"),
    ],
)
def test_bad_actions_raise_and_change_nothing(kind: str, rng: np.random.Generator) -> None:
    actions = rng.uniform(-1, 1, (6, 7))
    env = HawkmothHoverEnv(gust="severe", **LOOSE)
    reference = HawkmothHoverEnv(gust="severe", **LOOSE)
    env.reset(seed=9)
    reference.reset(seed=9)
    for a in actions[:3]:
        env.step(a)
        reference.step(a)
    with pytest.raises(InvalidActionError) as info:
        env.step(_bad_action(kind))
    assert isinstance(info.value, ValueError)
    if kind in ("nan", "inf", "-inf"):
        assert "action[2]" in str(info.value) and "right_stroke_mean" in str(info.value)
    for a in actions[3:]:
        got, want = env.step(a), reference.step(a)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1:4] == want[1:4] and same_info(got[4], want[4])


def test_out_of_range_actions_are_clipped() -> None:
    a = HawkmothHoverEnv(gust="none", **LOOSE)
    b = HawkmothHoverEnv(gust="none", **LOOSE)
    big = np.array([5, -3, 2, -9, 1.5, -1.01, 100], dtype=np.float64)
    ta = rollout(a, np.tile(big, (3, 1)), seed=0)
    tb = rollout(b, np.tile(np.clip(big, -1, 1), (3, 1)), seed=0)
    assert_same_trajectory(ta, tb)
    np.testing.assert_array_equal(ta[-1][0][16:], np.clip(big, -1, 1))


def test_list_actions_are_accepted() -> None:
    a, b = HawkmothHoverEnv(gust="none"), HawkmothHoverEnv(gust="none")
    a.reset(seed=0)
    b.reset(seed=0)
    act = [0.1, -0.2, 0.3, 0.0, 0.5, -0.5, 0.2]
    np.testing.assert_array_equal(a.step(act)[0], b.step(np.array(act, np.float64))[0])


# --- physics through the env --------------------------------------------------------------


def test_zero_action_calm_hover_is_mirror_symmetric() -> None:
    env = HawkmothHoverEnv(gust="none")
    traj = rollout(env, np.zeros((6, 7)), seed=0)
    assert len(traj) == 7  # none of these steps ended the episode
    lateral, longitudinal = idx(env, *LATERAL), idx(env, *LONGITUDINAL)
    for obs, *_ in traj[1:]:
        np.testing.assert_allclose(obs[lateral], 0.0, atol=1e-7)
    # while the longitudinal motion is well under way (the hover is not trimmed to rest)
    assert np.abs(traj[-1][0][longitudinal]).max() > 1e-2


def test_asymmetric_stroke_amplitude_rolls_the_moth() -> None:
    right_strong = np.array([0, 0.5, 0, 0, -0.5, 0, 0], dtype=np.float32)
    left_strong = np.array([0, -0.5, 0, 0, 0.5, 0, 0], dtype=np.float32)
    env = HawkmothHoverEnv(gust="none")
    a = rollout(env, np.tile(right_strong, (4, 1)), seed=0)
    b = rollout(HawkmothHoverEnv(gust="none"), np.tile(left_strong, (4, 1)), seed=0)
    p, gy = env.obs_names.index("p"), env.obs_names.index("gravity_y")
    rolls = np.array([s[0][p] for s in a[1:]])
    # the stronger right wing lifts the right side: negative roll rate, growing bank
    assert (rolls < -1e-2).all()
    assert a[-1][0][gy] < -0.1
    # mirror image: lateral components change sign, longitudinal ones stay
    lateral, longitudinal = idx(env, *LATERAL), idx(env, *LONGITUDINAL)
    for x, y in zip(a[1:], b[1:], strict=True):
        np.testing.assert_allclose(y[0][lateral], -x[0][lateral], rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(y[0][longitudinal], x[0][longitudinal], rtol=1e-4, atol=1e-6)


def _recombine(terms: dict[str, float], weights: dict[str, Any]) -> float:
    cost = sum(weights[k] * v for k, v in terms.items())
    if weights.get("bounded", True):
        return weights["alive"] / (1.0 + cost)
    return weights["alive"] - cost


def test_reward_terms_recombine_with_the_documented_weights(rng: np.random.Generator) -> None:
    env = HawkmothHoverEnv(gust="severe", **LOOSE)
    assert env.config["reward"] == DEFAULT_WEIGHTS
    assert env.reward_term_names == list(DEFAULT_WEIGHTS)[1:-1]
    for _, reward, _, _, info in rollout(env, rng.uniform(-1, 1, (15, 7)), seed=2)[1:]:
        assert set(info["reward_terms"]) == set(env.reward_term_names)
        assert reward == pytest.approx(_recombine(info["reward_terms"], DEFAULT_WEIGHTS), abs=1e-9)
        assert all(v >= 0.0 for v in info["reward_terms"].values())
        assert 0.0 < reward <= DEFAULT_WEIGHTS["alive"]  # bounded: staying alive pays


def test_reward_follows_custom_weights(rng: np.random.Generator) -> None:
    custom = {
        "alive": 0.5,
        "position": 2.0,
        "attitude": 0.0,
        "velocity": 3.0,
        "angular_velocity": 0.25,
        "action": 1.0,
        "action_change": 0.0,
        "bounded": False,
    }
    kwargs = {f"reward__{k}": v for k, v in custom.items()}
    env = gym.make(ENV_ID, gust="severe", **LOOSE, **kwargs).unwrapped
    base = HawkmothHoverEnv(gust="severe", **LOOSE)
    actions = rng.uniform(-1, 1, (10, 7))
    weighted, unweighted = rollout(env, actions, seed=1), rollout(base, actions, seed=1)
    for x, y in zip(weighted[1:], unweighted[1:], strict=True):
        # the weights change the reward only, not the flight or the terms
        np.testing.assert_array_equal(x[0], y[0])
        assert x[4]["reward_terms"] == y[4]["reward_terms"]
        assert x[1] == pytest.approx(_recombine(x[4]["reward_terms"], custom), abs=1e-9)
        assert x[1] != pytest.approx(y[1])


def test_reward_terms_measure_the_state(rng: np.random.Generator) -> None:
    env = HawkmothHoverEnv(gust="severe", **LOOSE)
    i = {n: k for k, n in enumerate(env.obs_names)}
    obs, _ = env.reset(seed=8)
    prev = np.zeros(7)
    for _ in range(10):
        a = rng.uniform(-1.5, 1.5, 7)
        obs, _, _, _, info = env.step(a)
        t = info["reward_terms"]
        clipped = np.clip(a, -1, 1)
        vel = obs[[i["u"], i["v"], i["w"]]].astype(float)
        omega = obs[[i["p"], i["q"], i["r"]]].astype(float)
        err = obs[[i["error_x"], i["error_y"], i["error_z"]]].astype(float)
        assert t["position"] == pytest.approx(info["position_error_r"] ** 2, rel=1e-12)
        assert t["position"] == pytest.approx(err @ err, rel=1e-5, abs=1e-12)
        assert t["attitude"] == pytest.approx(math.radians(info["tilt_deg"]) ** 2, rel=1e-9)
        assert math.degrees(math.acos(obs[i["gravity_z"]])) == pytest.approx(
            info["tilt_deg"], abs=1e-2
        )
        assert t["velocity"] == pytest.approx(vel @ vel, rel=1e-5, abs=1e-12)
        assert t["angular_velocity"] == pytest.approx(omega @ omega, rel=1e-5, abs=1e-12)
        assert t["action"] == pytest.approx(np.mean(clipped**2), rel=1e-12)
        assert t["action_change"] == pytest.approx(np.mean((clipped - prev) ** 2), rel=1e-12)
        prev = clipped


# --- termination and truncation -----------------------------------------------------------


def test_termination_follows_the_limits() -> None:
    # (the untrimmed kinematics tip over within a few wingbeats)
    env = HawkmothHoverEnv(gust="none", max_tilt_deg=20.0, hover__trim=False)
    traj = rollout(env, np.zeros((50, 7)), seed=0)
    *running, last = traj[1:]
    assert last[2] is True and last[3] is False
    assert last[4]["tilt_deg"] > 20.0 and not last[4]["diverged"]
    assert all(s[4]["tilt_deg"] <= 20.0 and not s[2] for s in running)
    assert len(running) >= 1
    env = HawkmothHoverEnv(
        gust="none", max_position_error_r=0.1, max_tilt_deg=180.0, hover__trim=False
    )
    *running, last = rollout(env, np.zeros((50, 7)), seed=0)[1:]
    assert last[2] and last[4]["position_error_r"] > 0.1
    assert all(s[4]["position_error_r"] <= 0.1 for s in running)


def test_truncation_at_the_time_limit() -> None:
    env = HawkmothHoverEnv(gust="none", max_wingbeats=2)
    traj = rollout(env, np.zeros((50, 7)), seed=0)
    assert len(traj) == 1 + 4  # two wingbeats of half-stroke control steps
    assert [s[3] for s in traj[1:]] == [False, False, False, True]
    assert not any(s[2] for s in traj[1:])
    assert traj[-1][4]["wingbeats"] == pytest.approx(2.0)
    env = HawkmothHoverEnv(gust="none", max_wingbeats=2, control_period="wingbeat")
    assert len(rollout(env, np.zeros((50, 7)), seed=0)) == 1 + 2


def test_default_limits_end_an_untrimmed_hover() -> None:
    env = HawkmothHoverEnv(gust="none", hover__trim=False)
    traj = rollout(env, np.zeros((300, 7)), seed=0)
    last = traj[-1]
    assert last[2] and not last[3]
    assert last[4]["tilt_deg"] > 60.0 or last[4]["position_error_r"] > 4.0


# --- sensors ------------------------------------------------------------------------------


def test_latency_delays_the_body_observation(rng: np.random.Generator) -> None:
    actions = rng.uniform(-1, 1, (10, 7))
    delayed = rollout(HawkmothHoverEnv(gust="severe", latency_wingbeats=1.0, **LOOSE), actions, 6)
    prompt = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), actions, 6)
    body = slice(0, 14)  # velocities, rates, gravity, heading, position error
    # one wingbeat is two control steps; before that the sensors still see the start
    for k in range(1, 11):
        want = prompt[k - 2][0][body] if k >= 2 else prompt[0][0][body]
        np.testing.assert_array_equal(delayed[k][0][body], want)
        # the phase and the previous action are not delayed, nor are the dynamics
        np.testing.assert_array_equal(delayed[k][0][14:], prompt[k][0][14:])
        assert same_info(delayed[k][4], prompt[k][4])


def test_sensor_noise_perturbs_only_the_sensed_components(rng: np.random.Generator) -> None:
    actions = rng.uniform(-1, 1, (20, 7))
    noisy = rollout(HawkmothHoverEnv(gust="severe", sensor_noise=0.01, **LOOSE), actions, 6)
    clean = rollout(HawkmothHoverEnv(gust="severe", **LOOSE), actions, 6)
    again = rollout(HawkmothHoverEnv(gust="severe", sensor_noise=0.01, **LOOSE), actions, 6)
    assert_same_trajectory(noisy, again)  # seeded noise
    diff = np.array([n[0] - c[0] for n, c in zip(noisy[1:], clean[1:], strict=True)])
    assert 0.006 < diff[:, :14].std() < 0.014
    np.testing.assert_array_equal(diff[:, 14:], 0.0)
    for n, c in zip(noisy[1:], clean[1:], strict=True):
        assert n[1] == c[1]  # the reward sees the true state


# --- robustness ---------------------------------------------------------------------------


def test_long_severe_gust_random_rollout_stays_finite(rng: np.random.Generator) -> None:
    env = HawkmothHoverEnv(gust="severe")
    env.reset(seed=123)
    episodes = 0
    for _ in range(1500):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 7))
        assert np.isfinite(obs).all()
        assert math.isfinite(reward)
        assert all(math.isfinite(v) for v in info["reward_terms"].values())
        assert not info["diverged"]
        if terminated or truncated:
            episodes += 1
            obs, _ = env.reset()
            assert np.isfinite(obs).all()
    assert episodes > 10


# Regression test (a fixed bug): rust/sim.rs `Simulator::step` once accepted a finite-but-
# blown-up state with a zero
# quaternion, see test_simulator.py; rust/env/ `HoverEnv::step`/`evaluate`/`observe` then
# report it): with a coarse but valid integration step the simulation blows up and the env
# returns observations with inf/NaN (velocities ~1e199 m/s cast to float32, a zero-quaternion
# attitude) and a NaN or ~-1e196 reward, sometimes with `diverged` still False, instead of
# ending the episode with info["diverged"] True and a finite observation and reward.
@pytest.mark.parametrize(
    ("kwargs", "random_actions"),
    [
        ({"steps_per_wingbeat": 4, "gust": "severe"}, True),
        (
            {
                "steps_per_wingbeat": 4,
                "gust": "none",
                "model__body__head__mass_mg": 0.001,
                "model__body__thorax__mass_mg": 0.001,
                "model__body__abdomen__mass_mg": 0.001,
                "hover__trim": False,
            },
            False,
        ),
    ],
    ids=["coarse-step", "tiny-body"],
)
def test_a_diverging_simulation_ends_the_episode_without_nan(
    kwargs: dict, random_actions: bool
) -> None:
    env = HawkmothHoverEnv(max_wingbeats=500, **LOOSE, **kwargs)
    env.reset(seed=1)
    actions = np.random.default_rng(0).uniform(-1, 1, (1000, 7))
    if not random_actions:
        actions[:] = 0.0
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        assert np.isfinite(obs).all(), obs
        assert math.isfinite(reward)
        if terminated or truncated:
            break
    assert terminated and info["diverged"]
    # the episode can be restarted
    obs, _ = env.reset()
    assert np.isfinite(obs).all()


# --- copying and rendering ----------------------------------------------------------------


def test_deepcopy_continues_identically_and_independently(rng: np.random.Generator) -> None:
    env = HawkmothHoverEnv(gust="severe", max_wingbeats=4, **LOOSE)
    env.reset(seed=21)
    for a in rng.uniform(-1, 1, (3, 7)):
        env.step(a)
    twin = copy.deepcopy(env)
    assert twin._core is not env._core
    actions = rng.uniform(-1, 1, (12, 7))
    for a in actions[:5]:  # to the end of the episode (truncation after 8 steps)
        x, y = env.step(a), twin.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4] and same_info(x[4], y[4])
    assert x[3]  # truncated
    # the next episode continues the same random stream in both
    assert_same_trajectory(rollout(env, actions[5:]), rollout(twin, actions[5:]))
    # independence: stepping the copy does not move the original
    before = env.pose()["state"]
    twin.reset(seed=0)
    twin.step(actions[0])
    np.testing.assert_array_equal(env.pose()["state"], before)


def test_render_rgb_array_shows_the_wings_moving() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array", gust="none")
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray)
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    assert first.shape[0] > 100 and first.shape[1] > 100
    assert first.std() > 1.0  # something was drawn
    env.step(np.zeros(7))  # a half-stroke later the wings are at the other end
    second = env.render()
    assert second.shape == first.shape
    assert (second != first).any(axis=2).mean() > 0.01
    env.close()


def test_render_without_a_render_mode() -> None:
    env = HawkmothHoverEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        HawkmothHoverEnv(render_mode="ascii")


def test_pickling_reproduces_the_episode_exactly() -> None:
    import pickle

    env = HawkmothHoverEnv(gust="severe")
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(7):
        env.step(rng.uniform(-1, 1, 7).astype(np.float32))
    env.reset()  # a continued random stream, not a seeded one
    for _ in range(5):
        env.step(rng.uniform(-1, 1, 7).astype(np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = rng.uniform(-1, 1, 7).astype(np.float32)
        first, second = env.step(a), clone.step(a)
        assert np.array_equal(first[0], second[0])
        assert first[1:4] == second[1:4]
    env.reset()
    clone.reset()
    assert np.array_equal(env.step(np.zeros(7))[0], clone.step(np.zeros(7))[0])


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"model__wing__mass_mg": "heavy"}, "model.wing.mass_mg"),
        ({"reward__bounded": 3}, "reward.bounded"),
        ({"hover__variables": ["phi_a0", "beta"]}, "hover.variables[1]"),
    ],
)
def test_wrongly_typed_values_name_their_field(overrides: dict, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        HawkmothHoverEnv(**overrides)
    assert err.value.field == field
