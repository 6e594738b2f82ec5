"""The study's conventions as options: defaults unchanged, each option's
physics, ``hawkmoth sensitivity`` and ``hawkmoth calibrate`` (which must never read an
analysis output), the ``study`` preset."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym import _core, cli, contract
from hawkmoth_gym.analyses import conventions
from hawkmoth_gym.model import ModelSpec

#: Every option set explicitly to its default.
DEFAULTS = (
    '[kinematics]\ndeviation_sign = "dorsal_positive"\n'
    '[aero]\nrotational_rate = "wing_spin"\n'
    '[body]\nhinge_placement = "long_axis"\n'
    '[wing]\nmass_distribution = "uniform_plate"\nmass_taper_exponent = 3.0\n'
)


def _trajectory(text: str) -> np.ndarray:
    sim = _core.Simulator(text)
    y = sim.state
    y[7], y[11] = 0.1, 3.0
    sim.state = y
    out = []
    for _ in range(6):
        sim.step(37)
        out.append(sim.state)
    return np.asarray(out)


def test_the_defaults_are_todays_model_bit_for_bit() -> None:
    a, b = _trajectory(""), _trajectory(DEFAULTS)
    assert a.tobytes() == b.tobytes()
    # and an option that is not the default changes the trajectory
    c = _trajectory('[kinematics]\ndeviation_sign = "ventral_positive"\n')
    assert np.abs(c - a).max() > 1e-6


def test_bad_option_words_name_their_field() -> None:
    with pytest.raises(_core.ConfigError) as err:
        _core.Simulator('[aero]\nrotational_rate = "alpha_dot"\n')
    assert err.value.field == "aero.rotational_rate"


def _balance(values: dict) -> dict:
    return conventions.balance_at_rest(conventions.model_text(ModelSpec(), values))


def test_options_move_the_balance_as_their_physics_says() -> None:
    base = _balance({})
    # MODEL.md: lift near the weight at the untrimmed measured kinematics
    assert 0.9 < base["lift_to_weight"] < 1.0
    assert base["Fz_W"] == pytest.approx(1.0 - base["lift_to_weight"], abs=1e-12)
    # negating the deviation reverses the aerodynamic pitching moment
    ventral = _balance({"kinematics.deviation_sign": "ventral_positive"})
    assert base["My_Wc"] > 0.1 and ventral["My_Wc"] < -0.03
    # the hinge does not change the forces on a body at rest, only their moment: a hinge
    # Δx further aft under a lift L adds −L Δx / c̄ (the wing's loads move with it)
    pivot = _balance({"body.hinge_placement": "dorsal_pivot"})
    for k in ("Fx_W", "Fz_W"):
        assert pivot[k] == pytest.approx(base[k], abs=1e-12)
    m = _core.Simulator(conventions.model_text(ModelSpec(), {})).units()
    dx = 4.34e-3  # tests the morphology: dorsal pivot 4.34 mm aft of the long-axis hinge
    expected = -base["lift_to_weight"] * dx / m["mean_chord_m"]
    assert pivot["My_Wc"] - base["My_Wc"] == pytest.approx(expected, rel=0.2)
    # the wing's mass distribution averages out at rest (periodic momentum)
    tapered = _balance({"wing.mass_taper_exponent": 1.0})
    for k in ("Fx_W", "Fz_W", "My_Wc"):
        assert tapered[k] == pytest.approx(base[k], abs=1e-12)


def test_sensitivity_command_writes_the_contract(tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    names = "kinematics.deviation_sign,body.stroke_plane_angle_deg"
    code = cli.main(
        ["sensitivity", "--parameters", names, "--no-progress", "--json", str(out),
         "--plot", str(tmp_path)]
    )  # fmt: skip
    assert code == 0
    data = json.loads(out.read_text())
    assert contract.missing_keys("sensitivity", data) == []
    assert [p["name"] for p in data["parameters"]] == names.split(",")
    beta = data["parameters"][1]
    # β is the strongest lever on Fx: ≈ +0.017 W per degree
    assert 0.012 < beta["dFx_W"] / (beta["high"] - beta["low"]) < 0.022
    assert (tmp_path / "sensitivity_tornado.png").stat().st_size > 10_000
    assert data["model"] == {"preset": "default", "overrides": {}}


def test_sensitivity_rejects_unknown_parameters() -> None:
    assert cli.main(["sensitivity", "--parameters", "wing.colour", "--no-progress"]) == 2


@pytest.fixture
def analyses_forbidden(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Every analysis output the calibration must not read raises when computed."""
    import hawkmoth_gym.analyses.damping as damping
    import hawkmoth_gym.analyses.floquet as floquet
    import hawkmoth_gym.analyses.linear as linear
    import hawkmoth_gym.analyses.modes as modes

    touched: list[str] = []

    def forbid(owner, name):
        def boom(*args, **kwargs):
            touched.append(name)
            raise AssertionError(f"calibrate computed {name}")

        monkeypatch.setattr(owner, name, boom)

    for module in (damping, modes, floquet, linear):
        for name in dir(module):
            if name.startswith(("run_", "cycle_averaged", "monodromy", "floquet")):
                if callable(getattr(module, name)):
                    forbid(module, name)
    for name in ("monodromy", "orbit_jacobians"):
        forbid(_core, name)
    return touched


def test_calibrate_never_reads_analysis_outputs(analyses_forbidden: list[str]) -> None:
    base = ModelSpec.of(
        "default",
        {
            "kinematics.deviation_sign": "ventral_positive",
            "aero.rotational_rate": "effective_angle",
        },
    )
    r = conventions.calibrate(
        base, ("wing.mass_taper_exponent",), max_evaluations=6, progress=False, verify=False
    )
    assert analyses_forbidden == []
    assert contract.missing_keys("calibrate", r) == []
    k = r["calibrated"]["wing.mass_taper_exponent"]
    assert 0.0 <= k <= 2.0
    assert r["cost"] <= r["initial_cost"]
    # the fit only ever evaluated the study's statements: trims at its frequency
    assert r["targets"] == {"frequency_hz": 29.46, "phi_a0": 0.05964, "alpha_a0": 3.8918,
                            "pitch_deg": 0.0}  # fmt: skip


def test_the_forbidden_analyses_really_raise(analyses_forbidden: list[str]) -> None:
    """The guard of the test above is live: computing a Floquet analysis trips it."""
    from hawkmoth_gym.analyses import floquet

    with pytest.raises(AssertionError):
        floquet.run_floquet(progress=False)
    assert analyses_forbidden


def test_the_study_preset_hovers_with_the_studys_two_variables() -> None:
    """The study's stated hover holds in the `study` preset: the measured kinematics at
    29.46 Hz, trimmed with a0 of φ and α only (body at the reference attitude), give a
    periodic orbit, with both a0 moved the study's way from the measured set."""
    from hawkmoth_gym.analyses.trim import model_toml

    text = model_toml("measured", 160, ModelSpec("study"))
    r = _core.trim(text, variables=["phi_a0", "alpha_a0"])
    assert r["converged"] and r["residual"] < 1e-10
    assert r["frequency_hz"] == 29.46
    assert r["meets_one_percent_rule"]
    phi, alpha = r["values"]["phi_a0"], r["values"]["alpha_a0"]
    # the study: φ 0.2830 → 0.05964 (down), α 3.4789 → 3.8918 (up); the calibration
    # meets both within its factor of 1.15
    f = conventions.TARGET_FACTOR
    assert phi < 0.2830 - 0.2 and 1 / f <= phi / 0.05964 <= f
    assert alpha > 3.4789 + 0.15 and 1 / f <= alpha / 3.8918 <= f
    # the default model cannot
    d = _core.trim(model_toml("measured", 160), variables=["phi_a0", "alpha_a0"])
    assert not d["converged"] and d["residual"] > 1e-3


def test_gym_make_takes_the_study_preset() -> None:
    import gymnasium as gym

    from hawkmoth_gym.model import preset_document

    doc = preset_document("study")
    env = gym.make("HawkmothHover-v0", model_preset="study", gust="none")
    try:
        model = env.unwrapped.config["model"]
        assert model["kinematics"]["deviation_sign"] == "ventral_positive"
        assert model["aero"]["rotational_rate"] == "effective_angle"
        assert model["wing"]["mass_taper_exponent"] == doc["wing"]["mass_taper_exponent"]
        obs, _ = env.reset(seed=0)
        assert np.all(np.isfinite(obs))
    finally:
        env.close()
    # keywords apply on top of the preset
    env = gym.make("HawkmothHover-v0", model_preset="study", model__wing__mass_mg=50.0)
    try:
        model = env.unwrapped.config["model"]
        assert model["wing"]["mass_mg"] == 50.0
        assert model["kinematics"]["deviation_sign"] == "ventral_positive"
    finally:
        env.close()
    with pytest.raises(_core.ConfigError):
        gym.make("HawkmothHover-v0", model_preset="no_such_preset")


# --- the calibration on the study's stated results ------------------------------------------


def _values(**over: float) -> dict:
    """A target evaluation with every value at the study's, then ``over``."""
    damping = {n.split(".", 1)[1]: t for n, t, _, _ in conventions.STUDY_TARGETS
               if n.startswith("damping.")}  # fmt: skip
    orbit = {n.split(".", 1)[1]: t for n, t, _, _ in conventions.STUDY_TARGETS
             if n.startswith("orbit.")}  # fmt: skip
    trim = {"phi_a0": 0.05964, "alpha_a0": 3.8918, "residual": 0.0, "converged": True,
            "pitch_rad": 0.0}  # fmt: skip
    out = {"damping": {"fit": damping, "first-crossing": dict(damping)}, "orbit": orbit,
           "trim": trim}  # fmt: skip
    for key, v in over.items():
        group, name = key.split("__")
        if group == "damping":
            out["damping"]["fit"][name] = v
        else:
            out[group][name] = v
    return out


def test_target_residuals_are_weighted_log_ratios() -> None:
    r, rows = conventions.target_residuals(_values())
    assert np.allclose(r, 0.0)
    assert all(row["met"] for row in rows)
    r, rows = conventions.target_residuals(
        _values(damping__q=2.39 * 2.0, orbit__xz_excursion=0.02, trim__phi_a0=-0.05964)
    )
    by = {row["name"]: row for row in rows}
    assert by["damping.q"]["residual"] == pytest.approx(np.log(2.0))
    assert not by["damping.q"]["met"] and by["damping.q"]["ratio"] == pytest.approx(2.0)
    # an upper bound: below it costs nothing
    assert by["orbit.xz_excursion"]["residual"] == 0.0 and by["orbit.xz_excursion"]["met"]
    # a value that may change sign: (value − target)/|target|
    assert by["trim.phi_a0"]["residual"] == pytest.approx(-2.0)
    # the first-crossing reading is the other method's column
    r2, _ = conventions.target_residuals(_values(damping__q=5.0), "first-crossing")
    assert np.allclose(r2, 0.0)
    # a hover off the reference attitude costs by Θ₀, a trim that fails by its residual
    v = _values()
    v["trim"].update(pitch_rad=2e-4)
    r, rows = conventions.target_residuals(v)
    assert r[-2] == pytest.approx(2.0) and not rows[-2]["met"] and r[-1] == 0.0
    v["trim"].update(residual=1e-6, converged=False)
    r, rows = conventions.target_residuals(v)
    assert r[-1] == pytest.approx(1.0) and not rows[-1]["met"]


def test_identifiability_finds_the_free_combination() -> None:
    """Two parameters the targets see only through their sum: one pinned combination
    (±(1, 1)/√2), one free ((1, −1)/√2), a zero singular value."""
    jac = np.array([[1.0, 1.0], [2.0, 2.0], [0.5, 0.5]])
    out = conventions.identifiability(jac, ["a", "b"], np.zeros(3), np.array([1.0, 1.0]))
    assert out["singular_values"][1] == pytest.approx(0.0, abs=1e-12)
    (pinned,), (free,) = out["pinned_by_name"], out["free_by_name"]
    assert abs(pinned["a"]) == pytest.approx(abs(pinned["b"])) == pytest.approx(2**-0.5)
    assert free["a"] == pytest.approx(-free["b"])
    assert out["parameter_order"] == ["a", "b"]
    assert out["free"][0] == pytest.approx([free["a"], free["b"]])


def test_target_reach_is_the_linear_program_of_the_bounds_and_the_hover() -> None:
    """A target 2 (log-ratio) too large, seen as a + b; the hover sees a − b, so holding it
    moves a and b together. With 0.5 range of room each the target falls by at most 1
    (a = b = −0.5) against the 2 − ln 1.15 it needs: unreachable; with Θ₀ free a moves
    alone and nothing more is gained (b = +0.5 would raise it). The shortest move that
    meets it, bounds ignored, is along (−1, −1)."""
    row, hover = np.array([1.0, 1.0]), np.array([1.0, -1.0])
    room_lo, room_hi = np.array([-0.5, -0.5]), np.array([0.5, 0.5])
    span = np.array([2.0, 10.0])
    out = conventions.target_reach(row, hover, room_lo, room_hi, 2.0, "log", ["a", "b"], span)
    need = 2.0 - math.log(conventions.TARGET_FACTOR)
    assert out["needed"] == pytest.approx(need)
    assert out["reach"] == pytest.approx(1.0)
    assert out["reach_without_hover"] == pytest.approx(1.0)
    assert out["best_move"] == pytest.approx({"a": -1.0, "b": -5.0})
    assert out["ranges_to_meet"] == pytest.approx(need / math.sqrt(2.0))
    assert out["meet_move"]["a"] == pytest.approx(-need / 2 * 2.0)
    assert out["meet_move"]["b"] == pytest.approx(-need / 2 * 10.0)
    # a signed target (a0 of φ): 0.125 of its value is 0.87/1.15 short of the band
    low = conventions.target_reach(row, hover, room_lo, room_hi, 0.125 - 1.0, "signed",
                                   ["a", "b"], span)  # fmt: skip
    assert low["needed"] == pytest.approx(1.0 / conventions.TARGET_FACTOR - 0.125)
    assert low["reach"] == pytest.approx(1.0)


def test_calibrate_on_the_studys_targets_writes_its_contract(tmp_path: Path) -> None:
    """A tiny budget (two parameters, one combination, one start, two evaluations): the
    document has the targets with their weights and the identifiability analysis."""
    r = conventions.calibrate_study(
        ModelSpec("study_trim_only"),
        ("body.body_angle_deg", "aero.translational_cp_x_hat"),
        max_evaluations=2,
        starts=1,
        fit_best=1,
        progress=False,
        discrete=(("kinematics.deviation_sign", ("ventral_positive",)),),
        methods=("fit",),
    )
    assert contract.missing_keys("calibrate", r) == []
    names = [row["name"] for row in r["targets"]]
    assert names[:7] == [f"damping.{k}" for k in
                         ("u", "v", "w_ascending", "w_descending", "p", "q", "r")]  # fmt: skip
    for row in r["targets"]:
        assert {"name", "target", "value", "ratio", "weight"} <= set(row)
        assert r["weights"][row["name"]] == row["weight"]
    ident = r["identifiability"]
    assert len(ident["singular_values"]) == 2
    assert len(ident["pinned"]) + len(ident["free"]) == 2
    assert r["evaluation_cost_s"]["mean"] > 0.0
    for u in r["unmet"]:
        if u["ratio"] is not None:
            assert {"needed", "reach", "reach_without_hover", "meeting_it_moves"} <= set(
                u["reach"]
            ), u["name"]
    from hawkmoth_gym.stages import conventions as stage

    assert "not met" in stage.study_targets_table(r) or not r["unmet"]
    json.dumps(r, allow_nan=False)


def test_the_study_preset_records_its_calibration() -> None:
    """The `study` preset's header holds the command that wrote it and a row per target
    with the model's value; evaluating the preset gives those values again."""
    from hawkmoth_gym.model import presets

    text = presets()["study"].read_text()
    assert "hawkmoth calibrate --targets study" in text
    rows = {}
    for line in text.splitlines():
        if line.startswith("#   "):
            name, rest = line[4:].split(": ", 1)
            rows[name] = [x.strip() for x in rest.split(",")]
    assert {n for n, _, _, _ in conventions.STUDY_TARGETS} <= set(rows)
    method = "fit" if "read by fit" in text else "first-crossing"
    values = conventions.target_values(ModelSpec("study"))
    _, now = conventions.target_residuals(values, method)
    for row in now:
        if row["name"] in rows:
            # the header keeps 6 significant figures
            assert row["value"] == pytest.approx(float(rows[row["name"]][1]), rel=1e-5, abs=1e-12)


def test_calibrate_rejects_bad_study_arguments() -> None:
    for bad in (["--starts", "0"], ["--fit-best", "0"], ["--max-evaluations", "0"]):
        assert cli.main(["calibrate", "--targets", "study", "--no-progress", *bad]) == 2, bad
    with pytest.raises(SystemExit) as exc:  # argparse's choices
        cli.main(["calibrate", "--targets", "everything"])
    assert exc.value.code == 2
