"""Rendering of the single and the vector env: one frame per env, frames between control
steps that show the wings flap, a render_fps that tells real time from slow motion, a
symmetric default camera, and mp4 files written by Gymnasium's own RecordVideo wrappers."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

ENV_ID = "HawkmothHover-v0"
ZEROS = np.zeros(7, np.float32)
#: The uniform 40-step grid: frames at evenly spaced instants, 20 RK4 steps a control step
#: (the environments' reversal grid has 18, unevenly spaced).
UNIFORM = {"model__integration__grid": "uniform"}


def _moving(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ between two frames."""
    return float((a != b).any(axis=2).mean())


def _control_rate(env) -> float:
    return 1.0 / env.unwrapped._core.control_period_s


def test_render_fps_is_real_time_for_one_frame_per_step() -> None:
    env = HawkmothHoverEnv(**UNIFORM, render_mode="rgb_array", gust="none")
    # one frame per control step (a half-stroke of the trimmed ~31 Hz hover)
    assert env.metadata["render_fps"] == pytest.approx(_control_rate(env), rel=1e-12)
    assert env.metadata["render_slow_motion"] == 1.0
    assert 55 < env.metadata["render_fps"] < 70
    env.reset(seed=0)
    t0 = env.pose()["time_s"]
    env.step(ZEROS)
    assert env.pose()["time_s"] - t0 == pytest.approx(1 / env.metadata["render_fps"])
    assert "render_fps" not in HawkmothHoverEnv.metadata  # no class-wide claim


def test_rgb_array_list_shows_the_wings_flap_in_slow_motion() -> None:
    env = gym.make(ENV_ID, **UNIFORM, render_mode="rgb_array_list", gust="none")
    meta = env.metadata
    assert env.unwrapped.render_substeps == 10
    assert meta["render_slow_motion"] == 20.0
    assert meta["render_fps"] == pytest.approx(10 * _control_rate(env) / 20.0, rel=1e-12)
    env.reset(seed=0)
    for _ in range(2):  # one wingbeat
        env.step(ZEROS)
    frames = env.render()
    assert isinstance(frames, list) and len(frames) == 1 + 2 * 10  # the reset's, then 20
    assert env.render() == []  # handed out once
    # the wings move between consecutive frames all through the wingbeat
    changes = [_moving(a, b) for a, b in itertools.pairwise(frames)]
    assert min(changes) > 0.005, changes
    # mid-downstroke and mid-upstroke: the wings pass the same place in opposite directions;
    # the frames at the two reversals are far apart
    assert _moving(frames[0], frames[10]) > 0.02
    with pytest.raises(ValueError, match="render_substeps"):
        HawkmothHoverEnv(**UNIFORM, render_mode="rgb_array_list", render_substeps=3)
    with pytest.raises(ValueError, match="rgb_array_list"):
        HawkmothHoverEnv(**UNIFORM, render_mode="rgb_array", render_substeps=4)
    with pytest.raises(ValueError, match="render_slow_motion"):
        HawkmothHoverEnv(**UNIFORM, render_mode="rgb_array_list", render_slow_motion=0)


def test_rendering_does_not_change_the_dynamics(rng) -> None:
    plain = HawkmothHoverEnv(**UNIFORM, gust="severe")
    drawn = HawkmothHoverEnv(
        **UNIFORM, gust="severe", render_mode="rgb_array_list", render_substeps=4
    )
    plain.reset(seed=1)
    drawn.reset(seed=1)
    for a in rng.uniform(-1, 1, (4, 7)).astype(np.float32):
        x, y = plain.step(a), drawn.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]


def test_the_default_camera_shows_both_wings_symmetrically() -> None:
    """In calm hover (mirror-symmetric), mid-downstroke, the drawn silhouette is
    mirror-symmetric about the image's vertical centre line."""
    env = HawkmothHoverEnv(**UNIFORM, render_mode="rgb_array_list", render_substeps=4, gust="none")
    env.reset(seed=0)
    env.step(ZEROS)
    frame = env.render()[2]  # half-way through the first half-stroke
    drawn = (frame < 250).any(axis=2)  # not the white background
    drawn[:40] = False  # the title
    cols = np.flatnonzero(drawn.any(axis=0))
    centre = (cols[0] + cols[-1]) / 2
    assert abs(centre - frame.shape[1] / 2) < 0.05 * frame.shape[1]
    box = drawn[:, cols[0] : cols[-1] + 1]
    overlap = (box & box[:, ::-1]).sum() / box.sum()
    assert overlap > 0.9, overlap
    # the two wings are drawn in their colours left and right of the centre
    orange = (frame[..., 0] > 200) & (frame[..., 2] < 150)
    blue = (frame[..., 2] > 150) & (frame[..., 0] < 150)
    mid = frame.shape[1] // 2
    assert orange[:, mid:].sum() > 5 * orange[:, :mid].sum()  # the right wing on the right
    assert blue[:, :mid].sum() > 5 * blue[:, mid:].sum()


def test_vector_render_returns_one_frame_per_env() -> None:
    vec = HawkmothVectorEnv(3, render_mode="rgb_array", per_env=[{}, {}, {"gust": "none"}])
    vec.reset(seed=0)
    frames = vec.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    assert all(f.shape == frames[0].shape and f.dtype == np.uint8 for f in frames)
    assert vec.metadata["render_fps"] == pytest.approx(_control_rate(vec), rel=1e-12)
    listed = HawkmothVectorEnv(2, render_mode="rgb_array_list", gust="none", render_substeps=2)
    listed.reset(seed=0)
    listed.step(np.zeros((2, 7), np.float32))
    out = listed.render()
    assert isinstance(out, tuple) and [len(x) for x in out] == [3, 3]
    np.testing.assert_array_equal(out[0][-1], out[1][-1])  # the same calm hover


def test_vector_list_render_starts_each_new_episode_with_its_first_frame() -> None:
    vec = HawkmothVectorEnv(
        2,
        render_mode="rgb_array_list",
        render_substeps=1,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        gust="none",
        max_episode_steps=2,
    )
    vec.reset(seed=0)
    vec.render()
    for _ in range(3):  # two steps, then the reset step
        vec.step(np.zeros((2, 7), np.float32))
    frames = vec.render()
    assert [len(f) for f in frames] == [3, 3]
    # the last frame is the new episode's first: the same as a fresh env's
    fresh = HawkmothVectorEnv(1, render_mode="rgb_array", gust="none")
    fresh.reset(seed=0)
    np.testing.assert_array_equal(frames[0][-1], fresh.render()[0])


def test_vector_record_video_writes_an_mp4(tmp_path) -> None:
    pytest.importorskip("moviepy")
    vec = gym.make_vec(ENV_ID, **UNIFORM, num_envs=2, render_mode="rgb_array", gust="none")
    vec = gym.wrappers.vector.RecordVideo(
        vec, str(tmp_path / "videos"), episode_trigger=lambda e: e == 0, video_length=6
    )
    vec.reset(seed=0)
    for _ in range(8):
        vec.step(np.zeros((2, 7), np.float32))
    vec.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    _check_video(videos[0], frames=7, width=2 * 480, fps=vec.metadata["render_fps"])


def test_single_record_video_writes_an_mp4_of_flapping_wings(tmp_path) -> None:
    """RecordVideo records one frame per step; with rgb_array_list the frames between the
    steps go to gymnasium.utils.save_video, which writes them at render_fps."""
    pytest.importorskip("moviepy")
    from gymnasium.utils.save_video import save_video

    env = gym.wrappers.RecordVideo(
        gym.make(ENV_ID, **UNIFORM, render_mode="rgb_array", gust="none"),
        str(tmp_path / "steps"),
        episode_trigger=lambda e: True,
    )
    env.reset(seed=0)
    for _ in range(4):
        env.step(ZEROS)
    env.close()
    (video,) = (tmp_path / "steps").glob("*.mp4")
    _check_video(video, frames=5, width=480, fps=env.metadata["render_fps"])

    listed = gym.make(
        ENV_ID, **UNIFORM, render_mode="rgb_array_list", gust="none", render_substeps=5
    )
    listed.reset(seed=0)
    for _ in range(4):
        listed.step(ZEROS)
    frames = listed.render()
    save_video(frames, str(tmp_path / "flap"), fps=listed.metadata["render_fps"])
    (video,) = (tmp_path / "flap").glob("*.mp4")
    _check_video(video, frames=21, width=480, fps=listed.metadata["render_fps"])


def _check_video(path, frames: int, width: int, fps: float) -> None:
    """The mp4 decodes (imageio's ffmpeg) to ``frames`` frames of ``width`` at ``fps``."""
    import imageio.v3 as iio

    shot = list(iio.imiter(path, plugin="FFMPEG"))
    assert len(shot) == frames
    assert shot[0].shape[1] == width
    assert iio.immeta(path, plugin="FFMPEG")["fps"] == pytest.approx(fps, rel=0.01)
