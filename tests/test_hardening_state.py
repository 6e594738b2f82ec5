"""No corrupt state is ever accepted, and no argument aborts the process: snapshot and
pickle restores validated whole and applied all or nothing, the analysis kernels'
sizes bounded before any allocation (rust/env/snapshot.rs, rust/batch.rs,
rust/python/analysis.rs)."""

from __future__ import annotations

import json
import pickle
import struct
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hawkmoth_gym  # noqa: F401  (registers the envs)
from hawkmoth_gym import (
    ConfigError,
    EnvClosedError,
    HawkmothError,
    InternalError,
    InvalidStateError,
    _core,
)

# --------------------------------------------------------------------------------------
# the analysis kernels: bounded before any allocation, in a child process


KERNEL_REPROS = textwrap.dedent(
    """
    import sys, time
    from hawkmoth_gym import _core, ConfigError
    sim = _core.Simulator()
    calls = {
        "orbit_jacobians steps=1e11": lambda: _core.orbit_jacobians(
            sim, 1e-6, 1e-6, steps=10**11, threads=1),
        "monodromy steps=1e11": lambda: _core.monodromy(sim, ["u"], [1e-6], steps=10**11),
        "monodromy steps=2**62": lambda: _core.monodromy(sim, ["u"], [1e-6], steps=2**62),
        "orbit_jacobians steps=2**62": lambda: _core.orbit_jacobians(
            sim, 1e-6, 1e-6, steps=2**62),
        "monodromy steps=-1": lambda: _core.monodromy(sim, ["u"], [1e-6], steps=-1),
        "monodromy steps=0": lambda: _core.monodromy(sim, ["u"], [1e-6], steps=0),
        "monodromy steps=1.5": lambda: _core.monodromy(sim, ["u"], [1e-6], steps=1.5),
        "monodromy threads=0": lambda: _core.monodromy(sim, ["u"], [1e-6], threads=0),
        "orbit_jacobians threads=-3": lambda: _core.orbit_jacobians(
            sim, 1e-6, 1e-6, threads=-3),
        "monodromy epsilons x 1e6": lambda: _core.monodromy(
            sim, ["u"] * 12, [1e-6] * 10**6, steps=1),
        "BatchEnv 10**5 envs": lambda: _core.BatchEnv(
            ["{}"] * 100_000, list(range(100_000))),
    }
    for name, call in calls.items():
        try:
            call()
        except ConfigError as err:
            print(name, "->", err.field)
        else:
            print(name, "-> accepted")
            sys.exit(3)
    # a huge thread count is capped, not spent on building threads
    t0 = time.perf_counter()
    _core.monodromy(sim, ["u"], [1e-6], steps=4, threads=100_000)
    print("threads=100000 built in", round(time.perf_counter() - t0, 3), "s")
    """
)


def test_the_kernels_refuse_absurd_sizes_with_a_config_error_in_a_child_process(
    tmp_path,
) -> None:
    """`steps=10**11` aborted the process (SIGABRT allocating 199 TB), `2**62` panicked
    on a capacity overflow, `threads=100000` spent ~20 s building threads: each is a
    ConfigError naming the argument, and the process exits normally."""
    r = subprocess.run(
        [sys.executable, "-c", KERNEL_REPROS],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,  # the installed package, not the source tree
    )
    assert r.returncode == 0, (r.returncode, r.stdout, r.stderr[-2000:])
    lines = dict(line.split(" -> ") for line in r.stdout.splitlines() if " -> " in line)
    assert len(lines) == 11, r.stdout
    for name, field in lines.items():
        expected = name.split()[1].split("=")[0]
        expected = {"epsilons": "epsilons", "10**5": "num_envs"}.get(expected, expected)
        assert field == expected, (name, field)
    assert "threads=100000 built in" in r.stdout


# --------------------------------------------------------------------------------------
# snapshots: the layout (rust/env/snapshot.rs, version 3) and its float fields

#: (name, bytes) of a snapshot of a hover env with no sensing latency and no pulses.
MAX_ACTION_DIM = 9
LAYOUT = [
    ("magic", 6),
    ("version", 2),
    ("fingerprint", 8),
    ("episode_start", 112),
    ("rng", 56),
    ("noise_rng", 56),
    ("state", 13 * 8),
    ("time", 8),
    ("step_count", 8),
    ("blend", 29 * 8),
    ("abdomen_blend", 6 * 8),
    ("calm", 1),
    ("n_pulses", 8),
    ("control_steps", 8),
    ("prev_action", MAX_ACTION_DIM * 8),
    ("nominal", 13 * 8),
    ("target_position", 3 * 8),
    ("history_len", 8),
    ("history", 13 * 8),
    ("history_head", 8),
    ("diverged", 1),
]
FLOAT_FIELDS = (
    "state",
    "time",
    "blend",
    "abdomen_blend",
    "prev_action",
    "nominal",
    "target_position",
    "history",
)


def _offsets() -> dict[str, tuple[int, int]]:
    out, at = {}, 0
    for name, size in LAYOUT:
        out[name] = (at, size)
        at += size
    return out


OFFSETS = _offsets()
SNAPSHOT_LEN = sum(size for _, size in LAYOUT)


def _float_slots() -> list[tuple[str, int]]:
    return [
        (f"{name}[{k}]", OFFSETS[name][0] + 8 * k)
        for name in FLOAT_FIELDS
        for k in range(OFFSETS[name][1] // 8)
    ]


def _put_f64(snap: bytes, at: int, value: float) -> bytes:
    return snap[:at] + struct.pack("<d", value) + snap[at + 8 :]


@pytest.fixture(scope="module")
def vec():
    """A vector env of two, three control steps into an episode at moderate gusts."""
    v = gym.make_vec("HawkmothHover-v0", num_envs=2, gust="moderate")
    v.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(3):
        v.step(rng.uniform(-0.5, 0.5, size=v.action_space.shape).astype(np.float32))
    yield v
    v.close()


def _configs(v) -> list[str]:
    """The JSON configurations of the vector env's envs (its adapter's)."""
    return list(v._adapter._configs)


def _fresh_core(v):
    return _core.BatchEnv(_configs(v), [0] * v.num_envs, autoreset=v._core.autoreset_mode)


def test_the_layout_of_the_test_is_the_core_s(vec) -> None:
    snap = vec._core.snapshot(0)
    assert len(snap) == SNAPSHOT_LEN
    assert snap[:6] == b"HMSNAP" and struct.unpack("<H", snap[6:8]) == (3,)


def _refused_or_identical(core, snap: bytes) -> str:
    """Restores ``snap`` into env 0 of ``core``: either an InvalidStateError that left the
    env as it was, or accepted — then the env's own snapshot is ``snap`` and a step gives
    finite numbers or a typed error (never a panic)."""
    before = core.snapshot(0)
    try:
        core.restore(0, snap, False)
    except InvalidStateError:
        assert core.snapshot(0) == before
        return "refused"
    assert core.snapshot(0) == snap
    try:
        obs, rew, *_ = core.step(np.zeros((core.num_envs, core.action_dim)))
    except InternalError:  # pragma: no cover - a panic is the bug this test looks for
        raise
    except HawkmothError:
        return "accepted, step refused"
    assert np.isfinite(obs).all() and np.isfinite(rew).all()
    core.restore(0, before, False)
    return "accepted"


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 1e300, -1e300])
def test_a_non_finite_or_huge_value_in_any_float_field_is_refused(vec, bad) -> None:
    """NaN in 74 of 77 float fields, 1e300 in the state, were accepted."""
    core = _fresh_core(vec)
    good = vec._core.snapshot(0)
    accepted = [
        slot
        for slot, at in _float_slots()
        if _refused_or_identical(core, _put_f64(good, at, bad)) != "refused"
    ]
    assert accepted == []


def test_a_zero_quaternion_and_an_unnormalised_one_are_refused(vec) -> None:
    core = _fresh_core(vec)
    good = vec._core.snapshot(0)
    qw = OFFSETS["state"][0] + 3 * 8
    zero = good
    for k in range(4):
        zero = _put_f64(zero, qw + 8 * k, 0.0)
    with pytest.raises(InvalidStateError, match="quaternion"):
        core.restore(0, zero, False)
    (w,) = struct.unpack("<d", good[qw : qw + 8])
    with pytest.raises(InvalidStateError, match="quaternion"):
        core.restore(0, _put_f64(good, qw, 2 * w + 1.0), False)


def test_a_nan_time_or_a_time_the_steps_do_not_give_is_refused(vec) -> None:
    core = _fresh_core(vec)
    good = vec._core.snapshot(0)
    at = OFFSETS["time"][0]
    (t,) = struct.unpack("<d", good[at : at + 8])
    for bad in (float("nan"), -1.0, 2 * t, t / 2, 1e9):
        with pytest.raises(InvalidStateError, match=r"time|snapshot"):
            core.restore(0, _put_f64(good, at, bad), False)


@pytest.mark.parametrize(
    "other",
    [
        {"gust": "severe"},
        {"action_set": "symmetric"},
        {"flower": {}},
        {"model": {"integration": {"steps_per_wingbeat": 20}}},
    ],
    ids=["gust", "action_set", "flower", "steps_per_wingbeat"],
)
def test_a_snapshot_of_another_configuration_is_refused(vec, other) -> None:
    """Snapshots made under another gust level, action set, flower or steps per
    wingbeat (100 -> 20) were accepted."""
    config = json.loads(_configs(vec)[0])
    for key, value in other.items():
        if isinstance(value, dict) and isinstance(config.get(key), dict):
            merged = json.loads(json.dumps(config[key]))
            for k, v in value.items():
                merged[k] = {**merged.get(k, {}), **v} if isinstance(v, dict) else v
            config[key] = merged
        else:
            config[key] = value
    try:
        core = _core.BatchEnv([json.dumps(config)], [0])
    except ConfigError as err:  # pragma: no cover - the other config must exist
        pytest.fail(f"the other configuration is invalid: {err}")
    source = vec._core.snapshot(0)
    before = core.snapshot(0)
    with pytest.raises(InvalidStateError, match="configuration"):
        core.restore(0, source, False)
    assert core.snapshot(0) == before


def _pickled_state(v) -> tuple[type, dict]:
    """The vector env's pickled dynamic state (its adapter's ``__getstate__``: the core's
    snapshots under ``_state``) and the class that unpickles it."""
    adapter = v._adapter
    return type(adapter), adapter.__getstate__()


def test_unpickling_a_tampered_vector_env_is_refused(vec) -> None:
    cls, state = _pickled_state(vec)
    snaps = state["_state"]["snapshots"]
    at = OFFSETS["state"][0]
    snaps[0] = _put_f64(snaps[0], at, float("nan"))
    blob = pickle.dumps(state)
    clone = object.__new__(cls)
    with pytest.raises(InvalidStateError):
        clone.__setstate__(pickle.loads(blob))
    # and through pickle itself: a vector env whose snapshot was tampered with
    tampered = pickle.dumps(vec).replace(vec._core.snapshot(0), snaps[0])
    with pytest.raises(InvalidStateError):
        pickle.loads(tampered)


@pytest.mark.parametrize("count", [0, 1, 3])
def test_a_snapshot_count_other_than_num_envs_is_a_typed_error(vec, count) -> None:
    """One snapshot for two envs was silently accepted, three raised a bare IndexError."""
    cls, state = _pickled_state(vec)
    snaps = state["_state"]["snapshots"]
    state["_state"]["snapshots"] = (snaps * 2)[:count]
    state["_state"]["ended"] = np.zeros(count, dtype=bool)
    clone = object.__new__(cls)
    with pytest.raises(InvalidStateError, match="per environment") as info:
        clone.__setstate__(state)
    assert info.value.field in ("snapshots", "ended")


def test_restore_all_is_all_or_nothing(vec) -> None:
    core = _fresh_core(vec)
    before = [core.snapshot(i) for i in range(2)]
    good = [vec._core.snapshot(i) for i in range(2)]
    bad = _put_f64(good[1], OFFSETS["time"][0], float("nan"))
    with pytest.raises(InvalidStateError, match="environment 1"):
        core.restore_all([good[0], bad], [False, False])
    assert [core.snapshot(i) for i in range(2)] == before  # env 0 untouched too
    with pytest.raises(InvalidStateError, match=r"snapshots\[0\]"):
        core.restore_all(["not bytes", good[1]], [False, False])
    core.restore_all(good, np.array([False, True]))
    assert [core.snapshot(i) for i in range(2)] == good
    assert list(core.ended) == [False, True]


@settings(
    max_examples=150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    edits=st.lists(
        st.tuples(st.integers(0, SNAPSHOT_LEN - 1), st.integers(0, 255)), min_size=1, max_size=4
    )
)
def test_any_corruption_of_a_snapshot_is_refused_or_restores_identically(vec, edits) -> None:
    """Random bytes anywhere in a snapshot: refused (the env unchanged), or accepted with
    the env's own snapshot equal to the bytes given and a step that stays finite."""
    good = bytearray(vec._core.snapshot(0))
    for at, value in edits:
        good[at] = value
    if "core" not in _CORES:
        _CORES["core"] = _fresh_core(vec)
    _refused_or_identical(_CORES["core"], bytes(good))


_CORES: dict[str, object] = {}


def test_an_untouched_snapshot_still_continues_bit_for_bit(vec) -> None:
    clone = pickle.loads(pickle.dumps(vec))
    action = np.full(vec.action_space.shape, 0.2, dtype=np.float32)
    a, b = vec.step(action), clone.step(action)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    clone.close()


# --------------------------------------------------------------------------------------
# one env, two threads


def test_two_threads_on_one_env_get_a_typed_error_and_close_never_raises() -> None:
    """Two threads stepping one env got pyo3's `RuntimeError: Already mutably borrowed`,
    and `close()` from another thread during `step` raised it although it never raises:
    now the second caller gets InvalidStateError naming `env` and `close` always works."""
    import threading

    core = _core.BatchEnv(["{}"] * 2, [0, 1], autoreset="same_step")
    core.reset([0, 1])
    actions = np.zeros((2, core.action_dim))
    errors: list[BaseException] = []
    busy = 0
    stop = threading.Event()

    def hammer() -> None:
        nonlocal busy
        while not stop.is_set():
            try:
                core.step(actions)
            except InvalidStateError as err:
                if err.field == "env":
                    busy += 1
                else:  # pragma: no cover
                    errors.append(err)
            except EnvClosedError:
                return
            except Exception as err:  # any other error is the bug
                errors.append(err)

    threads = [threading.Thread(target=hammer) for _ in range(2)]
    for t in threads:
        t.start()
    try:
        deadline = 200
        while busy == 0 and deadline and not errors:
            deadline -= 1
            threading.Event().wait(0.05)
        for _ in range(20):  # close and the getters from a third thread never raise
            assert core.closed is False or core.closed is True
    finally:
        core.close()
        stop.set()
        for t in threads:
            t.join(timeout=60)
    assert errors == [], errors[:3]
    assert busy > 0, "the two threads never met (no contention observed)"
    assert core.closed


@pytest.mark.parametrize(
    "key, value, field",
    [
        ("model__abdomen__joint_dorsal_offset_mm", 1e300, "abdomen.joint_dorsal_offset_mm"),
        ("model__wing__mass_mg", 1e308, "wing.mass_mg"),
        ("frequency_hz", 5e-324, "kinematics.frequency_hz"),
        ("frequency_hz", 1e300, "kinematics.frequency_hz"),
        ("model__wing__span_mm", 1e300, "wing.span_mm"),
    ],
)
def test_absurd_model_values_are_config_errors_naming_the_field(key, value, field) -> None:
    """Accepted before, and the run diverged (or reported "invalid state `u`")."""
    from hawkmoth_gym.config import build_config

    with pytest.raises(ConfigError) as info:
        build_config(None, **{key: value})
    assert info.value.field.endswith(field), info.value.field


@pytest.mark.parametrize(
    "options",
    [
        {"initial_perturbation": {"u": 10**400}},
        {"initial_perturbation": [10**400] + [0] * 11},
        {"disturbance_start_wingbeat": 10**400},
    ],
    ids=["mapping", "sequence", "start"],
)
def test_an_integer_beyond_the_float_range_in_a_reset_option_is_a_config_error(options) -> None:
    """`{"u": 10**400}` raised numpy's TypeError from isfinite."""
    env = gym.make("HawkmothHover-v0")
    try:
        with pytest.raises(ConfigError) as info:
            env.reset(seed=1, options=options)
        assert info.value.field.startswith("options.")
    finally:
        env.close()


@pytest.mark.parametrize(
    "key, value",
    [("abdomen.joint_dorsal_offset_mm", 1.5), ("abdomen.joint_from_tip_over_length", 0.4)],
)
def test_the_abdomen_joint_fields_can_be_set_at_their_default_table(key, value) -> None:
    """`--set` / `grid --param` refused the documented abdomen joint fields while the
    table had its default values (the normalised model document leaves it out)."""
    import tomllib

    from hawkmoth_gym.model import ModelSpec

    doc = tomllib.loads(ModelSpec(overrides=((key, value),)).apply(_core.Simulator().config()))
    assert doc["abdomen"][key.split(".")[1]] == value
    with pytest.raises(ConfigError, match="not a field"):
        ModelSpec(overrides=(("abdomen.bogus", 1.0),)).apply(_core.Simulator().config())


def test_a_non_finite_last_observation_in_a_pickle_is_refused(vec) -> None:
    """The pickled state's last observations are checked like its snapshots: a NaN there
    is refused and leaves the receiving env as it was."""
    cls, state = _pickled_state(vec)
    state["_state"]["obs"] = state["_state"]["obs"].copy()
    state["_state"]["obs"][1, 0] = np.nan
    clone = object.__new__(cls)
    with pytest.raises(InvalidStateError) as info:
        clone.__setstate__(pickle.loads(pickle.dumps(state)))
    assert info.value.field == "obs"
