"""The abdomen action set from Python: spaces and names, the checker,
vector == single, typed errors naming the field, and its authority in the cycle-averaged
control matrix (signs that follow from the geometry)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hawkmoth_gym  # noqa: F401  (registers the envs)
from hawkmoth_gym import ConfigError, InvalidActionError
from hawkmoth_gym.names import ACTION_NAMES

ENV_ID = "HawkmothHover-v0"


def test_abdomen_set_is_registered_with_its_names() -> None:
    names = ACTION_NAMES["abdomen"]
    assert names[:7] == ACTION_NAMES["default"]
    assert names[7:] == ("abdomen_pitch", "abdomen_yaw")
    env = gym.make(ENV_ID, action_set="abdomen").unwrapped
    assert env.action_space.shape == (9,)
    assert env.observation_space.shape == (25,)
    assert env.obs_names[-2:] == ["previous_abdomen_pitch", "previous_abdomen_yaw"]


def test_abdomen_env_passes_the_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(ENV_ID, action_set="abdomen").unwrapped, skip_render_check=True)


def test_zero_abdomen_actions_fly_like_the_default_set() -> None:
    a = gym.make(ENV_ID, action_set="default", gust="severe").unwrapped
    b = gym.make(ENV_ID, action_set="abdomen", gust="severe").unwrapped
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        w = rng.uniform(-0.5, 0.5, 7).astype(np.float32)
        oa, *_ = a.step(w)
        ob, *_ = b.step(np.concatenate([w, [0.0, 0.0]]).astype(np.float32))
        # the 16 base observations (state, phase, target) are bit-identical
        np.testing.assert_array_equal(oa[:16], ob[:16])


def test_abdomen_pitch_turns_the_body_against_it() -> None:
    """Ventral flexion (positive) pitches the body nose-down, dorsal flexion nose-up
    (angular momentum; the pitch angle from the observed gravity direction)."""

    def pitch(action: float) -> float:
        env = gym.make(ENV_ID, action_set="abdomen", gust="none").unwrapped
        env.reset(seed=0)
        a = np.zeros(9, dtype=np.float32)
        a[7] = action
        obs, *_ = env.step(a)
        gx = float(obs[env.obs_names.index("gravity_x")])
        return -float(np.arcsin(np.clip(gx, -1.0, 1.0)))

    base = pitch(0.0)
    assert pitch(1.0) < base - 0.01
    assert pitch(-1.0) > base + 0.01


def test_vector_equals_single_with_a_moving_abdomen() -> None:
    from hawkmoth_gym.vector import HawkmothVectorEnv

    n = 3
    venv = HawkmothVectorEnv(num_envs=n, action_set="abdomen", gust="moderate")
    singles = [gym.make(ENV_ID, action_set="abdomen", gust="moderate").unwrapped for _ in range(n)]
    obs, _ = venv.reset(seed=[10, 11, 12])
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=10 + i)
        np.testing.assert_array_equal(obs[i], o)
    rng = np.random.default_rng(1)
    for _ in range(8):
        act = rng.uniform(-1, 1, (n, 9)).astype(np.float32)
        obs, rew, *_ = venv.step(act)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(act[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r


def test_bad_abdomen_values_raise_typed_errors_naming_the_field() -> None:
    env = gym.make(ENV_ID, action_set="abdomen").unwrapped
    env.reset(seed=0)
    bad = np.zeros(9)
    bad[7] = np.nan
    with pytest.raises(InvalidActionError) as info:
        env.step(bad)
    assert "action[7]" in str(info.value) and "abdomen_pitch" in str(info.value)
    for kwargs, field in [
        ({"action_ranges__abdomen_pitch_deg": 80.0}, "action_ranges.abdomen_pitch_deg"),
        ({"action_ranges__abdomen_yaw_deg": -1.0}, "action_ranges.abdomen_yaw_deg"),
        (
            {"model__abdomen__joint_from_tip_over_length": 1.2},
            "model.abdomen.joint_from_tip_over_length",
        ),
    ]:
        with pytest.raises(ConfigError) as cinfo:
            gym.make(ENV_ID, action_set="abdomen", **kwargs)
        assert cinfo.value.field == field


def test_abdomen_columns_of_the_control_matrix() -> None:
    from hawkmoth_gym.analyses.linear import cycle_averaged_model

    m = cycle_averaged_model(action_set="abdomen", threads=1)
    B = np.asarray(m.B)
    s = {n: i for i, n in enumerate(m.state_names)}
    pitch, yaw = m.action_names.index("abdomen_pitch"), m.action_names.index("abdomen_yaw")
    # pitch: longitudinal only; ventral flexion moves the CM forward under the hinge's lift
    # and pitches nose-down (q-dot < 0)
    assert B[s["q"], pitch] < -1e-3
    for lat in ("v", "p", "r"):
        assert abs(B[s[lat], pitch]) < 1e-9
    # yaw: lateral only, and of the order of the wings' lateral authority
    assert abs(B[s["p"], yaw]) > 0.1 * abs(
        B[s["p"], m.action_names.index("right_stroke_amplitude")]
    )
    for lon in ("u", "w", "q"):
        assert abs(B[s[lon], yaw]) < 1e-9
    # the default set's columns are those of the default model
    d = cycle_averaged_model(action_set="default", threads=1)
    np.testing.assert_array_equal(B[:, :7], np.asarray(d.B))
