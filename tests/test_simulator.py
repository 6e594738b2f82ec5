"""The ``Simulator`` binding (rust/python/sim.rs): state access and validation, stepping,
divergence handling, diagnostics and the physics invariants they expose, copying."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hawkmoth_gym import (
    ConfigError,
    InvalidActionError,
    InvalidStateError,
    SimulationDivergedError,
    _core,
)
from hawkmoth_gym._core import Simulator
from hawkmoth_gym.names import SIMULATOR_STATE_NAMES as STATE_NAMES

REST = np.array([0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0], dtype=float)
NO_FORCES = "[physics]\ngravity = false\naerodynamics = false\n"
GRAVITY_ONLY = "[physics]\naerodynamics = false\n"
# Study masses (mg): head, thorax, abdomen and two wings.
TOTAL_MASS_KG = (34.01 + 481.98 + 843.67 + 2 * 48.33) * 1e-6
DIAGNOSTIC_KEYS = {
    "time_s",
    "right_angles_rad",
    "right_rates_radps",
    "right_accelerations_radps2",
    "left_angles_rad",
    "left_rates_radps",
    "left_accelerations_radps2",
    "aero_force_body_n",
    "aero_moment_body_nm",
    "external_force_body_n",
    "external_moment_body_nm",
    "wind_inertial_mps",
    "linear_momentum",
    "angular_momentum",
    "kinetic_energy_j",
    "potential_energy_j",
    "system_cm_m",
    "euler_321_rad",
    "state_derivative",
}


def tumbling(sim: Simulator) -> np.ndarray:
    """A moving, rotating, slightly displaced state (m, m/s, rad/s)."""
    s = sim.state.copy()
    s[0:3] = [0.01, -0.02, 0.005]
    s[7:13] = [0.1, -0.05, 0.02, 3.0, -2.0, 1.0]
    return s


# --- construction and configuration ----------------------------------------------------


def test_default_simulator_starts_at_rest() -> None:
    sim = Simulator()
    assert _core.STATE_LEN == len(STATE_NAMES) == 13
    assert STATE_NAMES[:3] == ("X", "Y", "Z") and STATE_NAMES[3] == "qw"
    np.testing.assert_array_equal(sim.state, REST)
    assert sim.state.dtype == np.float64
    assert sim.time == 0.0
    assert sim.steps_per_wingbeat == 40
    # the RK4 step divides the study's wingbeat (29.46 Hz) into 40 steps
    assert sim.dt == pytest.approx(1.0 / (29.46 * 40), rel=1e-12)
    assert sim.total_mass_kg == pytest.approx(TOTAL_MASS_KG, rel=1e-9)


def test_units_are_those_of_the_study() -> None:
    u = Simulator().units()
    assert u["time_s"] == pytest.approx(1.0 / 29.46, rel=1e-9)
    assert u["length_m"] == pytest.approx(0.0483, rel=1e-9)
    assert u["mean_chord_m"] == pytest.approx(0.01809, rel=1e-9)
    assert u["angular_velocity_radps"] == pytest.approx(u["velocity_mps"] / u["mean_chord_m"])
    # U = 2 Φ f r2 with Φ = 110.8°, r2 = 0.51 R
    expected_u = 2 * np.radians(110.8) * 29.46 * 0.51 * 0.0483
    assert u["velocity_mps"] == pytest.approx(expected_u, rel=1e-6)


def test_config_round_trips_through_toml() -> None:
    text = Simulator.default_config()
    assert "[physics]" in text
    a, b = Simulator(text), Simulator()
    assert a.config() == b.config()
    a.step(10)
    b.step(10)
    np.testing.assert_array_equal(a.state, b.state)


def test_partial_toml_overrides_only_what_it_names() -> None:
    sim = Simulator("[integration]\nsteps_per_wingbeat = 80\n")
    assert sim.steps_per_wingbeat == 80
    assert sim.dt == pytest.approx(Simulator().dt / 2)
    assert sim.total_mass_kg == pytest.approx(TOTAL_MASS_KG)


@pytest.mark.parametrize(
    ("toml", "field"),
    [
        ("[wing]\nmass_mg = -1\n", "wing.mass_mg"),
        ("[wing]\nmass_mg = nan\n", "wing.mass_mg"),
        ("[kinematics]\nfrequency_hz = 0\n", "kinematics.frequency_hz"),
        ("[kinematics]\nfrequency_hz = inf\n", "kinematics.frequency_hz"),
        ("[body.thorax]\nmass_mg = 0\n", "body.thorax.mass_mg"),
    ],
)
def test_invalid_model_config_names_the_field(toml: str, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        Simulator(toml)
    assert info.value.field == field
    assert field in str(info.value)


@pytest.mark.parametrize("toml", ["[colour]\nx = 1\n", "[wing]\ncolour = 1\n", "not toml ["])
def test_unparsable_model_config_is_a_config_error(toml: str) -> None:
    with pytest.raises(ConfigError, match="parse") as info:
        Simulator(toml)
    if "colour" in toml:
        assert "colour" in str(info.value)


# --- state get / set ---------------------------------------------------------------------


def test_state_round_trip() -> None:
    sim = Simulator()
    s = tumbling(sim)
    sim.state = s
    np.testing.assert_array_equal(sim.state, s)
    # float32 input is accepted and widened
    s32 = s.astype(np.float32)
    sim.state = s32
    np.testing.assert_array_equal(sim.state, s32.astype(np.float64))


def test_state_getter_returns_a_copy() -> None:
    sim = Simulator()
    s = sim.state
    s[:] = 7.0
    np.testing.assert_array_equal(sim.state, REST)
    assert not np.shares_memory(sim.state, sim.state)


def test_set_state_normalises_the_quaternion() -> None:
    sim = Simulator()
    s = REST.copy()
    s[3:7] = [2.0, 0.0, 0.0, 2.0]
    sim.state = s
    np.testing.assert_allclose(sim.state[3:7], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], rtol=1e-15)
    assert sim.diagnostics()["euler_321_rad"][0] == pytest.approx(np.pi / 2)  # yaw 90°


def _assert_state_refused(sim: Simulator, value, field: str) -> InvalidStateError:
    """Setting ``sim.state = value`` raises ``InvalidStateError`` naming ``field`` and leaves
    the state as it was; returns the error."""
    before = sim.state
    with pytest.raises(InvalidStateError) as info:
        sim.state = value
    assert info.value.field == field
    np.testing.assert_array_equal(sim.state, before)
    return info.value


@pytest.mark.parametrize("index", range(13))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_set_state_non_finite_names_the_component(index: int, bad: float) -> None:
    sim = Simulator()
    sim.step(3)
    s = sim.state.copy()
    s[index] = bad
    error = _assert_state_refused(sim, s, STATE_NAMES[index])
    assert isinstance(error, ValueError)
    assert f"`{STATE_NAMES[index]}`" in str(error)


@pytest.mark.parametrize(
    "value",
    [
        np.zeros(12),
        np.zeros(14),
        np.zeros((13, 1)),
        np.zeros((1, 13)),
        np.zeros(13, dtype=np.int64),
        np.zeros(26)[::2],
        REST.tolist(),
    ],
    ids=["len12", "len14", "col", "row", "int64", "strided", "list"],
)
def test_set_state_rejects_bad_arrays(value) -> None:
    sim = Simulator()
    sim.step(2)
    _assert_state_refused(sim, value, "state")


def test_set_state_rejects_a_zero_quaternion() -> None:
    sim = Simulator()
    s = REST.copy()
    s[3] = 0.0
    _assert_state_refused(sim, s, "quaternion")
    np.testing.assert_array_equal(sim.state, REST)


# --- stepping ----------------------------------------------------------------------------


def test_step_and_run_for_advance_whole_steps() -> None:
    sim = Simulator()
    sim.step()
    assert sim.time == pytest.approx(sim.dt)
    sim.step(39)
    assert sim.time == pytest.approx(40 * sim.dt)
    assert sim.time == pytest.approx(sim.units()["time_s"])  # one wingbeat
    sim.run_for(10.4 * sim.dt)
    assert sim.time == pytest.approx(50 * sim.dt)
    with pytest.raises(ConfigError):
        sim.run_for(-1.0)
    assert not np.array_equal(sim.state, REST)  # the moth moved


def test_an_absurd_state_diverges_and_keeps_the_last_state() -> None:
    sim = Simulator()
    sim.step(5)
    t0 = sim.time
    s = sim.state.copy()
    s[7] = 1e300  # refused by the setter: the bounds a step enforces
    with pytest.raises(InvalidStateError) as refused:
        sim.state = s
    assert refused.value.field == "velocity"
    s[7] = sim.state[7]
    s[10] = 9.9e4  # rad/s: just inside the bound, the next step blows up
    sim.state = s
    s = sim.state  # as stored (the quaternion renormalised)
    with pytest.raises(SimulationDivergedError) as info:
        sim.step()
    assert isinstance(info.value, RuntimeError)
    assert info.value.time_s == pytest.approx(t0)
    assert "beyond any flight" in info.value.reason
    np.testing.assert_array_equal(sim.state, s)
    assert sim.time == t0
    # step(n) stops at the divergence too, and the simulator stays usable with a sane state
    with pytest.raises(SimulationDivergedError):
        sim.step(10)
    assert sim.time == t0
    sane = s.copy()
    sane[10] = 0.0
    sim.state = sane
    sim.step(3)
    assert np.isfinite(sim.state).all()
    assert sim.time == pytest.approx(t0 + 3 * sim.dt)


# Regression test (a fixed bug): rust/sim.rs `Simulator::step`, the divergence check after
# `rk4_step_staged`, and
# rust/math.rs `quat_normalize`): a step whose state is finite but astronomically large
# (|q| components ~1e100, velocities ~1e199) is accepted; the quaternion norm overflows to
# inf, `quat_normalize` divides by it and leaves the zero quaternion, and the step returns Ok.
# The "last finite state" kept is then garbage (zero attitude) and the env built on it
# returns inf/NaN observations and rewards (see test_env.py). Reproduced with tiny body
# masses and 4 steps per wingbeat: the 4th step succeeds with q = 0 and |v| ~ 1e199 m/s.
def test_a_successful_step_always_leaves_a_unit_quaternion() -> None:
    toml = (
        "[integration]\nsteps_per_wingbeat = 4\n"
        "[body.head]\nmass_mg = 0.001\n"
        "[body.thorax]\nmass_mg = 0.001\n"
        "[body.abdomen]\nmass_mg = 0.001\n"
    )
    sim = Simulator(toml)
    diverged = False
    for _ in range(40):
        try:
            sim.step()
        except SimulationDivergedError:
            diverged = True
            break
        assert np.linalg.norm(sim.state[3:7]) == pytest.approx(1.0, abs=1e-9), sim.state
    assert diverged, "this unstable configuration is expected to diverge"


# --- diagnostics and invariants ----------------------------------------------------------


def test_diagnostics_keys_and_values_at_rest() -> None:
    sim = Simulator()
    d = sim.diagnostics()
    assert set(d) >= DIAGNOSTIC_KEYS
    assert d["time_s"] == 0.0
    for side in ("right", "left"):
        assert len(d[f"{side}_angles_rad"]) == 3
    assert d["state_derivative"].shape == (13,)
    np.testing.assert_array_equal(d["wind_inertial_mps"], [0, 0, 0])
    np.testing.assert_array_equal(d["external_force_body_n"], [0, 0, 0])
    # the wings start mirror-symmetric: equal angles, lateral aero force and moments zero
    np.testing.assert_allclose(d["right_angles_rad"], d["left_angles_rad"], atol=1e-15)
    assert abs(d["aero_force_body_n"][1]) < 1e-12
    assert abs(d["aero_moment_body_nm"][0]) < 1e-12
    assert abs(d["aero_moment_body_nm"][2]) < 1e-12
    # at rest the only kinetic energy is the wings' own (they are flapping)
    assert d["kinetic_energy_j"] > 0.0
    # potential energy −Σ m g Z (NED, zero at Z = 0) is −M g Z_cm
    m, g = sim.total_mass_kg, 9.80665
    assert d["potential_energy_j"] == pytest.approx(-m * g * d["system_cm_m"][2], rel=1e-9)
    sim.step(7)
    assert sim.diagnostics()["time_s"] == pytest.approx(sim.time)


def test_momentum_is_conserved_without_gravity_and_air() -> None:
    sim = Simulator(NO_FORCES)
    sim.state = tumbling(sim)
    d0 = sim.diagnostics()
    v0 = sim.state[7:13].copy()
    sim.step(2 * sim.steps_per_wingbeat)
    d1 = sim.diagnostics()
    p0, p1 = np.asarray(d0["linear_momentum"]), np.asarray(d1["linear_momentum"])
    h0, h1 = np.asarray(d0["angular_momentum"]), np.asarray(d1["angular_momentum"])
    # scales: the wings' momentum (m_w · 2π f R for each wing) and its moment arm R
    m_w, span = 48.33e-6, 0.0483
    p_scale = 2 * m_w * 2 * np.pi * 29.46 * span
    h_scale = p_scale * span
    assert np.linalg.norm(p1 - p0) / p_scale < 1e-4
    assert np.linalg.norm(h1 - h0) / h_scale < 1e-4
    # the system centre of mass drifts at P / M while the body itself is shaken about
    t = sim.time
    cm0, cm1 = np.asarray(d0["system_cm_m"]), np.asarray(d1["system_cm_m"])
    np.testing.assert_allclose(cm1 - cm0, p0 / sim.total_mass_kg * t, rtol=1e-3, atol=1e-6)
    assert np.linalg.norm(sim.state[7:13] - v0) > 1e-3


def test_gravity_only_momentum_grows_at_weight() -> None:
    sim = Simulator(GRAVITY_ONLY)
    d0 = sim.diagnostics()
    sim.step(2 * sim.steps_per_wingbeat)
    d1 = sim.diagnostics()
    dp = np.subtract(d1["linear_momentum"], d0["linear_momentum"])
    weight_impulse = sim.total_mass_kg * 9.80665 * sim.time
    np.testing.assert_allclose(dp, [0.0, 0.0, weight_impulse], atol=1e-3 * weight_impulse)
    # the system centre of mass falls (NED: +Z is down) by g t² / 2
    dz = d1["system_cm_m"][2] - d0["system_cm_m"][2]
    v_cm0 = d0["linear_momentum"][2] / sim.total_mass_kg
    assert dz == pytest.approx(v_cm0 * sim.time + 0.5 * 9.80665 * sim.time**2, rel=1e-3)
    assert d1["potential_energy_j"] < d0["potential_energy_j"]


def test_hover_kinematics_keep_lateral_states_zero() -> None:
    sim = Simulator()
    sim.step(3 * sim.steps_per_wingbeat)
    s = sim.state
    for name in ("Y", "qx", "qz", "v", "p", "r"):
        assert abs(s[STATE_NAMES.index(name)]) < 1e-12, name
    assert abs(s[STATE_NAMES.index("q")]) > 1e-3  # the longitudinal motion is not trivial


def test_asymmetric_stroke_rolls_towards_the_weaker_wing() -> None:
    sim = Simulator()
    f = 29.46
    sim.blend_kinematics(f, right={"stroke_scale": 1.2}, left={"stroke_scale": 0.8})
    sim.step(2 * sim.steps_per_wingbeat)
    p = sim.state[STATE_NAMES.index("p")]
    # more lift on the right wing lifts it: negative roll rate (x forward, y right, z down)
    assert p < -1.0
    mirrored = Simulator()
    mirrored.blend_kinematics(f, right={"stroke_scale": 0.8}, left={"stroke_scale": 1.2})
    mirrored.step(2 * sim.steps_per_wingbeat)
    flip = np.array([1, -1, 1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1], dtype=float)
    np.testing.assert_allclose(mirrored.state, flip * sim.state, rtol=1e-9, atol=1e-15)


def test_blend_kinematics_rejects_unknown_modifiers() -> None:
    sim = Simulator()
    with pytest.raises(InvalidActionError) as info:
        sim.blend_kinematics(29.46, right={"colour": 1.0})
    assert info.value.field == "right.colour"


def test_pulse_acts_only_during_its_window() -> None:
    sim = Simulator()
    sim.add_pulse(10 * sim.dt, 20 * sim.dt, [0.0, 1e-3, 0.0], [0.0, 0.0, 0.0])
    sim.step(5)
    np.testing.assert_array_equal(sim.diagnostics()["external_force_body_n"], [0, 0, 0])
    sim.step(15)  # the middle of the pulse: full strength (smooth-step shape)
    np.testing.assert_allclose(sim.diagnostics()["external_force_body_n"], [0, 1e-3, 0])
    sim.step(20)
    assert sim.state[STATE_NAMES.index("v")] > 0.0  # pushed to the right
    np.testing.assert_array_equal(sim.diagnostics()["external_force_body_n"], [0, 0, 0])
    sim.clear_pulses()
    sim.add_study_disturbance("lateral_1", sim.time)
    sim.step(20)
    assert np.linalg.norm(sim.diagnostics()["external_force_body_n"]) > 0
    with pytest.raises(ConfigError):
        sim.add_study_disturbance("sideways", 0.0)


def test_single_dof_constraint_holds_the_other_five() -> None:
    sim = Simulator()
    sim.set_constraint("w")
    axis = np.asarray(sim.dof_axis("w"))
    assert np.linalg.norm(axis) == pytest.approx(1.0)
    sim.step(40)
    s = sim.state
    v, omega = s[7:10], s[10:13]
    assert np.linalg.norm(v) > 1e-3
    np.testing.assert_allclose(np.cross(v, axis), 0.0, atol=1e-12)
    np.testing.assert_array_equal(omega, 0.0)
    with pytest.raises(ConfigError):
        sim.set_constraint("sideways")
    sim.set_constraint(None)
    sim.step(40)
    assert abs(sim.state[STATE_NAMES.index("q")]) > 0.0


# --- copying -----------------------------------------------------------------------------


def test_deepcopy_is_independent_and_continues_identically() -> None:
    sim = Simulator("[wind]\nsteady_mps = [0.3, -0.2, 0.0]\n")
    sim.add_pulse(0.01, 0.02, [1e-3, 0, 0], [0, 0, 1e-5])
    sim.step(7)
    twin = copy.deepcopy(sim)
    assert twin is not sim
    np.testing.assert_array_equal(twin.state, sim.state)
    assert twin.time == sim.time
    sim.step(60)
    twin.step(60)
    np.testing.assert_array_equal(twin.state, sim.state)
    assert twin.time == sim.time
    # independent: stepping or editing one leaves the other alone
    before = sim.state
    twin.step(5)
    twin.state = REST
    np.testing.assert_array_equal(sim.state, before)


def test_a_wrongly_typed_toml_value_names_its_field() -> None:
    from hawkmoth_gym import ConfigError
    from hawkmoth_gym._core import Simulator

    with pytest.raises(ConfigError) as err:
        Simulator('[wing]\nmass_mg = "heavy"\n')
    assert err.value.field == "wing.mass_mg"
