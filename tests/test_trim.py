"""The hover trim: a periodic orbit with zero mean body velocities (MODEL.md §7)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hawkmoth_gym import ConfigError, _core, cli, contract
from hawkmoth_gym.analyses import trim
from hawkmoth_gym.env import HawkmothHoverEnv

CONTRACT_KEYS = contract.TRIM


@pytest.fixture(scope="module")
def measured() -> dict:
    return trim.run_trim("measured")


def test_the_orbit_is_periodic_when_rerun_independently(measured: dict) -> None:
    ref = trim.hover_reference("measured")
    sim = ref.simulator()
    y0 = sim.state.copy()
    u = sim.units()
    for _ in range(2):
        sim.step(ref.steps_per_wingbeat)
        y = sim.state
        assert abs(y[7] - y0[7]) / u["velocity_mps"] < 1e-9
        assert abs(y[9] - y0[9]) / u["velocity_mps"] < 1e-9
        assert abs(y[11] - y0[11]) / u["angular_velocity_radps"] < 1e-9
        np.testing.assert_allclose(y[3:7], y0[3:7], atol=1e-9)
    assert measured["converged"] and measured["residual"] < 1e-9


def test_the_mean_velocities_meet_the_one_percent_rule(measured: dict) -> None:
    p2p = measured["peak_to_peak"]
    for name, mean in measured["mean_velocity"].items():
        assert abs(mean) <= 0.01 * p2p[name] + 1e-12, name
    assert measured["meets_one_percent_rule"]
    # the longitudinal states oscillate with the wingbeat, the lateral ones stay at zero
    assert p2p["u"] > 0.01 and p2p["w"] > 0.01 and p2p["q"] > 0.01
    assert p2p["v"] == p2p["p"] == p2p["r"] == 0.0


def test_the_mean_aerodynamic_force_carries_the_weight_on_the_orbit(measured: dict) -> None:
    # periodic momentum: the wingbeat-mean of the total external force vanishes
    assert measured["orbit_lift_to_weight"] == pytest.approx(1.0, abs=1e-4)
    # the untrimmed measured kinematics lift a little less than the weight: 0.947 W in
    # session 1's independent probe (body held level at rest, aerodynamic loads averaged)
    assert measured["lift_to_weight"] == pytest.approx(0.947, abs=0.002)


def test_the_json_has_the_contract_keys(measured: dict, tmp_path) -> None:
    path = tmp_path / "trim.json"
    assert cli.main(["trim", "--json", str(path), "--plot", str(tmp_path)]) == 0
    data = json.loads(path.read_text())
    assert CONTRACT_KEYS <= set(data)
    assert contract.missing_keys("trim", data) == []
    assert {"phi_a0", "alpha_a0"} <= set(data["trim"])
    assert set(data["mean_velocity"]) == {"u", "v", "w", "p", "q", "r"}
    assert set(data["peak_to_peak"]) == {
        "u",
        "v",
        "w",
        "p",
        "q",
        "r",
        "X",
        "Y",
        "Z",
        "pitch_deg",
    }
    assert (tmp_path / "trim_orbit_measured.png").stat().st_size > 10_000
    assert data["frequency_hz"] == pytest.approx(data["trim"]["frequency_hz"])


def test_the_sinusoidal_set_trims_too() -> None:
    r = trim.run_trim("sinusoidal")
    assert r["converged"] and r["meets_one_percent_rule"]
    assert r["kinematics"] == "sinusoidal"


def test_the_studys_two_variables_cannot_lift_the_weight_in_our_model() -> None:
    attempt = trim.study_variables_attempt()
    assert not attempt["converged"]
    assert attempt["orbit_lift_to_weight"] < 0.95  # the orbit descends: no hover


def test_bad_trim_variables_raise_a_config_error() -> None:
    with pytest.raises(ConfigError, match="beta"):
        _core.trim(variables=["beta"])
    with pytest.raises(ConfigError, match="twice"):
        _core.trim(variables=["phi_a0", "phi_a0"])
    with pytest.raises(ConfigError, match="theta_a0"):
        _core.trim(trim.model_toml("sinusoidal"), variables=["theta_a0", "phi_a0"])


def test_the_environment_holds_the_trimmed_orbit_at_zero_action() -> None:
    env = HawkmothHoverEnv(gust="none")
    obs0, _ = env.reset(seed=0)
    names = env.obs_names
    for k in range(20):  # 10 wingbeats
        obs, _, terminated, _, info = env.step(np.zeros(7, dtype=np.float32))
        assert not terminated
        if k % 2 == 1:  # whole wingbeats: back at the start of the orbit
            for s in ("u", "w", "q"):
                i = names.index(s)
                assert obs[i] == pytest.approx(obs0[i], abs=1e-5), (k, s)
    assert info["tilt_deg"] < 5.0
    # the same with the trim switched off tips over
    raw = HawkmothHoverEnv(gust="none", hover__trim=False)
    raw.reset(seed=0)
    ended = any(raw.step(np.zeros(7, dtype=np.float32))[2] for _ in range(20))
    assert ended


# --- forward flight -------------------------------------------------------------------


def test_speed_zero_is_the_hover_trim_bit_for_bit(measured: dict) -> None:
    """``--speed 0`` is the hover problem itself: the same numbers to the last bit."""
    zero = trim.run_trim("measured", speed_mps=0.0)
    assert zero["speed_mps"] == 0.0
    for key in ("trim", "mean_velocity", "peak_to_peak", "residual", "initial_state"):
        assert zero[key] == measured[key], key
    np.testing.assert_array_equal(zero["_orbit"]["states"], measured["_orbit"]["states"])


@pytest.fixture(scope="module")
def forward() -> dict:
    return trim.run_trim("measured", speed_mps=2.0)


def test_a_forward_trim_flies_level_at_the_commanded_speed(forward: dict, measured: dict) -> None:
    assert forward["converged"] and forward["residual"] < 1e-9
    assert forward["speed_mps"] == 2.0
    ve = forward["mean_earth_velocity_mps"]
    # the body-axis means equal the command's body-axis image, so the earth-axis mean
    # differs only by the product of the pitch and velocity oscillations (second order): 1 %
    assert abs(ve[0] - 2.0) < 0.02 and abs(ve[2]) < 0.02 and abs(ve[1]) < 1e-12
    # a periodic orbit carries the weight on the cycle average
    assert abs(forward["orbit_lift_to_weight"] - 1.0) < 1e-3
    # the orbit really advances: 2 m/s for one wingbeat
    y = np.asarray(forward["_orbit"]["states"])
    dx = y[-1, 0] - y[0, 0]
    assert abs(dx * forward["frequency_hz"] - 2.0) < 0.02
    # the trimmed kinematics differ from the hover's (the thrust against the drag)
    assert forward["trim"] != measured["trim"]


def test_forward_flight_measures(forward: dict, measured: dict) -> None:
    """C̄_L, power and body angle are in the ranges a hawkmoth's are in (Willmott &
    Ellington 1997: C̄_L of order 1 at hover, ~tens of mW for a 1.6 g moth) and the forward
    speed adds to the wing's speed relative to the air."""
    for r in (measured, forward):
        assert set(contract.TRIM) <= set(r)
        assert 0.3 < r["mean_lift_coefficient"] < 3.0, r["mean_lift_coefficient"]
        assert 1e-3 < r["aerodynamic_power_W"] < 0.5, r["aerodynamic_power_W"]
        assert -90.0 < r["body_angle_deg"] < 90.0
    assert forward["rms_r2_speed_mps"] > measured["rms_r2_speed_mps"]
    json.loads(json.dumps(trim.public(forward), allow_nan=False))


def test_cli_speed_flag_and_bad_speed(tmp_path) -> None:
    out = tmp_path / "trim.json"
    assert cli.main(["trim", "--speed", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["speed_mps"] == 1.0 and data["converged"]
    with pytest.raises(ConfigError) as err:
        _core.trim(speed_mps=float("nan"))
    assert err.value.field == "trim.speed_mps"
    assert cli.main(["trim", "--speed", "50"]) == 2
