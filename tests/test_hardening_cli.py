"""The command line refuses hostile argument values with one line and exit code 2 before
any work, for every option of every subcommand read from the parser (so a new option is
covered at once), and never replaces what is not a regular file (hawkmoth_gym/cli.py)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hawkmoth_gym import cli

#: Values no number-typed option may take.
HOSTILE = ["nan", "inf", "-inf", "1e400", "1_0", "", "abc", "0x10", "1" * 5000]
#: Option types that do not parse numbers (text and paths): not fuzzed here.
TEXT_TYPES = (None, str, Path)


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _numeric_options() -> list[tuple[str, str]]:
    out = []
    for name, parser in _subparsers().items():
        for action in parser._actions:
            if action.option_strings and action.type not in TEXT_TYPES and action.nargs != 0:
                if getattr(action.type, "__name__", "") in ("_controller",):
                    continue  # a name or a path: tested below
                out.append((name, action.option_strings[-1]))
    return out


NUMERIC = _numeric_options()


def test_the_fuzzed_options_include_every_subcommand_s_numbers() -> None:
    commands = {name for name, _ in NUMERIC}
    assert {"evaluate", "bench", "train", "sweep", "report"} <= commands, commands
    assert len(NUMERIC) >= 15, NUMERIC


@pytest.mark.parametrize("command, option", NUMERIC, ids=[f"{c} {o}" for c, o in NUMERIC])
def test_a_hostile_number_is_one_line_and_exit_2_before_any_work(
    command: str, option: str, capsys, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    for value in HOSTILE:
        with pytest.raises(SystemExit) as info:
            cli.main([command, option, value])
        out, err = capsys.readouterr()
        assert info.value.code == 2, (command, option, value)
        assert out == "" and len(err.strip().splitlines()) == 1, (command, option, value, err)
        assert option in err or "argument" in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_a_bad_episodes_per_level_is_refused_before_the_scenario_list(capsys) -> None:
    """`--episodes-per-level 1e26` (as digits) built its whole scenario list (2.5 GB
    after 30 s)."""
    for value in ("1" + "0" * 26, "100001", "-1"):
        with pytest.raises(SystemExit) as info:
            cli.main(["evaluate", "--controller", "open-loop", "--episodes-per-level", value])
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert "at most" in err or "at least" in err, err


def test_output_paths_that_are_not_regular_files_are_refused_up_front(tmp_path: Path) -> None:
    """The atomic writer replaced a FIFO or a symlink given as --json; /dev/null, run as
    root, became a regular file. A FIFO and a link are now one line and exit 2 before any
    work; the device is written through (tests/test_hardening_io.py)."""
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "elsewhere.json")
    for target, what in ((fifo, "FIFO"), (link, "symbolic link")):
        r = subprocess.run(
            [sys.executable, "-m", "hawkmoth_gym", "bench", "--json", str(target)],
            capture_output=True,
            text=True,
            timeout=600,
            cwd=tmp_path,
        )
        assert r.returncode == 2 and r.stdout == "", r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and what in r.stderr, r.stderr
    assert fifo.is_fifo() and link.is_symlink() and not (tmp_path / "elsewhere.json").exists()
