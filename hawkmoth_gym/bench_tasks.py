"""``hawkmoth bench``'s task figures: the flower-tracking env and the ``abdomen`` action set
against the hover env, measured interleaved in one run.

Four variants, each as a single env driven from Python and as the native vector env at
N = 64 (zero actions; episodes cut at :data:`EPISODE_STEPS` control steps in every variant,
so each runs its reset path equally often):

- ``hover``: ``HawkmothHover-v0`` with the default action set (the reference);
- ``flower``: ``HawkmothFlowerTrack-v0`` (the hover plus the moving target and its
  observation terms);
- ``hover_abdomen``: the hover with the ``abdomen`` action set (the abdomen segment moving
  through the multibody model);
- ``flower_abdomen``: both.

The ``abdomen`` variants move the abdomen: their abdomen actions alternate between
(0.5, −0.4) and (−0.5, 0.4) from step to step (:func:`abdomen_actions`), so every control
step blends it, while the wing actions stay zero as in the others. (With zero abdomen
actions the abdomen stays at rest and the core takes the rigid-body path of the hover,
which would measure nothing of the abdomen.)

The result holds the best rate of each variant and, in ``task_over_hover``, each variant's
median ratio to ``hover`` within a round of the interleaved rounds (paired, so the drifts of
a shared machine cancel). The tracking env and the abdomen set are meant to stay within
10 % of the hover (a ratio of at least 0.9).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from .env import HawkmothHoverEnv
from .flower import with_flower
from .vector import HawkmothVectorEnv

#: The variants: (flower task?, action set).
TASK_VARIANTS: dict[str, tuple[bool, str]] = {
    "hover": (False, "default"),
    "flower": (True, "default"),
    "hover_abdomen": (False, "abdomen"),
    "flower_abdomen": (True, "abdomen"),
}
#: Control steps per episode in every variant (the same reset share for all).
EPISODE_STEPS = 50
#: The vector env's size for the task figures.
VECTOR_SIZE = 64


def abdomen_actions(dim: int, rows: int | None = None) -> list[np.ndarray]:
    """The two action rows (or ``rows`` × dim batches) the abdomen variants alternate
    between: zero wing actions, abdomen pitch/yaw ±(0.5, −0.4)."""
    shape = (dim,) if rows is None else (rows, dim)
    out = [np.zeros(shape, dtype=np.float32) for _ in range(2)]
    out[0][..., 7:] = (0.5, -0.4)
    out[1][..., 7:] = (-0.5, 0.4)
    return out


def _timed(fn: Callable[[], int], min_time: float) -> float:
    """Units per second of ``fn`` (which returns the units done) over ``min_time`` s."""
    done, start = 0, time.perf_counter()
    while True:
        done += fn()
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return done / elapsed


def variant_env(variant: str, gust: str = "none") -> gym.Env:
    """The single env of ``variant`` (a key of :data:`TASK_VARIANTS`) as the bench runs it:
    in a ``TimeLimit`` of :data:`EPISODE_STEPS`, as ``gymnasium.make`` would wrap it."""
    flower, action_set = TASK_VARIANTS[variant]
    config = with_flower(None) if flower else None
    env = HawkmothHoverEnv(config=config, gust=gust, action_set=action_set)
    return gym.wrappers.TimeLimit(env, max_episode_steps=EPISODE_STEPS)


def _single_run(variant: str, gust: str) -> Callable[[], int]:
    env = variant_env(variant, gust)
    env.reset(seed=0)
    dim = int((env.action_space.shape or (0,))[0])
    zero = np.zeros(dim, dtype=np.float32)
    acts = abdomen_actions(dim) if TASK_VARIANTS[variant][1] == "abdomen" else [zero, zero]

    def run() -> int:
        for k in range(25):
            _, _, terminated, truncated, _ = env.step(acts[k % 2])
            if terminated or truncated:
                env.reset()
        return 25

    return run


def _vector_run(flower: bool, action_set: str, gust: str, threads: int) -> Callable[[], int]:
    config = with_flower(None) if flower else None
    venv = HawkmothVectorEnv(
        num_envs=VECTOR_SIZE,
        config=config,
        num_threads=threads,
        gust=gust,
        action_set=action_set,
        max_episode_steps=EPISODE_STEPS,
    )
    venv.reset(seed=0)
    dim = len(venv.action_names)
    zero = np.zeros((VECTOR_SIZE, dim), dtype=np.float32)
    acts = abdomen_actions(dim, VECTOR_SIZE) if action_set == "abdomen" else [zero, zero]

    def run() -> int:
        for k in range(4):
            venv.step(acts[k % 2])
        return 4 * VECTOR_SIZE

    return run


def task_rates(
    threads: int, gust: str, min_time: float, repeats: int
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """Steps/s of each variant of :data:`TASK_VARIANTS` as a single env (key ``"single"``)
    and as the native vector env at N = 64 (key ``"64"``): the best of the rounds, and each
    variant's median ratio to ``hover`` within a round."""
    runs: dict[str, dict[str, Callable[[], int]]] = {
        "single": {k: _single_run(k, gust) for k in TASK_VARIANTS},
        str(VECTOR_SIZE): {
            k: _vector_run(f, a, gust, threads) for k, (f, a) in TASK_VARIANTS.items()
        },
    }
    rounds = 5 * repeats
    best = {where: dict.fromkeys(r, 0.0) for where, r in runs.items()}
    ratios: dict[str, dict[str, list[float]]] = {w: {k: [] for k in r} for w, r in runs.items()}
    for _ in range(rounds):
        for where, variants in runs.items():
            rates = {k: _timed(fn, min_time / 5) for k, fn in variants.items()}
            for k, rate in rates.items():
                best[where][k] = max(best[where][k], rate)
                ratios[where][k].append(rate / rates["hover"])
    over = {w: {k: statistics.median(v) for k, v in r.items()} for w, r in ratios.items()}
    return best, over


def table_rows(result: dict[str, Any]) -> list[tuple[str, str, str]]:
    """Rows (what, rate, note) of the task figures of a bench result (none if absent)."""
    rows = []
    for where, rates in (result.get("task_steps_per_s") or {}).items():
        label = "single env" if where == "single" else f"native vector env, N = {where}"
        for variant, rate in rates.items():
            ratio = result["task_over_hover"][where][variant]
            rows.append(
                (f"{label}, {variant}", f"{rate:,.0f} steps/s", f"{ratio:.2f} × hover (paired)")
            )
    return rows


__all__ = [
    "EPISODE_STEPS",
    "TASK_VARIANTS",
    "VECTOR_SIZE",
    "abdomen_actions",
    "table_rows",
    "task_rates",
    "variant_env",
]
