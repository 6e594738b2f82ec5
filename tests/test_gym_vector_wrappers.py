"""Every ``gymnasium.wrappers.vector`` wrapper that applies to Box spaces, on the native
vector env in each autoreset mode, behaves exactly as on Gymnasium's own ``SyncVectorEnv``
over single envs: the same outputs bit for bit at every call, or the same refusal (e.g.
``NormalizeObservation`` accepts only ``NEXT_STEP``, ``RescaleObservation`` needs a bounded
observation space). Not applicable here: ``FilterObservation`` (Dict/Tuple spaces),
``GrayscaleObservation`` and ``ResizeObservation`` (image observations), ``JaxToNumpy`` /
``JaxToTorch`` (JAX envs), ``HumanRendering`` (a window). ``RecordVideo``: test_render.py."""

from __future__ import annotations

import gymnasium as gym
import gymnasium.wrappers as single
import gymnasium.wrappers.vector as vw
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from packaging.version import Version

import hawkmoth_gym  # noqa: F401  (registers HawkmothHover-v0)

ENV_ID = "HawkmothHover-v0"
MODES = list(AutoresetMode)
OBS_5 = gym.spaces.Box(-np.inf, np.inf, (5,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (7,), np.float32)


def _clean_rl_stack(env):
    """CleanRL's continuous-action PPO wrapper stack, vectorised."""
    env = vw.RecordEpisodeStatistics(env)
    env = vw.ClipAction(env)
    env = vw.NormalizeObservation(env)
    env = vw.TransformObservation(env, lambda o: np.clip(o, -10, 10))
    env = vw.NormalizeReward(env, gamma=0.99)
    return vw.TransformReward(env, lambda r: np.clip(r, -10, 10))


WRAPPERS = {
    "RecordEpisodeStatistics": vw.RecordEpisodeStatistics,
    "NormalizeObservation": vw.NormalizeObservation,
    "NormalizeReward": lambda e: vw.NormalizeReward(e, gamma=0.9),
    "ClipReward": lambda e: vw.ClipReward(e, min_reward=0.3, max_reward=0.7),
    "TransformReward": lambda e: vw.TransformReward(e, lambda r: 2.0 * r - 1.0),
    "VectorizeTransformReward": lambda e: vw.VectorizeTransformReward(
        e, single.TransformReward, func=lambda r: r * r
    ),
    "TransformObservation": lambda e: vw.TransformObservation(e, lambda o: 3.0 * o),
    "VectorizeTransformObservation": lambda e: vw.VectorizeTransformObservation(
        e, single.TransformObservation, func=lambda o: o[:5], observation_space=OBS_5
    ),
    "FlattenObservation": vw.FlattenObservation,
    "ReshapeObservation": lambda e: vw.ReshapeObservation(e, (23, 1)),
    "DtypeObservation": lambda e: vw.DtypeObservation(e, np.float64),
    "RescaleObservation": lambda e: vw.RescaleObservation(e, -1.0, 1.0),
    "ClipAction": vw.ClipAction,
    "RescaleAction": lambda e: vw.RescaleAction(e, 0.0, 1.0),
    "TransformAction": lambda e: vw.TransformAction(e, lambda a: 0.5 * a),
    "VectorizeTransformAction": lambda e: vw.VectorizeTransformAction(
        e, single.TransformAction, func=lambda a: -a, action_space=ACT
    ),
    "DictInfoToList": vw.DictInfoToList,
    "CleanRL stack": _clean_rl_stack,
}


def _scrub(record: list, statistics: bool = False) -> list:
    """Drops the wall-clock episode times of ``RecordEpisodeStatistics`` (``episode["t"]``,
    which no two runs share) from a run's record, or with ``statistics`` its episode
    statistics altogether; everything else stays."""
    for entry in record:
        if entry[0] == "step":
            infos = entry[1][4]
            for info in infos if isinstance(infos, list) else [infos]:
                if "episode" in info:
                    info["episode"].pop("t")
                    if statistics:
                        info.pop("episode"), info.pop("_episode")
    return record


# SyncVectorEnv (gymnasium 1.4.0) pops "reset_mask" out of the caller's options dict, so
# RecordEpisodeStatistics, which reads it after the inner reset, then restarts the
# statistics of every env: under DISABLED autoreset its returns and lengths are wrong over
# SyncVectorEnv. The native env leaves the dict alone; its statistics are checked against
# the rewards in test_record_episode_statistics_reports_every_episode instead.
SYNC_RESET_MASK_BUG = {"RecordEpisodeStatistics", "CleanRL stack"}


def _pair(mode: AutoresetMode, short_episodes: dict):
    kwargs = {"num_envs": 4, "vector_kwargs": {"autoreset_mode": mode}, **short_episodes}
    return (
        gym.make_vec(ENV_ID, **kwargs),
        gym.make_vec(ENV_ID, vectorization_mode="sync", **kwargs),
    )


def _wrap(make, env):
    try:
        return make(env), None
    except Exception as e:
        return None, type(e).__name__


@pytest.mark.parametrize("mode", MODES, ids=[m.name for m in MODES])
@pytest.mark.parametrize("name", list(WRAPPERS))
def test_wrapper_behaves_as_on_sync_vector_env(
    name, mode, rng, recorded, identical, short_episodes
) -> None:
    native, reference = _pair(mode, short_episodes)
    wrapped, refusal = _wrap(WRAPPERS[name], native)
    wrapped_ref, refusal_ref = _wrap(WRAPPERS[name], reference)
    assert refusal == refusal_ref, (refusal, refusal_ref)
    if refusal is not None:
        # in the default mode every wrapper works, bar one that needs finite bounds
        assert mode != AutoresetMode.NEXT_STEP or name == "RescaleObservation", refusal
        return
    actions = rng.uniform(-1, 1, (30, 4, 7)).astype(np.float32)
    statistics = mode == AutoresetMode.DISABLED and name in SYNC_RESET_MASK_BUG
    got = _scrub(recorded(wrapped, actions, seed=21), statistics)
    want = _scrub(recorded(wrapped_ref, actions, seed=21), statistics)
    identical(got, want)
    assert want[-1][0] != "raised", want[-1]
    ended = sum(bool(np.any(e[1][2]) or np.any(e[1][3])) for e in want if e[0] == "step")
    assert ended > 0  # across autoresets


def test_normalize_observation_works_in_the_default_mode() -> None:
    """This once raised "Expected autoreset_mode to be NEXT_STEP or DISABLED"."""
    env = vw.NormalizeObservation(gym.make_vec(ENV_ID, num_envs=4))
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs = env.step(np.zeros((4, 7), np.float32))[0]
    assert env.obs_rms.count > 5 and np.isfinite(obs).all()


@pytest.mark.parametrize("mode", MODES, ids=[m.name for m in MODES])
def test_record_episode_statistics_reports_every_episode(mode, rng, short_episodes: dict) -> None:
    """Episode returns and lengths read from ``infos["episode"]`` (CleanRL's way) equal the
    sums over the steps of each episode, in every mode (under DISABLED with masked resets
    of the ended envs only, the others carrying on)."""
    if mode == AutoresetMode.SAME_STEP and Version(gym.__version__) < Version("1.4"):
        pytest.skip("RecordEpisodeStatistics handles SAME_STEP from gymnasium 1.4 (#1624)")
    vec = gym.make_vec(ENV_ID, num_envs=3, vector_kwargs={"autoreset_mode": mode}, **short_episodes)
    env = vw.RecordEpisodeStatistics(vec)
    env.reset(seed=4)
    returns, lengths = np.zeros(3), np.zeros(3, dtype=int)
    reported = 0
    pending = np.zeros(3, dtype=bool)
    for a in rng.uniform(-1, 1, (40, 3, 7)).astype(np.float32):
        _, reward, terminated, truncated, info = env.step(a)
        returns[~pending] += reward[~pending]
        lengths[~pending] += 1
        done = terminated | truncated
        if done.any():
            for i in np.flatnonzero(info["_episode"]):
                assert info["episode"]["r"][i] == pytest.approx(returns[i], rel=1e-12)
                assert info["episode"]["l"][i] == lengths[i]
                returns[i], lengths[i] = 0.0, 0
                reported += 1
            np.testing.assert_array_equal(info["_episode"], done)
        pending = done & (mode == AutoresetMode.NEXT_STEP)
        if mode == AutoresetMode.DISABLED and done.any():
            env.reset(options={"reset_mask": done})
    assert reported >= 3


def test_numpy_to_torch(rng, recorded, identical, short_episodes) -> None:
    torch = pytest.importorskip("torch")
    native, reference = _pair(AutoresetMode.NEXT_STEP, short_episodes)
    actions = rng.uniform(-1, 1, (12, 4, 7)).astype(np.float32)
    runs = [
        recorded(vw.NumpyToTorch(env), actions, seed=2, prepare=torch.from_numpy)
        for env in (native, reference)
    ]
    identical(runs[0], runs[1])
    assert runs[0][-1][0] == "step" and isinstance(runs[0][-1][1][0], torch.Tensor)
