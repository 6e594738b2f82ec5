"""``HawkmothCruise-v0`` (hawkmoth_gym/cruise.py over rust/env/cruise.rs): Gymnasium's
checker, the single env against the native vector env across autoresets (bit for bit),
the SB3 adapter, determinism under a seed, the open loop's physics and the scheduled LQR's
design."""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import hawkmoth_gym  # noqa: F401  (registers the envs)
from hawkmoth_gym import ConfigError, ConfigTypeError
from hawkmoth_gym._core import TERMINATION_REASONS
from hawkmoth_gym.cruise import (
    CRUISE_OBS_NAMES,
    HawkmothCruiseEnv,
    HawkmothCruiseVectorEnv,
    make_cruise_sb3_vec_env,
)

# Short rough episodes with command changes every 2 wingbeats: they truncate (6 wingbeats
# = 12 steps) or terminate often, and cross steps and ramps.
SHORT = {
    "max_wingbeats": 6,
    "gust": "severe",
    "cruise__segment_wingbeats": 2.0,
    "cruise__ramp_wingbeats": 1.0,
}
INFO_KEYS = ("tilt_deg", "position_error_r", "wingbeats", "diverged", "termination_reason")
same_step_vec = functools.partial(HawkmothCruiseVectorEnv, autoreset_mode=AutoresetMode.SAME_STEP)


def test_gymnasium_checker_passes() -> None:
    env = gym.make("HawkmothCruise-v0", max_wingbeats=5)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_the_observation_ends_with_the_command_and_the_velocity_error() -> None:
    env = HawkmothCruiseEnv(gust="none", cruise__start_speed_mps=2.0)
    names = env.obs_names
    assert tuple(names[-4:]) == CRUISE_OBS_NAMES
    assert env.observation_space.shape == (len(names),) == (27,)
    obs, _ = env.reset(seed=0)
    # the command in U is the start speed; the orbit starts moving at about the command
    i = names.index("speed_command")
    assert obs[i] > 0
    obs2, *_ = env.step(np.zeros(7, np.float32))
    assert obs2[i] == obs[i]  # no change before the first segment ends
    assert obs2[names.index("error_x")] == 0.0
    assert "speed" in TERMINATION_REASONS


def test_bad_sections_are_refused_naming_the_field() -> None:
    with pytest.raises(ConfigTypeError) as e:
        HawkmothCruiseEnv(cruise=None)
    assert e.value.field == "cruise"
    with pytest.raises(ConfigError) as e2:
        HawkmothCruiseEnv(cruise__max_speed_mps=4.0)
    assert e2.value.field == "cruise.max_speed_mps"
    with pytest.raises(ConfigError) as e3:
        HawkmothCruiseEnv(cruise__start_speed_mps=0.7)
    assert e3.value.field == "cruise.start_speed_mps"


def test_vector_equals_single_envs_across_autoresets(against_singles) -> None:
    n, seed = 3, 40
    rng = np.random.default_rng(5)
    vec = same_step_vec(n, num_threads=2, **SHORT)
    singles = [HawkmothCruiseEnv(**SHORT) for _ in range(n)]
    actions = (rng.uniform(-0.6, 0.6, (n, 7)).astype(np.float32) for _ in range(40))
    ends = against_singles(vec, singles, seed, actions, INFO_KEYS)
    assert ends["terminated"] > 0 and ends["truncated"] > 0, ends
    vec.close()


def test_a_seed_determines_the_episode_and_seeds_differ() -> None:
    def rollout(seed: int) -> tuple[np.ndarray, np.ndarray]:
        env = HawkmothCruiseEnv(cruise__segment_wingbeats=3.0, cruise__ramp_wingbeats=1.0)
        obs, _ = env.reset(seed=seed)
        i = env.obs_names.index("speed_command")
        out, commands = [obs], [obs[i]]
        for _ in range(30):
            obs, _, te, tr, _ = env.step(np.zeros(7, np.float32))
            out.append(obs)
            commands.append(obs[i])
            if te or tr:
                break
        return np.stack(out), np.array(commands)

    a, _ = rollout(7)
    b, _ = rollout(7)
    np.testing.assert_array_equal(a, b)
    # other seeds draw other command profiles
    profiles = {tuple(rollout(s)[1].tolist()) for s in (1, 2, 3)}
    assert len(profiles) == 3


def test_the_sb3_adapter_runs_the_cruise_task() -> None:
    venv = make_cruise_sb3_vec_env(2, seed=3, max_wingbeats=2)
    obs = venv.reset()
    assert obs.shape == (2, 27)
    for _ in range(6):
        obs, reward, _done, _infos = venv.step(np.zeros((2, 7), np.float32))
        assert obs.shape == (2, 27) and reward.shape == (2,)
    venv.close()


def test_the_trimmed_open_loop_holds_a_constant_command_without_gusts() -> None:
    """Zero action at a constant 2 m/s command, still air: over the first 10 wingbeats
    (before the unstable orbit's departure grows, |μ| ≤ 2.2 per wingbeat from ~1e-12) the
    mean forward velocity over each 5-wingbeat window is the command within 1 % (the
    orbit's within-wingbeat surge enters a window that is not a whole number of the trim's
    wingbeats by < 0.3 %), and the body stays on the flight line."""
    env = HawkmothCruiseEnv(
        gust="none", cruise__start_speed_mps=2.0, cruise__segment_wingbeats=1000.0
    )
    env.reset(seed=0)
    window_s = 10 * env.unwrapped._core.control_period_s
    xs = [0.0]
    for k in range(1, 21):
        _, _, te, tr, info = env.step(np.zeros(7, np.float32))
        assert not te and not tr
        if k % 10 == 0:
            xs.append(float(info["state"][0]))
            assert info["position_error_r"] < 0.05
    np.testing.assert_allclose(np.diff(xs) / window_s, 2.0, rtol=0.01)
    env.close()


def test_the_scheduled_lqr_is_designed_about_every_trim() -> None:
    """One stabilising discrete LQR per schedule speed (closed-loop spectral radius < 1 at
    the control period), gains and operating points interpolated between them; at a
    schedule speed the interpolation returns that speed's own gain."""
    from hawkmoth_gym.cruise_control import ScheduledLQRController

    cfg = {"cruise": {"schedule_speeds_mps": [0.0, 1.0, 2.0], "max_speed_mps": 2.0}}
    ctrl = ScheduledLQRController.from_env_config(cfg)
    assert list(ctrl.speeds) == [0.0, 1.0, 2.0]
    for d in ctrl.designs:
        assert d.design_info["spectral_radius"] < 1.0
    K, x = ctrl._interp(np.array([1.0, 1.5]))
    np.testing.assert_array_equal(K[0], ctrl.gains[1])
    np.testing.assert_allclose(K[1], 0.5 * (ctrl.gains[1] + ctrl.gains[2]))
    # the operating point's body velocity is the speed seen from the pitched body
    assert x[0, 0] > 0 and ctrl.points[2][0] > ctrl.points[1][0]


def test_a_pickled_cruise_env_continues_bit_for_bit() -> None:
    import pickle

    env = HawkmothCruiseEnv(cruise__segment_wingbeats=2.0, cruise__ramp_wingbeats=1.0)
    env.reset(seed=12)
    rng = np.random.default_rng(1)
    for _ in range(7):
        env.step(rng.uniform(-0.3, 0.3, 7).astype(np.float32))
    copy = pickle.loads(pickle.dumps(env))
    for _ in range(8):
        a = rng.uniform(-0.3, 0.3, 7).astype(np.float32)
        x, y = env.step(a), copy.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]


def test_ramps_pass_through_intermediate_commands_and_steps_do_not() -> None:
    def commands(changes: str) -> np.ndarray:
        env = HawkmothCruiseEnv(
            gust="none",
            max_wingbeats=40,
            cruise__changes=changes,
            cruise__segment_wingbeats=10.0,
            cruise__ramp_wingbeats=5.0,
            cruise__max_speed_error_mps=20.0,
            termination__max_tilt_deg=180.0,
            termination__max_position_error_r=1000.0,
        )
        obs, _ = env.reset(seed=4)
        i = env.obs_names.index("speed_command")
        out = [obs[i]]
        for _ in range(79):
            obs, _, te, tr, _ = env.step(np.zeros(7, np.float32))
            out.append(obs[i])
            if te or tr:
                break
        return np.array(out, dtype=np.float64)

    steps, ramps = commands("steps"), commands("ramps")
    # steps: the command only takes the segment values (constant over 20 control steps)
    assert len(np.unique(steps)) <= 4
    # ramps: 10 control steps of every change lie strictly between its ends
    assert len(np.unique(ramps)) > 4 * 3
    assert np.all(np.abs(np.diff(ramps)) <= np.max(np.abs(np.diff(steps))) + 1e-6)


def test_the_task_spec_names_the_schedules_trim_options_for_cruise_only() -> None:
    """The LQR designs about the same trims the core steps about: the cruise task's spec
    carries the schedule's trim options (forward trims adjust a0 of φ and the frequency,
    pitch free), the hover task's has none."""
    from hawkmoth_gym import _core
    from hawkmoth_gym.config import build_config
    from hawkmoth_gym.cruise import with_cruise

    spec = _core.task_spec(build_config(with_cruise(None)))
    assert spec["cruise_trim"] == {"variables": ["phi_a0", "frequency_hz"], "free_pitch": True}
    assert "cruise_trim" not in _core.task_spec(build_config(None))


def test_common_horizon_rms_judges_both_on_the_steps_both_flew() -> None:
    """Each episode's RMS over the shorter flight (the longer one's later steps left out),
    then the mean over episodes; an episode neither flew counts 0 for both."""
    from hawkmoth_gym.cruise_control import common_horizon_rms

    own, ref = common_horizon_rms([[3.0, 4.0], [1.0], []], [[1.0, 1.0, 10.0], [2.0, 9.0], []])
    assert own == pytest.approx((math.sqrt(12.5) + 1.0 + 0.0) / 3)
    assert ref == pytest.approx((1.0 + 2.0 + 0.0) / 3)
