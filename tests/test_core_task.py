"""The core owns the task: the termination reason and the true state in the step infos,
the action mapping, control period and limits read from the core, and
``Simulator.trajectory`` (whole runs in one call)."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest

import hawkmoth_gym  # noqa: F401  (registers the envs)
from hawkmoth_gym import ConfigError, InvalidActionError, SimulationDivergedError, _core, names
from hawkmoth_gym._core import BatchEnv, Simulator
from hawkmoth_gym.analyses import linear as L
from hawkmoth_gym.config import build_config

REASONS = _core.TERMINATION_REASONS


def tilt_deg(states: np.ndarray) -> np.ndarray:
    """Tilt of the body z axis from the vertical of SI states ``(N, 13)``: R[2, 2] of the
    (unit) quaternion, 1 − 2(qx² + qy²)."""
    q = states[:, 3:7] / np.linalg.norm(states[:, 3:7], axis=1, keepdims=True)
    r22 = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return np.degrees(np.arccos(np.clip(r22, -1.0, 1.0)))


def threshold_reason(
    state: np.ndarray, length_m: float, diverged: bool, truncated: bool, term: dict
) -> str:
    """What the task's thresholds say of one true state (hover: the target is the origin):
    divergence, tilt, position, then the time limit."""
    if diverged:
        return "diverged"
    if tilt_deg(state[None])[0] > term["max_tilt_deg"]:
        return "tilt"
    if np.linalg.norm(state[:3]) / length_m > term["max_position_error_r"]:
        return "position"
    return "time_limit" if truncated else "none"


#: Episodes that end for each reason (hover task, calm air, seeded).
EPISODES = {
    # a roll command against a 2° tilt limit (the box is far)
    "tilt": (
        {"max_tilt_deg": 2.0, "max_position_error_r": 100.0},
        [0.0, 0.5, 0.0, 0.0, -0.5, 0.0, 0.0],
    ),
    # full thrust against a 0.05 R box (the tilt limit is far)
    "position": (
        {"max_tilt_deg": 179.0, "max_position_error_r": 0.05},
        [1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0],
    ),
    # a body of almost no mass at 4 RK4 steps per wingbeat blows up
    "diverged": (
        {
            "max_tilt_deg": 180.0,
            "max_position_error_r": 1e6,
            "max_wingbeats": 500.0,
            "steps_per_wingbeat": 4,
            "model__body__head__mass_mg": 0.001,
            "model__body__thorax__mass_mg": 0.001,
            "model__body__abdomen__mass_mg": 0.001,
            "hover__trim": False,
        },
        [0.0] * 7,
    ),
    # hover for one wingbeat
    "time_limit": ({"max_wingbeats": 1.0}, [0.0] * 7),
}


@pytest.mark.parametrize("expected", list(EPISODES))
def test_the_reported_reason_is_what_the_thresholds_say_of_the_true_state(
    expected: str,
) -> None:
    overrides, action = EPISODES[expected]
    text = build_config(None, gust="none", **overrides)
    cfg = json.loads(text)
    length_m = Simulator(L.model_toml_from_json(cfg["model"])).units()["length_m"]
    core = BatchEnv([text], [3], threads=1, autoreset=False)
    core.reset([3])
    a = np.asarray([action], dtype=np.float64)
    seen = []
    for _ in range(2000):
        _, _, term, trunc, info = core.step(a)
        reason = REASONS[info["termination_reason"][0]]
        state = info["state"][0]
        assert np.isfinite(state).all()
        want = threshold_reason(
            state, length_m, bool(info["diverged"][0]), bool(trunc[0]), cfg["termination"]
        )
        assert reason == want
        assert bool(term[0]) == (reason in ("tilt", "position", "diverged"))
        assert bool(trunc[0]) == (reason == "time_limit")
        seen.append(reason)
        if term[0] or trunc[0]:
            break
    assert seen[-1] == expected and set(seen[:-1]) <= {"none"}


def test_reasons_and_states_on_seeded_gust_episodes_with_autoreset() -> None:
    # random actions in severe gusts with a tight box: every step's reason is the
    # thresholds' verdict on its true state, through same-step autoresets
    n = 8
    configs = [build_config(None, gust="severe", max_position_error_r=0.5, max_wingbeats=20.0)] * n
    cfg = json.loads(configs[0])
    length_m = Simulator(L.model_toml_from_json(cfg["model"])).units()["length_m"]
    core = BatchEnv(configs, list(range(n)), threads=1, autoreset="same_step")
    core.reset(list(range(n)))
    rng = np.random.default_rng(0)
    counts: dict[str, int] = dict.fromkeys(REASONS, 0)
    for _ in range(120):
        _, _, _, trunc, info = core.step(rng.uniform(-1, 1, (n, 7)))
        for i in range(n):
            reason = REASONS[info["termination_reason"][i]]
            want = threshold_reason(
                info["state"][i],
                length_m,
                bool(info["diverged"][i]),
                bool(trunc[i]),
                cfg["termination"],
            )
            assert reason == want
            counts[reason] += 1
    assert counts["position"] + counts["tilt"] > 0 and counts["none"] > 0, counts


def test_state_equals_the_simulator_state_for_a_batch_of_one() -> None:
    text = build_config(None, gust="none")
    cfg = json.loads(text)
    hover = L.env_hover(cfg)
    core = BatchEnv([text], [0], threads=1, autoreset=False)
    core.reset([0])
    np.testing.assert_array_equal(core.states()[0], hover["initial_state"])
    steps, _, _ = core.timing()
    sim = Simulator(hover["config"])
    sim.state = hover["initial_state"]
    un = sim.units()
    rng = np.random.default_rng(1)
    for _ in range(6):
        a = rng.uniform(-1, 1, 7)
        _, _, _, _, info = core.step(a[None, :])
        f, right, left = L.action_to_kinematics(
            a, "default", cfg["action_ranges"], hover["frequency_hz"]
        )
        sim.blend_kinematics(
            f, right=right, left=left, duration_s=cfg["blend_fraction"] * steps * sim.dt
        )
        sim.step(steps)
        # bit for bit: the same mapping and the same RK4 steps
        np.testing.assert_array_equal(info["state"][0], sim.state)
        np.testing.assert_array_equal(core.states()[0], sim.state)
        x = info["linear_state"][0]
        y = sim.state
        np.testing.assert_array_equal(x[:3], y[7:10] / un["velocity_mps"])
        np.testing.assert_array_equal(x[3:6], y[10:13] / un["angular_velocity_radps"])
        np.testing.assert_array_equal(x[9:], y[:3] / un["length_m"])
        yaw, pitch, roll = _core.euler_321_from_quat(y[3:7])
        np.testing.assert_allclose(x[6:9], [roll, pitch, yaw], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(core.linear_states(), info["linear_state"])


@pytest.mark.parametrize("action_set", ["default", "symmetric", "extended"])
def test_the_core_action_mapping_is_what_the_env_applies(action_set: str) -> None:
    text = build_config(None, gust="none", action_set=action_set)
    cfg = json.loads(text)
    hover = L.env_hover(cfg)
    core = BatchEnv([text], [0], threads=1, autoreset=False)
    core.reset([0])
    m = core.action_dim
    steps, _, _ = core.timing()
    sim = Simulator(hover["config"])
    sim.state = hover["initial_state"]
    rng = np.random.default_rng(2)
    for _ in range(3):
        a = rng.uniform(-1.3, 1.3, m)  # beyond ±1: the core clips
        _, _, _, _, info = core.step(a[None, :])
        f, right, left, abdomen = _core.action_to_kinematics(text, list(a), hover["frequency_hz"])
        assert abdomen is None
        sim.blend_kinematics(
            f, right=right, left=left, duration_s=cfg["blend_fraction"] * steps * sim.dt
        )
        sim.step(steps)
        np.testing.assert_array_equal(info["state"][0], sim.state)


def test_the_action_mapping_table_matches_the_mapping() -> None:
    spec = _core.task_spec(
        build_config(None, action_set="extended", action_ranges__stroke_mean_deg=7.0)
    )
    table = spec["actions"]
    assert [a["name"] for a in table] == list(names.ACTION_NAMES["extended"])
    f0 = 25.0
    for i, row in enumerate(table):
        action = [0.0] * len(table)
        action[i] = 1.0
        ranges = {**L.json.loads(build_config(None))["action_ranges"], "stroke_mean_deg": 7.0}
        assert row["range"] == ranges[row["range_field"]]
        f, right, left = L.action_to_kinematics(action, "extended", ranges, f0)
        moved = {
            "frequency_fraction": f / f0 - 1.0,
            "stroke_amplitude_fraction": max(right["stroke_scale"], left["stroke_scale"]) - 1.0,
            "stroke_mean_deg": np.degrees(right["stroke_offset_rad"] + left["stroke_offset_rad"]),
            "feathering_mean_deg": np.degrees(
                right["feathering_offset_rad"] + left["feathering_offset_rad"]
            ),
            "deviation_mean_deg": np.degrees(
                right["deviation_offset_rad"] + left["deviation_offset_rad"]
            ),
        }
        # an action of +1 moves exactly the parameter its row names, by its range
        for field, value in moved.items():
            want = row["range"] if field == row["range_field"] else 0.0
            assert value == pytest.approx(want, rel=1e-12, abs=1e-15), (row["name"], field)
    # defaults per set, and the abdomen set's rows
    sets = _core.action_sets()
    assert set(sets) == set(names.ACTION_NAMES)
    abd = {a["name"]: a for a in sets["abdomen"]}
    assert abd["abdomen_pitch"]["range_field"] == "abdomen_pitch_deg"
    assert abd["abdomen_pitch"]["default_range"] == 15.0
    pitch, yaw = L.action_to_abdomen(
        [0.0] * 7 + [1.0, -0.5], "abdomen", {"abdomen_pitch_deg": 20.0}
    )
    assert pitch == pytest.approx(np.radians(20.0)) and yaw == pytest.approx(np.radians(-7.5))
    assert L.action_to_abdomen([0.0] * 9, "extended", {}) == (0.0, 0.0)


def test_bad_actions_and_sets_raise_typed_errors() -> None:
    text = build_config(None)
    with pytest.raises(InvalidActionError, match="expected 7 values"):
        _core.action_to_kinematics(text, [0.0] * 6, 25.0)
    with pytest.raises(InvalidActionError, match=r"action\[2\]"):
        _core.action_to_kinematics(text, [0.0, 0.0, float("nan"), 0, 0, 0, 0], 25.0)
    with pytest.raises(ConfigError, match="frequency_hz"):
        _core.action_to_kinematics(text, [0.0] * 7, -1.0)
    with pytest.raises(ValueError, match="action_set must be one of"):
        names.action_names("bogus")
    with pytest.raises(ConfigError):
        _core.task_spec('{"action_set": "bogus"}')


def test_names_are_looked_up_by_action_set() -> None:
    # extended and abdomen both have 9 actions: a dimension does not name a set
    assert names.action_sets_of_dim(9) == ["extended", "abdomen"]
    assert names.ACTION_NAMES["extended"][7:] == ("right_deviation_mean", "left_deviation_mean")
    for aset, want in names.ACTION_NAMES.items():
        core = BatchEnv([build_config(None, action_set=aset)], [0], 1, False)
        assert tuple(core.action_names()) == want
        assert core.task_spec()["action_names"] == list(want)
        assert core.task_spec()["obs_names"] == core.obs_names()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        by_dim = names.ACTION_NAMES_BY_DIM
    assert any(issubclass(x.category, DeprecationWarning) for x in w)
    assert 9 not in by_dim and by_dim[7] == names.ACTION_NAMES["default"]


@pytest.mark.parametrize(
    ("overrides", "period"),
    [({}, 0.5), ({"control_period": "wingbeat"}, 1.0), ({"control_period": {"steps": 5}}, 5 / 36)],
)
def test_the_control_period_and_limits_come_from_the_core(overrides: dict, period: float) -> None:
    from hawkmoth_gym.controllers import control_period_wingbeats

    text = build_config(None, **overrides)
    spec = _core.task_spec(text)
    assert spec["control_period_wingbeats"] == period
    assert control_period_wingbeats(json.loads(text)) == period
    core = BatchEnv([text], [0], 1, False)
    steps, max_steps, _ = core.timing()
    assert (spec["steps_per_control"], spec["max_control_steps"]) == (steps, max_steps)
    assert _core.LIMITS["max_flower_samples"] == 1_000_000
    assert _core.LIMITS["max_action_dim"] == max(len(a) for a in names.ACTION_NAMES.values())


def test_the_gym_envs_report_reason_and_state() -> None:
    env = gym.make("HawkmothHover-v0", gust="none", max_wingbeats=1.0)
    env.reset(seed=0)
    reasons = []
    for _ in range(2):
        _, _, term, trunc, info = env.step(np.zeros(7, dtype=np.float32))
        assert isinstance(info["termination_reason"], np.uint8)
        reasons.append(names.TERMINATION_REASONS[info["termination_reason"]])
        assert info["state"].shape == (13,)
        np.testing.assert_array_equal(info["state"], env.unwrapped.pose()["state"])
    assert reasons == ["none", "time_limit"] and trunc and not term
    venv = gym.make_vec("HawkmothHover-v0", num_envs=3, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    _, _, _, _, info = venv.step(np.zeros((3, 7), dtype=np.float32))
    assert info["termination_reason"].dtype == np.uint8
    assert list(info["termination_reason"]) == [REASONS.index("none")] * 3
    assert info["_termination_reason"].all()
    assert info["state"].shape == (3, 13)


def test_trajectory_equals_the_stepwise_loop_bit_for_bit() -> None:
    def fresh() -> Simulator:
        sim = Simulator()
        sim.add_study_disturbance("lateral_2", 0.0)
        return sim

    n = 97
    a = fresh()
    run = a.trajectory(n, record=["time", "state", "wing_angles"])
    b = fresh()
    t, states, angles = [b.time], [b.state], []

    def wings() -> None:
        d = b.diagnostics()
        angles.append([d["right_angles_rad"], d["left_angles_rad"]])

    wings()
    for _ in range(n):
        b.step(1)
        t.append(b.time)
        states.append(b.state)
        wings()
    assert run["steps"] == n and run["diverged_s"] is None
    np.testing.assert_array_equal(run["time"], t)
    np.testing.assert_array_equal(run["state"], np.array(states))
    np.testing.assert_array_equal(run["wing_angles"], np.array(angles))
    np.testing.assert_array_equal(a.state, b.state)
    # a trajectory continues where the simulator is; zero steps record the start only
    more = a.trajectory(0)
    assert more["state"].shape == (1, 13) and more["steps"] == 0
    np.testing.assert_array_equal(more["state"][0], b.state)


def test_trajectory_stops_at_a_divergence_where_step_raises() -> None:
    cfg = json.loads(build_config(None, steps_per_wingbeat=4, hover__trim=False))
    body = cfg["model"]["body"]
    for seg in ("head", "thorax", "abdomen"):
        body[seg]["mass_mg"] = 0.001
    toml = L.model_toml_from_json(cfg["model"])
    a, b = Simulator(toml), Simulator(toml)
    run = a.trajectory(2000)
    assert run["diverged_s"] is not None and run["steps"] < 2000
    rows = [b.state]
    with pytest.raises(SimulationDivergedError):
        for _ in range(2000):
            b.step(1)
            rows.append(b.state)
    assert run["diverged_s"] == b.time
    np.testing.assert_array_equal(run["state"], np.array(rows))
    assert run["state"].shape == (run["steps"] + 1, 13)


def test_trajectory_rejects_bad_arguments() -> None:
    sim = Simulator()
    with pytest.raises(ConfigError, match="record"):
        sim.trajectory(3, record=["bogus"])
    with pytest.raises(ConfigError, match="twice"):
        sim.trajectory(3, record=["state", "state"])
    with pytest.raises(ConfigError, match="n"):
        sim.trajectory(-1)
    with pytest.raises(ConfigError, match="10000000"):
        sim.trajectory(10**8)
    assert sim.time == 0.0


@pytest.mark.parametrize("action_set", ["symmetric", "abdomen"])
def test_orbit_jacobians_from_the_action_set_equal_the_given_columns(action_set: str) -> None:
    # the core's action columns (config=...) against columns given one by one from the
    # same mapping: the same numbers bit for bit
    cfg = json.loads(build_config(None, action_set=action_set))
    hover = L.env_hover(cfg)
    ranges, f0 = cfg["action_ranges"], hover["frequency_hz"]
    m = len(names.ACTION_NAMES[action_set])
    sim = Simulator(hover["config"])
    sim.state = hover["initial_state"]

    def unit(i: int, a: float) -> np.ndarray:
        x = np.zeros(m)
        x[i] = a
        return x

    kin = [
        lambda a, i=i: L.action_to_kinematics(unit(i, a), action_set, ranges, f0) for i in range(m)
    ]
    abd = [lambda a, i=i: L.action_to_abdomen(unit(i, a), action_set, ranges) for i in range(m)]
    given = L.orbit_jacobians(
        sim,
        10,
        kin,
        L.action_to_kinematics(np.zeros(m), action_set, ranges, f0),
        threads=1,
        abdomen=abd if action_set == "abdomen" else (),
    )
    core = L.orbit_jacobians(sim, 10, threads=1, env_config=cfg, frequency_hz=f0)
    for x, y in zip(given, core, strict=True):
        np.testing.assert_array_equal(x, y)
    assert core[1].shape == (10, 12, m)
    with pytest.raises(ConfigError, match="config"):
        _core.orbit_jacobians(
            sim, 1e-5, 1e-4, [(kin[0](1e-4), kin[0](-1e-4))], config=json.dumps(cfg)
        )
