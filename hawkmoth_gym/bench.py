"""``hawkmoth bench``: throughput of the simulator and the environments on this machine.

Every figure is measured in one run, side by side, so ratios compare like with like:

- ``rk4_steps_per_s_single``: RK4 steps of the default model per second, one thread,
  stepped inside Rust (``Simulator.step(n)``);
- ``env_steps_per_s_single``: control steps per second of one ``HawkmothHoverEnv`` driven
  from Python (default control period: one half-stroke, i.e. 18 RK4 steps of the
  environments' reversal grid);
- ``vec_env_steps_per_s``: environment steps per second of the native vector env at each N;
- ``sync_vector_env_steps_per_s``: ``gymnasium.vector.SyncVectorEnv`` over the single env
  at N = 8, and ``native_over_sync`` the ratio of the native vector env at the same N;
- ``vec_env_steps_per_s_by_autoreset``: the native vector env at N = 64 in each autoreset
  mode (``NextStep``, ``SameStep``, ``Disabled``; episodes cut at 50 steps so every mode's
  reset path runs, ``Disabled`` resetting the ended envs through ``reset_mask``), measured
  interleaved in 10 × repeats short rounds: the best rate of each, and in
  ``autoreset_over_same_step`` each mode's median ratio to ``SameStep`` within a round;
- ``vec_env_steps_per_s_by_lanes``: the native vector env at each N on each lane path of
  this CPU runs (``scalar``, ``portable``, ``v3``; chosen with the environment
  variable ``HAWKMOTH_LANES`` when the env is built), measured interleaved in short rounds:
  the best rate of each, and in ``lanes_over_scalar`` each path's median ratio to
  ``scalar`` within a round (paired, so a shared machine's drifts cancel);
- ``vec_env_steps_per_s_scalar``: the native vector env at each N with the lane path off
  (``scalar``, the same run's figures as in ``vec_env_steps_per_s_by_lanes``);
- ``simd``: the lane kernels dispatched on this machine, ``"avx2"`` where a new vector env
  steps on the AVX2/FMA (``v3``) kernels, else ``"none"``;
- ``task_steps_per_s`` and ``task_over_hover``: the flower-tracking env and the ``abdomen``
  action set against the hover env, single and at N = 64, interleaved
  (:mod:`hawkmoth_gym.bench_tasks`);
- ``info_mode_step_us``: µs per control step of the single env and of the native vector env
  at N = 1 in each info mode (``full``, ``flat``, ``episode``) beside ``core``, the core's
  own step of a batch of one called directly (the physics and the binding), measured
  interleaved in short rounds (best of each); ``python_over_core`` each one's median
  extra time over ``core`` within a round, as a fraction of ``core``; and
  ``vector_1_over_single``: per info mode, the vector env's time per step at N = 1 over
  the single env's, the median of the rounds' ratios (paired: measured side by side in
  each round), quartiles in ``vector_1_over_single_quartiles`` (:func:`info_mode_costs`).
- what training runs (:func:`gust_rates`): ``vec_env_steps_per_s_by_gust`` (the native
  vector env at N = 64) and ``env_steps_per_s_single_by_gust`` (the single env), in gusts
  ``none``, ``moderate`` and ``severe``, with episodes ended as a learning policy ends
  them (:data:`EARLY_END_SHARE` of the episodes cut at a seeded uniform length in
  :data:`EARLY_END_STEPS`, the rest running to the env's own end), each the median of
  alternated rounds with its quartiles in ``…_quartiles``; ``reset_cost_env_steps``: one
  env's reset in env-step equivalents per gust level (the time of resetting all 64 envs of
  the vector env over that of stepping them once, paired in alternated rounds: the median
  ratio, quartiles in ``reset_cost_env_steps_quartiles``).

Medians and quartiles: a shared machine's load drifts within a run, so a figure measured
once can be off by 2×; alternating short rounds of every configuration spreads the drift
over all of them, the median of the rounds is the figure and the quartiles say how much it
moved. A ratio is only claimed paired, from the rounds measured side by side.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import bench_tasks, provenance
from ._core import BatchEnv, Simulator
from .atomic import write_text
from .env import HawkmothHoverEnv
from .markdown import md_table, shown, sig
from .vector import HawkmothVectorEnv, default_threads


def _rate(fn: Callable[[], int], min_time: float, repeats: int) -> float:
    """Best of ``repeats`` timings of ``fn`` (which returns the units done), units per s."""
    best = 0.0
    for _ in range(repeats):
        done, start = 0, time.perf_counter()
        while True:
            done += fn()
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        best = max(best, done / elapsed)
    return best


def _autoreset_rates(
    threads: int, gust: str, min_time: float, repeats: int, n: int = 64
) -> tuple[dict[str, float], dict[str, float]]:
    """Env-steps/s of the native vector env at N = ``n`` in each autoreset mode (best of
    the rounds), and each mode's rate over ``SameStep``'s (median over the rounds of the
    ratio within a round: paired, so the drifts of a shared machine cancel)."""
    import statistics

    from gymnasium.vector import AutoresetMode

    runs = {}
    for mode in AutoresetMode:
        venv = HawkmothVectorEnv(
            num_envs=n, num_threads=threads, gust=gust, autoreset_mode=mode, max_episode_steps=50
        )
        venv.reset(seed=0)
        actions = np.zeros((n, len(venv.action_names)), dtype=np.float32)
        disabled = mode == AutoresetMode.DISABLED

        def run(venv=venv, actions=actions, disabled=disabled) -> int:
            for _ in range(10):
                _, _, terminated, truncated, _ = venv.step(actions)
                if disabled:
                    ended = terminated | truncated
                    if ended.any():
                        venv.reset(options={"reset_mask": ended})
            return 10 * n

        runs[mode.value] = run
    best = dict.fromkeys(runs, 0.0)
    ratios: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(10 * repeats):  # interleaved short rounds
        rates = {name: _rate(run, min_time / 10, 1) for name, run in runs.items()}
        for name, rate in rates.items():
            best[name] = max(best[name], rate)
            ratios[name].append(rate / rates["SameStep"])
    return best, {name: statistics.median(r) for name, r in ratios.items()}


def quartiles(values: list[float]) -> tuple[float, float, float]:
    """Lower quartile, median and upper quartile of ``values`` (linear interpolation)."""
    q1, med, q3 = np.quantile(np.asarray(values, dtype=float), [0.25, 0.5, 0.75])
    return float(q1), float(med), float(q3)


def alternated(
    runs: dict[str, Callable[[], int]], rounds: int, round_time: float
) -> dict[str, list[float]]:
    """Rates (units per s) of each of ``runs`` in ``rounds`` alternated rounds of about
    ``round_time`` s each (the order rotating from round to round, so no run always
    follows the same one)."""
    names = list(runs)
    rates: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            rates[name].append(_rate(runs[name], round_time, 1))
    return rates


#: Gust levels of the training configuration measured by :func:`gust_rates`.
GUST_LEVELS = ("none", "moderate", "severe")
#: Share of the episodes that :func:`gust_rates` ends early (as a learning policy's
#: crashes do); the others run to the env's own end (termination or its horizon).
EARLY_END_SHARE = 0.8
#: Range of the early episode lengths, control steps (uniform, seeded).
EARLY_END_STEPS = (10, 40)


class _EpisodeMix:
    """Seeded episode lengths: with probability :data:`EARLY_END_SHARE` a uniform length in
    :data:`EARLY_END_STEPS`, else unbounded (the env's own end)."""

    def __init__(self, n: int, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.left = self.draw(n)

    def draw(self, n: int) -> np.ndarray:
        lo, hi = EARLY_END_STEPS
        lengths = self.rng.integers(lo, hi + 1, size=n)
        early = self.rng.random(n) < EARLY_END_SHARE
        return np.where(early, lengths, np.iinfo(np.int64).max // 2)

    def tick(self, ended: np.ndarray) -> np.ndarray:
        """One step done; ``ended`` the envs that ended by themselves. Returns the envs to
        reset (ended by themselves or cut early) and draws their next lengths."""
        self.left -= 1
        reset = ended | (self.left <= 0)
        if reset.any():
            self.left[reset] = self.draw(int(reset.sum()))
        return reset


def _training_runs(
    gust: str, n: int, vec_kwargs: dict[str, Any], env_kwargs: dict[str, Any]
) -> dict[str, Callable[[], int]]:
    """The training configuration's two runs in gust level ``gust`` (``vec``: the native
    vector env at N = ``n``, ``DISABLED`` autoreset, ended envs reset through
    ``reset_mask``; ``single``: the single env), each with :class:`_EpisodeMix`'s episode
    ends and zero actions, returning the env-steps done. ``vec_kwargs`` / ``env_kwargs``:
    further keyword arguments of the vector / both envs. Self-contained (module names
    only), so ``benches/gust_ab.py`` runs this source under other wheels too."""
    from gymnasium.vector import AutoresetMode

    venv = HawkmothVectorEnv(
        num_envs=n,
        gust=gust,
        autoreset_mode=AutoresetMode.DISABLED,
        **vec_kwargs,
        **env_kwargs,
    )
    venv.reset(seed=0)
    actions = np.zeros((n, len(venv.action_names)), dtype=np.float32)
    mix = _EpisodeMix(n, seed=1)

    def vec() -> int:
        for _ in range(5):
            _, _, terminated, truncated, _ = venv.step(actions)
            reset = mix.tick(terminated | truncated)
            if reset.any():
                venv.reset(options={"reset_mask": reset})
        return 5 * n

    env = HawkmothHoverEnv(gust=gust, **env_kwargs)
    env.reset(seed=0)
    action = np.zeros(tuple(env.action_space.shape or ()), dtype=np.float32)
    single_mix = _EpisodeMix(1, seed=2)

    def single() -> int:
        for _ in range(20):
            _, _, terminated, truncated, _ = env.step(action)
            if single_mix.tick(np.array([terminated or truncated]))[0]:
                env.reset()
        return 20

    return {"vec": vec, "single": single}


def gust_rates(threads: int, min_time: float, repeats: int, n: int = 64) -> dict[str, Any]:
    """The training configuration's throughput and reset cost in each of
    :data:`GUST_LEVELS` (module docs): the keys ``vec_env_steps_per_s_by_gust``,
    ``env_steps_per_s_single_by_gust``, ``reset_cost_env_steps`` and their
    ``…_quartiles``."""
    from gymnasium.vector import AutoresetMode

    runs: dict[str, Callable[[], int]] = {}
    for gust in GUST_LEVELS:
        training = _training_runs(gust, n, {"num_threads": threads}, {})
        vec, single = training["vec"], training["single"]
        # the reset cost: all n envs reset, against one step of all n (paired below)
        rvenv = HawkmothVectorEnv(
            num_envs=n, num_threads=threads, gust=gust, autoreset_mode=AutoresetMode.DISABLED
        )
        rvenv.reset(seed=3)
        everyone = np.ones(n, dtype=bool)
        actions = np.zeros((n, len(rvenv.action_names)), dtype=np.float32)

        def resets(venv=rvenv, everyone=everyone) -> int:
            venv.reset(options={"reset_mask": everyone})
            return n

        def steps(venv=rvenv, actions=actions) -> int:
            _, _, terminated, truncated, _ = venv.step(actions)
            ended = terminated | truncated
            if ended.any():  # rare (the first steps of an episode); keeps the envs alive
                venv.reset(options={"reset_mask": ended})
            return n

        runs[f"vec/{gust}"] = vec
        runs[f"single/{gust}"] = single
        runs[f"reset/{gust}"] = resets
        runs[f"step/{gust}"] = steps
    rounds = 5 * repeats
    rates = alternated(runs, rounds, min_time / 5)
    out: dict[str, Any] = {
        "vec_env_steps_per_s_by_gust": {},
        "vec_env_steps_per_s_by_gust_quartiles": {},
        "env_steps_per_s_single_by_gust": {},
        "env_steps_per_s_single_by_gust_quartiles": {},
        "reset_cost_env_steps": {},
        "reset_cost_env_steps_quartiles": {},
    }
    for gust in GUST_LEVELS:
        q1, med, q3 = quartiles(rates[f"vec/{gust}"])
        out["vec_env_steps_per_s_by_gust"][gust] = {str(n): med}
        out["vec_env_steps_per_s_by_gust_quartiles"][gust] = {str(n): [q1, q3]}
        q1, med, q3 = quartiles(rates[f"single/{gust}"])
        out["env_steps_per_s_single_by_gust"][gust] = med
        out["env_steps_per_s_single_by_gust_quartiles"][gust] = [q1, q3]
        # env-resets/s and env-steps/s of the same round: cost ratio step rate / reset rate
        paired = [s / r for s, r in zip(rates[f"step/{gust}"], rates[f"reset/{gust}"], strict=True)]
        q1, med, q3 = quartiles(paired)
        out["reset_cost_env_steps"][gust] = med
        out["reset_cost_env_steps_quartiles"][gust] = [q1, q3]
    out["episode_mix"] = {
        "early_end_share": EARLY_END_SHARE,
        "early_end_steps": list(EARLY_END_STEPS),
        "num_envs": n,
        "rounds": rounds,
    }
    return out


LANE_PATHS = ("scalar", "portable", "v3")


def simd_dispatched() -> str:
    """``"avx2"`` if a new vector env steps on the AVX2/FMA lane kernels (the ``v3`` path,
    detected, or named by ``HAWKMOTH_LANES``), else ``"none"``."""
    import os

    path = os.environ.get("HAWKMOTH_LANES") or BatchEnv.detected_lane_path()
    return "avx2" if path == "v3" else "none"


def _lane_rates(
    sizes: tuple[int, ...], threads: int, gust: str, min_time: float, repeats: int
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """Env-steps/s of the native vector env at each N on each lane path (best of the
    rounds), and each path's rate over ``scalar`` (median over the rounds of the ratio
    within a round)."""
    import os
    import statistics

    runs: dict[str, dict[str, Callable[[], int]]] = {}
    saved = os.environ.get("HAWKMOTH_LANES")
    try:
        for path in LANE_PATHS:
            os.environ["HAWKMOTH_LANES"] = path
            try:
                venvs = {
                    n: HawkmothVectorEnv(num_envs=n, num_threads=threads, gust=gust) for n in sizes
                }
            except Exception:  # a path this CPU cannot run (no AVX2/FMA)
                continue
            runs[path] = {}
            for n, venv in venvs.items():
                venv.reset(seed=0)
                actions = np.zeros((n, len(venv.action_names)), dtype=np.float32)
                steps = max(1, 200 // n)

                def run(venv=venv, actions=actions, steps=steps, n=n) -> int:
                    for _ in range(steps):
                        venv.step(actions)
                    return steps * n

                runs[path][str(n)] = run
    finally:
        if saved is None:
            os.environ.pop("HAWKMOTH_LANES", None)
        else:
            os.environ["HAWKMOTH_LANES"] = saved
    best = {p: dict.fromkeys(r, 0.0) for p, r in runs.items()}
    ratios: dict[str, dict[str, list[float]]] = {p: {n: [] for n in r} for p, r in runs.items()}
    for _ in range(3 * repeats):  # interleaved short rounds
        for key in (str(n) for n in sizes):
            rates = {p: _rate(r[key], min_time / 3, 1) for p, r in runs.items()}
            for p, rate in rates.items():
                best[p][key] = max(best[p][key], rate)
                ratios[p][key].append(rate / rates["scalar"])
    return best, {p: {n: statistics.median(v) for n, v in r.items()} for p, r in ratios.items()}


def info_mode_costs(
    gust: str, min_time: float, repeats: int, rounds: int = 10
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]], dict[str, list[float]]]:
    """µs per control step of the single env and of the native vector env at N = 1 in each
    info mode, and of the bare core step (see the module): ``(step_us, python_over_core,
    vector_1_over_single)``, the last per mode ``[lower quartile, median, upper
    quartile]`` of the vector env's time over the single env's within a round.
    Interleaved: ``rounds`` × ``repeats`` rounds of ``min_time / rounds`` s each, so a
    shared machine's drift hits every variant alike."""
    from .adapter import INFO_MODES

    core = BatchEnv([json.dumps({"gust": gust})], [0], threads=1, autoreset="same_step")
    core.reset([0])
    runners: dict[str, Callable[[], int]] = {}
    zeros = np.zeros((1, core.action_dim), dtype=np.float32)

    def bare() -> int:
        for _ in range(20):
            core.step(zeros)
        return 20

    runners["core"] = bare
    for mode in INFO_MODES:
        env = HawkmothHoverEnv(gust=gust, info=mode)
        env.reset(seed=0)
        vec = HawkmothVectorEnv(1, num_threads=1, gust=gust, info=mode)
        vec.reset(seed=0)
        one = zeros[0]

        def single(env=env, one=one) -> int:
            for _ in range(20):
                _, _, terminated, truncated, _ = env.step(one)
                if terminated or truncated:
                    env.reset()
            return 20

        def vector(vec=vec) -> int:
            for _ in range(20):
                vec.step(zeros)
            return 20

        runners[f"single/{mode}"] = single
        runners[f"vector_1/{mode}"] = vector
    best: dict[str, float] = dict.fromkeys(runners, 0.0)
    ratios: dict[str, list[float]] = {k: [] for k in runners if k != "core"}
    pairs: dict[str, list[float]] = {mode: [] for mode in INFO_MODES}
    for _ in range(rounds * repeats):
        here = {k: _rate(fn, min_time / rounds, 1) for k, fn in runners.items()}
        for k, rate in here.items():
            best[k] = max(best[k], rate)
        for k in ratios:
            ratios[k].append(here["core"] / here[k] - 1.0)
        for mode in INFO_MODES:
            pairs[mode].append(here[f"single/{mode}"] / here[f"vector_1/{mode}"])
    step_us: dict[str, dict[str, float]] = {"core": {"core": 1e6 / best["core"]}}
    over: dict[str, dict[str, float]] = {}
    for key, rate in best.items():
        if key == "core":
            continue
        kind, mode = key.split("/")
        step_us.setdefault(kind, {})[mode] = 1e6 / rate
        over.setdefault(kind, {})[mode] = float(np.median(ratios[key]))
    vector_over_single = {mode: list(quartiles(r)) for mode, r in pairs.items()}
    return step_us, over, vector_over_single


def info_mode_rows(result: dict[str, Any]) -> list[list[str]]:
    """Table rows of the vector env at N = 1 against the single env per info mode (none
    if ``result`` has no ``vector_1_over_single``)."""
    rows = []
    step_us = result.get("info_mode_step_us") or {}
    quarts = result.get("vector_1_over_single_quartiles") or {}
    for mode, med in (result.get("vector_1_over_single") or {}).items():
        single = (step_us.get("single") or {}).get(mode)
        vector = (step_us.get("vector_1") or {}).get(mode)
        q = quarts.get(mode)
        iqr = f"quartiles {sig(q[0])}–{sig(q[1])}; " if q else ""
        rows.append(
            [
                f"native vector env, N = 1, info {mode}, over the single env",
                f"{sig(med)} × the time",
                f"paired median, {iqr}best {sig(vector)} vs {sig(single)} µs per step",
            ]
        )
    return rows


def run_bench(
    sizes: tuple[int, ...] = (1, 8, 64, 256),
    min_time: float = 1.0,
    repeats: int = 3,
    threads: int | None = None,
    gust: str = "none",
    progress: bool = True,
) -> dict[str, Any]:
    """Measures every figure; returns the CLI contract's dict (plus extra keys)."""
    import gymnasium as gym
    from tqdm import tqdm

    threads = threads or default_threads()
    # the single env first: a bad gust level is refused before the progress bar starts
    env = HawkmothHoverEnv(gust=gust)
    tasks = 8 + len(sizes) + 1
    bar = tqdm(total=tasks, desc="bench", disable=not progress, leave=False)

    sim = Simulator()
    sim.step(200)

    def rk4() -> int:
        sim.step(2000)
        return 2000

    rk4_rate = _rate(rk4, min_time, repeats)
    bar.update()

    env.reset(seed=0)
    action_shape = tuple(env.action_space.shape or ())
    action = np.zeros(action_shape, dtype=np.float32)

    def single() -> int:
        for _ in range(50):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return 50

    single_rate = _rate(single, min_time, repeats)
    bar.update()

    vec_rates: dict[str, float] = {}
    for n in sizes:
        venv = HawkmothVectorEnv(num_envs=n, num_threads=threads, gust=gust)
        venv.reset(seed=0)
        actions = np.zeros((n, action_shape[0]), dtype=np.float32)
        steps = max(1, 400 // n)

        def vec(venv=venv, actions=actions, steps=steps, n=n) -> int:
            for _ in range(steps):
                venv.step(actions)
            return steps * n

        vec_rates[str(n)] = _rate(vec, min_time, repeats)
        bar.update()

    by_mode, over_same_step = _autoreset_rates(threads, gust, min_time, repeats)
    bar.update()

    by_lanes, lanes_over_scalar = _lane_rates(sizes, threads, gust, min_time, repeats)
    bar.update()

    by_task, task_over_hover = bench_tasks.task_rates(threads, gust, min_time, repeats)
    bar.update()

    info_step_us, info_over_core, vector_over_single = info_mode_costs(gust, min_time, repeats)
    bar.update()
    by_gust = gust_rates(threads, min_time, repeats)
    bar.update()

    n_sync = 8
    sync = gym.vector.SyncVectorEnv(
        [lambda: HawkmothHoverEnv(gust=gust) for _ in range(n_sync)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    sync.reset(seed=0)
    sync_actions = np.zeros((n_sync, action_shape[0]), dtype=np.float32)

    def sync_step() -> int:
        for _ in range(20):
            sync.step(sync_actions)
        return 20 * n_sync

    sync_rate = _rate(sync_step, min_time, repeats)
    bar.update()
    native = vec_rates.get(str(n_sync))
    if native is None:
        venv = HawkmothVectorEnv(num_envs=n_sync, num_threads=threads, gust=gust)
        venv.reset(seed=0)
        native = _rate(lambda: (venv.step(sync_actions), 20 * n_sync)[1], min_time, repeats)
    bar.update()
    bar.close()
    return {
        "rk4_steps_per_s_single": rk4_rate,
        "env_steps_per_s_single": single_rate,
        "vec_env_steps_per_s": vec_rates,
        "threads": threads,
        "sync_vector_env_steps_per_s": {str(n_sync): sync_rate},
        "vec_env_steps_per_s_by_autoreset": by_mode,
        "autoreset_over_same_step": over_same_step,
        "vec_env_steps_per_s_by_lanes": by_lanes,
        "lanes_over_scalar": lanes_over_scalar,
        "vec_env_steps_per_s_scalar": dict(by_lanes["scalar"]),
        "simd": simd_dispatched(),
        "task_steps_per_s": by_task,
        "task_over_hover": task_over_hover,
        "info_mode_step_us": info_step_us,
        "python_over_core": info_over_core,
        "vector_1_over_single": {m: q[1] for m, q in vector_over_single.items()},
        "vector_1_over_single_quartiles": {m: [q[0], q[2]] for m, q in vector_over_single.items()},
        **by_gust,
        "native_over_sync": native / sync_rate,
        "rk4_step_us": 1e6 / rk4_rate,
        "rk4_steps_per_env_step": int(sim.steps_per_wingbeat // 2),
        "gust": gust,
        "machine": provenance.machine(),
        "git": provenance.git(),
        "versions": provenance.versions(),
        "date": provenance.utc_now(),
    }


def gust_rows(result: dict[str, Any]) -> list[list[str]]:
    """Table rows of :func:`gust_rates`' keys in ``result`` (none if absent)."""
    rows: list[list[str]] = []
    vec = result.get("vec_env_steps_per_s_by_gust") or {}
    vq = result.get("vec_env_steps_per_s_by_gust_quartiles") or {}
    single = result.get("env_steps_per_s_single_by_gust") or {}
    sq = result.get("env_steps_per_s_single_by_gust_quartiles") or {}
    cost = result.get("reset_cost_env_steps") or {}
    cq = result.get("reset_cost_env_steps_quartiles") or {}

    def iqr(q: Any) -> str:
        return f"quartiles {sig(q[0])}–{sig(q[1])}" if q else ""

    for gust, by_n in vec.items():
        for n, rate in by_n.items():
            rows.append(
                [
                    f"native vector env, N = {n}, gust {gust}, early ends",
                    f"{sig(rate)} env-steps/s",
                    iqr(vq.get(gust, {}).get(n)),
                ]
            )
    for gust, rate in single.items():
        rows.append(
            [f"single env, gust {gust}, early ends", f"{sig(rate)} steps/s", iqr(sq.get(gust))]
        )
    for gust, c in cost.items():
        rows.append([f"one env's reset, gust {gust}", f"{sig(c)} env-steps", iqr(cq.get(gust))])
    return rows


def print_table(result: dict[str, Any]) -> None:
    """A readable summary of a bench result."""
    rows = [
        (
            "RK4 step, single thread (Rust)",
            f"{result['rk4_steps_per_s_single']:,.0f} steps/s",
            f"{result['rk4_step_us']:.2f} µs/step",
        ),
        ("single env through Python", f"{result['env_steps_per_s_single']:,.0f} steps/s", ""),
    ]
    for n, rate in result["vec_env_steps_per_s"].items():
        rows.append(
            (
                f"native vector env, N = {n}",
                f"{rate:,.0f} env-steps/s",
                f"{result['threads']} threads",
            )
        )
    for mode, rate in result["vec_env_steps_per_s_by_autoreset"].items():
        ratio = result["autoreset_over_same_step"][mode]
        rows.append(
            (
                f"native vector env, N = 64, {mode}",
                f"{rate:,.0f} env-steps/s",
                f"{ratio:.2f} × SameStep (paired median)",
            )
        )
    for path, rates in result.get("vec_env_steps_per_s_by_lanes", {}).items():
        for n, rate in rates.items():
            ratio = result["lanes_over_scalar"][path][n]
            rows.append(
                (
                    f"native vector env, N = {n}, {path} lanes",
                    f"{rate:,.0f} env-steps/s",
                    f"{ratio:.2f} × scalar (paired median)",
                )
            )
    rows += bench_tasks.table_rows(result)
    rows += [(row[0], row[1], row[2]) for row in gust_rows(result)]
    rows += [(row[0], row[1], row[2]) for row in info_mode_rows(result)]
    for n, rate in result["sync_vector_env_steps_per_s"].items():
        rows.append(
            (
                f"gymnasium SyncVectorEnv, N = {n}",
                f"{rate:,.0f} env-steps/s",
                f"native / sync = {result['native_over_sync']:.1f}x",
            )
        )
    if "simd" in result:
        rows.append(("lane kernels dispatched (simd)", result["simd"], ""))
    width = max(len(r[0]) for r in rows)
    print(f"hawkmoth bench — {result['machine']['cpu']}, {result['date']}")
    for name, value, note in rows:
        print(f"  {name:<{width}}  {value:>24}  {note}")


def markdown_section(out_dir: Path) -> list[str]:
    """The report's throughput section (below its heading): the table of
    ``OUT/bench.json`` (``hawkmoth bench --json``), or a note saying how to make it."""
    md: list[str] = []
    path = out_dir / "bench.json"
    if not path.is_file():
        return [
            *md,
            f"No `{path.name}` in the output directory: run `hawkmoth bench --json "
            f"{shown(path)}` before `hawkmoth report` (as `make demo` does) to include the "
            "throughput of this machine.",
            "",
        ]
    try:
        b = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        return [*md, f"`{path.name}` could not be read: {err}.", ""]
    rows = [
        [
            "RK4 step, one thread (Rust)",
            f"{sig(b.get('rk4_steps_per_s_single'))} steps/s",
            f"{sig(b.get('rk4_step_us'))} µs per step",
        ],
        ["single env through Python", f"{sig(b.get('env_steps_per_s_single'))} steps/s", ""],
    ]
    for n, rate in (b.get("vec_env_steps_per_s") or {}).items():
        rows.append(
            [
                f"native vector env, N = {n}",
                f"{sig(rate)} env-steps/s",
                f"{b.get('threads')} threads",
            ]
        )
    rows += [list(row) for row in bench_tasks.table_rows(b)]
    rows += gust_rows(b)
    rows += info_mode_rows(b)
    for n, rate in (b.get("sync_vector_env_steps_per_s") or {}).items():
        note = ""
        if b.get("native_over_sync") is not None:
            note = f"native / sync = {sig(b['native_over_sync'])}×"
        rows.append([f"gymnasium SyncVectorEnv, N = {n}", f"{sig(rate)} env-steps/s", note])
    machine = b.get("machine", {})
    md.append(
        f"`hawkmoth bench` ({b.get('date', 'date unknown')}, {machine.get('cpu', 'CPU unknown')}"
        f", gusts `{b.get('gust', 'none')}`); one env step = "
        f"{b.get('rk4_steps_per_env_step', '?')} RK4 steps (a half-stroke). "
        "BENCHMARKS.md says what each figure means."
    )
    md += md_table(["what", "rate", "note"], rows, "lrl")
    return md


def main(json_path: Path | None = None, **kwargs: Any) -> dict[str, Any]:
    result = run_bench(**kwargs)
    print_table(result)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        write_text(json_path, json.dumps(result, indent=2) + "\n")
    return result
