"""The native vector env (hawkmoth_gym/vector.py over rust/batch.rs): ``make_vec``, same-step
autoreset against N single envs step by step, independence of threads and batch size,
seeding, input validation, fresh buffers, and memory over a long run."""

from __future__ import annotations

import copy
import functools
import json
import os
import pickle
import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from hawkmoth_gym import ConfigError, InvalidActionError, InvalidIndexError
from hawkmoth_gym._core import BatchEnv
from hawkmoth_gym.config import build_config
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

ENV_ID = "HawkmothHover-v0"
INFO_KEYS = ("tilt_deg", "position_error_r", "wingbeats", "diverged")
# The same-step mode (the SB3 adapter's): final observations in the infos. The other modes
# are compared with Gymnasium's SyncVectorEnv in test_autoreset.py.
same_step_vec = functools.partial(HawkmothVectorEnv, autoreset_mode=AutoresetMode.SAME_STEP)


def actions_for(rng: np.random.Generator, steps: int, n: int, k: int = 7) -> np.ndarray:
    return rng.uniform(-1, 1, (steps, n, k)).astype(np.float32)


def run(vec: HawkmothVectorEnv, seed: Any, actions: np.ndarray) -> list[tuple[Any, ...]]:
    out: list[tuple[Any, ...]] = [vec.reset(seed=seed)]
    out.extend(vec.step(a) for a in actions)
    return out


def assert_same_rows(a: list, b: list, rows: slice | None = None) -> None:
    """Two runs agree (on ``rows``): observations, rewards, flags and final observations."""
    rows = rows or slice(None)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0][rows], y[0][rows])
        if len(x) == 2:
            continue
        for k in (1, 2, 3):
            np.testing.assert_array_equal(x[k][rows], y[k][rows])
        for key in INFO_KEYS:
            if key in x[4] or key in y[4]:  # absent when every env was reset in the step
                np.testing.assert_array_equal(x[4][key][rows], y[4][key][rows])
        done = np.logical_or(x[2], x[3])[rows]
        for i in np.flatnonzero(done):
            j = np.arange(len(x[2]))[rows][i]
            np.testing.assert_array_equal(x[4]["final_obs"][j], y[4]["final_obs"][j])


# --- make_vec ----------------------------------------------------------------------------


def test_make_vec_returns_the_native_vector_env() -> None:
    vec = gym.make_vec(ENV_ID, num_envs=64)
    assert type(vec) is HawkmothVectorEnv
    assert vec.num_envs == 64
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.single_observation_space.shape == (23,)
    assert vec.observation_space.shape == (64, 23)
    assert vec.action_space.shape == (64, 7)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (64, 23) and obs.dtype == np.float32
    assert obs in vec.observation_space
    obs, reward, terminated, truncated, info = vec.step(vec.action_space.sample())
    assert obs.shape == (64, 23) and obs.dtype == np.float32
    assert reward.shape == (64,) and terminated.shape == (64,) and truncated.shape == (64,)
    assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_
    for key in INFO_KEYS:
        assert info[key].shape == (64,) and info["_" + key].all()
    names = BatchEnv.reward_term_names()
    assert set(info["reward_terms"]) == {*names, *("_" + n for n in names)}
    vec.close()


def test_make_vec_keyword_overrides_take_effect() -> None:
    vec = gym.make_vec(
        ENV_ID, num_envs=3, gust="severe", control_period="wingbeat", action_set="symmetric"
    )
    assert vec.config["gust"] == "severe"
    assert vec.config["control_period"] == "wingbeat"
    assert vec.single_action_space.shape == (4,) and vec.single_observation_space.shape == (20,)
    vec.reset(seed=0)
    info = vec.step(np.zeros((3, 4), np.float32))[4]
    np.testing.assert_allclose(info["wingbeats"], 1.0)
    vec = gym.make_vec(
        ENV_ID, num_envs=2, frequency_hz=27.0, reward__position=2.0, hover__trim=False
    )
    assert vec.config["model"]["kinematics"]["frequency_hz"] == 27.0
    assert vec.config["reward"]["position"] == 2.0
    vec.reset(seed=0)
    vec.step(np.zeros((2, 7), np.float32))
    assert vec.pose(1)["time_s"] == pytest.approx(0.5 / 27.0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"model__wing__mass_mg": -1}, "model.wing.mass_mg"),
        ({"frequency_hz": 0}, "model.kinematics.frequency_hz"),
        ({"colour": 3}, "colour"),
    ],
)
def test_make_vec_rejects_invalid_overrides(kwargs: dict, name: str) -> None:
    with pytest.raises(ConfigError, match=name.replace(".", r"\.")):
        gym.make_vec(ENV_ID, num_envs=2, **kwargs)


def test_a_failed_construction_closes_quietly(monkeypatch) -> None:
    """Gymnasium 1.1 (the minimum, make test-min-deps) closes a vector env from __del__
    even when its constructor raised: that printed "Exception ignored ... no attribute
    '_core'" after every rejected make_vec."""
    import gc

    unraisable: list = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    half_built = HawkmothVectorEnv.__new__(HawkmothVectorEnv)
    half_built.close()  # what gymnasium 1.1's VectorEnv.__del__ does
    del half_built
    for kwargs in ({"num_envs": 2, "colour": "red"}, {"num_envs": 0}):
        with pytest.raises((ConfigError, ValueError)):
            HawkmothVectorEnv(**kwargs)
    gc.collect()
    assert unraisable == []


def test_constructor_checks() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        HawkmothVectorEnv(0)
    with pytest.raises(ValueError, match="per_env"):
        HawkmothVectorEnv(2, per_env=[{}])
    vec = HawkmothVectorEnv(2)
    with pytest.raises(ValueError, match="seeds"):
        vec.reset(seed=[1, 2, 3])


# --- the batch equals N single envs ------------------------------------------------------


@pytest.mark.parametrize(
    "episodes", ["short_episodes", "noisy_episodes"], ids=["short", "short-noisy"]
)
def test_batch_equals_single_envs_across_autoresets(
    episodes: str, rng: np.random.Generator, request: pytest.FixtureRequest
) -> None:
    kwargs = request.getfixturevalue(episodes)
    n, seed = 4, 30
    vec = same_step_vec(n, num_threads=2, **kwargs)
    singles = [HawkmothHoverEnv(**kwargs) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    names = vec.reward_term_names
    terminations = truncations = 0
    for actions in actions_for(rng, 30, n):
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            assert reward[i] == r
            assert (terminated[i], truncated[i]) == (te, tr)
            # an ended episode's info is in final_info; the step's info is the reset's (none)
            if te or tr:
                assert "tilt_deg" not in info or not info["_tilt_deg"][i]
            else:
                for key in INFO_KEYS:
                    assert info[key][i] == inf[key] and info["_" + key][i], key
                for name in names:
                    assert info["reward_terms"][name][i] == inf["reward_terms"][name]
            if te or tr:
                terminations += te
                truncations += tr
                # the episode's last observation and info, then the next episode's first
                assert info["_final_obs"][i] and info["_final_info"][i]
                np.testing.assert_array_equal(info["final_obs"][i], o)
                for key in INFO_KEYS:
                    assert info["final_info"][key][i] == inf[key]
                    assert info["final_info"]["_" + key][i]
                o, _ = env.reset()
            elif "final_obs" in info:
                assert not info["_final_obs"][i] and info["final_obs"][i] is None
                assert not info["final_info"]["_tilt_deg"][i]
            np.testing.assert_array_equal(obs[i], o)
    # the run exercised both ways an episode ends
    assert terminations > 0 and truncations > 0


def test_results_do_not_depend_on_the_thread_count(
    rng: np.random.Generator, noisy_episodes: dict
) -> None:
    actions = actions_for(rng, 20, 5)
    one = run(same_step_vec(5, num_threads=1, **noisy_episodes), 7, actions)
    two = run(same_step_vec(5, num_threads=2, **noisy_episodes), 7, actions)
    assert any(np.logical_or(s[2], s[3]).any() for s in one[1:])
    assert_same_rows(one, two)


def test_results_do_not_depend_on_the_batch_size(
    rng: np.random.Generator, short_episodes: dict
) -> None:
    actions = actions_for(rng, 20, 5)
    five = run(same_step_vec(5, num_threads=2, **short_episodes), 40, actions)
    three = run(same_step_vec(3, num_threads=2, **short_episodes), 40, actions[:, :3])
    assert any(np.logical_or(s[2], s[3]).any() for s in three[1:])
    for x, y in zip(five, three, strict=True):
        np.testing.assert_array_equal(x[0][:3], y[0])
        if len(x) == 5:
            for k in (1, 2, 3):
                np.testing.assert_array_equal(x[k][:3], y[k])


def test_per_env_overrides_apply_to_one_env_each() -> None:
    vec = same_step_vec(2, per_env=[{"gust": "none"}, {"gust": "severe"}], max_tilt_deg=180)
    vec.reset(seed=0)
    for _ in range(4):
        obs = vec.step(np.zeros((2, 7), np.float32))[0]
    lateral = [vec.obs_names.index(n) for n in ("v", "p", "r", "error_y")]
    assert np.abs(obs[0, lateral]).max() < 1e-7  # calm: mirror-symmetric
    assert np.abs(obs[1, lateral]).max() > 1e-4  # gusty


def test_study_disturbance_pushes_one_env() -> None:
    vec = same_step_vec(2, gust="none")
    vec.reset(seed=0)
    vec.set_study_disturbance(1, "lateral_1", 0.0)
    for _ in range(2):
        obs = vec.step(np.zeros((2, 7), np.float32))[0]
    v = vec.obs_names.index("v")
    assert obs[0, v] == 0.0
    assert obs[1, v] > 1e-3  # F_y = 2 W pushes it to the right
    with pytest.raises(InvalidIndexError):
        vec.set_study_disturbance(5, "lateral_1", 0.0)
    with pytest.raises(ConfigError, match="unknown disturbance"):
        vec.set_study_disturbance(0, "sideways", 0.0)


def test_deepcopy_continues_identically(rng: np.random.Generator, short_episodes: dict) -> None:
    vec = same_step_vec(3, num_threads=2, **short_episodes)
    vec.reset(seed=8)
    for a in actions_for(rng, 4, 3):
        vec.step(a)
    twin = copy.deepcopy(vec)
    actions = actions_for(rng, 12, 3)
    a = [vec.step(x) for x in actions]
    b = [twin.step(x) for x in actions]
    assert any(np.logical_or(s[2], s[3]).any() for s in a)  # across autoresets
    assert_same_rows(a, b)


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=[m.name for m in AutoresetMode])
def test_pickle_continues_bit_for_bit(
    mode, rng: np.random.Generator, identical, noisy_episodes: dict
) -> None:
    """A pickled vector env is rebuilt from its configurations and a snapshot of each env
    (mid-episode, mid-blend, with a pending next-step reset): it then continues exactly as
    the original, and the pickle does not grow with the steps taken."""
    kwargs = {**noisy_episodes, "autoreset_mode": mode, "max_episode_steps": 5}
    vec = HawkmothVectorEnv(3, num_threads=2, **kwargs)
    vec.reset(seed=8)
    vec.set_study_disturbance(2, "lateral_2", 1.0)
    actions = actions_for(rng, 40, 3)
    for t, a in enumerate(actions[:7]):
        out = vec.step(a)
        ended = np.logical_or(out[2], out[3])
        if mode == AutoresetMode.DISABLED and ended.any() and t < 6:
            vec.reset(options={"reset_mask": ended})
    size = len(pickle.dumps(vec))
    twin = pickle.loads(pickle.dumps(vec))
    assert twin._core is not vec._core
    np.testing.assert_array_equal(twin._core.ended, vec._core.ended)
    if mode == AutoresetMode.DISABLED:
        vec.reset(options={"reset_mask": vec._core.ended | np.eye(3, dtype=bool)[0]})
        twin.reset(options={"reset_mask": twin._core.ended | np.eye(3, dtype=bool)[0]})
    for a in actions[7:]:
        x, y = vec.step(a), twin.step(a)
        identical(x, y)
        ended = np.logical_or(x[2], x[3])
        if mode == AutoresetMode.DISABLED and ended.any():
            identical(
                vec.reset(options={"reset_mask": ended.copy()}),
                twin.reset(options={"reset_mask": ended.copy()}),
            )
    assert abs(len(pickle.dumps(vec)) - size) < 64  # a snapshot, not a log of actions


def run_fresh_interpreter(script: str, cwd, *args: str, **env_vars: str):
    """Runs ``script`` in a new interpreter in ``cwd`` (which keeps the source tree off
    sys.path: the installed package runs), with ``env_vars`` added to the environment."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | env_vars
    return subprocess.run(
        [sys.executable, "-c", script, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


PICKLE_CHILD = """
import pickle, sys
import numpy as np
import hawkmoth_gym  # noqa: F401
vec = pickle.loads(open(sys.argv[1], "rb").read())
actions = np.load(sys.argv[2])
out = [vec.step(a)[:4] for a in actions]
np.savez(sys.argv[3], *[x for step in out for x in step])
"""


def test_pickled_vector_env_continues_in_another_process(
    tmp_path, rng, short_episodes: dict
) -> None:
    """What a subprocess or a Ray actor does with it: a fresh interpreter (its own trim
    cache and pools) continues the unpickled env bit for bit."""
    vec = HawkmothVectorEnv(2, num_threads=2, **short_episodes)
    vec.reset(seed=3)
    actions = actions_for(rng, 16, 2)
    for a in actions[:5]:
        vec.step(a)
    (tmp_path / "env.pkl").write_bytes(pickle.dumps(vec))
    np.save(tmp_path / "actions.npy", actions[5:])
    result = run_fresh_interpreter(PICKLE_CHILD, tmp_path, "env.pkl", "actions.npy", "out.npz")
    assert result.returncode == 0, result.stderr
    child = np.load(tmp_path / "out.npz")
    mine = [x for a in actions[5:] for x in vec.step(a)[:4]]
    assert len(child.files) == len(mine)
    for k, x in enumerate(mine):
        np.testing.assert_array_equal(child[f"arr_{k}"], x)


def test_a_malformed_snapshot_is_refused() -> None:
    from hawkmoth_gym import InvalidIndexError, InvalidStateError

    vec = HawkmothVectorEnv(1, gust="none")
    snap = vec._core.snapshot(0)
    with pytest.raises(InvalidStateError, match="snapshot"):
        vec._core.restore(0, snap[:-3], False)
    with pytest.raises(InvalidIndexError, match="index"):
        vec._core.restore(1, snap, False)


# --- seeding ---------------------------------------------------------------------------


def test_same_seed_same_run_different_seed_different_gusts(
    rng: np.random.Generator, short_episodes: dict
) -> None:
    actions = np.repeat(actions_for(rng, 10, 1), 3, axis=1)  # the same action in every row
    a = run(same_step_vec(3, **short_episodes), 5, actions)
    b = run(same_step_vec(3, **short_episodes), 5, actions)
    assert_same_rows(a, b)
    c = run(same_step_vec(3, **short_episodes), 6, actions)
    # seed 6 gives env i the stream env i + 1 had with seed 5, and env 2 a new one
    for x, y in zip(a, c, strict=True):
        np.testing.assert_array_equal(y[0][:2], x[0][1:])
    assert not np.array_equal(c[3][0][2], a[3][0][2])
    assert not np.array_equal(a[3][0][0], a[3][0][1])  # the envs' gusts differ


def test_seed_list_seeds_each_env(rng: np.random.Generator, short_episodes: dict) -> None:
    actions = actions_for(rng, 5, 2)
    listed = run(same_step_vec(2, **short_episodes), [11, 10], actions)
    counted = run(same_step_vec(2, **short_episodes), 10, actions[:, ::-1].copy())
    for x, y in zip(listed, counted, strict=True):
        np.testing.assert_array_equal(x[0], y[0][::-1])


def test_unseeded_reset_then_continue(rng: np.random.Generator, short_episodes: dict) -> None:
    actions = actions_for(rng, 4, 2)
    a = run(same_step_vec(2, **short_episodes), None, actions)
    b = run(same_step_vec(2, **short_episodes), None, actions)
    assert not np.array_equal(a[-1][0], b[-1][0])
    # reset() after a seeded one continues each stream: a new episode, not a replay
    vec = same_step_vec(2, **short_episodes)
    first = run(vec, 3, actions)
    second = run(vec, None, actions)
    assert not np.array_equal(first[-1][0], second[-1][0])


# --- bad inputs ---------------------------------------------------------------------------


def _bad_actions(kind: str, n: int) -> np.ndarray:
    good = np.zeros((n, 7), np.float32)
    if kind == "nan-row-1":
        good[1, 3] = np.nan
        return good
    if kind == "inf-row-2":
        good[2, 0] = np.inf
        return good
    return {
        "short-rows": np.zeros((n - 1, 7), np.float32),
        "long-rows": np.zeros((n + 1, 7), np.float32),
        "short-cols": np.zeros((n, 6), np.float32),
        "flat": np.zeros(n * 7, np.float32),
        "3d": np.zeros((n, 7, 1), np.float32),
        "complex": np.zeros((n, 7), np.complex64),
        "ragged": [[0.0] * 7] * (n - 1) + [[0.0] * 6],
    }[kind]


@pytest.mark.parametrize(
    "kind",
    [
        *("nan-row-1", "inf-row-2"),
        *("short-rows", "long-rows", "short-cols", "flat", "3d"),
        *("complex", "ragged"),
    ],
)
def test_bad_actions_raise_and_change_nothing(
    kind: str, rng: np.random.Generator, short_episodes: dict
) -> None:
    n = 3
    actions = actions_for(rng, 8, n)
    vec = same_step_vec(n, num_threads=2, **short_episodes)
    reference = same_step_vec(n, num_threads=2, **short_episodes)
    vec.reset(seed=1)
    reference.reset(seed=1)
    for a in actions[:4]:
        vec.step(a)
        reference.step(a)
    with pytest.raises(InvalidActionError) as info:
        vec.step(_bad_actions(kind, n))
    assert isinstance(info.value, ValueError)
    if kind == "nan-row-1":
        assert "env 1" in str(info.value) and "action[3]" in str(info.value)
    if kind == "inf-row-2":
        assert "env 2" in str(info.value) and "frequency" in str(info.value)
    for a in actions[4:]:
        x, y = vec.step(a), reference.step(a)
        assert_same_rows([x], [y])


def test_float64_actions_equal_float32_values(
    rng: np.random.Generator, short_episodes: dict
) -> None:
    actions = actions_for(rng, 6, 2)
    a = run(same_step_vec(2, **short_episodes), 0, actions)
    b = run(same_step_vec(2, **short_episodes), 0, actions.astype(np.float64))
    assert_same_rows(a, b)


# --- buffers ------------------------------------------------------------------------------


def test_observations_are_fresh_arrays(rng: np.random.Generator, short_episodes: dict) -> None:
    vec = same_step_vec(3, **short_episodes)
    seen = [vec.reset(seed=0)[0]]
    kept = seen[0].copy()
    finals = []
    for a in actions_for(rng, 10, 3):
        obs, _, _, _, info = vec.step(a)
        seen.append(obs)
        if "final_obs" in info:
            finals.extend(info["final_obs"][info["_final_obs"]])
    assert finals
    arrays = seen + finals
    for i, x in enumerate(arrays):
        for y in arrays[i + 1 :]:
            assert not np.shares_memory(x, y)
    np.testing.assert_array_equal(seen[0], kept)


# --- rendering ----------------------------------------------------------------------------


def test_render_rgb_array() -> None:
    """One frame per env (it once was env 0's frame alone); more in
    test_render.py."""
    vec = HawkmothVectorEnv(2, render_mode="rgb_array", gust="none")
    vec.reset(seed=0)
    frames = vec.render()
    assert isinstance(frames, tuple) and len(frames) == 2
    for frame in frames:
        assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    with pytest.warns(UserWarning, match="render_mode"):
        assert HawkmothVectorEnv(2).render() is None


def test_render_does_not_leak_figures() -> None:
    import matplotlib.pyplot as plt

    vec = HawkmothVectorEnv(1, render_mode="rgb_array", gust="none")
    vec.reset(seed=0)
    vec.render()
    open_figures = len(plt.get_fignums())
    for _ in range(3):
        vec.step(np.zeros((1, 7), np.float32))
        vec.render()
    assert len(plt.get_fignums()) == open_figures


# --- the core batch directly --------------------------------------------------------------


def test_batch_env_checks_its_arguments(short_episodes: dict) -> None:
    cfg = build_config(None, **short_episodes)
    with pytest.raises(ConfigError) as info:
        BatchEnv([cfg, cfg], [1])
    assert info.value.field == "seeds"
    with pytest.raises(ConfigError) as info:
        BatchEnv([], [])
    assert info.value.field == "num_envs"
    sym = build_config(None, action_set="symmetric")
    with pytest.raises(ConfigError) as info:
        BatchEnv([cfg, sym], [1, 2])
    assert info.value.field == "action_set"
    batch = BatchEnv([cfg, cfg], [1, 2], threads=2)
    assert (batch.num_envs, batch.obs_dim, batch.action_dim, batch.threads) == (2, 23, 7, 2)
    # the hover (trimmed) wingbeat period, ~31.5 Hz, not the untrimmed model's 29.46 Hz
    assert batch.timing() == (18, 6, pytest.approx(1 / 31.49, rel=1e-3))
    with pytest.raises(ConfigError):
        batch.reset([1, 2, 3])
    with pytest.raises(InvalidIndexError):
        batch.pose(2)


def test_batch_env_reset_one_resets_only_that_env(short_episodes: dict) -> None:
    cfg = build_config(None, **short_episodes)
    batch = BatchEnv([cfg, cfg], [1, 2], threads=1, autoreset=False)
    batch.reset([1, 2])
    for _ in range(3):
        obs = batch.step(np.full((2, 7), 0.3, np.float32))[0]
    state_1 = batch.pose(1)["state"]
    first = batch.reset_one(0, 1)
    assert first.shape == (23,)
    assert first[batch.obs_names().index("gravity_z")] == 1.0
    np.testing.assert_array_equal(batch.pose(1)["state"], state_1)
    assert not np.array_equal(obs[0], first)
    assert batch.pose(0)["time_s"] == 0.0


def test_batch_env_without_autoreset_keeps_the_final_state() -> None:
    cfg = build_config(None, gust="none", max_wingbeats=1)
    batch = BatchEnv([cfg], [0], autoreset=False)
    batch.reset(None)
    for _ in range(2):
        _, _, terminated, truncated, info = batch.step(np.zeros((1, 7)))
    assert truncated[0] and not terminated[0] and not info["reset"][0]
    assert info["wingbeats"][0] == pytest.approx(1.0)
    assert batch.pose(0)["time_s"] > 0.0  # not reset


# --- memory -------------------------------------------------------------------------------

# Run in a fresh interpreter with one malloc arena: with the default per-thread arenas of
# glibc the rayon workers' allocations make the RSS swing by several MiB either way, which
# would hide a leak (or fake one). One arena keeps the noise under ~0.5 MiB.
MEMORY_SCRIPT = """
import gc, json, os
import numpy as np
from hawkmoth_gym.vector import HawkmothVectorEnv

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

n = 64
vec = HawkmothVectorEnv(n, num_threads=2, max_wingbeats=5, gust="severe")
vec.reset(seed=0)
actions = np.random.default_rng(0).uniform(-1, 1, (8, n, 7)).astype(np.float32)
for k in range(40):  # warm-up: pools, allocator, every code path incl. autoreset
    vec.step(actions[k % 8])
gc.collect()
before = rss()
resets = 0
for k in range(800):  # 51 200 env steps = 1.02 million RK4 steps
    obs, reward, terminated, truncated, info = vec.step(actions[k % 8])
    resets += int(np.logical_or(terminated, truncated).sum())
del obs, reward, terminated, truncated, info
gc.collect()
print(json.dumps({"growth": rss() - before, "resets": resets}))
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="needs /proc (Linux)")
def test_a_long_run_does_not_grow_memory(tmp_path) -> None:
    result = run_fresh_interpreter(MEMORY_SCRIPT, tmp_path, MALLOC_ARENA_MAX="1")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["resets"] > 100  # the autoreset path ran too
    growth = report["growth"]
    assert growth < 2 * 2**20, f"RSS grew by {growth / 2**20:.2f} MiB over 51 200 env steps"
