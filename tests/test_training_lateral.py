"""The fast recipe's sideways options: the reward's lateral weights
(``env.reward__lateral_position`` / ``reward__lateral_velocity``) and the denser late
evaluations (``eval.late_from`` / ``eval.late_freq``), where the competence check runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym.training_config import TrainingConfigError, load_config, next_eval_step

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "hawkmoth_gym" / "data" / "configs" / "smoke.toml"


def test_late_evaluations_come_every_late_freq_steps_from_their_fraction_on() -> None:
    cfg = load_config(SMOKE, total_timesteps=1_000_000, eval={"freq": 100_000})
    # off by default: every eval.freq steps, whatever the step the last one ran at
    # (a vector step of 64 envs overshoots the multiple)
    assert next_eval_step(cfg, 0) == 100_000
    assert next_eval_step(cfg, 100_032) == 200_000
    assert next_eval_step(cfg, 699_999) == 700_000
    late = load_config(
        SMOKE,
        total_timesteps=1_000_000,
        eval={"freq": 100_000, "late_from": 0.65, "late_freq": 25_000},
    )
    assert next_eval_step(late, 0) == 100_000
    assert next_eval_step(late, 600_000) == 650_000  # the first late one, at 65 %
    assert next_eval_step(late, 650_010) == 675_000
    assert next_eval_step(late, 675_000) == 700_000
    assert next_eval_step(late, 990_000) == 1_000_000
    # a fraction that is no multiple of late_freq: the first multiple past it
    odd = load_config(
        SMOKE,
        total_timesteps=1_000_000,
        eval={"freq": 100_000, "late_from": 0.61, "late_freq": 25_000},
    )
    assert next_eval_step(odd, 600_000) == 625_000
    # no periodic evaluations at all: none late either
    none = load_config(SMOKE, eval={"freq": 0, "late_from": 0.5})
    assert next_eval_step(none, 0) is None


@pytest.mark.parametrize(
    ("key", "bad"),
    [
        ("late_from", 1.0),
        ("late_from", -0.1),
        ("late_from", True),
        ("late_from", "late"),
        ("late_from", math.nan),
        ("late_freq", 0),
        ("late_freq", 2.5),
        ("late_freq", False),
    ],
)
def test_bad_late_evaluation_keys_are_refused_naming_the_key(key: str, bad) -> None:
    with pytest.raises(TrainingConfigError, match=rf"eval\.{key}"):
        load_config(SMOKE, eval={"late_from": 0.5, key: bad})


def _episode(**options):
    from hawkmoth_gym.env import HawkmothHoverEnv

    env = HawkmothHoverEnv(gust="moderate", max_wingbeats=5, **options)
    env.reset(seed=7)
    rng = np.random.default_rng(1)
    out = []
    for _ in range(8):
        a = rng.uniform(-0.3, 0.3, env.action_space.shape)
        o, r, *_ = env.step(a)
        out.append((o, r))
    return env, out


def test_the_lateral_weights_lower_the_reward_and_leave_the_flight_alone() -> None:
    plain, a = _episode()
    weighted, b = _episode(reward__lateral_position=30.0, reward__lateral_velocity=5.0)
    lower = 0
    for (o1, r1), (o2, r2) in zip(a, b, strict=True):
        np.testing.assert_array_equal(o1, o2)  # the same flight, bit for bit
        # the bounded reward stays in (0, 1]; the extra cost can only lower it
        assert 0.0 < r2 <= r1 <= 1.0
        lower += r2 < r1
    assert lower == len(a)  # a gusty flight is never exactly on the lateral axis' zero
    # the defaults leave the configuration as it was (and its fingerprint)
    assert "lateral_position" not in plain.config["reward"]
    assert "lateral_velocity" not in plain.config["reward"]
    assert weighted.config["reward"]["lateral_position"] == 30.0


@pytest.mark.parametrize("key", ["lateral_position", "lateral_velocity"])
def test_a_negative_lateral_weight_is_refused_naming_the_field(key: str) -> None:
    from hawkmoth_gym import ConfigError
    from hawkmoth_gym.env import HawkmothHoverEnv

    with pytest.raises(ConfigError, match=rf"reward\.{key}"):
        HawkmothHoverEnv(**{f"reward__{key}": -1.0})
    with pytest.raises(ConfigError, match=rf"reward\.{key}"):
        load_config(SMOKE, env={f"reward__{key}": -2.0})


def test_the_airspeed_sensor_appends_the_velocity_relative_to_the_air() -> None:
    from hawkmoth_gym.env import HawkmothHoverEnv

    plain = HawkmothHoverEnv(gust="severe", max_wingbeats=5)
    sensed = HawkmothHoverEnv(gust="severe", max_wingbeats=5, sensors__airspeed=True)
    assert sensed.observation_space.shape[0] == plain.observation_space.shape[0] + 3
    names = sensed.unwrapped.obs_names
    assert list(names[-3:]) == ["airspeed_u", "airspeed_v", "airspeed_w"]
    o1, _ = plain.reset(seed=3)
    o2, _ = sensed.reset(seed=3)
    n = o1.shape[0]
    np.testing.assert_array_equal(o1, o2[:n])
    gust_seen = 0.0
    for _ in range(10):
        a = np.zeros(plain.action_space.shape)
        o1, r1, *_ = plain.step(a)
        o2, r2, *_ = sensed.step(a)
        np.testing.assert_array_equal(o1, o2[:n])  # the same flight, bit for bit
        assert r1 == r2
        # the ground-relative body velocity less the airspeed is the wind in body axes
        gust_seen = max(gust_seen, float(np.abs(o2[:3] - o2[n:]).max()))
    assert gust_seen > 1e-3  # severe gusts show (the wind in U)
    assert "airspeed" not in plain.config["sensors"]
    assert sensed.config["sensors"]["airspeed"] is True


def test_env_by_gust_adds_its_options_to_the_envs_of_its_level() -> None:
    from hawkmoth_gym.training_config import stage_env_options

    stages = [[0.0, "moderate"], [0.5, ["moderate", "moderate", "severe"]]]
    cfg = load_config(
        SMOKE,
        ppo={"n_envs": 6},
        env={"reward__position": 20.0},
        curriculum={"stages": stages},
        env_by_gust={"severe": {"reward__survival": 1.0}},
    )
    base = dict(cfg["env"])  # the smoke config's options and the one above
    assert base["reward__position"] == 20.0
    common, per_env = stage_env_options(cfg, 0)
    assert common == {**base, "gust": "moderate"} and per_env is None
    common, per_env = stage_env_options(cfg, 1)
    assert common == base
    assert (
        per_env
        == [
            {"gust": "moderate"},
            {"gust": "moderate"},
            {"gust": "severe", "reward__survival": 1.0},
        ]
        * 2
    )
    # without the table: the gust levels alone, as before
    plain = load_config(SMOKE, ppo={"n_envs": 6}, curriculum={"stages": stages})
    assert (
        stage_env_options(plain, 1)[1]
        == [
            {"gust": "moderate"},
            {"gust": "moderate"},
            {"gust": "severe"},
        ]
        * 2
    )
    # a stage of one level takes its options into the common ones
    one = load_config(
        SMOKE,
        curriculum={"stages": [[0.0, "severe"]]},
        env_by_gust={"severe": {"reward__survival": 0.5}},
    )
    assert stage_env_options(one, 0)[0]["reward__survival"] == 0.5


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"light": {"reward__survival": 1.0}}, r"env_by_gust\.light.*no training env"),
        ({"severe": 3}, r"env_by_gust\.severe. must be a table"),
        ({"severe": {"gust": "light"}}, r"env_by_gust\.severe\.gust"),
        ({"severe": {"reward__survival": -1.0}}, r"env_by_gust\.severe.*reward\.survival"),
        ({"severe": {"no_such_option": 1}}, r"env_by_gust\.severe"),
    ],
)
def test_bad_env_by_gust_tables_are_refused_naming_the_key(table, match: str) -> None:
    with pytest.raises(TrainingConfigError, match=match):
        load_config(
            SMOKE,
            curriculum={"stages": [[0.0, ["moderate", "severe"]]]},
            env_by_gust=table,
        )
