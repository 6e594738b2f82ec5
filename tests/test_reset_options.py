"""``reset(options=...)`` (hawkmoth_gym/inputs.py): a study disturbance set and its start,
an initial state perturbation, per env on the vector env; unknown keys and bad values
raise a ConfigError naming ``options.KEY`` before anything is reset."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest

from hawkmoth_gym import ConfigError
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.names import MODE_NAMES, STATE_NAMES
from hawkmoth_gym.vector import HawkmothVectorEnv

LOOSE = {"max_tilt_deg": 180.0, "max_position_error_r": 1e6}
CALM = {"gust": "none", **LOOSE}
SEVERE = {"gust": "severe", **LOOSE}
ZERO = np.zeros(7, np.float32)
# observation indices (rust/env/observation.rs BASE_OBS_NAMES)
U, W, Q, GX, ZERR = 0, 2, 4, 6, 13


def run(env: HawkmothHoverEnv, steps: int, seed: int = 0, options: Any = None) -> np.ndarray:
    """Observations of a zero-action episode: reset, then ``steps`` steps."""
    obs = [env.reset(seed=seed, options=options)[0]]
    obs += [env.step(ZERO)[0] for _ in range(steps)]
    return np.array(obs)


def test_names_are_the_documented_ones() -> None:
    assert MODE_NAMES[0] == "longitudinal_1" and len(MODE_NAMES) == 6
    assert STATE_NAMES == ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw", "X", "Y", "Z")


@pytest.mark.parametrize("name", MODE_NAMES)
def test_disturbance_option_equals_the_vector_envs_study_disturbance(name: str) -> None:
    options = {"disturbance": name, "disturbance_start_wingbeat": 1.0}
    got = run(HawkmothHoverEnv(**SEVERE), 8, seed=4, options=options)
    vec = HawkmothVectorEnv(1, **SEVERE)
    vec.reset(seed=4)
    vec.set_study_disturbance(0, name, 1.0)
    want = [vec.step(ZERO[None])[0][0] for _ in range(8)]
    np.testing.assert_array_equal(got[1:], want)
    # the drawn gusts are replaced: the severe-gust env flies as the calm one
    np.testing.assert_array_equal(got, run(HawkmothHoverEnv(**CALM), 8, seed=4, options=options))


def test_disturbance_starts_when_asked_and_pushes_as_the_study_says() -> None:
    env = HawkmothHoverEnv(**CALM)
    calm = run(env, 10)
    pushed = run(
        env, 10, options={"disturbance": "longitudinal_1", "disturbance_start_wingbeat": 2}
    )
    # the control step is half a wingbeat: the first four steps are the calm ones
    np.testing.assert_array_equal(pushed[:5], calm[:5])
    assert not np.array_equal(pushed[6], calm[6])
    # longitudinal_1: F_x = +2 W and M_y = +0.1 W c̄ (body axes): u and q grow
    after = 7  # half a wingbeat after the pulse's end
    assert pushed[after, U] - calm[after, U] > 0.05
    assert pushed[after, Q] - calm[after, Q] > 0.0
    # a reset without options is a plain episode again
    np.testing.assert_array_equal(run(env, 10), calm)


def test_disturbance_default_start_is_the_reset() -> None:
    env = HawkmothHoverEnv(**CALM)
    a = run(env, 4, options={"disturbance": "longitudinal_3"})
    b = run(env, 4, options={"disturbance": "longitudinal_3", "disturbance_start_wingbeat": 0})
    np.testing.assert_array_equal(a, b)
    calm = run(env, 4)
    # longitudinal_3 pushes down (F_z = +2 W, z down): w grows at once
    assert a[1, W] - calm[1, W] > 0.05


def test_initial_perturbation_moves_the_first_observation() -> None:
    env = HawkmothHoverEnv(**CALM)
    base = env.reset(seed=0)[0]
    obs, _ = env.reset(seed=0, options={"initial_perturbation": {"u": 0.1, "Z": 0.5}})
    assert obs[U] - base[U] == pytest.approx(0.1, abs=1e-6)
    assert obs[ZERR] - base[ZERR] == pytest.approx(0.5, abs=1e-6)
    others = [i for i in range(len(obs)) if i not in (U, ZERR)]
    np.testing.assert_allclose(obs[others], base[others], atol=1e-7)
    # a pitch-up tilts gravity in body axes: g_x = −sin Θ
    obs, _ = env.reset(seed=0, options={"initial_perturbation": {"pitch": 0.2}})
    pitch0 = -np.arcsin(base[GX])
    assert obs[GX] == pytest.approx(-np.sin(pitch0 + 0.2), abs=1e-6)


def test_initial_perturbation_as_12_values_equals_the_mapping() -> None:
    env = HawkmothHoverEnv(**CALM)
    mapping = {"v": 0.05, "p": -0.1, "roll": 0.1, "X": 0.2}
    values = [mapping.get(name, 0.0) for name in STATE_NAMES]
    a = run(env, 6, options={"initial_perturbation": mapping})
    b = run(env, 6, options={"initial_perturbation": values})
    c = run(env, 6, options={"initial_perturbation": np.array(values, np.float32)})
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a, c, atol=1e-5)
    # an asymmetric start breaks the mirror symmetry the calm hover keeps
    assert np.abs(a[-1, 1]).max() > 1e-3  # v
    np.testing.assert_array_equal(run(env, 2, options={"initial_perturbation": {}}), run(env, 2))


def test_options_survive_pickling() -> None:
    env = HawkmothHoverEnv(**SEVERE)
    options = {"disturbance": "lateral_1", "initial_perturbation": {"q": 0.05}}
    env.reset(seed=2, options=options)
    for _ in range(3):
        env.step(ZERO)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(4):
        np.testing.assert_array_equal(clone.step(ZERO)[0], env.step(ZERO)[0])


@pytest.mark.parametrize(
    "options, field",
    [
        ({"disturbanse": "lateral_1"}, "options.disturbanse"),
        ({"seed": 1}, "options.seed"),
        ({"disturbance": "lateral_9"}, "options.disturbance"),
        ({"disturbance": 3}, "options.disturbance"),
        ({"disturbance_start_wingbeat": 1.0}, "options.disturbance_start_wingbeat"),
        (
            {"disturbance": "lateral_1", "disturbance_start_wingbeat": -1},
            "options.disturbance_start_wingbeat",
        ),
        (
            {"disturbance": "lateral_1", "disturbance_start_wingbeat": "1"},
            "options.disturbance_start_wingbeat",
        ),
        (
            {"disturbance": "lateral_1", "disturbance_start_wingbeat": np.nan},
            "options.disturbance_start_wingbeat",
        ),
        ({"initial_perturbation": {"theta": 0.1}}, "options.initial_perturbation.theta"),
        ({"initial_perturbation": {"q": np.inf}}, "options.initial_perturbation.q"),
        ({"initial_perturbation": {"q": "big"}}, "options.initial_perturbation.q"),
        ({"initial_perturbation": [0.0] * 11}, "options.initial_perturbation"),
        ({"initial_perturbation": "u"}, "options.initial_perturbation"),
        (["disturbance"], "options"),
    ],
)
def test_bad_options_raise_naming_the_key_and_change_nothing(options: Any, field: str) -> None:
    env, reference = HawkmothHoverEnv(**SEVERE), HawkmothHoverEnv(**SEVERE)
    env.reset(seed=1)
    reference.reset(seed=1)
    env.step(ZERO)
    reference.step(ZERO)
    with pytest.raises(ConfigError) as info:
        env.reset(seed=5, options=options)
    assert info.value.field == field
    assert isinstance(info.value, ValueError)
    np.testing.assert_array_equal(env.step(ZERO)[0], reference.step(ZERO)[0])


# --- the vector env ---------------------------------------------------------------------


def test_vector_options_per_env_equal_single_envs() -> None:
    n = 3
    names = ["longitudinal_1", None, "lateral_3"]
    starts = [0.5, None, 1.0]
    perturbations = np.zeros((n, 12))
    perturbations[1, STATE_NAMES.index("w")] = 0.1
    perturbations[2, STATE_NAMES.index("yaw")] = 0.3
    vec = HawkmothVectorEnv(n, **SEVERE)
    options = {
        "disturbance": names,
        "disturbance_start_wingbeat": starts,
        "initial_perturbation": perturbations,
    }
    first, _ = vec.reset(seed=[7, 8, 9], options=options)
    rows = [first] + [vec.step(np.zeros((n, 7), np.float32))[0] for _ in range(6)]
    got = np.stack(rows, axis=1)
    for i in range(n):
        single: dict[str, Any] = {"initial_perturbation": perturbations[i]}
        if names[i] is not None:
            single |= {"disturbance": names[i], "disturbance_start_wingbeat": starts[i]}
        np.testing.assert_array_equal(
            got[i], run(HawkmothHoverEnv(**SEVERE), 6, seed=7 + i, options=single)
        )


def test_vector_options_for_all_envs_and_as_mappings() -> None:
    vec = HawkmothVectorEnv(2, **CALM)
    a, _ = vec.reset(seed=0, options={"initial_perturbation": {"q": 0.1}})
    b, _ = vec.reset(seed=0, options={"initial_perturbation": [{"q": 0.1}, {"q": 0.1}]})
    c, _ = vec.reset(seed=0, options={"initial_perturbation": [None, {"q": 0.1}]})
    plain, _ = vec.reset(seed=0)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(c[0], plain[0])
    np.testing.assert_array_equal(c[1], a[1])
    assert a[0, Q] - plain[0, Q] == pytest.approx(0.1, abs=1e-6)


@pytest.mark.parametrize(
    "options, field",
    [
        ({"disturbance": ["lateral_1"]}, "options.disturbance"),
        (
            {"disturbance": "lateral_1", "disturbance_start_wingbeat": [1, 2, 3]},
            "options.disturbance_start_wingbeat",
        ),
        ({"initial_perturbation": np.zeros((3, 12))}, "options.initial_perturbation"),
        ({"initial_perturbation": [{"q": 0.1}, {"x": 0.1}]}, "options.initial_perturbation.x"),
        ({"reset_everything": True}, "options.reset_everything"),
    ],
)
def test_vector_bad_options_raise_naming_the_key(options: dict, field: str) -> None:
    vec = HawkmothVectorEnv(2, **CALM)
    vec.reset(seed=0)
    with pytest.raises(ConfigError) as info:
        vec.reset(seed=1, options=options)
    assert info.value.field == field
