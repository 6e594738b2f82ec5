"""Ctrl-C is reliable: a SIGINT always ends the CLI with exit code 130
and never leaves a partial output file.

The cause of the runs that exited 0 after Ctrl-C: CPython runs the SIGINT handler at the
next bytecode boundary of the main thread; when that is inside a weakref callback, a
``__del__``, a gc callback or an exit hook, the KeyboardInterrupt it raises is printed as
"Exception ignored in ..." and dropped, and the command carries on (during the run) or
the process exits 0 (during interpreter shutdown, where torch, matplotlib and logging run
such hooks). The fix: the CLI's handler also *records* the interrupt, and every atomic
write and the CLI's exit check it; after the command, SIGINT gets its default action, so a
Ctrl-C during shutdown ends the process by the signal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

WEAKREF_SCRIPT = textwrap.dedent(
    """
    import sys, time, weakref
    from pathlib import Path

    def swallowing_command(out: Path) -> int:
        # a weakref callback that runs Python code for a while (as matplotlib's and
        # tqdm's do); the SIGINT lands inside it
        class Obj:
            pass

        def callback(ref):
            t = time.perf_counter()
            while time.perf_counter() - t < 1.5:
                pass

        o = Obj()
        r = weakref.ref(o, callback)
        print("ready", flush=True)
        del o
        from hawkmoth_gym.atomic import write_text
        write_text(out / "REPORT.md", "a report\\n")
        return 0

    out = Path(sys.argv[2])
    if sys.argv[1] == "plain":  # what Python does without the CLI's handler
        sys.exit(swallowing_command(out))
    from hawkmoth_gym import cli
    cli._report = lambda args: swallowing_command(args.out)
    sys.exit(cli.main(["report", "--out", str(out)]))
    """
)


def _run_and_interrupt(argv: list[str], delay_s: float, timeout_s: float = 120.0):
    """Starts ``argv``, waits for its first output line and ``delay_s`` more, sends
    SIGINT; returns (exit code, stderr, seconds from SIGINT to exit)."""
    p = subprocess.Popen(  # outside the source tree (its package has no compiled core)
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        cwd=tempfile.gettempdir(),
    )
    assert p.stdout is not None
    p.stdout.readline()
    time.sleep(delay_s)
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
        pytest.fail(f"no exit {timeout_s} s after SIGINT: {err[-2000:]}")
    return p.returncode, err, time.perf_counter() - t0


def _env() -> dict:
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    env.setdefault("RAYON_NUM_THREADS", "1")
    return env


def test_python_swallows_a_ctrl_c_inside_a_weakref_callback(tmp_path: Path) -> None:
    """The root cause, reproduced without the CLI's handler: the run exits 0."""
    rc, err, _ = _run_and_interrupt(
        [sys.executable, "-c", WEAKREF_SCRIPT, "plain", str(tmp_path)], 0.3
    )
    assert "Exception ignored" in err and "KeyboardInterrupt" in err
    assert rc == 0 and (tmp_path / "REPORT.md").is_file()


def test_a_swallowed_ctrl_c_still_ends_the_command_with_130(tmp_path: Path) -> None:
    rc, err, _ = _run_and_interrupt(
        [sys.executable, "-c", WEAKREF_SCRIPT, "cli", str(tmp_path)], 0.3
    )
    assert rc == 130, err
    assert err.strip().splitlines()[-1] == "hawkmoth report: interrupted"
    assert not (tmp_path / "REPORT.md").exists()


def test_ctrl_c_at_random_times_during_report_exits_130(tmp_path: Path) -> None:
    """A bounded loop: SIGINT at seeded random times into ``hawkmoth report``."""
    rng = np.random.default_rng(12)
    delays = rng.uniform(0.0, 6.0, size=4)
    for k, delay in enumerate(delays):
        out = tmp_path / f"r{k}"
        rc, err, _ = _run_and_interrupt(
            [sys.executable, "-m", "hawkmoth_gym", "report", "--out", str(out)], float(delay)
        )
        assert rc == 130, f"try {k} (SIGINT {delay:.2f} s after start): rc {rc}\n{err[-3000:]}"
        assert "hawkmoth report: interrupted" in err
        assert not (out / "REPORT.md").exists()
        # every file written before the interrupt is whole
        for f in out.rglob("*"):
            assert ".tmp-" not in f.name, f
            if f.suffix == ".json":
                import json

                json.loads(f.read_text())


SHUTDOWN_SCRIPT = textwrap.dedent(
    """
    import atexit, sys, time
    from pathlib import Path

    def slow_teardown():
        # a library's exit hook / finalizer running Python code at interpreter shutdown
        print("teardown", flush=True)
        t = time.perf_counter()
        while time.perf_counter() - t < 2.0:
            pass

    atexit.register(slow_teardown)
    from hawkmoth_gym import cli
    from hawkmoth_gym.atomic import write_text

    def quick(args):
        write_text(args.out / "REPORT.md", "done\\n")
        return 0

    cli._report = quick
    sys.argv = ["hawkmoth", "report", "--out", sys.argv[1]]
    sys.exit(cli.main())
    """
)


def test_a_ctrl_c_during_interpreter_shutdown_is_not_an_exit_0(tmp_path: Path) -> None:
    """After the command, SIGINT has its default action: a Ctrl-C during the teardown
    (where Python drops a KeyboardInterrupt raised in an exit hook) ends the process by
    the signal, not with exit code 0; the report was complete before."""
    rc, err, _ = _run_and_interrupt([sys.executable, "-c", SHUTDOWN_SCRIPT, str(tmp_path)], 0.5)
    assert rc == -signal.SIGINT, (rc, err)
    assert (tmp_path / "REPORT.md").read_text() == "done\n"


def test_the_cli_called_from_python_restores_the_callers_handler(tmp_path: Path) -> None:
    from hawkmoth_gym import cli

    before = signal.getsignal(signal.SIGINT)
    assert cli.main(["trim", "--variables", "bogus"]) == 2
    assert signal.getsignal(signal.SIGINT) is before
