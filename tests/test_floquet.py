"""Floquet stability (hawkmoth_gym/analyses/floquet.py) and the cycle-averaged linear model
(hawkmoth_gym/analyses/linear.py).

Floquet: the finite-difference monodromy of a linear periodic system whose monodromy
matrix is known in closed form (a Lyapunov–Floquet transformation of a constant system,
M = expm(A₀T)); on the hawkmoth, the neutral multipliers of position and heading (= 1)
in the 12-state version, the step-size plateau, the cross-check against the product of
the orbit's Jacobians, the JSON contract and the comparison with the nonlinear responses.
Linear model: the zero-order hold against a closed form, A's
kinematic rows, the longitudinal/lateral decoupling, B's mirror structure, the env's hover
state, controllability of the default 7-action set.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

from hawkmoth_gym import contract
from hawkmoth_gym.analyses import floquet as F
from hawkmoth_gym.analyses import linear as L
from hawkmoth_gym.analyses.trim import hover_reference
from hawkmoth_gym.markdown import sig
from hawkmoth_gym.stages import floquet as floquet_stage

LON = ["u", "w", "q", "pitch", "X", "Z"]
LAT = ["v", "p", "r", "roll", "yaw", "Y"]


# --- a linear periodic system with a known monodromy matrix -------------------------------


def _rotation(t: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """P(t): rotation by ωt in the (x0, x1) plane, identity on x2; and Ṗ."""
    c, s = math.cos(omega * t), math.sin(omega * t)
    P = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    dP = omega * np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])
    return P, dP


def _periodic_flow(A0: np.ndarray, T: float, steps: int = 400):
    """One-period map of x' = A(t) x with A(t) = P A₀ Pᵀ + Ṗ Pᵀ (x = P y, y' = A₀ y),
    P(T) = P(0) = I, by RK4 — so its monodromy matrix is expm(A₀ T)."""
    omega = 2.0 * math.pi / T

    def A(t: float) -> np.ndarray:
        P, dP = _rotation(t, omega)
        return P @ A0 @ P.T + dP @ P.T

    def flow(z: np.ndarray) -> np.ndarray:
        x = np.array(z, dtype=float)
        h = T / steps
        for k in range(steps):
            t = k * h
            k1 = A(t) @ x
            k2 = A(t + h / 2) @ (x + h / 2 * k1)
            k3 = A(t + h / 2) @ (x + h / 2 * k2)
            k4 = A(t + h) @ (x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    return flow


def test_monodromy_of_a_known_periodic_system() -> None:
    T = 1.0
    A0 = np.array([[-0.1, 2.0, 0.0], [-2.0, -0.1, 0.3], [0.0, 0.0, 0.25]])
    flow = _periodic_flow(A0, T)
    M = F.monodromy_fd(flow, 3, 1e-4)
    expected = scipy.linalg.expm(A0 * T)
    np.testing.assert_allclose(M, expected, atol=1e-8)
    mu, modes = F.floquet_modes(M, ["a", "b", "c"], 10.0, {"a": 1.0, "b": 1.0, "c": 1.0})
    assert abs(mu[0]) == pytest.approx(math.exp(0.25), rel=1e-8)
    osc = [m for m in modes if m["oscillatory"]]
    assert len(osc) == 1
    assert osc[0]["multiplier_abs"] == pytest.approx(math.exp(-0.1), rel=1e-8)
    assert osc[0]["frequency_hz"] == pytest.approx(2.0 / (2 * math.pi) * 10.0, rel=1e-7)
    assert osc[0]["t_half"] == pytest.approx(math.log(2) / 0.1, rel=1e-7)
    assert osc[0]["t_double"] is None
    real = next(m for m in modes if not m["oscillatory"])
    assert real["t_double"] == pytest.approx(math.log(2) / 0.25, rel=1e-7)
    assert real["dominant_states"][0] == "c"


def test_zoh_against_a_closed_form() -> None:
    # ZOH of a double integrator
    Ad, Bd = L.discretize_zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 0.5)
    np.testing.assert_allclose(Ad, [[1.0, 0.5], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(Bd, [[0.125], [0.5]], atol=1e-15)


# --- the hawkmoth's Floquet analysis ------------------------------------------------------


@pytest.fixture(scope="module")
def section() -> F.OrbitSection:
    return F.OrbitSection(hover_reference())


def test_neutral_multipliers_of_position_and_heading(section: F.OrbitSection) -> None:
    M12 = section.monodromy(F.FULL_STATES, 1e-5)
    mu = np.linalg.eigvals(M12)
    near = sorted(mu, key=lambda z: abs(z - 1.0))[:4]
    assert max(abs(z - 1.0) for z in near) < 1e-9
    body = [F.FULL_STATES.index(s) for s in F.REDUCED_STATES]
    for s in F.NEUTRAL_STATES:
        j = F.FULL_STATES.index(s)
        np.testing.assert_allclose(M12[body, j], 0.0, atol=1e-9)
        assert M12[j, j] == pytest.approx(1.0, abs=1e-9)
    # the reduced block of the full matrix is the reduced monodromy
    M8 = section.monodromy(F.REDUCED_STATES, 1e-5)
    np.testing.assert_allclose(M12[np.ix_(body, body)], M8, atol=1e-9)


def test_mirror_symmetry_decouples_the_monodromy(section: F.OrbitSection) -> None:
    M8 = section.monodromy(F.REDUCED_STATES, 1e-5)
    lon = [F.REDUCED_STATES.index(s) for s in ("u", "w", "q", "pitch")]
    lat = [F.REDUCED_STATES.index(s) for s in ("v", "p", "r", "roll")]
    assert np.max(np.abs(M8[np.ix_(lon, lat)])) < 1e-9
    assert np.max(np.abs(M8[np.ix_(lat, lon)])) < 1e-9


@pytest.fixture(scope="module")
def result() -> dict:
    return F.run_floquet(progress=False)


def test_json_contract(result: dict) -> None:
    data = json.loads(F.to_json(result))
    assert contract.missing_keys("floquet", data) == []
    assert len(data["multipliers"]) == len(F.REDUCED_STATES)
    for z in data["multipliers"]:
        assert set(z) == {"re", "im"}
    for m in data["modes"]:
        assert set(m) >= contract.FLOQUET_MODE
        assert (m["t_half"] is None) != (m["t_double"] is None)
        assert m["stable"] == (m["multiplier_abs"] < 1.0) == (m["t_half"] is not None)
        assert 0.0 <= m["frequency_hz"] <= 0.5 * data["frequency_hz"]
        assert m["dominant_states"] and set(m["dominant_states"]) <= set(F.REDUCED_STATES)
    # a mode per real multiplier or conjugate pair
    n_real = sum(1 for z in data["multipliers"] if abs(z["im"]) < 1e-12)
    assert len(data["modes"]) == n_real + (len(data["multipliers"]) - n_real) // 2
    assert {"cycle_averaged", "comparison_with_modes", "step_size_study", "full_state"} <= set(data)


def test_step_size_plateau(result: dict) -> None:
    study = result["step_size_study"]
    assert study["plateau_spread"] < 1e-3
    assert 1e-7 <= study["chosen_epsilon"] <= 1e-3
    assert min(study["max_change_to_next"]) < 1e-8


def test_jacobian_product_reproduces_the_multipliers(result: dict) -> None:
    fd = np.sort(np.abs([complex(z["re"], z["im"]) for z in result["multipliers"]]))
    jp = np.sort(
        np.abs([complex(z["re"], z["im"]) for z in result["jacobian_product"]["multipliers"]])
    )
    np.testing.assert_allclose(jp, fd, rtol=2e-3, atol=2e-4)


def test_unstable_modes_match_the_nonlinear_responses(result: dict) -> None:
    comp = result["comparison_with_modes"]
    assert comp, "the hover orbit is unstable"
    for c in comp:
        if c["masked_by_a_faster_mode"]:
            continue
        assert c["linear_range_agrees"]
        assert set(c["disturbance_sets"]) == {
            n for n in result["modes_summary"] if n.startswith(c["symmetry_class"])
        }
        for e in c["disturbance_sets"].values():
            lr = e["linear_range"]
            assert lr["t_double"] == pytest.approx(c["t_double"], rel=0.02)
            assert lr["frequency_hz"] == pytest.approx(c["frequency_hz"], abs=0.05)
            assert e["study_amplitude"]["dominant_states_move"]


def test_table_and_plots(result: dict, tmp_path) -> None:
    text = floquet_stage.format_table(result)
    assert "cycle-averaged" in text and "step-size study" in text
    paths = floquet_stage.plot_floquet(result, tmp_path)
    assert {p.name for p in paths} == {"floquet_multipliers.png", "floquet_eigenvectors.png"}
    assert all(p.stat().st_size > 10_000 for p in paths)


# --- the cycle-averaged linear model ------------------------------------------------------


@pytest.fixture(scope="module")
def model() -> L.LinearModel:
    return L.cycle_averaged_model()


def _ix(names: list[str]) -> list[int]:
    return [L.STATE_NAMES.index(s) for s in names]


def test_model_interface(model: L.LinearModel) -> None:
    assert model.state_names == list(L.STATE_NAMES)
    assert model.action_names == list(L.ACTION_NAMES["default"])
    assert model.A.shape == (12, 12) and model.B.shape == (12, 7)
    assert np.all(np.isfinite(model.A)) and np.all(np.isfinite(model.B))
    assert len(model.eigenvalues()) == 12
    # the orbit is periodic: its mean derivative is ~0 next to the matrix entries (the
    # plain mean of the samples' derivatives: on the uniform grid, where they are equally
    # spaced; the env's reversal grid's samples are not)
    uniform = L.cycle_averaged_model({"model": {"integration": {"grid": "uniform"}}})
    assert max(abs(x) for x in uniform.info["mean_derivative"]) < 1e-3
    json.dumps(model.to_dict(), allow_nan=False)


def test_action_names_match_the_env() -> None:
    from hawkmoth_gym._core import BatchEnv
    from hawkmoth_gym.config import build_config

    for aset, names in L.ACTION_NAMES.items():
        core = BatchEnv([build_config(None, action_set=aset, gust="none")], [0], 1, False)
        assert tuple(core.action_names()) == names


def test_action_mapping_matches_the_env() -> None:
    # one env control step with an action = the simulator blended to the kinematics of
    # action_to_kinematics over the env's blend window: bit for bit
    from hawkmoth_gym._core import BatchEnv, Simulator
    from hawkmoth_gym.config import build_config

    text = build_config(None, gust="none")
    cfg = json.loads(text)
    hover = L.env_hover(cfg)
    a = np.array([0.3, -0.5, 0.7, -0.2, 0.4, -0.6, 0.1])
    core = BatchEnv([text], [0], 1, False)
    core.reset([0])
    steps, _, _ = core.timing()
    core.step(a[None, :])
    sim = Simulator(hover["config"])
    sim.state = hover["initial_state"]
    f, right, left = L.action_to_kinematics(
        a, "default", cfg["action_ranges"], hover["frequency_hz"]
    )
    sim.blend_kinematics(
        f, right=right, left=left, duration_s=cfg["blend_fraction"] * steps * sim.dt
    )
    sim.step(steps)
    np.testing.assert_array_equal(sim.state, core.pose(0)["state"])


def test_hover_state_is_the_env_reset_state(model: L.LinearModel) -> None:
    from hawkmoth_gym._core import BatchEnv
    from hawkmoth_gym.config import build_config

    core = BatchEnv([build_config(None, gust="none")], [0], 1, False)
    core.reset([0])
    np.testing.assert_allclose(core.pose(0)["state"], model.hover_state, atol=1e-14)


def test_kinematic_rows(model: L.LinearModel) -> None:
    A, un = model.A, model.units
    T = un["time_s"]
    pos = un["velocity_mps"] * T / un["length_m"]  # d(X/R)/d(wingbeat) per (u/U)
    rate = un["angular_velocity_radps"] * T  # d(angle)/d(wingbeat) per (p/(U/c̄))
    i = L.STATE_NAMES.index
    for x, v in (("X", "u"), ("Y", "v"), ("Z", "w")):
        assert A[i(x), i(v)] == pytest.approx(pos, rel=0.01)
    for a, w in (("roll", "p"), ("pitch", "q"), ("yaw", "r")):
        assert A[i(a), i(w)] == pytest.approx(rate, rel=0.01)
    # angles and positions depend only on the velocities (and weakly on the attitude)
    kin = _ix(["roll", "pitch", "yaw", "X", "Y", "Z"])
    np.testing.assert_allclose(A[np.ix_(kin, kin)], 0.0, atol=1e-3)
    # nothing depends on position or heading
    np.testing.assert_allclose(A[:, _ix(["X", "Y", "Z"])], 0.0, atol=1e-9)
    np.testing.assert_allclose(A[:9, _ix(["yaw"])], 0.0, atol=1e-9)
    # gravity: du/dpitch = −g T/U, dv/droll = +g T/U at a level attitude
    g = 9.80665 * T / un["velocity_mps"]
    assert A[i("u"), i("pitch")] == pytest.approx(-g, rel=0.02)
    assert A[i("v"), i("roll")] == pytest.approx(g, rel=0.02)
    # actions act on the body velocities only
    np.testing.assert_allclose(model.B[6:], 0.0, atol=1e-12)


def test_longitudinal_lateral_decoupling(model: L.LinearModel) -> None:
    A, B = model.A, model.B
    scale = np.max(np.abs(A))
    assert np.max(np.abs(A[np.ix_(_ix(LON), _ix(LAT))])) < 1e-6 * scale
    assert np.max(np.abs(A[np.ix_(_ix(LAT), _ix(LON))])) < 1e-6 * scale
    # mirror actions: right and left act alike on the longitudinal states and oppositely
    # on the lateral ones; the frequency is symmetric
    names = model.action_names
    for what in ("stroke_amplitude", "stroke_mean", "feathering_mean"):
        r, l_ = names.index(f"right_{what}"), names.index(f"left_{what}")
        np.testing.assert_allclose(B[_ix(LON), r], B[_ix(LON), l_], atol=1e-6)
        np.testing.assert_allclose(B[_ix(LAT), r], -B[_ix(LAT), l_], atol=1e-6)
    np.testing.assert_allclose(B[_ix(LAT), names.index("frequency")], 0.0, atol=1e-9)
    # more flapping (frequency, amplitude) lifts: w (down) decreases
    assert B[L.STATE_NAMES.index("w"), names.index("frequency")] < 0.0


def test_zoh_matches_a_fine_integration(model: L.LinearModel) -> None:
    dt = 0.5
    Ad, Bd = model.discretize(dt)
    rng = np.random.default_rng(7)
    x0 = rng.normal(size=12) * 0.01
    a = rng.uniform(-1, 1, size=7)
    n = 2000
    h = dt / n
    x = x0.copy()

    def f(y: np.ndarray) -> np.ndarray:
        return model.A @ y + model.B @ a

    for _ in range(n):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(Ad @ x0 + Bd @ a, x, rtol=1e-10, atol=1e-13)


def test_controllable_with_the_default_actions(model: L.LinearModel) -> None:
    c = model.controllability()
    assert c["rank"] == 12 and c["controllable"]
    d = model.controllability(0.5)
    assert d["rank"] == 12 and d["controllable"]


def test_analysis_orbit_gives_nearly_the_same_model(model: L.LinearModel) -> None:
    fine = L.cycle_averaged_model({"model": {"integration": {"steps_per_wingbeat": 160}}})
    assert np.max(np.abs(fine.A - model.A)) < 0.02 * np.max(np.abs(model.A))
    assert np.max(np.abs(fine.B - model.B)) < 0.02 * np.max(np.abs(model.B))


def test_symmetric_action_set(model: L.LinearModel) -> None:
    sym = L.cycle_averaged_model(action_set="symmetric")
    assert sym.action_names == list(L.ACTION_NAMES["symmetric"])
    np.testing.assert_allclose(sym.A, model.A)
    # a symmetric action = the right and left ones together
    names = model.action_names
    for what in ("stroke_amplitude", "stroke_mean", "feathering_mean"):
        both = model.B[:, names.index(f"right_{what}")] + model.B[:, names.index(f"left_{what}")]
        np.testing.assert_allclose(sym.B[:, sym.action_names.index(what)], both, atol=1e-6)


def test_cycle_averaged_side_by_side(result: dict) -> None:
    cyc = result["cycle_averaged"]
    assert cyc["controllable"]
    rows = cyc["side_by_side"]
    assert sum(1 for r in rows if "floquet_exponent_per_wingbeat" in r) == 8
    assert sum(1 for r in rows if "averaged_eigenvalue_per_wingbeat" in r) == 8
    # the longitudinal oscillatory divergence is in both
    lon = [r for r in rows if r["symmetry_class"] == "longitudinal"]
    fe, ae = lon[0]["floquet_exponent_per_wingbeat"], lon[0]["averaged_eigenvalue_per_wingbeat"]
    assert fe["re"] > 0 and ae["re"] > 0
    assert ae["re"] == pytest.approx(fe["re"], rel=0.1)
    assert abs(ae["im"]) == pytest.approx(abs(fe["im"]), rel=0.1)


def test_across_speed_follows_the_multipliers_and_records_a_failed_trim(tmp_path) -> None:
    """The report's across-speed family: V = 0 is the hover analysis's multipliers, a speed
    whose trim does not converge (8 m/s: docs/analyses.md §8) is recorded, not raised, and
    the root-locus figure is drawn from what converged."""
    out = F.across_speed((0.0, 1.0, 8.0))
    hover, fwd, fast = out["points"]
    assert (
        hover["result"]["multipliers"]
        == F.run_floquet(progress=False, with_modes=False)["multipliers"]
    )
    assert fwd["result"] is not None and fast["result"] is None
    assert "trim at 8 m/s" in fast["error"] and "did not converge" in fast["error"]
    tracks = out["root_locus"]["tracks"]
    assert all([q["speed_mps"] for q in t] == [0.0, 1.0] for t in tracks)
    paths = F.plot_root_locus(out, tmp_path, "locus.png")
    assert paths == [tmp_path / "locus.png"] and paths[0].stat().st_size > 5000
    md = floquet_stage.markdown_section(
        {**F.run_floquet(progress=False, with_modes=False), "across_speed": out}, [], tmp_path
    )
    text = "\n".join(md)
    assert "Across forward speed" in text and f"no trim at {sig(8.0)} m/s" in text
