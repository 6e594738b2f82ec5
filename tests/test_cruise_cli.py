"""``hawkmoth evaluate --task cruise``: the cruise controllers on the seeded cruise scenarios
(JSON, table, progress bar, figure; user errors are exit code 2 naming the option)."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from hawkmoth_gym.cli import main
from hawkmoth_gym.cruise_control import CruiseOpenLoop, evaluate_cruise
from hawkmoth_gym.stages.cruise import parse_controllers


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory) -> tuple[dict, Path, str]:
    """One run of the command (a module fixture cannot take capsys: the streams are
    redirected by hand)."""
    out = tmp_path_factory.mktemp("cruise_cli")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()) as so:
        code = main(
            [
                "evaluate",
                "--task",
                "cruise",
                "--controller",
                "open-loop,lqr",
                "--episodes-per-level",
                "3",
                "--json",
                str(out / "cruise.json"),
                "--plot",
                str(out / "fig"),
            ]
        )
    assert code == 0
    return json.loads((out / "cruise.json").read_text()), out, so.getvalue() + err.getvalue()


def test_the_json_has_every_controller_level_and_episode(cli_run) -> None:
    data, _, _ = cli_run
    assert data["task"] == "cruise"
    assert data["seeds"] == [1000, 1001, 1002]
    assert data["gusts"] == ["none", "moderate"]
    assert data["policy"] is None
    assert list(data["table"]) == ["open_loop", "scheduled_lqr"]
    for rows in data["table"].values():
        for g in data["gusts"]:
            row = rows[g]
            eps = row["episodes"]
            assert len(eps["survived"]) == 3
            assert row["survived"] == sum(eps["survived"])
            assert row["survival"] == pytest.approx(row["survived"] / 3)
            steps = eps["control_steps"]
            # flown wingbeats: control steps × the control period, at most the time limit
            dt = data["control_period_wingbeats"]
            assert row["mean_wingbeats_flown"] == pytest.approx(sum(steps) / 3 * dt)
            assert all(s * dt <= data["max_wingbeats"] + dt for s in steps)
            assert row["rms_speed_error_mps"] > 0.0


def test_the_command_is_the_library_evaluation(cli_run) -> None:
    """The command's numbers are :func:`evaluate_cruise`'s on the same seeds (deterministic:
    equal to the last bit)."""
    data, _, _ = cli_run
    lib = evaluate_cruise({"open_loop": CruiseOpenLoop(7).act}, seeds=data["seeds"])
    for g in data["gusts"]:
        assert lib["table"]["open_loop"][g]["episodes"] == data["table"]["open_loop"][g]["episodes"]


def test_the_open_loop_falls_and_the_lqr_flies_in_still_air(cli_run) -> None:
    """Physics of the two baselines on the orbit's instability: without feedback the moth
    tilts away within 40 wingbeats (measured 30 on average over these seeds); the
    scheduled LQR holds it at least twice as long on average (measured 113 of the 150
    wingbeats) and flies some scenario to the time limit (2 of these 3; it survives about
    60 % of the 32 evaluation scenarios, so a count over 3 seeds is not pinned)."""
    data, _, _ = cli_run
    ol, lqr = data["table"]["open_loop"]["none"], data["table"]["scheduled_lqr"]["none"]
    assert ol["survived"] == 0 and ol["mean_wingbeats_flown"] < 40
    assert lqr["mean_wingbeats_flown"] > 2 * ol["mean_wingbeats_flown"]
    assert lqr["survived"] >= 1


def test_table_progress_bar_and_figure(cli_run) -> None:
    _, out, text = cli_run
    assert "open_loop" in text and "scheduled_lqr" in text and "survival" in text
    assert "evaluate cruise" in text  # the tqdm bar's description, on stderr
    assert (out / "fig" / "cruise_eval.png").stat().st_size > 5000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--task", "cruise", "--controller", "pid"], "--controller"),
        (["--task", "cruise", "--controller", "lqr,lqr"], "--controller"),
        (["--task", "cruise", "--controller", "ppo,x.zip"], "--controller"),
        (
            ["--task", "cruise", "--controller", "lqr", "--episodes-per-level", "0"],
            "seeds_per_level",
        ),
        (["--task", "cruise", "--controller", "lqr", "--seed", "-1"], "seed"),
        (["--task", "cruise", "--controller", "missing.zip"], "--controller"),
        (["--task", "plane"], "--task"),
        (["--controller", "lqr-soft"], "--controller"),
        (["--controller", "all"], "--controller"),
        ([], "--controller"),
    ],
)
def test_user_errors_are_exit_code_2_naming_the_option(argv, needle, capsys) -> None:
    try:
        code = main(["evaluate", *argv])
    except SystemExit as stop:  # argparse's own refusals
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_a_policy_of_another_task_is_refused(capsys) -> None:
    """The hover policy (observation 23 entries) is not a cruise controller (27)."""
    pytest.importorskip("stable_baselines3")
    from hawkmoth_gym.resources import policy_path

    hover = policy_path("ppo_hover")
    assert main(["evaluate", "--task", "cruise", "--controller", str(hover)]) == 2
    err = capsys.readouterr().err
    assert "PolicyMismatchError" in err and "observation" in err


def test_parse_controllers() -> None:
    assert parse_controllers("all") == ("open-loop", "lqr", "lqr-soft", "ppo")
    assert parse_controllers(" lqr , open-loop ") == ("lqr", "open-loop")
    assert parse_controllers("p.zip,lqr") == ("p.zip", "lqr")
