"""The stable-baselines3 adapter (hawkmoth_gym/sb3.py): the SB3 env checker on the single env,
same-step autoreset with ``terminal_observation`` and ``TimeLimit.truncated``, equality with
the Gymnasium vector env, the VecMonitor / VecNormalize wrappers and a tiny PPO run."""

from __future__ import annotations

import functools
import gc
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize  # noqa: E402

from hawkmoth_gym import ConfigError, InvalidActionError  # noqa: E402
from hawkmoth_gym.env import HawkmothHoverEnv  # noqa: E402
from hawkmoth_gym.sb3 import HawkmothSB3VecEnv, make_sb3_vec_env  # noqa: E402
from hawkmoth_gym.vector import HawkmothVectorEnv  # noqa: E402

# Episodes that end by truncation: calm air, zero action, two wingbeats (4 control steps),
# limits wide enough that the untrimmed hover does not terminate first.
TRUNCATING = {"gust": "none", "max_wingbeats": 2}
# Episodes that end by termination: the untrimmed hover tips over 60° within ~4 wingbeats.
# the untrimmed kinematics tip over within a few wingbeats
TERMINATING = {"gust": "none", "hover__trim": False}


def test_sb3_env_checker_passes_on_the_single_env() -> None:
    env = HawkmothHoverEnv()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught] == []


def test_adapter_is_an_sb3_vec_env() -> None:
    venv = make_sb3_vec_env(3, seed=5)
    assert isinstance(venv, VecEnv) and isinstance(venv, HawkmothSB3VecEnv)
    assert venv.num_envs == 3
    assert venv.observation_space.shape == (23,) and venv.action_space.shape == (7,)
    obs = venv.reset()
    assert obs.shape == (3, 23) and obs.dtype == np.float32
    obs, rewards, dones, infos = venv.step(np.zeros((3, 7), np.float32))
    assert obs.shape == (3, 23)
    assert rewards.shape == (3,) and rewards.dtype == np.float32
    assert dones.shape == (3,) and dones.dtype == np.bool_
    assert len(infos) == 3 and all(isinstance(i, dict) for i in infos)
    assert {"tilt_deg", "position_error_r", "wingbeats", "diverged"} <= set(infos[0])
    assert venv.get_attr("reward_term_names") == [venv.reward_term_names] * 3
    assert venv.env_is_wrapped(object) == [False] * 3
    venv.close()


def test_adapter_has_the_gymnasium_envs_config_and_info_mode() -> None:
    venv = make_sb3_vec_env(2, seed=0, gust="light", info="flat")
    env = HawkmothHoverEnv(gust="light", info="flat")
    assert venv.config == env.config and venv.config["gust"] == "light"
    assert venv.info_mode == env.info_mode == "flat"
    venv.close()
    env.close()


def test_adapter_equals_the_gymnasium_vector_env(rng: np.random.Generator) -> None:
    kwargs = {"gust": "severe", "max_wingbeats": 3}
    venv = make_sb3_vec_env(4, seed=17, **kwargs)
    vec = HawkmothVectorEnv(4, autoreset_mode="SameStep", **kwargs)  # the adapter's mode
    np.testing.assert_array_equal(venv.reset(), vec.reset(seed=17)[0])
    ended = 0
    for _ in range(15):
        a = rng.uniform(-1, 1, (4, 7)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(a)
        gobs, grew, term, trunc, ginfo = vec.step(a)
        np.testing.assert_array_equal(obs, gobs)
        np.testing.assert_array_equal(rewards, grew.astype(np.float32))
        np.testing.assert_array_equal(dones, term | trunc)
        for i in range(4):
            assert ("terminal_observation" in infos[i]) == bool(dones[i])
            if dones[i]:
                ended += 1
                np.testing.assert_array_equal(
                    infos[i]["terminal_observation"], ginfo["final_obs"][i]
                )
                assert infos[i]["TimeLimit.truncated"] == bool(trunc[i] and not term[i])
    assert ended > 0


def test_truncated_episodes_report_time_limit_and_terminal_observation() -> None:
    n, seed = 3, 2
    venv = make_sb3_vec_env(n, seed=seed, **TRUNCATING)
    singles = [HawkmothHoverEnv(**TRUNCATING) for _ in range(n)]
    first = venv.reset()
    last = []
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(first[i], env.reset(seed=seed + i)[0])
    for step in range(4):
        obs, _, dones, infos = venv.step(np.zeros((n, 7), np.float32))
        last = [env.step(np.zeros(7)) for env in singles]
        if step < 3:
            assert not dones.any()
            assert all("terminal_observation" not in i for i in infos)
            assert not any(i["TimeLimit.truncated"] for i in infos)
    assert dones.all()
    for i in range(n):
        assert last[i][3] and not last[i][2]  # the single env truncated
        assert infos[i]["TimeLimit.truncated"] is True
        np.testing.assert_array_equal(infos[i]["terminal_observation"], last[i][0])
        # the returned observation is the first of the next episode: the hover reference
        np.testing.assert_array_equal(obs[i], singles[i].reset()[0])
    assert not np.array_equal(infos[0]["terminal_observation"], obs[0])


def test_terminated_episodes_are_not_time_limit_truncated() -> None:
    venv = make_sb3_vec_env(2, seed=0, **TERMINATING)
    venv.reset()
    for _ in range(300):
        _, _, dones, infos = venv.step(np.zeros((2, 7), np.float32))
        if dones.any():
            break
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is False
        assert "terminal_observation" in info
        assert info["tilt_deg"] > 60.0 or info["position_error_r"] > 4.0


def test_seed_sets_the_next_reset() -> None:
    a = make_sb3_vec_env(2, seed=0, gust="severe")
    b = make_sb3_vec_env(2, seed=9, gust="severe")
    assert a.seed(9) == [9, 10]
    np.testing.assert_array_equal(a.reset(), b.reset())
    act = np.full((2, 7), 0.2, np.float32)
    for _ in range(3):
        np.testing.assert_array_equal(a.step(act)[0], b.step(act)[0])
    # other seeds, other gusts
    c, d = make_sb3_vec_env(2, seed=10, gust="severe"), make_sb3_vec_env(2, seed=0, gust="severe")
    c.reset()
    d.reset()
    assert not np.array_equal(c.step(act)[0], d.step(act)[0])


def test_bad_actions_raise() -> None:
    venv = make_sb3_vec_env(2)
    venv.reset()
    bad = np.zeros((2, 7), np.float32)
    bad[1, 4] = np.nan
    with pytest.raises(InvalidActionError, match="env 1"):
        venv.step(bad)
    with pytest.raises(InvalidActionError):
        venv.step(np.zeros((3, 7), np.float32))
    venv.step(np.zeros((2, 7), np.float32))


def test_vec_monitor_records_episodes() -> None:
    venv = VecMonitor(make_sb3_vec_env(2, seed=1, **TRUNCATING))
    venv.reset()
    total = np.zeros(2)
    for _ in range(4):
        _, rewards, dones, infos = venv.step(np.zeros((2, 7), np.float32))
        total += rewards
    assert dones.all()
    for i, info in enumerate(infos):
        assert info["episode"]["l"] == 4
        assert info["episode"]["r"] == pytest.approx(total[i], rel=1e-5)
        assert info["TimeLimit.truncated"] is True


def test_vec_normalize_over_vec_monitor(rng: np.random.Generator) -> None:
    venv = VecNormalize(VecMonitor(make_sb3_vec_env(4, seed=3, gust="severe", max_wingbeats=3)))
    obs = venv.reset()
    assert obs.shape == (4, 23)
    episodes = 0
    for _ in range(60):
        obs, rewards, dones, infos = venv.step(rng.uniform(-1, 1, (4, 7)).astype(np.float32))
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
        assert np.abs(obs).max() <= venv.clip_obs
        for info, done in zip(infos, dones, strict=True):
            if done:
                episodes += 1
                assert "episode" in info
                assert np.isfinite(info["terminal_observation"]).all()
    assert episodes > 0
    assert venv.obs_rms.count > 200  # the running statistics are being fitted
    raw = venv.get_original_obs()
    np.testing.assert_allclose(venv.normalize_obs(raw), obs, rtol=1e-5, atol=1e-5)


@pytest.mark.usefixtures("one_torch_thread")
def test_tiny_ppo_learns_without_error() -> None:
    venv = VecNormalize(VecMonitor(make_sb3_vec_env(4, seed=0, num_threads=1, max_wingbeats=5)))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=64,
        n_epochs=2,
        policy_kwargs={"net_arch": [16]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(256)
    assert model.num_timesteps == 256
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 7)
    assert np.isfinite(action).all()


# --- as SB3's own DummyVecEnv over single envs ------------------------------------------


def _dummy(n: int, seed: int | None, per_env: list[dict] | None = None, **kwargs: Any) -> Any:
    """SB3's DummyVecEnv over ``n`` single envs, seeded as ``make_vec_env(seed=...)``."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    overrides = [{**kwargs, **(per_env[i] if per_env else {})} for i in range(n)]
    venv = DummyVecEnv([functools.partial(HawkmothHoverEnv, **o) for o in overrides])
    if seed is not None:
        venv.seed(seed)
    return venv


def _assert_same_infos(got: list[dict], want: list[dict]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert set(g) == set(w)
        for key, value in w.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(g[key], value)
            else:
                assert g[key] == value, key


def test_adapter_steps_as_dummy_vec_env_across_autoresets(rng: np.random.Generator) -> None:
    n, kwargs = 3, {"gust": "severe", "max_wingbeats": 2.5}
    per_env = [{}, {"gust": "light"}, {"hover__trim": False, "gust": "none"}]
    ours = make_sb3_vec_env(n, seed=11, per_env=per_env, **kwargs)
    theirs = _dummy(n, 11, per_env, **kwargs)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    assert ours.reset_infos == theirs.reset_infos
    done = 0
    for _ in range(14):
        a = rng.uniform(-1, 1, (n, 7)).astype(np.float32)
        o, r, d, i = ours.step(a)
        to, tr, td, ti = theirs.step(a)
        np.testing.assert_array_equal(o, to)
        np.testing.assert_array_equal(r, tr)
        assert r.dtype == tr.dtype and d.dtype == td.dtype
        np.testing.assert_array_equal(d, td)
        _assert_same_infos(i, ti)
        assert ours.reset_infos == theirs.reset_infos
        done += int(d.sum())
    assert done >= n  # every env went through an autoreset
    # a reset() after the episodes continues each random stream, as the single envs do
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    a = np.full((n, 7), 0.3, np.float32)
    np.testing.assert_array_equal(ours.step(a)[0], theirs.step(a)[0])


def test_reset_options_as_dummy_vec_env() -> None:
    n = 2
    options = [{"disturbance": "lateral_2", "disturbance_start_wingbeat": 0.5}, {}]
    ours, theirs = make_sb3_vec_env(n, seed=3), _dummy(n, 3)
    for venv in (ours, theirs):
        venv.set_options(options)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    zero = np.zeros((n, 7), np.float32)
    for _ in range(4):
        np.testing.assert_array_equal(ours.step(zero)[0], theirs.step(zero)[0])
    # the options held for that reset only (SB3 clears them), then one dict for all
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    for venv in (ours, theirs):
        venv.set_options({"initial_perturbation": {"w": 0.1}})
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    with pytest.raises(ConfigError) as info:
        ours.set_options({"disturbance": "sideways"})
    assert info.value.field == "options.disturbance"
    with pytest.raises(ConfigError, match="one dict per environment"):
        ours.set_options([{}])


def test_seed_none_draws_random_episodes_as_sb3() -> None:
    kw = {"gust": "severe"}
    a, b = make_sb3_vec_env(2, **kw), make_sb3_vec_env(2, **kw)
    a.reset()
    b.reset()
    act = np.zeros((2, 7), np.float32)
    oa, ob = a.step(act)[0], b.step(act)[0]
    assert not np.array_equal(oa, ob)
    assert not np.array_equal(oa[0], oa[1])
    seeds = a.seed()  # SB3: a random base seed, then base + i
    assert seeds[1] == seeds[0] + 1 and isinstance(seeds[0], int)
    np.testing.assert_array_equal(a.reset(), make_sb3_vec_env(2, seed=seeds[0], **kw).reset())


def test_get_attr_set_attr_env_method_per_index() -> None:
    per_env = [{"gust": "none"}, {"gust": "severe"}, {"gust": "light", "max_wingbeats": 7}]
    ours = make_sb3_vec_env(3, seed=0, per_env=per_env)
    theirs = _dummy(3, 0, per_env)
    ours.reset()
    theirs.reset()
    assert ours.get_attr("config") == theirs.get_attr("config")
    assert [c["gust"] for c in ours.get_attr("config")] == ["none", "severe", "light"]
    assert ours.get_attr("config", indices=[2])[0]["termination"]["max_wingbeats"] == 7
    assert ours.get_attr("render_mode") == theirs.get_attr("render_mode") == [None] * 3
    assert ours.get_attr("action_names", 1) == theirs.get_attr("action_names", 1)
    assert ours.get_attr("metadata", 0) == theirs.get_attr("metadata", 0)
    for i, spec in enumerate(ours.get_attr("spec")):
        assert spec.id == "HawkmothHover-v0"
        assert gym.make(spec).unwrapped.config == ours.get_attr("config", i)[0]
    for env_i in (ours, theirs):
        with pytest.raises(AttributeError):
            env_i.get_attr("no_such_attribute")
        env_i.set_attr("label", "b", indices=[1])
        assert env_i.get_attr("label", indices=[1]) == ["b"]
        with pytest.raises(AttributeError):
            env_i.get_attr("label", indices=0)
    a = np.full((3, 7), 0.2, np.float32)
    ours.step(a)
    theirs.step(a)
    for idx in (None, 1, [0, 2]):
        got, want = ours.env_method("pose", indices=idx), theirs.env_method("pose", indices=idx)
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g["state"], w["state"])
    # a study disturbance in env 1 only
    before = ours.env_method("pose", indices=[0, 2])
    ours.env_method("set_study_disturbance", "longitudinal_3", indices=[1])
    theirs.env_method("reset", seed=5, options={"disturbance": "longitudinal_3"}, indices=[1])
    got = ours.env_method("reset", seed=5, options={"disturbance": "longitudinal_3"}, indices=[1])
    want = theirs.env_method("pose", indices=[1])
    np.testing.assert_array_equal(
        ours.env_method("pose", indices=[1])[0]["state"], want[0]["state"]
    )
    assert got[0][1] == {}
    for b, g in zip(before, ours.env_method("pose", indices=[0, 2]), strict=True):
        np.testing.assert_array_equal(b["state"], g["state"])
    with pytest.raises(ConfigError, match="indices"):
        ours.get_attr("config", indices=[3])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"num_envs": 3, "per_env": [{}, {}]}, "per_env"),
        ({"num_envs": 2, "per_env": [{}, {}, {}]}, "per_env"),
        ({"num_envs": 2, "per_env": [{}, "severe"]}, "per_env[1]"),
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2.0}, "num_envs"),
        ({"num_envs": 1, "render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_construction_raises_config_error_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        HawkmothSB3VecEnv(**kwargs)
    assert info.value.field == field


# --- SB3's VecEnv wrappers --------------------------------------------------------------


def test_vec_frame_stack_stacks_the_adapters_observations() -> None:
    from stable_baselines3.common.vec_env import VecFrameStack

    raw_env = make_sb3_vec_env(2, seed=0, **TRUNCATING)
    reference = make_sb3_vec_env(2, seed=0, **TRUNCATING)
    venv = VecFrameStack(raw_env, n_stack=3)
    first = venv.reset()
    raw = [reference.reset()]
    assert first.shape == (2, 69)
    np.testing.assert_array_equal(first[:, :46], 0.0)
    np.testing.assert_array_equal(first[:, 46:], raw[0])
    a = np.full((2, 7), 0.1, np.float32)
    for _ in range(3):
        obs, _, dones, _ = venv.step(a)
        raw.append(reference.step(a)[0])
        assert not dones.any()
    np.testing.assert_array_equal(obs, np.concatenate(raw[1:4], axis=1))
    obs, _, dones, infos = venv.step(a)  # the fourth step truncates
    ref_obs, _, _, ref_infos = reference.step(a)
    assert dones.all()
    # the stack restarts from the next episode's first observation ...
    np.testing.assert_array_equal(obs[:, :46], 0.0)
    np.testing.assert_array_equal(obs[:, 46:], ref_obs)
    # ... and the terminal observation is stacked with the two before it
    for i in range(2):
        want = np.concatenate([raw[2][i], raw[3][i], ref_infos[i]["terminal_observation"]])
        np.testing.assert_array_equal(infos[i]["terminal_observation"], want)


def test_images_are_one_frame_per_env_as_dummy_vec_env() -> None:
    n, kw = 2, {"gust": "severe"}
    ours = make_sb3_vec_env(n, seed=4, render_mode="rgb_array", **kw)
    theirs = _dummy(n, 4, render_mode="rgb_array", **kw)
    assert ours.render_mode == theirs.render_mode == "rgb_array"
    assert ours.metadata["render_fps"] == theirs.get_attr("metadata")[0]["render_fps"]
    ours.reset()
    theirs.reset()
    for step in range(2):
        a = np.array([[0.5] * 7, [-0.5] * 7], np.float32) * (1 - 2 * step)
        ours.step(a)
        theirs.step(a)
    got, want = ours.get_images(), theirs.get_images()
    assert len(got) == n
    for g, w in zip(got, want, strict=True):
        assert g.dtype == np.uint8 and g.ndim == 3 and g.shape[2] == 3
        np.testing.assert_array_equal(g, w)
    assert not np.array_equal(got[0], got[1])
    np.testing.assert_array_equal(ours.render(), theirs.render())  # SB3 tiles the frames
    ours.close()
    plain = make_sb3_vec_env(1, seed=0)
    with pytest.warns(UserWarning, match="rgb_array"):
        assert plain.get_images() == [None]


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_vec_video_recorder_writes_an_mp4(tmp_path, monkeypatch) -> None:
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    unraisable: list[Any] = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    venv = VecVideoRecorder(
        VecMonitor(make_sb3_vec_env(2, seed=0, render_mode="rgb_array", gust="severe")),
        str(tmp_path),
        record_video_trigger=lambda step: step == 0,
        video_length=5,
        name_prefix="hover",
    )
    fps = HawkmothHoverEnv(render_mode="rgb_array").metadata["render_fps"]
    assert venv.frames_per_sec == fps
    venv.reset()
    for _ in range(7):
        venv.step(np.zeros((2, 7), np.float32))
    venv.close()
    del venv
    gc.collect()
    videos = list(tmp_path.glob("hover-step-0-to-step-5.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert unraisable == []


# --- the list infos the core makes -------------------------------------------------------


def _converted_step_wait(env: HawkmothSB3VecEnv, actions: np.ndarray) -> tuple:
    """The SB3 step as assembled in Python from the core's arrays, one env at a time (the
    reference for the list the core makes)."""
    obs, reward, terminated, truncated, raw = env._adapter.step(actions)
    convert = env._adapter.info
    dones = terminated | truncated
    time_limit = (truncated & ~terminated).tolist()
    infos = []
    for i in range(env.num_envs):
        info = convert.one(raw, i, bool(dones[i]))
        info["TimeLimit.truncated"] = time_limit[i]
        if raw["reset"][i]:
            info["terminal_observation"] = raw["final_obs"][i]
        infos.append(info)
    return obs.copy(), reward.astype(np.float32), dones, infos


def _makers() -> list[Any]:
    from hawkmoth_gym.cruise import make_cruise_sb3_vec_env
    from hawkmoth_gym.flower import make_flower_sb3_vec_env

    return [make_sb3_vec_env, make_flower_sb3_vec_env, make_cruise_sb3_vec_env]


@pytest.mark.parametrize("task", [0, 1, 2], ids=["hover", "flower", "cruise"])
@pytest.mark.parametrize("info", ["full", "flat", "episode"])
def test_the_list_infos_the_core_makes_are_the_converted_ones(
    task: int, info: str, rng: np.random.Generator, identical: Any
) -> None:
    make = _makers()[task]
    kw = {"max_wingbeats": 2, "gust": "severe", "info": info}
    ours, twin = make(3, seed=5, **kw), make(3, seed=5, **kw)
    identical(ours.reset(), twin.reset())
    ends = 0
    for _ in range(16):
        a = rng.uniform(-1, 1, (3, *ours.action_space.shape)).astype(np.float32)
        got = ours.step(a)
        want = _converted_step_wait(twin, a)
        identical(got, want)
        # the key order too: the single env's keys, TimeLimit.truncated, terminal_observation
        assert [list(d) for d in got[3]] == [list(d) for d in want[3]]
        ends += int(got[2].sum())
    assert ends >= 3


@pytest.mark.parametrize("info", ["full", "flat", "episode"])
def test_the_list_infos_are_dummy_vec_envs_in_types_and_key_order(
    info: str, rng: np.random.Generator, identical: Any
) -> None:
    kw = {"max_wingbeats": 2, "gust": "severe", "info": info}
    ours, theirs = make_sb3_vec_env(2, seed=3, **kw), _dummy(2, 3, **kw)
    identical(ours.reset(), theirs.reset())
    for _ in range(12):
        a = rng.uniform(-1, 1, (2, 7)).astype(np.float32)
        got, want = ours.step(a), theirs.step(a)
        identical(got, want)
        assert [list(d) for d in got[3]] == [list(d) for d in want[3]]
        assert ours.reset_infos == theirs.reset_infos


def test_the_list_infos_keep_sb3s_vec_env_contract() -> None:
    # what SB3's VecEnv contract asks of step_wait (DummyVecEnv's behaviour): a list of
    # one dict per env, TimeLimit.truncated a bool in each, terminal_observation (the
    # final observation) exactly on the envs that are done; VecMonitor reads it
    from stable_baselines3.common.utils import check_for_correct_spaces

    env = make_sb3_vec_env(2, seed=0, max_wingbeats=2)
    check_for_correct_spaces(env, env.observation_space, env.action_space)
    monitor = VecMonitor(env)
    obs = monitor.reset()
    assert obs.shape == (2, *env.observation_space.shape)
    episodes = 0
    for _ in range(10):
        _, reward, dones, infos = monitor.step(np.zeros((2, 7), np.float32))
        assert reward.dtype == np.float32 and dones.dtype == np.bool_
        assert isinstance(infos, list) and len(infos) == 2
        for done, info in zip(dones, infos, strict=True):
            assert isinstance(info["TimeLimit.truncated"], bool)
            assert ("terminal_observation" in info) == bool(done) == ("episode" in info)
            if done:
                final = info["terminal_observation"]
                assert final.dtype == np.float32 and final.shape == env.observation_space.shape
                episodes += 1
    assert episodes >= 2
