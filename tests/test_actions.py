"""Actions in every form a user may hold them (hawkmoth_gym/inputs.py): whatever the action
space contains (lists, tuples, float16, bool/small ints, strided views, the other byte
order) and integer arrays are accepted by the single env, the vector env and the SB3
adapter, and step exactly as the float32 array of the same values; a wrong shape names
``action`` / ``actions`` and the env's own shape; NaN/inf still raise the typed error."""

from __future__ import annotations

import pickle
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from hawkmoth_gym import InvalidActionError
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

# Severe gusts, loose limits: every step moves the moth and no episode ends.
KW = {"gust": "severe", "max_tilt_deg": 180.0, "max_position_error_r": 1e6}
# Values exact in float16, float32 and float64, so every form carries the same numbers.
VALUES = np.array([0.5, -0.25, 1.0, 0.0, -1.0, 0.125, -0.75])
INTS = np.array([1, 0, -1, 0, 1, -1, 0])

# form name -> (values it carries, the form built from those values)
SINGLE_FORMS: dict[str, tuple[np.ndarray, Callable[[np.ndarray], Any]]] = {
    "list": (VALUES, lambda v: [float(x) for x in v]),
    "tuple": (VALUES, lambda v: tuple(float(x) for x in v)),
    "list-of-ints": (INTS, lambda v: [int(x) for x in v]),
    "[0]*7": (np.zeros(7), lambda v: [0] * 7),
    "int64": (INTS, lambda v: v.astype(np.int64)),
    "int8": (INTS, lambda v: v.astype(np.int8)),
    "uint8": (np.abs(INTS), lambda v: v.astype(np.uint8)),
    "bool": (np.abs(INTS), lambda v: v.astype(bool)),
    "float16": (VALUES, lambda v: v.astype(np.float16)),
    "float64": (VALUES, lambda v: v.astype(np.float64)),
    "big-endian": (VALUES, lambda v: v.astype(">f4")),
    "strided": (VALUES, lambda v: np.repeat(v.astype(np.float32), 2)[::2]),
    "reversed": (VALUES, lambda v: v.astype(np.float32)[::-1].copy()[::-1]),
    "read-only": (VALUES, lambda v: _read_only(v.astype(np.float32))),
}
# what Gymnasium's own Box.contains accepts among them (int64 is refused by it: numpy does
# not cast int64 to float32 safely; we take it anyway, its values are exact)
CONTAINED = {"list", "tuple", "[0]*7", "int8", "uint8", "bool", "float16", "big-endian"}
CONTAINED |= {"strided", "reversed", "read-only", "list-of-ints"}


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _steps(env: HawkmothHoverEnv, actions: list[Any]) -> list[tuple[Any, ...]]:
    env.reset(seed=3)
    return [env.step(a) for a in actions]


@pytest.mark.parametrize("form", sorted(SINGLE_FORMS))
def test_single_env_accepts_every_form_and_steps_as_float32(form: str) -> None:
    values, build = SINGLE_FORMS[form]
    space = HawkmothHoverEnv(**KW).action_space
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Box.contains warns when it casts a list
        assert space.contains(build(values)) == (form in CONTAINED)
    actions = [values, values[::-1].copy(), np.roll(values, 3)]
    got = _steps(HawkmothHoverEnv(**KW), [build(a) for a in actions])
    want = _steps(HawkmothHoverEnv(**KW), [a.astype(np.float32) for a in actions])
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g[0], w[0])
        assert g[1:4] == w[1:4]
        ginfo, winfo = dict(g[4]), dict(w[4])
        np.testing.assert_array_equal(ginfo.pop("state"), winfo.pop("state"))
        assert ginfo == winfo
    # the previous action in the observation is the action taken
    np.testing.assert_array_equal(got[-1][0][-7:], actions[-1].astype(np.float32))


def test_single_env_copies_the_action_it_keeps() -> None:
    """The env keeps its episode's actions (pickling replays them): changing the caller's
    array afterwards changes nothing."""
    env, reference = HawkmothHoverEnv(**KW), HawkmothHoverEnv(**KW)
    env.reset(seed=1)
    reference.reset(seed=1)
    a = np.asfortranarray(VALUES.astype(np.float32))
    env.step(a)
    reference.step(VALUES.astype(np.float32))
    a[:] = -1.0
    clone = pickle.loads(pickle.dumps(env))
    want = reference.step(np.zeros(7))[0]
    np.testing.assert_array_equal(env.step(np.zeros(7))[0], want)
    np.testing.assert_array_equal(clone.step(np.zeros(7))[0], want)


@pytest.mark.parametrize(
    "bad, shape",
    [
        (np.zeros((1, 7), np.float32), "(1, 7)"),
        (np.zeros(6), "(6,)"),
        (np.float32(0.0), "()"),
        ([0.0] * 8, "(8,)"),
        (np.zeros((7, 1)), "(7, 1)"),
    ],
)
def test_single_env_wrong_shape_names_action_and_its_own_shape(bad: Any, shape: str) -> None:
    env = HawkmothHoverEnv()
    env.reset(seed=0)
    with pytest.raises(InvalidActionError) as info:
        env.step(bad)
    assert info.value.field == "action"
    message = str(info.value)
    assert "expected shape (7,)" in message and f"got {shape}" in message
    assert "actions" not in message and "(1, 7)" not in message.replace(f"got {shape}", "")


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_single_env_non_finite_names_the_component(dtype: type, value: float) -> None:
    env = HawkmothHoverEnv()
    env.reset(seed=0)
    a = np.zeros(7, dtype)
    a[2] = value
    with pytest.raises(InvalidActionError) as info:
        env.step(a)
    assert info.value.field == "action[2] (right_stroke_mean)"
    assert "env 0" not in str(info.value)
    env.step(np.zeros(7))  # the env is still usable


@pytest.mark.parametrize("bad", ["0000000", np.zeros(7, complex), [0.0, "a", 0, 0, 0, 0, 0]])
def test_single_env_non_numeric_actions_raise(bad: Any) -> None:
    env = HawkmothHoverEnv()
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="`action`"):
        env.step(bad)


# --- the vector env ---------------------------------------------------------------------

N = 3
BATCH = np.stack([VALUES, -VALUES, np.roll(VALUES, 2)])
VECTOR_FORMS: dict[str, Callable[[np.ndarray], Any]] = {
    "nested-list": lambda v: v.tolist(),
    "tuple-of-tuples": lambda v: tuple(tuple(r) for r in v.tolist()),
    "int64": lambda v: np.sign(v).astype(np.int64),
    "float16": lambda v: v.astype(np.float16),
    "float64": lambda v: v.astype(np.float64),
    "fortran": lambda v: np.asfortranarray(v.astype(np.float32)),
    "transposed": lambda v: np.ascontiguousarray(v.T.astype(np.float32)).T,
    "strided": lambda v: np.repeat(v.astype(np.float32), 2, axis=1)[:, ::2],
    "big-endian": lambda v: v.astype(">f8"),
}


def _values_of(form: str) -> np.ndarray:
    return np.sign(BATCH) if form == "int64" else BATCH


def _vector_steps(vec: Any, actions: list[Any]) -> list[tuple[Any, ...]]:
    vec.reset(seed=5)
    return [vec.step(a) for a in actions]


@pytest.mark.parametrize("form", sorted(VECTOR_FORMS))
def test_vector_env_accepts_every_form_and_steps_as_float32(form: str) -> None:
    values = _values_of(form)
    build = VECTOR_FORMS[form]
    actions = [values, -values, values]
    got = _vector_steps(HawkmothVectorEnv(N, **KW), [build(a) for a in actions])
    want = _vector_steps(HawkmothVectorEnv(N, **KW), [a.astype(np.float32) for a in actions])
    for g, w in zip(got, want, strict=True):
        for x, y in zip(g[:4], w[:4], strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("bad", [np.zeros((N, 6)), np.zeros(7), np.zeros((N + 1, 7)), [[0.0] * 7]])
def test_vector_env_wrong_shape_names_actions_and_the_batch_shape(bad: Any) -> None:
    vec = HawkmothVectorEnv(N)
    vec.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"expected shape \(3, 7\)") as info:
        vec.step(bad)
    assert info.value.field == "actions"


def test_vector_env_non_finite_names_the_env_and_component() -> None:
    vec = HawkmothVectorEnv(N)
    vec.reset(seed=0)
    a = np.zeros((N, 7), np.float16)
    a[1, 0] = np.inf
    with pytest.raises(InvalidActionError) as info:
        vec.step(a)
    assert info.value.field == "env 1: action[0] (frequency)"


# --- the SB3 adapter --------------------------------------------------------------------


@pytest.mark.parametrize("form", ["nested-list", "int64", "float16", "fortran", "transposed"])
def test_sb3_adapter_accepts_every_form(form: str) -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    values, build = _values_of(form), VECTOR_FORMS[form]
    runs = []
    for make in (build, lambda v: v.astype(np.float32)):
        venv = make_sb3_vec_env(N, seed=5, **KW)
        venv.reset()
        runs.append([venv.step(make(a)) for a in (values, -values)])
    for g, w in zip(*runs, strict=True):
        for x, y in zip(g[:3], w[:3], strict=True):
            np.testing.assert_array_equal(x, y)
    venv = make_sb3_vec_env(N, seed=0)
    venv.reset()
    with pytest.raises(InvalidActionError, match=r"`actions`: expected shape \(3, 7\)"):
        venv.step(np.zeros((N, 6), np.float32))
