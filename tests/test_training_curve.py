"""The learning curve and the competence criterion of ``hawkmoth train``: the criterion's
logic on given scores, its config checks, the evaluation set it is judged on, and short
smoke runs that write the curve files and stop (or not) at the first competent
evaluation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from hawkmoth_gym.training_common import competence, curve_point, time_to_competence
from hawkmoth_gym.training_config import DEFAULTS, TrainingConfigError, load_config

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "hawkmoth_gym" / "data" / "configs" / "smoke.toml"
FAST = REPO / "hawkmoth_gym" / "data" / "configs" / "fast.toml"

CRITERION = DEFAULTS["competence"]


def _scores(**kw) -> dict:
    """Scores of a competent evaluation under the default criterion, with ``kw`` changed."""
    s = {
        "survival_rate_moderate": 1.0,
        "survival_rate_severe": 1.0,
        "mean_rms_position_R_moderate": 0.08,
        "mean_rms_position_R_severe": 0.3,
        "disturbances": 6,
        "disturbances_survived": 6,
    }
    s.update(kw)
    return s


def test_the_default_criterion_is_severe_survival_moderate_rms_and_every_pulse() -> None:
    assert CRITERION["min_survival"] == {"severe": 1.0}
    assert CRITERION["max_rms_R"] == {"moderate": 0.1}
    assert CRITERION["disturbances"] and CRITERION["enabled"] and CRITERION["stop"]
    res = competence(_scores(), CRITERION)
    assert res["met"]
    assert [c["name"] for c in res["checks"]] == [
        "survival_severe",
        "rms_R_moderate",
        "disturbances_survived",
    ]
    # the bound itself passes (≥ survival, ≤ RMS)
    assert competence(_scores(mean_rms_position_R_moderate=0.1), CRITERION)["met"]


@pytest.mark.parametrize(
    "change",
    [
        {"survival_rate_severe": 0.95},  # one severe episode of 20 lost
        {"mean_rms_position_R_moderate": 0.1001},
        {"disturbances_survived": 5},
        {"disturbances": 0, "disturbances_survived": 0},  # no pulses flown: not shown
    ],
)
def test_each_condition_alone_fails_the_criterion(change: dict) -> None:
    res = competence(_scores(**change), CRITERION)
    assert not res["met"]
    assert sum(not c["ok"] for c in res["checks"]) == 1


def test_a_missing_score_or_a_disabled_criterion_is_never_met() -> None:
    scores = _scores()
    del scores["survival_rate_severe"]
    res = competence(scores, CRITERION)
    assert not res["met"] and res["checks"][0]["value"] is None
    assert not competence(_scores(), {**CRITERION, "enabled": False})["met"]
    empty = {**CRITERION, "min_survival": {}, "max_rms_R": {}, "disturbances": False}
    assert not competence(_scores(), empty)["met"]  # nothing asked: nothing shown


def test_time_to_competence_is_the_first_competent_point() -> None:
    def point(wall: float, steps: int, ok: bool) -> dict:
        p = curve_point(_scores(competent=ok), wall, wall / 2, steps)
        assert p["competent"] is ok
        return p

    curve = [point(10.0, 1000, False), point(20.0, 2000, True), point(30.0, 3000, True)]
    assert time_to_competence(curve) == {
        "time_to_competence_s": 20.0,
        "cpu_s_to_competence": 10.0,
        "env_steps_to_competence": 2000,
    }
    assert time_to_competence(curve[:1])["time_to_competence_s"] is None
    p = curve[1]
    assert p["survival"] == {"moderate": 1.0, "severe": 1.0}  # gust levels in order
    assert p["rms_R"] == {"moderate": 0.08, "severe": 0.3}
    assert p["disturbances_survived"] == 6


def test_the_criterion_is_checked_against_the_evaluation(tmp_path: Path) -> None:
    # smoke evaluates light gusts only: the default criterion names severe and moderate
    with pytest.raises(TrainingConfigError, match=r"competence\.min_survival\.severe"):
        load_config(SMOKE, competence={"min_survival": {"severe": 1.0}})
    with pytest.raises(TrainingConfigError, match=r"competence\.max_rms_R\.light.*\[0\.0, inf\]"):
        load_config(SMOKE, competence={"max_rms_R": {"light": -0.1}})
    with pytest.raises(TrainingConfigError, match=r"competence\.min_survival\.light.*\[0\.0"):
        load_config(SMOKE, competence={"min_survival": {"light": 1.5}})
    with pytest.raises(TrainingConfigError, match=r"competence\.max_rms_R\.light.*number"):
        load_config(SMOKE, competence={"max_rms_R": {"light": "small"}})
    with pytest.raises(TrainingConfigError, match=r"competence\.stop"):
        load_config(SMOKE, competence={"stop": 1})
    with pytest.raises(TrainingConfigError, match=r"competence\.disturbances.*pulses"):
        load_config(SMOKE, eval={"disturbances": False})
    with pytest.raises(TrainingConfigError, match=r"competence\.bogus"):
        load_config(SMOKE, competence={"bogus": 1})
    # disabled, a criterion on levels the evaluation does not fly is accepted
    cfg = load_config(SMOKE, competence={"enabled": False, "min_survival": {"severe": 1.0}})
    assert cfg["competence"]["min_survival"] == {"severe": 1.0}  # replaced, not merged
    # the shipped configs all load
    for path in sorted((REPO / "hawkmoth_gym" / "data" / "configs").glob("*.toml")):
        load_config(path)


def test_the_fast_recipe_is_judged_on_the_reports_86_scenarios() -> None:
    from hawkmoth_gym.evaluate import scenario_set
    from hawkmoth_gym.training_common import eval_scenarios

    cfg = load_config(FAST)
    assert cfg["competence"] == CRITERION
    assert eval_scenarios(cfg) == scenario_set(20, 0)  # hawkmoth evaluate's default set
    assert len(eval_scenarios(cfg)) == 86
    assert cfg["eval"]["max_wingbeats"] == 150.0


def _train(out: Path, **overrides) -> dict:
    pytest.importorskip("stable_baselines3", reason="training needs stable-baselines3")
    torch = pytest.importorskip("torch", reason="training needs torch")
    from hawkmoth_gym.training import main as train_main

    threads = torch.get_num_threads()
    try:
        assert train_main(SMOKE, out, command=["test"], **overrides) == 0
    finally:
        torch.set_num_threads(threads)
    return json.loads((out / "meta.json").read_text())


def test_a_run_writes_its_learning_curve_beside_the_model(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3", reason="training needs stable-baselines3")
    torch = pytest.importorskip("torch", reason="training needs torch")
    import argparse

    from hawkmoth_gym.training import add_arguments, run_from_args

    # through the command line, with --seed over the config's; an RMS bound of exactly
    # 0 is never met
    config = tmp_path / "never.toml"
    config.write_text(
        SMOKE.read_text().replace("max_rms_R = { light = 0.5 }", "max_rms_R = { light = 0.0 }")
    )
    out = tmp_path / "run"
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--config", str(config), "--out", str(out), "--seed", "3"])
    threads = torch.get_num_threads()
    try:
        assert run_from_args(args) == 0
    finally:
        torch.set_num_threads(threads)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seed"] == 3 and meta["competence"]["max_rms_R"] == {"light": 0.0}
    curve = json.loads((out / "learning_curve.json").read_text())
    log = json.loads((out / "training_log.json").read_text())
    # one point per evaluation (at 1024 and at the end, 2048), in order
    assert [p["env_steps"] for p in curve] == [e["step"] for e in log["evaluations"]]
    assert [p["env_steps"] for p in curve] == [1024, 2048]
    for p, e in zip(curve, log["evaluations"], strict=True):
        assert {"wall_s", "env_steps", "survival", "rms_R", "cpu_s", "competent"} <= set(p)
        assert p["survival"] == {"light": e["survival_rate_light"]}
        assert p["rms_R"] == {"light": e["mean_rms_position_R_light"]}
        assert p["disturbances"] == 6 and p["competent"] is False
    walls = [p["wall_s"] for p in curve]
    assert 0 < walls[0] < walls[1] <= meta["timing"]["wall_clock_s"]
    png = (out / "learning_curve.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert meta["time_to_competence_s"] is None and meta["env_steps_to_competence"] is None
    assert meta["stopped_at_competence"] is False
    assert meta["total_env_steps"] == 2048
    assert meta["files"]["learning_curve"] == "learning_curve.json"


def test_a_met_criterion_stops_the_run_and_records_the_time(tmp_path: Path) -> None:
    out = tmp_path / "run"
    # met by any policy that flies the evaluation at all
    always = {
        "stop": True,
        "min_survival": {"light": 0.0},
        "max_rms_R": {"light": math.inf},
        "disturbances": False,
    }
    meta = _train(out, competence=always)
    curve = json.loads((out / "learning_curve.json").read_text())
    assert len(curve) == 1 and curve[0]["competent"] is True
    # stopped in the rollout of the first evaluation, at 1024 steps of 2048
    assert meta["stopped_at_competence"] is True
    assert meta["total_env_steps"] == meta["env_steps_to_competence"] == 1024
    assert meta["time_to_competence_s"] == curve[0]["wall_s"] > 0
    assert meta["best"]["competent"] is True and meta["best"]["step"] == 1024
    # the final model is the competent one: the same parameters as best/
    assert _policy_bytes(out) == _policy_bytes(out / "best")


def _policy_bytes(directory: Path) -> bytes:
    import zipfile

    with zipfile.ZipFile(directory / "model.zip") as z:
        return z.read("policy.pth")
