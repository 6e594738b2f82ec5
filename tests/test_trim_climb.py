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


# --- Floquet multipliers across the climb rate (``hawkmoth grid floquet --param climb``)


def _key(z: complex) -> tuple[float, float]:
    return (round(z.real, 9), round(z.imag, 9))


@pytest.fixture(scope="module")
def floquet_climb(tmp_path_factory) -> tuple[dict, object]:
    out = tmp_path_factory.mktemp("floquet_climb")
    argv = ["grid", "floquet", "--param", "climb=-0.5:0.5:0.5", "--json", str(out / "g.json")]
    assert main([*argv, "--plot", str(out / "fig")]) == 0
    return json.loads((out / "g.json").read_text()), out


def test_floquet_climb_zero_is_the_hover_analysis(floquet_climb) -> None:
    """The W = 0 point is ``hawkmoth floquet`` of the hover orbit, multiplier for
    multiplier (the same trim, the same monodromy: bit for bit)."""
    from hawkmoth_gym.analyses.floquet import run_floquet

    grid, _ = floquet_climb
    zero = next(p["result"] for p in grid["points"] if p["values"]["climb"] == 0.0)
    hover = run_floquet(progress=False, with_modes=False, with_cycle_averaged=False)
    assert zero["climb_mps"] == 0.0
    assert zero["multipliers"] == hover["multipliers"]
    assert zero["frequency_hz"] == hover["frequency_hz"]


def test_floquet_each_climb_point_is_the_orbit_of_that_climbing_trim(floquet_climb) -> None:
    """Each point's orbit is ``hawkmoth trim --climb W``'s: the same wingbeat frequency; the
    multipliers move with W (a climbing orbit is not the hover one), and the shared
    multipliers of a real system come in conjugate pairs."""
    grid, _ = floquet_climb
    for p in grid["points"]:
        w, r = p["values"]["climb"], p["result"]
        assert r["climb_mps"] == w
        t = trim.run_trim("measured", climb_mps=w)
        assert r["frequency_hz"] == pytest.approx(t["frequency_hz"], rel=1e-12)
        mu = sorted((complex(z["re"], z["im"]) for z in r["multipliers"]), key=_key)
        conj = sorted((z.conjugate() for z in mu), key=_key)
        np.testing.assert_allclose(mu, conj, atol=1e-9)
    radii = [p["result"]["spectral_radius"] for p in grid["points"]]
    # −0.5, 0, 0.5 m/s: different orbits, different spectra (measured 1.347, 1.280, 1.209:
    # climbing damps the lateral roll divergence); 1 % apart at least
    assert radii[0] > 1.01 * radii[1] > 1.01**2 * radii[2], radii


def test_floquet_climb_root_locus_tracks_and_figure(floquet_climb) -> None:
    """The grid over climb alone is followed as a root locus keyed by ``climb_mps`` (each
    point's multipliers once across the tracks) and drawn."""
    grid, out = floquet_climb
    locus = grid["root_locus"]
    ws = [-0.5, 0.0, 0.5]
    for track in locus["tracks"]:
        assert [q["climb_mps"] for q in track] == ws
        assert all("speed_mps" not in q for q in track)
    for k, w in enumerate(ws):
        on_tracks = sorted(
            (complex(t[k]["multiplier"]["re"], t[k]["multiplier"]["im"]) for t in locus["tracks"]),
            key=_key,
        )
        point = next(p["result"] for p in grid["points"] if p["values"]["climb"] == w)
        assert on_tracks == sorted(
            (complex(z["re"], z["im"]) for z in point["multipliers"]), key=_key
        )
    for e in locus["events"]:
        assert "climb_mps" in e and ws[0] <= e["between_mps"][0] < e["between_mps"][1] <= ws[-1]
    assert (out / "fig" / "grid_floquet_root_locus_climb.png").stat().st_size > 5000


def test_floquet_grid_refuses_a_bad_climb_rate(capsys) -> None:
    """A climb rate the trim refuses (|W| > 5 m/s) is a user error naming the field, before
    or at its point: exit code 2."""
    assert main(["grid", "floquet", "--param", "climb=6,7"]) == 2
    assert "climb_mps" in capsys.readouterr().err
