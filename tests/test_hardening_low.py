"""Small robustness guarantees of the command line and the vector env: an argument error
is one line before any progress bar or work, a sweep stays inside its storage folder, the
outputs of one command are committed together, and a shared flower trajectory is not
copied into every env of a vector env (hawkmoth_gym/cli.py, scale/sweep.py, atomic.py,
vector.py)."""

from __future__ import annotations

import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hawkmoth_gym  # registers the envs
from hawkmoth_gym import cli

SMOKE = Path(hawkmoth_gym.__file__).parent / "data" / "configs" / "smoke.toml"


def _run(argv: list[str]) -> int:
    try:
        return cli.main(argv)
    except SystemExit as exit_:  # argparse's errors
        return int(exit_.code or 0)


#: A bad value of one argument of each subcommand, each of which passes argparse's own
#: parsing or is refused by it; either way the answer is one line and exit code 2.
BAD_ARGUMENTS = [
    ["trim", "--set", "wing.bogus=1"],
    ["trim", "--variables", "bogus"],
    ["damping", "--set", "wing.bogus=1"],
    ["modes", "--set", "wing.mass_mg=-1"],
    ["floquet", "--set", "wing.bogus=1"],
    ["calibrate", "--max-evaluations", "-1"],
    ["calibrate", "--steps-per-wingbeat", "1"],
    ["calibrate", "--targets", "study", "--seed", "-1"],
    ["evaluate", "--controller", "open-loop", "--seed", "-1"],
    ["tracking", "--controller", "open-loop", "--seed", "-1"],
    ["report", "--seed", "-1", "--out", "r"],
    ["grid", "trim", "--param", "wing.bogus=1:2:1"],
    ["bench", "--quick", "--gust", "bogus"],
    ["sweep", "--config", str(SMOKE), "--grid", "seed=1", "--name", "../.."],
]


@pytest.mark.parametrize("argv", BAD_ARGUMENTS, ids=[" ".join(a[:3]) for a in BAD_ARGUMENTS])
def test_an_argument_error_is_one_line_before_any_progress_bar_or_work(
    argv: list[str], capsys, tmp_path: Path, monkeypatch
) -> None:
    """`bench --gust bogus` and `calibrate --steps-per-wingbeat 1` printed a progress bar
    before the error, `calibrate --seed -1` a traceback, `report --seed -1` failed after
    30 s of analyses."""
    monkeypatch.chdir(tmp_path)
    code = _run(argv)
    out, err = capsys.readouterr()
    assert code == 2, (argv, code, err)
    assert out == "", out
    assert len(err.splitlines()) == 1 and err.endswith("\n"), err
    assert "%|" not in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == [], list(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("name", ["../..", "..", ".", "a/b", "/abs", ""])
def test_a_sweep_name_that_leaves_the_storage_folder_is_refused(
    name: str, capsys, tmp_path: Path
) -> None:
    """`sweep --name ../..` put the trials two levels above --storage."""
    storage = tmp_path / "deep" / "storage"
    argv = ["sweep", "--config", str(SMOKE), "--grid", "seed=1", "--storage", str(storage)]
    code = _run([*argv, "--name", name])
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "name" in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written, not even the storage


def test_an_unwritable_sweep_storage_is_refused_before_the_first_trial(
    capsys, tmp_path: Path
) -> None:
    """A storage folder that cannot be written failed only after the trial had trained."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    storage = blocker / "storage"  # below a regular file: never writable, even for root
    argv = ["sweep", "--config", str(SMOKE), "--grid", "seed=1", "--storage", str(storage)]
    code = _run(argv)
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and len(err.splitlines()) == 1 and "--storage" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def _interrupt_figures(monkeypatch) -> None:
    import matplotlib.figure

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", interrupted)


@pytest.mark.parametrize(
    "argv",
    [["trim"], ["grid", "trim", "--param", "wing.mass_mg=40,41"]],
    ids=["trim", "grid"],
)
def test_an_interrupt_while_plotting_leaves_no_json(
    argv: list[str], capsys, tmp_path: Path, monkeypatch
) -> None:
    """Ctrl-C while the figures were written left a complete --json: the JSON and the
    figures of one command are one result, the JSON written last."""
    _interrupt_figures(monkeypatch)
    out_json = tmp_path / "out.json"
    code = _run([*argv, "--json", str(out_json), "--plot", str(tmp_path / "figs")])
    err = capsys.readouterr().err
    assert code == 130, err
    assert not out_json.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != "figs"] == []  # no temporary


#: Samples of the long trajectory (the largest a trajectory file may hold).
LONG_TRAJECTORY = 1_000_000


def test_a_shared_flower_trajectory_is_not_copied_into_every_env(tmp_path: Path) -> None:
    """A 1M-sample trajectory file made a vector env of 8 a 124 MB pickle (one copy of the
    trajectory, 16 MB as float64 pairs, in every env's config): the pickle holds it once."""
    t = np.linspace(0.0, 100.0, LONG_TRAJECTORY)
    path = tmp_path / "long.npy"
    np.save(path, np.stack([t, 0.01 * np.sin(t)], axis=1))
    one_copy = LONG_TRAJECTORY * 2 * 8  # bytes: two float64 columns
    envs = gym.make_vec(
        "HawkmothFlowerTrack-v0",
        num_envs=8,
        vectorization_mode="vector_entry_point",
        flower__trajectory_file=str(path),
    )
    try:
        size = len(pickle.dumps(envs.unwrapped))
    finally:
        envs.close()
    # one copy, its text form at most ~2.5x the binary one, plus the envs' own state
    assert size < 3 * one_copy, size
