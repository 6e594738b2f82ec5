"""Climbing and descending trims: ``hawkmoth trim --climb W`` (m/s, positive up)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hawkmoth_gym import _core
from hawkmoth_gym.analyses import trim
from hawkmoth_gym.cli import main


@pytest.fixture(scope="module")
def level() -> dict:
    return trim.run_trim("measured")


@pytest.fixture(scope="module")
def climbing() -> dict:
    return trim.run_trim("measured", climb_mps=0.5)


def test_climb_zero_is_the_hover_trim_bit_for_bit(level: dict) -> None:
    zero = trim.run_trim("measured", climb_mps=0.0)
    assert zero["climb_mps"] == 0.0
    for key in ("trim", "mean_velocity", "peak_to_peak", "residual", "initial_state"):
        assert zero[key] == level[key], key
    np.testing.assert_array_equal(zero["_orbit"]["states"], level["_orbit"]["states"])


def test_a_climbing_trim_rises_at_the_commanded_rate(climbing: dict) -> None:
    assert climbing["converged"] and climbing["residual"] < 1e-9
    assert climbing["climb_mps"] == 0.5
    north, east, down = climbing["mean_earth_velocity_mps"]
    # the body-axis means are the command's body-axis image, so the earth-axis mean is
    # the command up to the second-order coupling of the pitch oscillation (a few
    # degrees) with the velocity oscillation: 1 % of W
    assert down == pytest.approx(-0.5, abs=0.005)
    assert abs(north) < 0.005
    assert east == 0.0 or abs(east) < 1e-12
    # on a periodic orbit the momentum returns: the mean vertical air force is the weight
    assert climbing["orbit_lift_to_weight"] == pytest.approx(1.0, abs=1e-3)


def test_climbing_costs_at_least_the_potential_energy_rate(level: dict, climbing: dict) -> None:
    """Climbing at W raises the potential energy at m g W; the hinges' flapping power pays
    for it (and the rest, the power lost to the air, changes with the kinematics)."""
    mgw = _core.Simulator(trim.model_toml("measured", 160, trim.DEFAULT_MODEL)).total_mass_kg
    mgw *= 9.80665 * 0.5
    rise = climbing["flapping_power_W"] - level["flapping_power_W"]
    assert rise >= mgw, (rise, mgw)
    # the difference of the two power measures is the air loads' work on the body's own
    # motion; climbing, it grows by m g W. 10 %: at hover it is not zero but ≈ 3 % of the
    # power (exchanged with the wings' inertial reactions over the cycle), and that part
    # moves with the trimmed frequency (+8 % at 0.5 m/s); measured excess 4 %
    body = lambda r: r["flapping_power_W"] - r["aerodynamic_power_W"]  # noqa: E731
    assert body(climbing) - body(level) == pytest.approx(mgw, rel=0.1)
    # a faster wingbeat lifts the weight against the climb's downwash-like inflow
    assert climbing["frequency_hz"] > level["frequency_hz"]


def test_climb_combines_with_speed() -> None:
    r = trim.run_trim("measured", speed_mps=1.0, climb_mps=0.25)
    assert r["converged"]
    north, _, down = r["mean_earth_velocity_mps"]
    assert north == pytest.approx(1.0, abs=0.01)
    assert down == pytest.approx(-0.25, abs=0.01)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 5.5, -6.0])
def test_bad_climb_rates_are_refused(bad: float) -> None:
    with pytest.raises(_core.ConfigError, match=r"trim\.climb_mps"):
        trim.run_trim("measured", climb_mps=bad)


def test_the_cli_takes_climb_and_refuses_bad_values(tmp_path, capsys) -> None:
    out = tmp_path / "trim.json"
    assert main(["trim", "--climb", "0.25", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["climb_mps"] == 0.25 and data["converged"]
    capsys.readouterr()
    assert main(["trim", "--climb", "9"]) == 2
    assert "climb_mps" in capsys.readouterr().err
    # the command line refuses a non-finite number before the core sees it
    with pytest.raises(SystemExit) as stop:
        main(["trim", "--climb", "nan"])
    assert stop.value.code == 2
    assert "--climb" in capsys.readouterr().err
    with pytest.raises(_core.ConfigError) as err:
        _core.trim(climb_mps=9.0)
    assert err.value.field == "trim.climb_mps"


def test_grid_takes_the_climb_rate(tmp_path) -> None:
    out = tmp_path / "grid.json"
    assert main(["grid", "trim", "--param", "climb=0:0.5:0.25", "--json", str(out)]) == 0
    points = json.loads(out.read_text())["points"]
    assert [p["result"]["climb_mps"] for p in points] == [0.0, 0.25, 0.5]
    assert all(p["result"]["converged"] for p in points)
