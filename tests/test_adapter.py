"""The one adapter under the single env, the vector env and the SB3 adapter
(hawkmoth_gym/adapter.py): refused resets change nothing, pickling by snapshot (closed
stays closed, no growth with the episode), Python's error types for keywords and values,
sizes bounded before work, the lean info modes, and the vector surface (call / get_attr /
set_attr) against SyncVectorEnv."""

from __future__ import annotations

import copy
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv

import hawkmoth_gym  # noqa: F401 - registers the envs
from hawkmoth_gym import (
    ConfigError,
    ConfigTypeError,
    EnvClosedError,
    HawkmothError,
    InvalidStateError,
    UnexpectedKeywordError,
)
from hawkmoth_gym.env import HawkmothHoverEnv
from hawkmoth_gym.flower import HawkmothFlowerTrackEnv, HawkmothFlowerTrackVectorEnv
from hawkmoth_gym.vector import HawkmothVectorEnv

# Short calm episodes that end (by truncation or termination) within the runs below.
SHORT = {"max_wingbeats": 2.0, "gust": "severe"}
BAD_RESET = {"initial_perturbation": {"X": 1e300}}


def same_info(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Two infos are equal: the same keys, every value equal (arrays element by element)."""
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _actions(rng: np.random.Generator, n: int, shape: tuple[int, ...]) -> np.ndarray:
    return rng.uniform(-1, 1, (n, *shape)).astype(np.float32)


# --- a refused reset changes nothing --------------------------------------------------


def test_a_refused_reset_of_the_single_env_leaves_it_exactly_as_it_was() -> None:
    rng = np.random.default_rng(0)
    env = HawkmothHoverEnv(**SHORT)
    env.reset(seed=1)
    acts = _actions(rng, 12, env.action_space.shape)
    for a in acts[:3]:
        env.step(a)
    twin = copy.deepcopy(env)
    with pytest.raises(InvalidStateError):
        env.reset(seed=2, options=BAD_RESET)
    # the random generator of gymnasium's seeding is untouched too
    assert env.np_random.bit_generator.state == twin.np_random.bit_generator.state
    for a in acts[3:]:
        out, ref = env.step(a), twin.step(a)
        np.testing.assert_array_equal(out[0], ref[0])
        assert out[1:4] == ref[1:4]
        assert same_info(out[4], ref[4])
    # and a pickle taken now restores this episode, not the refused one
    back = pickle.loads(pickle.dumps(env))
    a = acts[0]
    np.testing.assert_array_equal(back.step(a)[0], env.step(a)[0])


def test_a_refused_unseeded_reset_puts_the_generator_back_in_its_state() -> None:
    # an env never seeded draws its episode seed from gymnasium's generator: a refused
    # reset must undo that draw (the same generator object, in its state before)
    env = HawkmothHoverEnv(**SHORT)
    generator = env.np_random
    before = generator.bit_generator.state
    with pytest.raises(InvalidStateError):
        env.reset(options=BAD_RESET)
    assert env.np_random is generator
    assert generator.bit_generator.state == before
    # and the next reset draws what it would have drawn
    twin = HawkmothHoverEnv(**SHORT)
    twin.np_random.bit_generator.state = before
    np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])


@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
def test_a_refused_reset_of_the_vector_env_leaves_it_exactly_as_it_was(mode: str) -> None:
    rng = np.random.default_rng(1)
    vec = HawkmothVectorEnv(3, num_threads=1, autoreset_mode=mode, **SHORT)
    vec.reset(seed=5)
    acts = _actions(rng, 10, vec.single_action_space.shape)
    acts = np.repeat(acts[:, None, :], 3, axis=1)
    for a in acts[:2]:
        vec.step(a)
    twin = copy.deepcopy(vec)
    mask = np.array([True, False, True])
    bad = {
        "reset_mask": mask,
        "initial_perturbation": [None, None, BAD_RESET["initial_perturbation"]],
    }
    with pytest.raises(InvalidStateError):
        vec.reset(seed=9, options=bad)
    np.testing.assert_array_equal(vec._core.ended, twin._core.ended)
    for a in acts[2:]:
        if mode == "Disabled" and twin._core.ended.any():
            break
        out, ref = vec.step(a), twin.step(a)
        for x, y in zip(out[:4], ref[:4], strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_refused_reset_of_the_sb3_adapter_leaves_it_exactly_as_it_was() -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    rng = np.random.default_rng(2)
    a = make_sb3_vec_env(2, seed=3, num_threads=1, **SHORT)
    a.reset()
    acts = _actions(rng, 8, (2, 7))
    for x in acts[:3]:
        a.step(x)
    twin = copy.deepcopy(a)
    a.set_options(BAD_RESET)
    with pytest.raises(InvalidStateError):
        a.reset()
    for x in acts[3:]:
        out, ref = a.step(x), twin.step(x)
        np.testing.assert_array_equal(out[0], ref[0])
        np.testing.assert_array_equal(out[1], ref[1])


def test_the_sb3_restore_is_all_or_nothing() -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    rng = np.random.default_rng(3)
    acts = _actions(rng, 12, (3, 7))
    a = make_sb3_vec_env(3, seed=3, num_threads=1, **SHORT)
    a.reset()
    for x in acts[:4]:
        a.step(x)
    snap = a.snapshot()
    b = make_sb3_vec_env(3, seed=50, num_threads=1, **SHORT)
    b.reset()
    b.step(acts[0])
    twin = copy.deepcopy(b)
    # env 0 and 1 would restore; env 2's snapshot is truncated: nothing may change
    bad = copy.deepcopy(snap)
    bad["batch"]["snapshots"][2] = bad["batch"]["snapshots"][2][:-5]
    with pytest.raises(InvalidStateError):
        b.restore(bad)
    for broken in ({}, {"batch": snap["batch"]}, {"batch": {}, "next_seeds": [None] * 3}):
        with pytest.raises(ConfigError):
            b.restore(broken)
    for x in acts[4:]:
        out, ref = b.step(x), twin.step(x)
        np.testing.assert_array_equal(out[0], ref[0])
    # the good snapshot continues bit for bit
    obs = b.restore(snap)
    assert obs.shape == (3, a.observation_space.shape[0])
    for x in acts[4:]:
        out, ref = b.step(x), a.step(x)
        np.testing.assert_array_equal(out[0], ref[0])
        np.testing.assert_array_equal(out[1], ref[1])


# --- pickling by snapshot -------------------------------------------------------------


def _makers() -> list[Any]:
    return [
        lambda: HawkmothHoverEnv(**SHORT),
        lambda: HawkmothFlowerTrackEnv(**SHORT),
        lambda: HawkmothVectorEnv(2, num_threads=1, **SHORT),
        lambda: HawkmothFlowerTrackVectorEnv(2, num_threads=1, **SHORT),
    ]


@pytest.mark.parametrize("index", range(4))
def test_a_closed_env_pickles_and_deep_copies_closed(index: int) -> None:
    env = _makers()[index]()
    env.reset(seed=0)
    env.close()
    for copied in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert copied._core.closed
        with pytest.raises(EnvClosedError):
            copied.reset(seed=0)
        copied.close()  # closing again never raises


def test_a_closed_sb3_adapter_pickles_closed() -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    env = make_sb3_vec_env(2, seed=0, num_threads=1)
    env.reset()
    env.close()
    for copied in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert copied._core.closed
        with pytest.raises(EnvClosedError):
            copied.reset()


@pytest.mark.parametrize("index", range(4))
def test_a_pickle_holds_the_state_not_the_actions(index: int) -> None:
    """A snapshot, not an action history: the pickle does not grow with the episode,
    and the unpickled env continues bit for bit."""
    rng = np.random.default_rng(index)
    env = _makers()[index]()
    env.reset(seed=4)
    acts = _actions(rng, 30, env.action_space.shape)
    env.step(acts[0])
    short = len(pickle.dumps(env))
    for a in acts[1:3]:
        env.step(a)
    assert len(pickle.dumps(env)) == short
    back = pickle.loads(pickle.dumps(env))
    for a in acts[3:]:
        out, ref = env.step(a), back.step(a)
        np.testing.assert_array_equal(out[0], ref[0])
        np.testing.assert_array_equal(out[1], ref[1])


# --- Python's error types ---------------------------------------------------------------


def _constructors() -> list[tuple[str, Any]]:
    return [
        ("gym.make", lambda **kw: gym.make("HawkmothHover-v0", **kw)),
        ("gym.make flower", lambda **kw: gym.make("HawkmothFlowerTrack-v0", **kw)),
        ("gym.make_vec", lambda **kw: gym.make_vec("HawkmothHover-v0", 2, **kw)),
        ("gym.make_vec flower", lambda **kw: gym.make_vec("HawkmothFlowerTrack-v0", 2, **kw)),
        ("HawkmothHoverEnv", lambda **kw: HawkmothHoverEnv(**kw)),
        ("HawkmothVectorEnv", lambda **kw: HawkmothVectorEnv(2, **kw)),
        ("HawkmothFlowerTrackEnv", lambda **kw: HawkmothFlowerTrackEnv(**kw)),
        ("HawkmothFlowerTrackVectorEnv", lambda **kw: HawkmothFlowerTrackVectorEnv(2, **kw)),
    ]


@pytest.mark.parametrize("name", [n for n, _ in _constructors()])
def test_an_unknown_keyword_is_a_type_error_worded_as_python_words_it(name: str) -> None:
    make = dict(_constructors())[name]
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'frameskip'") as info:
        make(frameskip=1)
    assert isinstance(info.value, UnexpectedKeywordError)
    assert isinstance(info.value, ConfigError) and isinstance(info.value, HawkmothError)
    assert info.value.field == "frameskip"
    # a nested keyword that names no field likewise
    with pytest.raises(UnexpectedKeywordError, match="'reward__nope'"):
        make(reward__nope=1.0)


@pytest.mark.parametrize("name", [n for n, _ in _constructors()])
def test_a_wrong_type_is_a_type_error_and_a_bad_value_a_value_error(name: str) -> None:
    make = dict(_constructors())[name]
    with pytest.raises(TypeError) as info:
        make(blend_fraction="half")
    assert isinstance(info.value, ConfigTypeError)
    assert info.value.field == "blend_fraction"
    with pytest.raises(ValueError) as bad:
        make(blend_fraction=7.0)
    assert isinstance(bad.value, ConfigError) and not isinstance(bad.value, TypeError)
    assert bad.value.field == "blend_fraction"


def test_the_sb3_adapter_words_errors_as_python_does() -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    with pytest.raises(UnexpectedKeywordError, match="unexpected keyword argument 'frameskip'"):
        make_sb3_vec_env(2, frameskip=1)
    with pytest.raises(ConfigTypeError):
        make_sb3_vec_env(2, blend_fraction="half")


def test_a_flower_env_refuses_flower_none() -> None:
    for make in (
        lambda: HawkmothFlowerTrackEnv(flower=None),
        lambda: HawkmothFlowerTrackVectorEnv(2, flower=None),
        lambda: gym.make("HawkmothFlowerTrack-v0", flower=None),
    ):
        with pytest.raises(ConfigTypeError, match="flower") as info:
            make()
        assert info.value.field == "flower"
    # a dict replaces the section; {} is the default flower
    env = HawkmothFlowerTrackEnv(flower={})
    assert "flower" in env.config and env.obs_names[-1] == "flower_z"


def test_num_envs_is_bounded_before_any_work() -> None:
    """10**20 environments: refused at once naming num_envs (nothing replicated)."""
    for make in (
        lambda: gym.make_vec("HawkmothHover-v0", num_envs=10**20),
        lambda: gym.make_vec("HawkmothFlowerTrack-v0", num_envs=10**20),
        lambda: HawkmothVectorEnv(num_envs=10**20),
    ):
        with pytest.raises(ConfigError, match="num_envs") as info:
            make()
        assert info.value.field == "num_envs"
    with pytest.raises(ConfigTypeError, match="num_envs"):
        HawkmothVectorEnv(num_envs=2.0)  # type: ignore[arg-type]


def test_vector_argument_errors_are_typed() -> None:
    with pytest.raises(ConfigError, match="autoreset_mode"):
        HawkmothVectorEnv(2, autoreset_mode="Sometimes")
    with pytest.raises(ConfigTypeError, match="max_episode_steps"):
        HawkmothVectorEnv(2, max_episode_steps=2.5)
    with pytest.raises(ConfigError, match="max_episode_steps"):
        HawkmothVectorEnv(2, max_episode_steps=0)
    with pytest.raises(ConfigError, match="render_mode"):
        HawkmothVectorEnv(2, render_mode="human")
    with pytest.raises(ConfigError, match="info"):
        HawkmothVectorEnv(2, info="lean")
    vec = HawkmothVectorEnv(2, num_threads=1)
    with pytest.raises(ConfigTypeError, match="reset_mask"):
        vec.reset(options={"reset_mask": [True, False]})
    with pytest.raises(ConfigError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
    with pytest.raises(ConfigError, match="seed"):
        vec.reset(seed=[1, 2, 3])
    with pytest.raises(ConfigError, match="values"):
        vec.set_attr("x", [1, 2, 3])


# --- lean infos -------------------------------------------------------------------------


def _flat(full: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in full.items():
        if key == "reward_terms":
            out.update({f"reward_terms/{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def test_the_single_env_info_modes_carry_the_full_modes_values() -> None:
    rng = np.random.default_rng(7)
    envs = {mode: HawkmothHoverEnv(info=mode, **SHORT) for mode in ("full", "flat", "episode")}
    for env in envs.values():
        env.reset(seed=3)
    ends = 0
    for a in _actions(rng, 40, envs["full"].action_space.shape):
        out = {mode: env.step(a) for mode, env in envs.items()}
        full = out["full"][4]
        assert same_info(out["flat"][4], _flat(full))
        assert all(not isinstance(v, dict) for v in out["flat"][4].values())
        ended = out["full"][2] or out["full"][3]
        assert same_info(out["episode"][4], _flat(full) if ended else {})
        if ended:
            ends += 1
            for env in envs.values():
                env.reset()
    assert ends >= 2  # the episode mode was seen at episode ends


def _vector_infos_equal(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for key in a:
        if isinstance(a[key], dict):
            _vector_infos_equal(a[key], b[key])
        elif a[key].dtype == object:
            for x, y in zip(a[key], b[key], strict=True):
                np.testing.assert_array_equal(x, y)
        else:
            np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
@pytest.mark.parametrize("info", ["flat", "episode"])
def test_the_vector_info_modes_equal_sync_vector_env_and_the_full_values(
    mode: str, info: str
) -> None:
    rng = np.random.default_rng(8)
    n = 3
    kw = {**SHORT, "info": info}
    native = HawkmothVectorEnv(n, num_threads=1, autoreset_mode=mode, **kw)
    full = HawkmothVectorEnv(n, num_threads=1, autoreset_mode=mode, **SHORT)
    sync = SyncVectorEnv(
        [lambda: HawkmothHoverEnv(**kw) for _ in range(n)], autoreset_mode=AutoresetMode(mode)
    )
    for env in (native, full, sync):
        env.reset(seed=11)
    saw_end = False
    for a in _actions(rng, 30, (n, 7)):
        outs = [env.step(a) for env in (native, full, sync)]
        for x, y in zip(outs[0][:4], outs[2][:4], strict=True):
            np.testing.assert_array_equal(x, y)
        _vector_infos_equal(outs[0][4], outs[2][4])
        # every value of the lean info is the full info's
        lean, ref = outs[0][4], outs[1][4]
        for key, value in lean.items():
            if key.startswith("reward_terms/"):
                name = key.split("/", 1)[1]
                np.testing.assert_array_equal(value, ref["reward_terms"][name])
            elif key.startswith("_reward_terms/"):
                np.testing.assert_array_equal(value, ref["reward_terms"]["_" + key.split("/")[1]])
            elif key not in ("final_info", "_final_info", "final_obs", "_final_obs"):
                np.testing.assert_array_equal(value, ref[key])
        ended = outs[1][2] | outs[1][3]
        saw_end |= bool(ended.any())
        if mode == "Disabled" and ended.any():
            for env in (native, full, sync):
                env.reset(options={"reset_mask": ended})
    assert saw_end


# --- the vector surface ------------------------------------------------------------------

#: Registered env id and keywords of every env the vector surface is compared on.
REGISTERED = [
    ("HawkmothHover-v0", {}),
    ("HawkmothHover-v0", {"action_set": "abdomen"}),
    ("HawkmothFlowerTrack-v0", {}),
]


@pytest.mark.parametrize(("env_id", "kw"), REGISTERED)
def test_call_get_attr_and_set_attr_equal_sync_vector_env(env_id: str, kw: dict) -> None:
    n = 2
    native = gym.make_vec(env_id, n, num_threads=1, **kw)
    sync = gym.make_vec(env_id, n, vectorization_mode="sync", **kw)
    for env in (native, sync):
        env.reset(seed=21)
    for name in (
        "render_mode",
        "observation_space",
        "action_space",
        "obs_names",
        "action_names",
        "reward_term_names",
        "config",
        "info_mode",
    ):
        got, want = native.get_attr(name), sync.get_attr(name)
        assert isinstance(got, tuple) and len(got) == n
        assert got == tuple(want), name
        assert native.call(name) == sync.call(name)
    assert native.call("render") == sync.call("render") == (None, None)
    for a, b in zip(native.call("pose"), sync.call("pose"), strict=True):
        np.testing.assert_array_equal(a["state"], b["state"])
    # set_attr: one value for all, or one per env; then visible to get_attr
    for env in (native, sync):
        env.set_attr("tag", ["a", "b"])
    assert native.get_attr("tag") == sync.get_attr("tag") == ("a", "b")
    for env in (native, sync):
        env.set_attr("tag", 3)
    assert native.get_attr("tag") == sync.get_attr("tag") == (3, 3)
    # a method with arguments: the same study disturbance on every env, same steps after
    for env in (native, sync):
        env.call("set_study_disturbance", "longitudinal_1", 0.0)
    act = np.zeros((n, native.single_action_space.shape[0]), np.float32)
    np.testing.assert_array_equal(native.step(act)[0], sync.step(act)[0])
    with pytest.raises(AttributeError):
        native.get_attr("no_such_attribute")


def test_every_native_vector_class_has_vector_env_as_a_direct_base() -> None:
    for cls in (HawkmothVectorEnv, HawkmothFlowerTrackVectorEnv):
        assert VectorEnv in cls.__bases__, cls


def test_the_sb3_adapter_takes_the_info_modes() -> None:
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    rng = np.random.default_rng(9)
    envs = {m: make_sb3_vec_env(2, seed=4, num_threads=1, info=m, **SHORT) for m in INFO}
    for env in envs.values():
        env.reset()
    ends = 0
    for a in _actions(rng, 20, (2, 7)):
        out = {m: env.step(a) for m, env in envs.items()}
        for i, full in enumerate(out["full"][3]):
            sb3_keys = {k: v for k, v in full.items() if k in SB3_KEYS}
            flat, episode = out["flat"][3][i], out["episode"][3][i]
            rest = {k: v for k, v in full.items() if k not in SB3_KEYS}
            assert same_info({k: v for k, v in flat.items() if k not in SB3_KEYS}, _flat(rest))
            for k in sb3_keys:  # always there, in every mode
                np.testing.assert_array_equal(flat[k], full[k])
                np.testing.assert_array_equal(episode[k], full[k])
            if out["full"][2][i]:
                ends += 1
                assert same_info(
                    {k: v for k, v in episode.items() if k not in SB3_KEYS}, _flat(rest)
                )
            else:
                assert set(episode) == {"TimeLimit.truncated"}
    assert ends > 0


INFO = ("full", "flat", "episode")
SB3_KEYS = ("TimeLimit.truncated", "terminal_observation")


# --- one config form ---------------------------------------------------------------------


def test_the_simulator_takes_the_dict_and_json_form_the_envs_take() -> None:
    import json

    from hawkmoth_gym._core import Simulator
    from hawkmoth_gym.model import dumps

    toml_text = Simulator.default_config()
    as_dict = json.loads(Simulator().config_json())
    assert Simulator(as_dict).config() == toml_text
    assert Simulator(json.dumps(as_dict)).config() == toml_text
    changed = {"wing": {"mass_mg": 45.0}}
    sim = Simulator(changed)
    assert json.loads(sim.config_json())["wing"]["mass_mg"] == 45.0
    # the env's model section is the same form: one parser
    env = HawkmothHoverEnv(config={"model": changed}, hover__trim=False)
    # (the env's own integrator where the document names none: the reversal grid)
    model = json.loads(sim.config_json())
    model["integration"] = {"grid": "reversal", "steps_per_wingbeat": 36}
    assert env.config["model"] == model
    with pytest.raises(ConfigError, match=r"wing\.nope"):
        Simulator({"wing": {"nope": 1}})
    with pytest.raises(ConfigError, match=r"wing\.mass_mg"):
        Simulator({"wing": {"mass_mg": "heavy"}})
    # TOML at the file boundary only, written by a TOML library
    import tomllib

    doc = {"body": {"body_angle_deg": 30.0}, "kinematics": {"frequency_hz": 25.0}}
    assert tomllib.loads(dumps(doc)) == doc


def test_the_bench_measures_each_info_mode_beside_the_core_step() -> None:
    from hawkmoth_gym import bench

    step_us, over, paired = bench.info_mode_costs("none", min_time=0.02, repeats=1, rounds=2)
    assert set(step_us) == {"core", "single", "vector_1"}
    for kind in ("single", "vector_1"):
        assert set(step_us[kind]) == set(INFO) == set(over[kind])
        assert all(t > 0 for t in step_us[kind].values())
    assert step_us["core"]["core"] > 0
    # the vector env over the single env, paired: quartiles around the median
    assert set(paired) == set(INFO)
    assert all(0 < q1 <= med <= q3 for q1, med, q3 in paired.values())
    result = {
        "info_mode_step_us": step_us,
        "vector_1_over_single": {m: q[1] for m, q in paired.items()},
        "vector_1_over_single_quartiles": {m: [q[0], q[2]] for m, q in paired.items()},
    }
    rows = bench.info_mode_rows(result)
    assert [r[0].split(", ")[2] for r in rows] == [f"info {m}" for m in INFO]
    assert bench.info_mode_rows({}) == []


def test_every_error_class_is_under_the_root_and_importable_where_it_was() -> None:
    import inspect

    from hawkmoth_gym import atomic, controllers, errors, training_config
    from hawkmoth_gym.analyses import tracking

    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass) if c.__module__]
    exceptions = [c for c in classes if issubclass(c, BaseException)]
    assert len(exceptions) >= 17
    for cls in exceptions:
        assert issubclass(cls, HawkmothError), cls
    # the former homes hand out the same classes
    assert atomic.CorruptFileError is errors.CorruptFileError
    assert atomic.OutputPathError is errors.OutputPathError
    assert controllers.RiccatiError is errors.RiccatiError
    assert tracking.PolicyNotFoundError is errors.PolicyNotFoundError
    assert tracking.PolicyMismatchError is errors.PolicyMismatchError
    assert training_config.TrainingConfigError is errors.TrainingConfigError
    assert issubclass(errors.PolicyNotFoundError, FileNotFoundError)
    assert issubclass(errors.VectorKwargsError, gym.error.Error)
    assert issubclass(errors.RiccatiError, errors.NotConvergedError)


# --- the infos the core makes -----------------------------------------------------------


def _identical(a: Any, b: Any, where: str = "info") -> None:
    """``a`` and ``b`` alike in every respect a user can see: types (a Python float is not
    a numpy float64), keys in order, dtypes, shapes and values."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        assert list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for key in a:
            _identical(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _identical(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        if a.dtype == object:
            for x, y in zip(a, b, strict=True):
                _identical(x, y, where)
        else:
            np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where


@pytest.mark.parametrize("info", ["full", "flat", "episode"])
def test_the_single_env_info_the_core_makes_is_the_converters(info: str) -> None:
    # the converter of the core's arrays (the reference) on a twin stepped alike
    rng = np.random.default_rng(12)
    env, twin = HawkmothHoverEnv(info=info, **SHORT), HawkmothHoverEnv(info=info, **SHORT)
    for e in (env, twin):
        e.reset(seed=5)
    ends = 0
    for a in _actions(rng, 40, env.action_space.shape):
        obs, reward, term, trunc, got = env.step(a)
        o, r, t, u, raw = twin._adapter.step(a[None, :])
        t, u = t.item(0), u.item(0)
        _identical((obs, reward, term, trunc), (o[0], r.item(0), t, u))
        _identical(got, twin._adapter.info.one(raw, 0, t or u))
        if term or trunc:
            ends += 1
            for e in (env, twin):
                e.reset()
    assert ends >= 2


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
@pytest.mark.parametrize("info", ["full", "flat", "episode"])
def test_the_vector_infos_the_core_makes_are_the_converters(n: int, mode: str, info: str) -> None:
    rng = np.random.default_rng(13)
    kw = {**SHORT, "info": info, "autoreset_mode": mode, "num_threads": 1}
    env, twin = HawkmothVectorEnv(n, **kw), HawkmothVectorEnv(n, **kw)
    for e in (env, twin):
        e.reset(seed=21)
    ended_steps = 0
    for a in _actions(rng, 40, (n, 7)):
        got = env.step(a)
        o, r, t, u, raw = twin._adapter.step(a)
        _identical(got, (o.copy(), r, t, u, twin._infos(raw, t, u)))
        ended = t | u
        ended_steps += bool(ended.any())
        if mode == "Disabled" and ended.any():
            for e in (env, twin):
                e.reset(options={"reset_mask": ended})
    assert ended_steps >= 2


def test_the_core_refuses_a_bad_info_mode_and_single_on_a_batch() -> None:
    env = HawkmothVectorEnv(2, num_threads=1)
    env.reset(seed=0)
    zeros = np.zeros((2, 7), dtype=np.float32)
    with pytest.raises(ConfigError, match="info"):
        env._core.step_infos(zeros, "nested")
    with pytest.raises(ConfigError, match="single"):
        env._core.step_infos(zeros, "full", True)


@pytest.mark.parametrize("env_id", ["HawkmothFlowerTrack-v0", "HawkmothCruise-v0"])
def test_the_other_tasks_infos_the_core_makes_are_the_converters(env_id: str) -> None:
    rng = np.random.default_rng(14)
    env, twin = (gym.make(env_id, max_wingbeats=2.0).unwrapped for _ in range(2))
    vec, vtwin = (
        gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point") for _ in range(2)
    )
    for e in (env, twin, vec, vtwin):
        e.reset(seed=9)
    for a in _actions(rng, 12, (2, *env.action_space.shape)):
        obs, reward, term, trunc, got = env.step(a[0])
        o, r, t, u, raw = twin._adapter.step(a[:1])
        t, u = t.item(0), u.item(0)
        _identical(
            (obs, reward, term, trunc, got),
            (o[0], r.item(0), t, u, twin._adapter.info.one(raw, 0, t or u)),
        )
        o, r, t, u, raw = vtwin.unwrapped._adapter.step(a)
        _identical(vec.step(a), (o.copy(), r, t, u, vtwin.unwrapped._infos(raw, t, u)))
        if term or trunc:
            for e in (env, twin):
                e.reset()


def _arrays(tree: Any, where: str = "info") -> list[tuple[str, np.ndarray]]:
    """Every numpy array in an info (nested dicts and object arrays included), by path."""
    out: list[tuple[str, np.ndarray]] = []
    if isinstance(tree, dict):
        for key, value in tree.items():
            out += _arrays(value, f"{where}[{key!r}]")
    elif isinstance(tree, np.ndarray):
        out.append((where, tree))
        if tree.dtype == object:
            for i, item in enumerate(tree):
                out += _arrays(item, f"{where}[{i}]")
    return out


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
@pytest.mark.parametrize("info", ["full", "flat", "episode"])
def test_no_two_arrays_of_vector_steps_share_memory(n: int, mode: str, info: str) -> None:
    # as SyncVectorEnv's: every mask `_key` and every entry is an array of its own, and no
    # array of a step is one of the next step's, so a client writing into one (e.g.
    # clearing a mask) changes nothing else
    rng = np.random.default_rng(15)
    env = HawkmothVectorEnv(n, num_threads=1, autoreset_mode=mode, info=info, **SHORT)
    obs, _ = env.reset(seed=3)
    before: list[tuple[str, np.ndarray]] = [("reset obs", obs)]
    masks_seen = 0
    for step, a in enumerate(_actions(rng, 40, (n, 7))):
        o, r, t, u, got = env.step(a)
        now = [("obs", o), ("reward", r), ("terminated", t), ("truncated", u)]
        now += _arrays(got)
        masks_seen += sum(name.rsplit("[", 1)[-1].startswith("'_") for name, _ in now)
        arrays = now + before
        for i, (p, x) in enumerate(now):
            for q, y in arrays[i + 1 :]:
                if x.dtype != object and y.dtype != object:
                    assert not np.shares_memory(x, y), f"step {step}: {p} shares memory with {q}"
        # writing into one mask changes no other array of the step
        masks = [(p, x) for p, x in now if p.rsplit("[", 1)[-1].startswith("'_")]
        if masks:
            copies = [(p, x.copy()) for p, x in now if x.dtype != object]
            masks[0][1][:] = ~masks[0][1]
            for (p, x), (_, saved) in zip(
                [(p, x) for p, x in now if x.dtype != object], copies, strict=True
            ):
                if x is not masks[0][1]:
                    np.testing.assert_array_equal(x, saved, err_msg=p)
        before = now
        ended = t | u
        if mode == "Disabled" and ended.any():
            env.reset(options={"reset_mask": ended})
    assert masks_seen > 0


def _step_arrays(out: tuple) -> list[tuple[str, np.ndarray]]:
    o, r, t, u, info = out
    arrays = [("obs", o), ("reward", r), ("terminated", t), ("truncated", u)]
    return [(p, x) for p, x in arrays + _arrays(info) if x.dtype != object]


@pytest.mark.parametrize("info", ["full", "episode"])
def test_an_array_a_client_still_holds_never_changes(info: str) -> None:
    # the core fills a step's arrays again only when no one else can see them: every
    # array held (strongly, or only weakly, or its dtype or flags changed before it was
    # let go) keeps the values it was returned with
    import weakref

    rng = np.random.default_rng(16)
    env = HawkmothVectorEnv(2, num_threads=1, info=info, **SHORT)
    env.reset(seed=4)
    held: list[tuple[str, np.ndarray, np.ndarray]] = []
    weak: list[tuple[str, Any, np.ndarray]] = []
    for step, a in enumerate(_actions(rng, 40, (2, 7))):
        arrays = _step_arrays(env.step(a))
        if step % 3 == 0:
            held += [(f"step {step} {p}", x, x.copy()) for p, x in arrays]
        elif step % 3 == 1:
            weak += [(f"step {step} {p}", weakref.ref(x), x.copy()) for p, x in arrays]
        else:
            for _, x in arrays:
                if x.dtype == np.bool_:
                    x.flags.writeable = False
        del arrays
    for where, x, saved in held:
        np.testing.assert_array_equal(x, saved, err_msg=where)
    for where, ref, saved in weak:
        x = ref()
        if x is not None:
            np.testing.assert_array_equal(x, saved, err_msg=where)
    for p, x in _step_arrays(env.step(np.zeros((2, 7), np.float32))):
        assert x.flags.writeable, p
