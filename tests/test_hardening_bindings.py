"""Hardening of the binding layer: each test reproduces a
defect's minimal repro, then asserts the fixed behaviour.

- no Rust panic crosses into Python (InternalError, a HawkmothError, never PanicException);
- study disturbances start at the trimmed wingbeat and stroke phase; ``timing()`` reports
  the trimmed period;
- long calls answer Ctrl-C, absurd lengths are refused, the pool is bounded by the CPUs,
  the trim runs with the GIL released;
- one state validation, validated times, exact JSON float round trips, typed errors naming
  the field, no nonsense configuration accepted, no use after ``close()``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import hawkmoth_gym
from hawkmoth_gym import (
    ConfigError,
    EnvClosedError,
    HawkmothError,
    InternalError,
    InvalidIndexError,
    InvalidStateError,
    _core,
)
from hawkmoth_gym._core import MAX_STEPS_PER_CALL, BatchEnv, Simulator
from hawkmoth_gym.config import build_config
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

PYTHON_DIR = Path(__file__).resolve().parents[1] / "rust" / "python"
CALM = {"gust": "none", "max_wingbeats": 20}


def _calm_batch(n: int = 2, **overrides) -> BatchEnv:
    cfg = build_config(None, **{**CALM, **overrides})
    return BatchEnv([cfg] * n, [0] * n, threads=1, autoreset=False)


# --- item 2: no panic across the boundary -------------------------------------------------


def test_a_panic_becomes_internal_error_not_panic_exception() -> None:
    with pytest.raises(InternalError, match="deliberate panic") as info:
        _core._debug_panic()
    err = info.value
    assert isinstance(err, HawkmothError) and isinstance(err, RuntimeError)
    assert isinstance(err, Exception)  # PanicException is a BaseException only
    assert err.reason == "deliberate panic (debug hook)"
    try:  # what user code writes
        _core._debug_panic("caught")
    except Exception as e:
        assert type(e).__name__ == "InternalError"


@pytest.mark.parametrize("make", [Simulator, _calm_batch], ids=["Simulator", "BatchEnv"])
def test_an_object_that_panicked_refuses_every_later_call(make) -> None:
    obj = make()
    with pytest.raises(InternalError, match="debug hook"):
        obj._debug_panic()
    for call in (
        lambda: obj._debug_panic(),
        lambda: obj.step(1) if isinstance(obj, Simulator) else obj.reset(),
        lambda: obj.time if isinstance(obj, Simulator) else obj.num_envs,
    ):
        with pytest.raises(InternalError, match="unusable after an earlier internal error"):
            call()
    if isinstance(obj, BatchEnv):
        obj.close()  # cleanup never raises, even on a poisoned object
    fresh = make()  # other objects are unaffected
    assert (fresh.time == 0.0) if isinstance(fresh, Simulator) else fresh.num_envs == 2


def _entry_points(source: str) -> list[tuple[str, str]]:
    """``(name, body start)`` of every pyo3 entry point of one file of rust/python/: the
    functions of each ``#[pymethods]`` block, and each ``#[pyfunction]`` / ``#[pymodule]``."""

    def body_after(pos: int) -> str:
        depth = 0
        i = pos
        while True:
            c = source[i]
            if c in "([<":
                depth += 1
            elif c in ")]>" and source[i - 1] != "-":
                depth -= 1
            elif c == "{" and depth == 0:
                return source[i + 1 : i + 120].strip()
            i += 1

    found = []
    for m in re.finditer(r"#\[pymethods\]\s*impl\s+\w+\s*\{", source):
        depth, i = 1, m.end()
        start = i
        while depth:
            depth += {"{": 1, "}": -1}.get(source[i], 0)
            i += 1
        block = source[start:i]
        offset = start
        for f in re.finditer(r"\n    (?:pub(?:\([^)]*\))?\s+)?fn (\w+)", block):
            found.append((f.group(1), body_after(offset + f.end())))
    free = r"#\[(pyfunction|pymodule)\](?:\s*#\[[^\]]*\])*\s*(?:pub(?:\([^)]*\))?\s+)?fn (\w+)"
    for m in re.finditer(free, source):
        found.append((m.group(2), body_after(m.end())))
    return found


def test_every_entry_point_runs_inside_the_panic_guard() -> None:
    files = sorted(PYTHON_DIR.rglob("*.rs"))
    entries = []
    for path in files:
        source = path.read_text()
        found = _entry_points(source)
        # per file, the scan sees every free entry point and every #[pymethods] block
        free = len(re.findall(r"#\[(?:pyfunction|pymodule)\]", source))
        methods = len(re.findall(r"#\[pymethods\]", source))
        assert len(found) >= free + methods, f"{path.name}: the scan missed entry points"
        entries += found
    names = {n for n, _ in entries}
    # the scan finds the entry points (a broken scan would pass vacuously)
    assert {"step", "reset", "run_for", "state", "set_state", "trim", "_core", "new"} <= names
    assert {"monodromy", "quat_rotate", "_raise_core_error", "_debug_panic"} <= names
    assert len(entries) >= 65  # rust/python.rs had 65 before its split into rust/python/
    unguarded = [
        n
        for n, body in entries
        if not re.match(r"(guard\(|self\s*\.guard\s*\.(run|open|debug_panic)\()", body)
    ]
    assert unguarded == [], f"entry points outside the panic guard: {unguarded}"


# --- item 5: study disturbances in trimmed wingbeats ------------------------------------------


def test_study_disturbance_starts_at_the_trimmed_wingbeat_and_phase() -> None:
    batch = _calm_batch()
    names = batch.obs_names()
    _, _, period = batch.timing()
    batch.reset([0, 0])
    batch.set_study_disturbance(1, "longitudinal_1", 10)
    zero = np.zeros((2, batch.action_dim))
    first_difference = None
    for k in range(24):
        obs = batch.step(zero)[0]
        a, b = batch.pose(0), batch.pose(1)
        if k == 19:  # the end of wingbeat 10 (half-stroke control: 2 steps per wingbeat)
            assert a["time_s"] == pytest.approx(10 * period, rel=1e-12)
            # at the stroke phase of the episode start (phase 0, start of a downstroke)
            assert obs[0, names.index("sin_phase")] == pytest.approx(0.0, abs=1e-6)
            assert obs[0, names.index("cos_phase")] == pytest.approx(1.0, abs=1e-9)
        if first_difference is None and not np.array_equal(a["state"], b["state"]):
            first_difference = k
    # unchanged through wingbeat 10, changed within the next half-stroke; with the
    # untrimmed period (29.46 Hz vs the trimmed ~31.5 Hz) it started at wingbeat 10.70
    assert first_difference == 20


def test_timing_reports_the_trimmed_period() -> None:
    batch = _calm_batch(1)
    steps_per_control, _, period = batch.timing()
    batch.reset([0])
    zero = np.zeros((1, batch.action_dim))
    batch.step(zero)
    batch.step(zero)  # two half-strokes: one hover wingbeat
    assert batch.pose(0)["time_s"] == pytest.approx(period, rel=1e-12)
    # the trim on the env's step grid (the reversal grid at 36 steps per wingbeat)
    trimmed = _core.trim('[integration]\ngrid = "reversal"\n', steps_per_wingbeat=36)
    assert period == pytest.approx(1.0 / trimmed["frequency_hz"], rel=1e-12)
    assert abs(period - 1 / 29.46) > 1e-4  # not the untrimmed model's period
    assert steps_per_control == 18


# --- item 6: signals, absurd lengths, threads, GIL --------------------------------------------


def _interrupt(code: str, tmp_path: Path) -> tuple[float, int, str]:
    """Runs ``code`` in a fresh interpreter, sends SIGINT once it printed ``ready`` (and
    entered the Rust call), and returns (seconds until it exited, return code, stderr)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=tmp_path,  # not the repo root: import the installed package
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        time.sleep(0.5)  # well inside the call, which runs for hours
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        return time.monotonic() - t0, proc.returncode, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT semantics")
@pytest.mark.parametrize("call", ["sim.step(10**9)", "sim.run_for(1e5)"], ids=["step", "run_for"])
def test_ctrl_c_interrupts_a_long_simulator_call_within_a_second(call, tmp_path) -> None:
    code = (
        "from hawkmoth_gym._core import Simulator\n"
        "sim = Simulator()\n"
        "print('ready', flush=True)\n"
        f"{call}\n"
    )
    elapsed, rc, err = _interrupt(code, tmp_path)
    assert "KeyboardInterrupt" in err, err
    assert rc != 0
    assert elapsed < 1.0


def test_an_interrupted_call_equals_an_uninterrupted_one() -> None:
    """The signal checks slice the work but do not change it: 3,000 steps in slices equal
    3,000 steps in single calls bit for bit."""
    a, b = Simulator(), Simulator()
    a.step(3000)
    for _ in range(3000):
        b.step()
    np.testing.assert_array_equal(a.state, b.state)
    assert a.time == b.time


def test_absurd_run_lengths_are_refused_naming_the_argument() -> None:
    sim = Simulator()
    with pytest.raises(ConfigError) as info:
        sim.step(10**12)
    assert info.value.field == "n"
    with pytest.raises(ConfigError):
        sim.step(MAX_STEPS_PER_CALL + 1)
    sim.step(0)  # zero steps: fine
    with pytest.raises(ConfigError) as info:
        sim.run_for(1e300)
    assert info.value.field == "duration_s"
    for bad in (-1.0, float("nan"), float("inf"), "1"):
        with pytest.raises(ConfigError) as info:
            sim.run_for(bad)
        assert info.value.field == "duration_s"
    assert sim.time == 0.0
    with pytest.raises(ConfigError) as info:
        build_config(None, control_period=2**31)
    assert info.value.field == "control_period"
    with pytest.raises(ConfigError) as info:
        build_config(None, control_period=100 * 36 + 1)
    assert info.value.field == "control_period"
    build_config(None, control_period=100 * 36)  # 100 wingbeats of 36 steps: the largest


def test_threads_are_bounded_by_the_cpus_and_the_envs() -> None:
    cfg = build_config(None, **CALM)
    batch = BatchEnv([cfg] * 3, [0, 1, 2], threads=10000)
    assert 1 <= batch.threads <= min(3, os.cpu_count() or 1)
    with pytest.raises(ConfigError) as info:
        BatchEnv([cfg], [0], threads=0)
    assert info.value.field == "threads"


def test_env_construction_releases_the_gil_during_the_trim() -> None:
    """Another Python thread keeps running while a BatchEnv is built around a trim that is
    not memoised yet (a fresh model: a frequency no other test uses)."""
    # a fine trim (2000 steps per wingbeat: ~0.2 s in the LTO build) takes a while;
    # 29.4611 Hz is used nowhere else
    cfg = build_config(None, frequency_hz=29.4611, steps_per_wingbeat=2000, **CALM)
    done = threading.Event()
    built: list[float] = []

    def build() -> None:
        t0 = time.perf_counter()
        BatchEnv([cfg], [0])
        built.append(time.perf_counter() - t0)
        done.set()

    ticks = 0
    t = threading.Thread(target=build)
    t.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.0005)
    t.join()
    # holding the GIL, the constructor would let this loop tick at most a few times
    # (the switch interval is 5 ms); released, it ticks throughout the trim
    assert built[0] > 0.05, "the trim was memoised: pick another frequency"
    assert ticks >= 20


# --- item 7: one state validation ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("index", "value", "field"),
    [
        (3, 1e200, "quaternion"),  # |q|² overflows: normalising gave a zero quaternion
        (7, 1e300, "velocity"),
        (8, 2e3, "velocity"),
        (11, 1e9, "angular_velocity"),
        (0, 1e300, "position"),
        (2, -2e6, "position"),
        (9, float("nan"), "w"),
    ],
)
def test_the_state_setter_refuses_what_a_step_would_refuse(index, value, field) -> None:
    sim = Simulator()
    sim.step(3)
    before, t = sim.state, sim.time
    s = before.copy()
    s[index] = value
    with pytest.raises(InvalidStateError) as info:
        sim.state = s
    assert info.value.field == field
    np.testing.assert_array_equal(sim.state, before)
    assert sim.time == t
    sim.step()  # still usable


def test_a_large_but_normalisable_quaternion_is_accepted() -> None:
    sim = Simulator()
    s = sim.state.copy()
    s[3:7] = [1e150, 0.0, 0.0, 1e150]
    sim.state = s
    np.testing.assert_allclose(sim.state[3:7], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], rtol=1e-15)


# --- item 8: validated times -------------------------------------------------------------------


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), "soon"])
def test_add_study_disturbance_refuses_a_bad_start(bad) -> None:
    sim, reference = Simulator(), Simulator()
    with pytest.raises(ConfigError) as info:
        sim.add_study_disturbance("longitudinal_1", bad)
    assert info.value.field == "start_s"
    sim.step(40)
    reference.step(40)
    np.testing.assert_array_equal(sim.state, reference.state)  # nothing was scheduled


@pytest.mark.parametrize("bad", [-1e300, -1.0, float("nan"), float("inf")])
def test_set_study_disturbance_refuses_a_bad_start(bad) -> None:
    batch = _calm_batch()
    batch.reset([0, 0])
    with pytest.raises(ConfigError) as info:
        batch.set_study_disturbance(0, "longitudinal_1", bad)
    assert info.value.field == "start_wingbeat"
    zero = np.zeros((2, batch.action_dim))
    for _ in range(4):
        batch.step(zero)
    np.testing.assert_array_equal(batch.pose(0)["state"], batch.pose(1)["state"])


# --- item 9: exact float round trip through JSON --------------------------------------------


def test_configs_round_trip_floats_exactly_through_json() -> None:
    rng = np.random.default_rng(9)
    # random bit patterns: every mantissa, exponents from 1e-300 to 1e300
    mantissa = rng.uniform(1.0, 2.0, 3000)
    exponent = rng.integers(-990, 990, 3000)
    values = np.ldexp(mantissa, exponent)
    changed = 0
    for v in values.tolist():
        cfg = json.loads(build_config(None, max_position_error_r=v))
        changed += cfg["termination"]["max_position_error_r"] != v
    assert changed == 0


# --- item 10: typed errors naming the field -----------------------------------------------------


@pytest.mark.parametrize("bad", [-1, 2**64, 2**70, 1.5, "0", True])
def test_bad_seeds_raise_config_error_naming_the_seed(bad) -> None:
    cfg = build_config(None, **CALM)
    with pytest.raises(ConfigError) as info:
        BatchEnv([cfg, cfg], [0, bad])
    assert info.value.field == "seeds[1]"
    batch = BatchEnv([cfg], [0])
    with pytest.raises(ConfigError) as info:
        batch.reset([bad])
    assert info.value.field == "seeds[0]"
    with pytest.raises(ConfigError) as info:
        batch.reset_one(0, bad)
    assert info.value.field == "seed"
    with pytest.raises(ConfigError) as info:
        BatchEnv([cfg], [0], threads=bad)
    assert info.value.field == "threads"
    with pytest.raises(ConfigError) as info:
        Simulator().step(bad)
    assert info.value.field == "n"


def test_the_largest_seed_is_accepted() -> None:
    batch = _calm_batch(1)
    batch.reset([2**64 - 1])
    batch.reset_one(0, np.uint64(2**64 - 1))


@pytest.mark.parametrize("bad", [-1, 2, 2**64, "0", 0.0, None])
def test_bad_indices_raise_invalid_index_error(bad) -> None:
    batch = _calm_batch()
    batch.reset([0, 0])
    calls = [
        lambda: batch.pose(bad),
        lambda: batch.reset_one(bad),
        lambda: batch.episode_start_state(bad),
        lambda: batch.set_study_disturbance(bad, "lateral_1", 0.0),
        lambda: batch.reset_from_state(bad, batch.episode_start_state(0)),
    ]
    for call in calls:
        with pytest.raises(InvalidIndexError) as info:
            call()
        assert isinstance(info.value, IndexError) and isinstance(info.value, HawkmothError)
        assert info.value.field == "index"
    # the vector env's method reaches the same check
    vec = HawkmothVectorEnv(2, **CALM)
    vec.reset(seed=0)
    with pytest.raises(InvalidIndexError):
        vec.set_study_disturbance(5, "lateral_1", 0.0)


@pytest.mark.parametrize("bad", ["x", None, [0.1], True])
def test_sensor_noise_of_the_wrong_type_names_the_field(bad) -> None:
    with pytest.raises(ConfigError) as info:
        build_config(None, sensor_noise=bad)
    assert info.value.field == "sensor_noise"


def test_every_exception_class_is_exported_and_documented() -> None:
    for name in (
        "ConfigError",
        "InvalidActionError",
        "InvalidStateError",
        "InvalidIndexError",
        "SimulationDivergedError",
        "NotConvergedError",
        "EnvClosedError",
        "InternalError",
    ):
        cls = getattr(hawkmoth_gym, name)
        assert cls is getattr(_core, name)
        assert issubclass(cls, HawkmothError)
        assert cls.__doc__ and name in hawkmoth_gym.__doc__
        assert name in hawkmoth_gym.__all__


# --- item 11: nonsense refused --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"sensor_noise": 4.9e162}, "sensors.velocity_noise"),
        ({"sensors__position_noise": 101.0}, "sensors.position_noise"),
        ({"reward__action_change": 1.8e308}, "reward.action_change"),
        ({"reward__position": -1.0}, "reward.position"),
        ({"reward__alive": -1.0}, "reward.alive"),
        ({"reward__alive": 0.0}, "reward.alive"),
        ({"reward__alive": 2e6}, "reward.alive"),
    ],
)
def test_nonsense_configs_are_refused(overrides, field) -> None:
    with pytest.raises(ConfigError) as info:
        build_config(None, **overrides)
    assert info.value.field == field


@pytest.mark.parametrize("text", ["[]", "[1, 2]", '{"reward": []}', '{"model": {"wing": []}}'])
def test_a_json_array_is_not_a_config(text) -> None:
    with pytest.raises(ConfigError):
        BatchEnv.normalise_config(text)


def test_the_largest_weights_keep_the_reward_inside_its_bounds(rng) -> None:
    big = {
        f"reward__{k}": 1e6
        for k in ("position", "attitude", "velocity", "angular_velocity", "action", "action_change")
    }
    env = HawkmothHoverEnv(gust="severe", max_wingbeats=10, reward__alive=1e6, **big)
    env.reset(seed=1)
    for _ in range(20):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 7))
        assert np.isfinite(obs).all()
        assert 0.0 < reward <= 1e6
        if terminated or truncated:
            env.reset()


def test_the_largest_sensor_noise_keeps_observations_finite() -> None:
    env = HawkmothHoverEnv(gust="none", max_wingbeats=5, sensor_noise=100.0)
    obs, _ = env.reset(seed=0)
    assert np.isfinite(obs).all()
    obs = env.step(np.zeros(7))[0]
    assert np.isfinite(obs).all() and np.abs(obs).max() > 10.0  # the noise is there


def test_no_step_or_reset_after_close() -> None:
    env = HawkmothHoverEnv(**CALM)
    env.reset(seed=0)
    env.step(np.zeros(7))
    env.close()
    env.close()  # idempotent, as Gymnasium requires
    with pytest.raises(EnvClosedError):
        env.step(np.zeros(7))
    with pytest.raises(EnvClosedError):
        env.reset()
    assert env.pose()["state"].shape == (13,)  # reading stays possible

    vec = HawkmothVectorEnv(2, **CALM)
    vec.reset(seed=0)
    vec.close()
    with pytest.raises(EnvClosedError):
        vec.step(np.zeros((2, 7), np.float32))

    batch = _calm_batch()
    assert not batch.closed
    batch.close()
    assert batch.closed
    for call in (
        lambda: batch.step(np.zeros((2, 7))),
        lambda: batch.reset(),
        lambda: batch.reset_one(0),
        lambda: batch.set_study_disturbance(0, "lateral_1", 0.0),
    ):
        with pytest.raises(EnvClosedError):
            call()


@pytest.mark.parametrize("bad", [-1, 2**64, 1.5, "a", True])
def test_the_gymnasium_envs_refuse_bad_seeds_with_config_error(bad) -> None:
    env = HawkmothHoverEnv(**CALM)
    with pytest.raises(ConfigError) as info:
        env.reset(seed=bad)
    assert info.value.field == "seed"
    vec = HawkmothVectorEnv(2, **CALM)
    with pytest.raises(ConfigError) as info:
        vec.reset(seed=bad)
    assert info.value.field == "seed"
    with pytest.raises(ConfigError) as info:
        vec.reset(seed=[0, bad])
    assert info.value.field == "seed[1]"


def test_wrong_argument_types_raise_typed_errors_naming_the_argument() -> None:
    from hawkmoth_gym import InvalidActionError

    with pytest.raises(ConfigError) as info:
        _core.trim(steps_per_wingbeat=-1)
    assert info.value.field == "steps_per_wingbeat"
    with pytest.raises(ConfigError) as info:
        _core.trim(max_iterations=2**32)
    assert info.value.field == "max_iterations"
    sim = Simulator()
    with pytest.raises(ConfigError) as info:
        sim.blend_kinematics("fast")
    assert info.value.field == "frequency_hz"
    with pytest.raises(InvalidActionError) as info:
        sim.blend_kinematics(29.46, right={"stroke_scale": "big"})
    assert info.value.field == "right.stroke_scale"
    with pytest.raises(InvalidActionError) as info:
        sim.blend_kinematics(29.46, left=[1.0])
    assert info.value.field == "left"
    with pytest.raises(ConfigError) as info:
        sim.add_pulse(0.0, 0.01, "up", [0.0, 0.0, 0.0])
    assert info.value.field == "pulse.force_body_n"
    with pytest.raises(ConfigError) as info:
        sim.add_pulse(0.0, None, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert info.value.field == "pulse.duration_s"
    sim.step(2)  # nothing was scheduled or changed
    reference = Simulator()
    reference.step(2)
    np.testing.assert_array_equal(sim.state, reference.state)
