"""`hawkmoth bench`'s result keys of shared/spec/CLI.md ("Additions"): the vector env with the
lane path off, and the SIMD kernels dispatched on this machine."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym import bench
from hawkmoth_gym._core import BatchEnv
from hawkmoth_gym.vector import HawkmothVectorEnv


def _cpu_has_avx2_fma() -> bool | None:
    """From /proc/cpuinfo (None where there is none to read)."""
    info = Path("/proc/cpuinfo")
    if not info.is_file():
        return None
    flags = next(
        (
            line.split(":", 1)[1].split()
            for line in info.read_text().splitlines()
            if line.startswith("flags")
        ),
        None,
    )
    return None if flags is None else ("avx2" in flags and "fma" in flags)


def test_detected_lane_path_follows_the_cpu(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HAWKMOTH_LANES", raising=False)
    detected = BatchEnv.detected_lane_path()
    assert detected in ("scalar", "v3")
    has = _cpu_has_avx2_fma()
    if has is not None and os.uname().machine == "x86_64":
        assert (detected == "v3") == has
    # a new vector env steps on it, and HAWKMOTH_LANES overrides it
    assert HawkmothVectorEnv(num_envs=4, num_threads=1)._core.lane_path == detected
    monkeypatch.setenv("HAWKMOTH_LANES", "portable")
    assert HawkmothVectorEnv(num_envs=4, num_threads=1)._core.lane_path == "portable"
    assert bench.simd_dispatched() == "none"
    monkeypatch.setenv("HAWKMOTH_LANES", "scalar")
    assert bench.simd_dispatched() == "none"
    monkeypatch.delenv("HAWKMOTH_LANES")
    assert bench.simd_dispatched() == ("avx2" if detected == "v3" else "none")


def test_bench_reports_the_scalar_vector_env_and_the_simd_kernels(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("HAWKMOTH_LANES", raising=False)
    result = bench.run_bench(sizes=(4, 8), min_time=0.01, repeats=1, progress=False)
    scalar = result["vec_env_steps_per_s_scalar"]
    assert set(scalar) == {"4", "8"}
    # the lane path off: the same run's scalar figures, measured (positive)
    assert scalar == result["vec_env_steps_per_s_by_lanes"]["scalar"]
    assert all(rate > 0 for rate in scalar.values())
    assert result["simd"] == ("avx2" if BatchEnv.detected_lane_path() == "v3" else "none")
    if result["simd"] == "avx2":
        assert "v3" in result["vec_env_steps_per_s_by_lanes"]
    # what training runs: the gust levels side by side, the reset cost, medians + quartiles
    for key in ("vec_env_steps_per_s_by_gust", "env_steps_per_s_single_by_gust"):
        assert set(result[key]) == {"none", "moderate", "severe"}
    for gust in bench.GUST_LEVELS:
        med = result["vec_env_steps_per_s_by_gust"][gust]["64"]
        q1, q3 = result["vec_env_steps_per_s_by_gust_quartiles"][gust]["64"]
        assert 0 < q1 <= med <= q3
        med = result["env_steps_per_s_single_by_gust"][gust]
        q1, q3 = result["env_steps_per_s_single_by_gust_quartiles"][gust]
        assert 0 < q1 <= med <= q3
        cost = result["reset_cost_env_steps"][gust]
        q1, q3 = result["reset_cost_env_steps_quartiles"][gust]
        assert 0 < q1 <= cost <= q3
    assert result["episode_mix"]["early_end_share"] == bench.EARLY_END_SHARE


def test_the_episode_mix_ends_the_documented_share_early() -> None:
    # 20,000 episodes: the early share is a binomial proportion (sd 0.003 at 0.8), so 0.02
    # is ~7 sd; the early lengths are uniform over the documented range
    mix = bench._EpisodeMix(20_000, seed=5)
    lo, hi = bench.EARLY_END_STEPS
    early = mix.left <= hi
    assert abs(early.mean() - bench.EARLY_END_SHARE) < 0.02
    assert mix.left[early].min() == lo and mix.left[early].max() == hi
    # the same seed gives the same lengths; an env that ends by itself is reset and redrawn
    assert (bench._EpisodeMix(20_000, seed=5).left == mix.left).all()
    small = bench._EpisodeMix(3, seed=1)
    small.left[:] = [5, 1, 100]
    ended = np.array([True, False, False])
    reset = small.tick(ended)
    assert reset.tolist() == [True, True, False]
    assert small.left[2] == 99


def test_quartiles_and_alternated_rounds() -> None:
    assert bench.quartiles([1.0, 2.0, 3.0, 4.0, 5.0]) == (2.0, 3.0, 4.0)
    calls: list[str] = []

    def make(name: str):
        def run() -> int:
            calls.append(name)
            return 1

        return run

    rates = bench.alternated({"a": make("a"), "b": make("b")}, rounds=4, round_time=0.0)
    assert {k: len(v) for k, v in rates.items()} == {"a": 4, "b": 4}
    assert all(r > 0 for v in rates.values() for r in v)
    # the order rotates: a first in even rounds, b first in odd ones
    assert calls[:4] == ["a", "b", "b", "a"]


def test_the_ab_workers_run_the_bench_s_own_training_runs() -> None:
    """``benches/gust_ab.py`` hands its workers the source of ``bench._EpisodeMix`` and
    ``bench._training_runs`` (one copy of the training configuration): that source runs on
    its own, without the package's module globals, and steps both envs."""
    import importlib.util
    import sys

    benches = Path(__file__).resolve().parent.parent / "benches"
    sys.path.insert(0, str(benches))
    try:
        spec = importlib.util.spec_from_file_location("gust_ab", benches / "gust_ab.py")
        assert spec is not None and spec.loader is not None
        gust_ab = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(gust_ab)
    finally:
        sys.path.remove(str(benches))
    head = gust_ab.WORKER.split("\nwork = {}")[0]
    scope: dict = {}
    exec(compile(head, "gust_ab worker", "exec"), scope)
    runs = scope["_training_runs"]("moderate", 4, {}, {"max_wingbeats": 3.0})
    assert runs["vec"]() == 5 * 4
    assert runs["single"]() == 20
