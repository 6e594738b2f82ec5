"""The single-DOF passive-damping experiment (hawkmoth_gym.analyses.damping, MODEL.md §7).

Runs at 40 RK4 steps per wingbeat (the analysis default is 160; the half-lives agree to
< 1 %) over 25 wingbeats, enough for the slowest DOF (v, t_half ≈ 18 wingbeats) to halve.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hawkmoth_gym import contract
from hawkmoth_gym._core import Simulator
from hawkmoth_gym.analyses import damping as D
from hawkmoth_gym.stages import damping as damping_stage

STEPS = 40
WINDOW = 25
CONTRACT_T_HALF_KEYS = contract.DAMPING_T_HALF


@pytest.fixture(scope="module")
def config() -> str:
    return D.damping_config(STEPS)


@pytest.fixture(scope="module")
def result() -> dict:
    """The study's procedure as it was: the set as given, runs from rest, the first
    crossing of half the initial envelope."""
    return D.run_damping(
        steps_per_wingbeat=STEPS,
        wingbeats=WINDOW,
        progress=False,
        keep_traces=True,
        reference="free",
        t_half_method="first-crossing",
    )


@pytest.fixture(scope="module")
def trimmed() -> dict:
    """The default: the trimmed reference and the fitted half-life."""
    return D.run_damping(
        steps_per_wingbeat=STEPS, wingbeats=WINDOW, progress=False, keep_traces=True
    )


def test_config_is_the_sinusoidal_set_with_gravity(config: str) -> None:
    assert 'kind = "sinusoidal"' in config
    assert "gravity = true" in config
    sim = Simulator(config)
    assert sim.steps_per_wingbeat == STEPS
    # t = 0: φ = φ_amp sin 0 = 0, θ = 0, α = α0 + α_amp tanh(C sin(−π/2))/tanh(C) = 45°
    phi, theta, alpha = sim.diagnostics()["right_angles_rad"]
    assert phi == pytest.approx(0.0, abs=1e-12)
    assert theta == 0.0
    assert math.degrees(alpha) == pytest.approx(45.0, abs=1e-9)
    with pytest.raises(ValueError, match="even"):
        D.damping_config(41)


def test_every_dof_is_passively_damped(result: dict) -> None:
    """The study found every single DOF passively damped; so does our model: every run's
    envelope halves within the window, and the response ends well below its start."""
    runs = result["runs"]
    assert len(runs) == 36
    assert result["not_halved"] == []
    for run in runs:
        assert run["t_half"] is not None and 0.0 < run["t_half"] < WINDOW, run
        assert run["final_envelope"] < 0.5 * run["envelope_initial"], run
    for key, value in result["t_half"].items():
        assert value is not None and 0.0 < value < WINDOW, key


def test_summary_is_the_mean_over_runs_and_w_splits_by_direction(result: dict) -> None:
    runs = result["runs"]
    for dof in ("u", "v", "p", "q", "r"):
        mine = [r["t_half"] for r in runs if r["dof"] == dof]
        assert len(mine) == 6
        assert result["t_half"][dof] == pytest.approx(np.mean(mine))
    w_runs = [r for r in runs if r["dof"] == "w"]
    # w > 0 is along +z_sp, downward in NED: descending; w < 0 ascending
    assert {r["vertical"] for r in w_runs if r["initial"] < 0} == {"ascending"}
    assert {r["vertical"] for r in w_runs if r["initial"] > 0} == {"descending"}
    for direction in ("ascending", "descending"):
        mine = [r["t_half"] for r in w_runs if r["vertical"] == direction]
        assert len(mine) == 3
        assert result["t_half"][f"w_{direction}"] == pytest.approx(np.mean(mine))


def test_negative_w_moves_the_body_up(config: str) -> None:
    """Pins the ascending sign: a negative w start raises the body (Z decreases, NED)."""
    _, states, axis = D.simulate("w", -0.2, config, 1)
    assert axis[2] > 0.0  # z_sp points down at the hover attitude
    assert states[STEPS // 4, 2] < 0.0
    _, states, _ = D.simulate("w", +0.2, config, 1)
    assert states[STEPS // 4, 2] > 0.0


@pytest.mark.parametrize("dof", D.DOFS)
def test_constrained_dofs_stay_fixed(dof: str, config: str) -> None:
    """Only the free DOF moves: the other five stroke-plane velocities stay zero — exactly
    for the held translations or rotations, to rounding across the free axis."""
    initial = D.initial_velocities(dof)[2]
    _, states, axis = D.simulate(dof, initial, config, 3)
    a = np.asarray(axis)
    if dof in D.TRANSLATIONS:
        held_rates, free = states[:, 10:13], states[:, 7:10]
        # no rotation at all: angular velocity and attitude exactly as at the start
        assert np.all(held_rates == 0.0)
        assert np.all(states[:, 3:7] == states[0, 3:7])
    else:
        held_rates, free = states[:, 7:10], states[:, 10:13]
        # no translation at all: velocity and position exactly as at the start
        assert np.all(held_rates == 0.0)
        assert np.all(states[:, 0:3] == states[0, 0:3])
    along = free @ a
    across = free - np.outer(along, a)
    assert np.max(np.abs(across)) <= 1e-14 * np.max(np.abs(along))
    # body components the free axis does not touch are exactly zero
    for k in np.flatnonzero(a == 0.0):
        assert np.all(free[:, k] == 0.0)
    # and the free DOF does move
    assert np.ptp(along) > 0.1 * abs(along[0])


def test_unperturbed_responses(result: dict, config: str) -> None:
    """By mirror symmetry the lateral DOFs stay at rest without a start velocity, so only
    u, w, q need the unperturbed response subtracted; theirs moves (gravity, mean forces)."""
    units = Simulator(config).units()
    for dof in ("v", "p", "r"):
        _, states, axis = D.simulate(dof, 0.0, config, 3)
        assert np.max(np.abs(D.dof_response(dof, states, axis, units))) < 1e-12
    base = result["traces"]["baselines"]
    assert set(base) == set(D.BASELINE_SUBTRACTED)
    for dof in D.BASELINE_SUBTRACTED:
        assert np.ptp(base[dof]) > 1e-3, dof
    # the subtracted response starts exactly at the initial velocity
    for run, x in zip(result["runs"], result["traces"]["runs"], strict=True):
        assert x[0] == pytest.approx(run["initial"], abs=1e-12)


def test_json_has_the_contract_keys(result: dict) -> None:
    doc = json.loads(D.to_json(result))
    assert doc["units"] == "wingbeats"
    assert set(doc["t_half"]) == CONTRACT_T_HALF_KEYS
    assert "traces" not in doc
    assert len(doc["runs"]) == 36
    for run in doc["runs"]:
        assert {"dof", "initial", "t_half", "main_frequency_over_f"} <= set(run)
        assert run["dof"] in D.DOFS
        assert isinstance(run["t_half"], float)
        f = run["main_frequency_over_f"]
        assert isinstance(f, float) and D.MIN_CYCLES / WINDOW <= f < STEPS / 2
    initials = {d: sorted(r["initial"] for r in doc["runs"] if r["dof"] == d) for d in D.DOFS}
    assert initials["u"] == [-0.3, -0.2, -0.1, 0.1, 0.2, 0.3]
    assert initials["q"] == [-0.15, -0.1, -0.05, 0.05, 0.1, 0.15]
    assert doc["steps_per_wingbeat"] == STEPS and doc["window_wingbeats"] == WINDOW
    assert doc["kinematics"]["kind"] == "sinusoidal"
    assert doc["gravity"] is True


def test_table_and_plots(result: dict, tmp_path) -> None:
    table = damping_stage.format_table(result)
    for label in ("w ascending", "w descending", "u (x_sp)", "r (z_sp)", "U/c̄"):
        assert label in table
    paths = damping_stage.plot_damping(result, tmp_path / "figs")
    assert sorted(p.name for p in paths) == sorted(f"damping_{d}.png" for d in D.DOFS)
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bare = {k: v for k, v in result.items() if k != "traces"}
    with pytest.raises(ValueError, match="keep_traces"):
        damping_stage.plot_damping(bare, tmp_path)


def test_subset_and_a_window_too_short() -> None:
    """One DOF at a time; a run that does not halve in its window reports None (and the
    JSON stays valid)."""
    for method in D.T_HALF_METHODS:
        short = D.run_damping(
            steps_per_wingbeat=STEPS, wingbeats=3, progress=False, dofs=["v"],
            t_half_method=method,
        )  # fmt: skip
        assert set(short["t_half"]) == {"v"}
        # the fit's half-life (≈ 16 wingbeats) lies beyond the run: not halved either
        assert short["t_half"]["v"] is None, method
        assert len(short["not_halved"]) == 6
        json.loads(D.to_json(short))
    with pytest.raises(ValueError, match="reference"):
        D.run_damping(dofs=["v"], progress=False, reference="held")
    with pytest.raises(ValueError, match="unknown DOF"):
        D.run_damping(dofs=["x"], progress=False)


def test_the_stage_prints_and_writes_json() -> None:
    config = damping_stage.Config(
        steps_per_wingbeat=STEPS, wingbeats=WINDOW, figures=False, progress=False
    )
    result = damping_stage.run(config)
    assert result.exit_code() == 0
    assert "mean t_half per DOF" in result.table()
    (name, text), *rest = result.documents().items()
    assert name == "damping" and not rest
    doc = json.loads(text)
    assert set(doc["t_half"]) == CONTRACT_T_HALF_KEYS


# --- the trimmed reference and the fitted half-life ----------------------------------------


def test_the_trim_zeroes_the_held_mean_fx_and_my(config: str) -> None:
    """The sinusoidal set's own hover trim: with its mean stroke and feathering angles the
    held body's wingbeat-mean Fx and My vanish (Newton to 1e-12); Fz is what is left
    against the weight (the trim does not balance it: two unknowns)."""
    trim = D.trim_sinusoidal(config)
    assert trim["converged"]
    loads = D.held_loads(trim["config"])
    assert abs(loads["force_W"][0]) < 1e-9
    assert abs(loads["moment_Wc"][1]) < 1e-9
    assert trim["Fz_W"] == pytest.approx(loads["force_W"][2] + 1.0, abs=1e-12)
    # the untrimmed set pushes forward and pitches up (the free reference's drift)
    raw = D.held_loads(config)
    assert raw["force_W"][0] > 0.1 and raw["moment_Wc"][1] > 0.1
    # the per-DOF trim of u zeroes the force along x_sp with the weight's component
    per = D.trim_sinusoidal(config, "u")
    assert abs(D.dof_load(per["config"], "u")) < 1e-9
    with pytest.raises(ValueError, match="translation"):
        D.trim_sinusoidal(config, "q")


def test_trimmed_references_do_not_drift(trimmed: dict) -> None:
    """Every DOF's reference is its periodic orbit: over the window its wingbeat mean moves
    by far less than the 1 % of the smallest perturbation the check allows."""
    ref = trimmed["reference"]
    assert ref["kind"] == "trimmed"
    assert ref["drifting"] == []
    for dof in D.DOFS:
        assert ref["drift_over_perturbation"][dof] < 1e-3 * D.DRIFT_LIMIT, dof
    # the lateral references stay at rest by mirror symmetry (the trim keeps it)
    for dof in ("v", "p", "r"):
        assert np.max(np.abs(trimmed["traces"]["baselines"][dof])) < 1e-12, dof
    # q's own trim holds the reference attitude on the orbit
    assert ref["per_dof_trim"]["q"]["converged"]
    # u and w settle off zero (the weight is not balanced): said, with the remedy
    assert {"u", "w"} <= set(ref["missing_balance"])
    assert "--per-dof-trim" in ref["missing_balance"]["u"]


def test_a_drifting_reference_is_flagged(monkeypatch: pytest.MonkeyPatch) -> None:
    """A reference that does not start on the periodic orbit (here u from rest, the free
    reference's start) drifts, and the check says so, naming the balance."""
    monkeypatch.setattr(
        D, "periodic_start", lambda dof, config: {"velocity": 0.0, "angle_rad": 0.0}
    )
    r = D.run_damping(
        steps_per_wingbeat=STEPS, wingbeats=WINDOW, progress=False, dofs=["u"],
        with_free_reference=False,
    )  # fmt: skip
    assert r["reference"]["drifting"] == ["u"]
    assert r["reference"]["drift_over_perturbation"]["u"] > D.DRIFT_LIMIT
    assert "drifts" in r["reference"]["missing_balance"]["u"]


def test_reference_drift_of_a_planted_ramp() -> None:
    t = np.arange(10 * 40 + 1) / 40
    ramp = 0.002 * t + 0.01 * np.sin(2 * np.pi * t)
    d = D.reference_drift(t, ramp, 0.1)
    # the wingbeat means move by 0.002 per wingbeat over 9 wingbeats: 0.018 / 0.1
    assert d["drift_over_perturbation"] == pytest.approx(0.18, rel=1e-3)
    assert D.reference_drift(t, 0.01 * np.sin(2 * np.pi * t), 0.1)["drift"] == pytest.approx(
        0.0, abs=1e-12
    )


def test_the_fit_recovers_planted_decays() -> None:
    """An exponential with a wingbeat ripple, and a slow damped oscillation: the fit reads
    their half-lives (the ripple averages out of the wingbeat means) within 1e-6, and the
    interval holds the truth; noise widens the interval and still holds it."""
    from hawkmoth_gym.analyses import decay

    t = np.arange(30 * 40 + 1) / 40
    x = 0.2 * np.exp(-math.log(2) / 3.0 * t) * (1 + 0.3 * np.sin(2 * np.pi * t))
    tk, yk = decay.wingbeat_means(t, x)
    fit = decay.fit_decay(tk, yk)
    assert fit is not None and fit.kind == "exponential"
    assert fit.t_half == pytest.approx(3.0, rel=1e-3)
    osc = np.exp(-math.log(2) / 4.0 * t) * np.cos(2 * np.pi * 0.2 * t)
    fit = decay.fit_decay(*decay.wingbeat_means(t, osc))
    assert fit is not None and fit.kind == "damped_oscillation"
    assert fit.t_half == pytest.approx(4.0, rel=2e-2)
    assert fit.frequency == pytest.approx(0.2, rel=2e-2)
    rng = np.random.default_rng(0)
    noisy = 0.2 * np.exp(-math.log(2) / 3.0 * t) + rng.normal(0, 2e-3, t.size)
    fit = decay.fit_decay(*decay.wingbeat_means(t, noisy))
    assert fit is not None and fit.ci is not None
    assert fit.ci[0] < 3.0 < fit.ci[1]


def test_trimmed_json_has_ci_spread_and_the_free_reference(trimmed: dict) -> None:
    doc = json.loads(D.to_json(trimmed))
    assert contract.missing_keys("damping", doc) == []
    assert set(doc["t_half"]) == CONTRACT_T_HALF_KEYS
    assert doc["t_half_method"] == "fit"
    assert set(doc["reference"]["trim"]) == {"stroke_mean_deg", "feathering_mean_deg"}
    assert set(doc["t_half_free_reference"]) == CONTRACT_T_HALF_KEYS
    assert set(doc["t_half_by_method"]) == {"fit", "first-crossing"}
    for key in CONTRACT_T_HALF_KEYS:
        lo, hi = doc["t_half_spread"][key]
        dof = key[0]
        runs = [r for r in doc["runs"] if r["dof"] == dof]
        if key.startswith("w_"):
            runs = [r for r in runs if r["vertical"] == key[2:]]
        values = [r["t_half"] for r in runs]
        assert lo == min(values) and hi == max(values)
        ci = doc["t_half_ci"][key]
        assert ci[0] <= doc["t_half"][key] <= ci[1], key
        for r in runs:
            assert r["t_half"] == r["t_half_fit"]


def test_the_cli_takes_reference_and_method(tmp_path) -> None:
    from hawkmoth_gym import cli

    out = tmp_path / "d.json"
    code = cli.main(["damping", "--reference", "free", "--t-half-method", "first-crossing",
                     "--json", str(out)])  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["reference"]["kind"] == "free" and doc["t_half_method"] == "first-crossing"
    assert doc["t_half_free_reference"] is None
    with pytest.raises(SystemExit) as exc:  # argparse's choices
        cli.main(["damping", "--reference", "held"])
    assert exc.value.code == 2


def test_per_dof_trims_put_u_and_w_on_a_zero_mean_orbit() -> None:
    """Without it u and w settle on orbits off zero (said in ``missing_balance``); their
    own orbit trims bring the reference's mean to zero within the Newton tolerance."""
    r = D.run_damping(
        steps_per_wingbeat=STEPS, wingbeats=WINDOW, progress=False, dofs=["u", "w"],
        per_dof_trim=True, with_free_reference=False,
    )  # fmt: skip
    ref = r["reference"]
    assert ref["missing_balance"] == {} and ref["drifting"] == []
    for dof in ("u", "w"):
        assert ref["per_dof_trim"][dof]["converged"], dof
        assert ref["mean_over_perturbation"][dof] < 1e-6, dof
    with pytest.raises(ValueError, match="orbit trim"):
        D.trim_dof_orbit(D.damping_config(STEPS), "p")


def test_the_attitude_regression_recovers_a_planted_rate() -> None:
    """A rate whose means decay by a = 0.6 a step while a turn Θ, integrated from it, adds
    a gravity moment b sin Θ (the pendulum of the wings' mass): the regression reads
    a's half-life exactly, where a one-mode fit of the same means does not."""
    from hawkmoth_gym.analyses import decay

    a, b, n = 0.6, 0.08, 20
    y, turn = np.empty(n), np.empty(n)
    y[0], turn[0] = 0.15, 0.0
    for k in range(n - 1):
        turn[k + 1] = turn[k] + 2.0 * y[k]
        y[k + 1] = a * y[k] + b * math.sin(turn[k])
    tk = np.arange(n) + 0.5
    fit = decay.fit_rate_with_attitude(tk, y, np.sin(turn), np.cos(turn) - 1.0)
    truth = math.log(2) / -math.log(a)
    assert fit is not None and fit.kind == "rate_with_attitude"
    assert fit.t_half == pytest.approx(truth, rel=1e-9)
    assert fit.attitude_coefficients[0] == pytest.approx(b, rel=1e-9)
    one = decay.fit_decay(tk, y)
    assert one is not None and abs(one.t_half - truth) > 0.25 * truth
    # the curve drawn is the rate's own decay from the first mean
    assert fit.curve(tk[:1])[0] == pytest.approx(y[0])
    with pytest.raises(ValueError, match="one length"):
        decay.fit_rate_with_attitude(tk, y, np.sin(turn)[:-1], np.cos(turn))


def test_q_and_p_read_the_rate_with_gravity_separated() -> None:
    """Gravity acting on the turned body (the wings' mass offset) is what spread the
    one-mode fit of q over its runs: with gravity off there is no attitude mode and the
    regression's half-life is each run's one-mode fit; with gravity on the regression
    reads within 10 % of the gravity-free rate (aerodynamic and inertial damping), and
    the six runs agree within 5 % of their mean (one-mode fit: 2.9–7.1 wingbeats)."""
    from hawkmoth_gym.analyses import decay
    from hawkmoth_gym.model import ModelSpec

    def run(model: ModelSpec) -> dict:
        return D.run_damping(
            steps_per_wingbeat=STEPS, wingbeats=WINDOW, progress=False, dofs=["p", "q"],
            keep_traces=True, with_free_reference=False, model=model,
        )  # fmt: skip

    on = run(ModelSpec.of("default"))
    off = run(ModelSpec.of("default").with_overrides([("physics.gravity", False)]))
    t = off["traces"]["t"]
    for r, x in zip(off["runs"], off["traces"]["runs"], strict=True):
        one = decay.fit_decay(*decay.wingbeat_means(t, x))
        assert one is not None and r["t_half"] == pytest.approx(one.t_half, rel=0.05), r
    for dof in ("p", "q"):
        assert on["t_half"][dof] == pytest.approx(off["t_half"][dof], rel=0.10), dof
        lo, hi = on["t_half_spread"][dof]
        assert lo > 0.95 * on["t_half"][dof] and hi < 1.05 * on["t_half"][dof], dof
    assert {r["fit"]["kind"] for r in on["runs"]} == {"rate_with_attitude"}


def test_the_study_presets_q_runs_agree_within_a_quarter() -> None:
    """The study preset's six q half-lives (the analysis default, 160 steps a wingbeat)
    lie within ±25 % of their mean: the criterion the calibration's damping q rests on."""
    from hawkmoth_gym.model import ModelSpec

    r = D.run_damping(progress=False, dofs=["q"], wingbeats=WINDOW, with_free_reference=False,
                      model=ModelSpec.of("study"))  # fmt: skip
    mean = r["t_half"]["q"]
    lo, hi = r["t_half_spread"]["q"]
    assert 0.75 * mean <= lo and hi <= 1.25 * mean, (lo, mean, hi)
    assert r["reference"]["drifting"] == []
    # the study-like reading stays available beside it
    assert all(x["t_half_first_crossing"] is not None for x in r["runs"])
