"""Autoreset modes of the native vector env against Gymnasium's own ``SyncVectorEnv``.

For each mode (``NEXT_STEP``, ``SAME_STEP``, ``DISABLED``) ``gym.make_vec`` of the native
env and ``SyncVectorEnv`` over single ``HawkmothHover-v0`` envs (``gym.make``, so with the
same ``TimeLimit`` for ``max_episode_steps``) return the same observations, rewards,
terminations, truncations and infos bit for bit, step after step, across autoresets
(modelled on Gymnasium's tests/vector/test_autoreset_mode.py, written anew)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from hawkmoth_gym import InvalidActionError
from hawkmoth_gym.vector import HawkmothVectorEnv

ENV_ID = "HawkmothHover-v0"
MODES = list(AutoresetMode)


def pair(n: int, mode: AutoresetMode, **kwargs):
    """The native env and Gymnasium's ``SyncVectorEnv``, both made by ``gym.make_vec``."""
    native = gym.make_vec(ENV_ID, num_envs=n, vector_kwargs={"autoreset_mode": mode}, **kwargs)
    reference = gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": mode},
        **kwargs,
    )
    assert isinstance(native, HawkmothVectorEnv) and isinstance(reference, SyncVectorEnv)
    return native, reference


def random_actions(rng: np.random.Generator, steps: int, n: int, k: int = 7) -> np.ndarray:
    return rng.uniform(-1, 1, (steps, n, k)).astype(np.float32)


@pytest.mark.parametrize("mode", MODES, ids=[m.name for m in MODES])
@pytest.mark.parametrize("episodes", ["short", "noisy", "time-limit"])
def test_native_equals_sync_vector_env(
    mode, episodes, rng, lockstep, short_episodes, noisy_episodes
) -> None:
    kwargs = {
        "short": short_episodes,
        "noisy": noisy_episodes,
        "time-limit": {"gust": "severe", "max_tilt_deg": 15, "max_episode_steps": 5},
    }[episodes]
    native, reference = pair(4, mode, **kwargs)
    assert native.metadata["autoreset_mode"] == mode
    counts = lockstep(native, reference, random_actions(rng, 40, 4), seed=11)
    assert counts["raised"] == 0 and counts["terminated"] > 0 and counts["truncated"] > 0, counts
    if mode == AutoresetMode.DISABLED:
        assert counts["masked_resets"] > 0


def test_time_limit_truncates_like_gymnasium_time_limit(rng, lockstep) -> None:
    """``max_episode_steps`` truncates at exactly that many steps, also on the step that
    terminates (``TimeLimit`` sets both flags then)."""
    native, reference = pair(3, AutoresetMode.NEXT_STEP, max_episode_steps=3, gust="none")
    native.reset(seed=0)
    for _ in range(2):
        assert not native.step(np.zeros((3, 7), np.float32))[3].any()
    assert native.step(np.zeros((3, 7), np.float32))[3].all()
    # a tilt limit the first step already breaks: terminated and truncated on step 1
    native, reference = pair(
        2, AutoresetMode.SAME_STEP, max_episode_steps=1, gust="severe", max_tilt_deg=1.0
    )
    counts = lockstep(native, reference, np.ones((6, 2, 7), np.float32), seed=1)
    assert counts["both"] > 0, counts


def test_next_step_ignores_the_actions_of_envs_being_reset(rng, lockstep, short_episodes) -> None:
    native, reference = pair(4, AutoresetMode.NEXT_STEP, **short_episodes)
    counts = lockstep(native, reference, random_actions(rng, 30, 4), seed=5, nan_in_reset_rows=True)
    assert counts["terminated"] + counts["truncated"] > 0


def test_make_vec_defaults_to_next_step() -> None:
    vec = gym.make_vec(ENV_ID, num_envs=2)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert HawkmothVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    # the mode is per instance: another env's mode leaves the class and this one alone
    other = HawkmothVectorEnv(2, autoreset_mode="SameStep")
    assert other.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    with pytest.raises(ValueError, match="autoreset_mode"):
        HawkmothVectorEnv(2, autoreset_mode="sometimes")


def test_next_step_reset_step_reports_nothing_for_the_reset_env() -> None:
    vec = HawkmothVectorEnv(2, autoreset_mode=AutoresetMode.NEXT_STEP, gust="none")
    vec.reset(seed=0)
    # env 1 tilts over quickly with a full one-sided action; env 0 hovers
    a = np.zeros((2, 7), np.float32)
    a[1, 1], a[1, 4] = 1.0, -1.0
    for _ in range(200):
        obs, reward, terminated, truncated, info = vec.step(a)
        if terminated[1] or truncated[1]:
            break
    else:
        pytest.fail("env 1 never ended")
    final = obs[1].copy()
    obs, reward, terminated, truncated, info = vec.step(a)
    assert reward[1] == 0.0 and not terminated[1] and not truncated[1]
    assert not info["_tilt_deg"][1] and info["tilt_deg"][1] == 0.0 and info["_tilt_deg"][0]
    assert obs[1][vec.obs_names.index("gravity_z")] == 1.0  # level: a new episode
    assert not np.array_equal(obs[1], final)


def test_disabled_refuses_to_step_an_ended_env_as_sync_vector_env_does(
    rng, identical, short_episodes
) -> None:
    """Gymnasium: "Stepping a sub-environment that has ended without resetting it is an
    error, SyncVectorEnv raises an AssertionError". Here InvalidActionError names the env
    and nothing is stepped: after a masked reset both continue identically."""
    native, reference = pair(3, AutoresetMode.DISABLED, **short_episodes, max_episode_steps=2)
    identical(native.reset(seed=3), reference.reset(seed=3))
    actions = random_actions(rng, 4, 3)
    for a in actions[:2]:
        identical(native.step(a), reference.step(a))
    with pytest.raises(AssertionError):
        reference.step(actions[2])
    with pytest.raises(InvalidActionError, match=r"env 0.*reset_mask"):
        native.step(actions[2])
    mask = np.array([True, False, True])
    identical(
        native.reset(options={"reset_mask": mask.copy()}),
        reference.reset(options={"reset_mask": mask.copy()}),
    )
    with pytest.raises(InvalidActionError, match="env 1"):  # still ended
        native.step(actions[2])
    mask = np.array([False, True, False])
    identical(
        native.reset(options={"reset_mask": mask.copy()}),
        reference.reset(options={"reset_mask": mask.copy()}),
    )
    identical(native.step(actions[3]), reference.step(actions[3]))


@pytest.mark.parametrize("mode", MODES, ids=[m.name for m in MODES])
def test_reset_mask_resets_only_the_masked_envs(mode, rng, identical, short_episodes) -> None:
    native, reference = pair(4, mode, **short_episodes)
    actions = random_actions(rng, 3, 4)
    identical(native.reset(seed=2), reference.reset(seed=2))
    for a in actions:
        identical(native.step(a), reference.step(a))
    mask = np.array([False, True, False, True])
    before = [native.pose(i)["state"] for i in range(4)]
    got = native.reset(seed=[None, 40, None, None], options={"reset_mask": mask.copy()})
    want = reference.reset(seed=[None, 40, None, None], options={"reset_mask": mask.copy()})
    identical(got, want)
    np.testing.assert_array_equal(native.pose(0)["state"], before[0])
    assert native.pose(1)["time_s"] == 0.0
    identical(native.step(actions[0]), reference.step(actions[0]))


@pytest.mark.parametrize(
    ("options", "error"),
    [
        ({"reset_mask": [True, False]}, TypeError),
        ({"reset_mask": np.array([1, 0])}, TypeError),
        ({"reset_mask": np.array([True])}, ValueError),
        ({"reset_mask": np.array([False, False])}, ValueError),
    ],
)
def test_bad_reset_masks_are_refused_as_by_sync_vector_env(options, error) -> None:
    native, reference = pair(2, AutoresetMode.DISABLED, gust="none")
    native.reset(seed=0)
    reference.reset(seed=0)
    with pytest.raises((error, AssertionError)):  # gymnasium < 1.2 asserts
        reference.reset(options=dict(options))
    with pytest.raises(error, match="reset_mask"):
        native.reset(options=dict(options))


def test_make_vec_keywords_mean_what_they_say() -> None:
    vec = gym.make_vec(ENV_ID, num_envs=4, max_episode_steps=50, vector_kwargs={"num_threads": 1})
    assert isinstance(vec, HawkmothVectorEnv)
    assert (vec.num_envs, vec.num_threads, vec.max_episode_steps) == (4, 1, 50)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    calm = gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=50, gust="none")
    calm.reset(seed=0)
    zeros = np.zeros((2, 7), np.float32)
    for _ in range(49):
        _, _, terminated, truncated, _ = calm.step(zeros)
        assert not terminated.any() and not truncated.any()
    assert calm.step(zeros)[3].all()  # step 50: truncated (the task's own limit is 300)
    # keywords directly, as Gymnasium asks of vector entry points; env keywords alongside
    vec = gym.make_vec(
        ENV_ID, num_envs=2, num_threads=2, autoreset_mode=AutoresetMode.DISABLED, gust="light"
    )
    assert (vec.num_threads, vec.config["gust"]) == (2, "light")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    # the spec records the keywords: make_vec(spec) rebuilds the same env
    again = gym.make_vec(vec.spec)
    assert (again.num_envs, again.num_threads, again.config) == (2, 2, vec.config)
    assert again.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    with pytest.raises(gym.error.Error, match="copy"):
        gym.make_vec(ENV_ID, num_envs=2, vector_kwargs={"copy": False})
    with pytest.raises(gym.error.Error, match="num_threads"):
        gym.make_vec(ENV_ID, num_envs=2, num_threads=1, vector_kwargs={"num_threads": 2})
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=2.5)


def test_make_vec_passes_other_calls_through_unchanged() -> None:
    """The ``vector_kwargs`` shim leaves every other env and mode to Gymnasium."""
    sync = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="sync", vector_kwargs={"copy": False}
    )
    assert isinstance(sync, SyncVectorEnv) and sync.copy is False
    cartpole = gym.make_vec(
        "CartPole-v1",
        num_envs=2,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
    )
    assert cartpole.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    with pytest.raises(gym.error.Error, match="vector_kwargs"):
        gym.make_vec("CartPole-v1", num_envs=2, vector_kwargs={"copy": False})
