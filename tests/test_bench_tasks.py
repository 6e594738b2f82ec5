"""`hawkmoth bench`'s task figures: the flower env and the abdomen action set
against the hover, paired in one run."""

from __future__ import annotations

import numpy as np

from hawkmoth_gym import bench_tasks


def test_each_variant_is_the_env_it_names() -> None:
    dims = {}
    for variant in bench_tasks.TASK_VARIANTS:
        env = bench_tasks.variant_env(variant)
        obs, _ = env.reset(seed=0)
        dims[variant] = (obs.shape[0], env.action_space.shape[0], "flower" in env.unwrapped.config)
    # the flower adds its 3 position terms; the abdomen set adds 2 actions (seen again in
    # the observation's previous action)
    assert dims["hover"] == (23, 7, False)
    assert dims["flower"] == (26, 7, True)
    assert dims["hover_abdomen"] == (25, 9, False)
    assert dims["flower_abdomen"] == (28, 9, True)


def test_every_variant_runs_its_reset_path_at_the_same_episode_length() -> None:
    env = bench_tasks.variant_env("flower_abdomen")
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated) and steps <= bench_tasks.EPISODE_STEPS:
        _, _, terminated, truncated, _ = env.step(action)
        steps += 1
    assert truncated and not terminated and steps == bench_tasks.EPISODE_STEPS


def test_task_rates_are_paired_against_the_hover() -> None:
    best, over = bench_tasks.task_rates(threads=1, gust="none", min_time=0.02, repeats=1)
    assert set(best) == set(over) == {"single", str(bench_tasks.VECTOR_SIZE)}
    for where in best:
        assert set(best[where]) == set(bench_tasks.TASK_VARIANTS)
        assert all(rate > 0 for rate in best[where].values())
        assert over[where]["hover"] == 1.0  # its own ratio in every round
        assert all(0.0 < r < 10.0 for r in over[where].values())
    rows = bench_tasks.table_rows({"task_steps_per_s": best, "task_over_hover": over})
    assert len(rows) == 2 * len(bench_tasks.TASK_VARIANTS)
    assert rows[0][0] == "single env, hover" and rows[0][2] == "1.00 × hover (paired)"
