"""The free-flight disturbance responses (hawkmoth_gym/analyses/modes.py): the JSON contract
of ``hawkmoth modes``, the mirror symmetry of the responses (a longitudinal set leaves the
lateral states at zero; a lateral set moves the longitudinal ones only through its
nonlinear coupling), exactly one of t_half / t_double per state, the states each set must
move, the linear-range runs, and the signal helpers (stroboscopic multiplier, continuous
Euler angles)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hawkmoth_gym import cli
from hawkmoth_gym._core import quat_from_euler_321
from hawkmoth_gym.analyses import modes as M
from hawkmoth_gym.analyses.trim import hover_reference
from hawkmoth_gym.stages import modes as modes_stage

LATERAL_STATES = ("v", "p", "r", "roll", "yaw", "Y")
LONGITUDINAL_STATES = ("u", "w", "q", "pitch", "X", "Z")


@pytest.fixture(scope="module")
def result() -> dict:
    return M.run_modes(progress=False)


def test_json_contract(result: dict) -> None:
    data = json.loads(M.to_json(result))
    assert set(data["modes"]) == set(M.MODE_NAMES)
    for name, m in data["modes"].items():
        assert m["disturbance"] == M.DISTURBANCES[name]
        assert isinstance(m["short_window"], dict) and m["short_window"]
        for s, entry in m["short_window"].items():
            assert s in M.STATES
            assert set(entry) >= {"t_half", "t_double"}
        assert isinstance(m["main_frequencies_hz"], dict)
        for freqs in m["main_frequencies_hz"].values():
            assert isinstance(freqs, list)
            assert all(isinstance(f, float) and f > 0 for f in freqs)
        d = m["diverged_at_wingbeat"]
        assert d is None or (isinstance(d, float) and 0.0 < d <= M.LONG_WINDOW_WINGBEATS)


def test_contract_disturbances() -> None:
    assert M.DISTURBANCES["longitudinal_1"] == {"Fx": 2.0, "My": 0.1}
    assert M.DISTURBANCES["longitudinal_2"] == {"Fx": 2.0, "My": -0.1}
    assert M.DISTURBANCES["lateral_3"] == {"Mx": 0.1, "Mz": -0.1}


def test_exactly_one_growth_time_per_state(result: dict) -> None:
    for m in result["modes"].values():
        for entry in m["short_window"].values():
            numbers = [v for v in (entry["t_half"], entry["t_double"]) if v is not None]
            assert len(numbers) == 1
            assert numbers[0] > 0.0 and math.isfinite(numbers[0])


@pytest.mark.parametrize("name", ["longitudinal_1", "longitudinal_2", "longitudinal_3"])
def test_longitudinal_sets_leave_lateral_states_at_zero(result: dict, name: str) -> None:
    m = result["modes"][name]
    for s in LATERAL_STATES:
        assert m["peak_deviation"][s] < 1e-9, s
        assert s not in m["short_window"]


@pytest.mark.parametrize("name", ["lateral_1", "lateral_2", "lateral_3"])
def test_lateral_sets_move_longitudinal_states_only_nonlinearly(result: dict, name: str) -> None:
    m = result["modes"][name]
    for s, entry in m["short_window"].items():
        assert entry["coupling"] == ("direct" if s in LATERAL_STATES else "nonlinear")
    # to first order the longitudinal states do not move: with the pulse scaled by 1e-4
    # their deviation is ~1e-4 of the lateral ones' (it is quadratic in the amplitude)
    ref = hover_reference()
    units = ref.units
    base, _ = M.simulate(ref, None, 3)
    small, _ = M.simulate(ref, name, 3, scale=1e-4)
    dev = M.deviations(small, base, units)
    lon = np.max(np.abs(dev[:, [M.STATES.index(s) for s in ("u", "w", "q", "pitch")]]))
    lat = np.max(np.abs(dev[:, [M.STATES.index(s) for s in ("v", "p", "r", "roll")]]))
    assert lon < 1e-3 * lat


@pytest.mark.parametrize(
    ("name", "states"),
    [
        ("longitudinal_1", ("u", "q", "pitch")),
        ("longitudinal_2", ("u", "q", "pitch")),
        ("longitudinal_3", ("w", "u", "pitch")),
        ("lateral_1", ("v", "p", "roll")),
        ("lateral_2", ("v", "p", "roll")),
        ("lateral_3", ("p", "r", "roll")),
    ],
)
def test_each_set_moves_its_states(result: dict, name: str, states: tuple[str, ...]) -> None:
    sw = result["modes"][name]["short_window"]
    for s in states:
        assert s in sw, s


@pytest.mark.parametrize("name", M.MODE_NAMES)
def test_study_scale_matches_add_study_disturbance(name: str) -> None:
    # the Python table of the six sets drives the same pulse as the core's own
    ref = hover_reference()
    a = ref.simulator()
    a.add_study_disturbance(name, 0.0)
    b, _ = M.simulate(ref, name, 2, scale=1.0)  # through add_pulse, from M.DISTURBANCES
    a.step(2 * ref.steps_per_wingbeat)
    np.testing.assert_allclose(a.state, b[-1], rtol=1e-12, atol=1e-12)


def test_every_set_leaves_the_linear_range(result: dict) -> None:
    # the hover is unstable (see test_floquet): every response grows out of the linear range
    for m in result["modes"].values():
        assert m["diverged_at_wingbeat"] is not None
        assert m["divergence"]["criterion"] in ("tilt", "velocity", "simulator")
        assert m["divergence"]["leading_states"]


def test_linear_range_sees_one_dominant_multiplier_per_class(result: dict) -> None:
    for cls in ("longitudinal", "lateral"):
        mus = [
            m["linear_range"]["stroboscopic_multiplier"]
            for n, m in result["modes"].items()
            if M.symmetry_class(n) == cls
        ]
        for mu in mus[1:]:
            assert mu["abs"] == pytest.approx(mus[0]["abs"], rel=1e-3)
        assert mus[0]["abs"] > 1.0


def test_stroboscopic_multiplier_recovers_known_roots() -> None:
    k = np.arange(30)
    mu = 1.1 * np.exp(0.35j)
    z = np.column_stack([np.real(2.0 * mu**k), np.real((0.5 - 1j) * mu**k)])
    est = M.stroboscopic_multiplier(z)
    assert est["order"] == 2
    assert complex(est["re"], est["im"]) == pytest.approx(mu, abs=1e-10)
    # a decaying transient (a third root the order-2 fit does not have) costs a little
    z += 0.3 * np.column_stack([0.6**k, -(0.6**k)])
    est = M.stroboscopic_multiplier(z[5:])
    assert complex(est["re"], est["im"]) == pytest.approx(mu, abs=1e-3)
    real = np.column_stack([1.28**k, 0.3 * 1.28**k]) + 1e-3 * np.column_stack([0.5**k] * 2)
    est = M.stroboscopic_multiplier(real)
    assert est["abs"] == pytest.approx(1.28, rel=1e-5)
    assert est["im"] == pytest.approx(0.0, abs=1e-9)
    assert M.multiplier_times(2.0) == (None, pytest.approx(1.0))
    assert M.multiplier_times(0.5) == (pytest.approx(1.0), None)


def test_euler_angles_continue_through_vertical_pitch() -> None:
    pitch = np.linspace(0.0, math.radians(120.0), 200)
    q = np.array([quat_from_euler_321(0.0, p, 0.0) for p in pitch])
    e = M.euler321_continuous(q)
    np.testing.assert_allclose(e[:, 1], pitch, atol=1e-7)
    np.testing.assert_allclose(e[:, [0, 2]], 0.0, atol=1e-7)


def test_table_and_plot(tmp_path) -> None:
    r = M.run_modes(names=("lateral_3",), wingbeats=12, progress=False, keep_traces=True)
    text = modes_stage.format_table(r)
    assert "lateral_3" in text and "t_double" in text
    paths = modes_stage.plot_modes(r, tmp_path)
    assert [p.name for p in paths] == ["modes_lateral_3.png"]
    assert paths[0].stat().st_size > 10_000
    assert "_traces" not in json.loads(M.to_json(r))


def test_main_writes_json(tmp_path, capsys) -> None:
    path = tmp_path / "modes.json"
    assert cli.main(["modes", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert set(data["modes"]) == set(M.MODE_NAMES)
    assert "longitudinal_1" in capsys.readouterr().out
