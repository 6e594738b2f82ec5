"""Ctrl-C attack (not part of ``make test``): SIGINT at seeded random times into a
figure-heavy loop of the project (the modes analysis' twelve-panel figures, drawn over and
over) and counts the interrupts Python dropped.

    python benches/sigint.py [--tries 20] [--seed 2] [--max-delay 8] [--handler]

Without ``--handler`` the loop runs with Python's default SIGINT handler: a SIGINT that
lands inside a weakref callback (matplotlib's and tqdm's ``WeakSet``\\ s, run when
objects die) raises its KeyboardInterrupt there, where CPython prints "Exception ignored"
and drops it; the process keeps running (counted as *dropped*). With ``--handler`` the
CLI's handler (:func:`hawkmoth_gym.atomic.install_interrupt_handler`) is installed: the
dropped interrupt is still recorded and the next figure write
(:func:`hawkmoth_gym.atomic.save_figure`) stops the loop. Prints one line per try and the
counts; exits 1 if any interrupt was dropped *and* the process kept running.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time

LOOP = """
import pathlib, sys, tempfile
from hawkmoth_gym.analyses import modes
if sys.argv[1] == "handler":
    from hawkmoth_gym.atomic import install_interrupt_handler
    install_interrupt_handler()
result = modes.run_modes(progress=False, keep_traces=True)
out = pathlib.Path(tempfile.mkdtemp())
print("ready", flush=True)
for _ in range(1000):
    modes.plot_modes(result, out)
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="sigint.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--tries", type=int, default=20)
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--max-delay", type=float, default=8.0, help="seconds after 'ready'")
    p.add_argument("--grace", type=float, default=20.0, help="seconds to wait for the exit")
    p.add_argument("--handler", action="store_true", help="install the CLI's handler")
    a = p.parse_args(argv)
    rng = random.Random(a.seed)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    dropped = kept_running = 0
    for k in range(a.tries):
        proc = subprocess.Popen(
            [sys.executable, "-c", LOOP, "handler" if a.handler else "plain"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert proc.stdout is not None
        proc.stdout.readline()
        delay = rng.uniform(0.5, a.max_delay)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=a.grace)
            outcome = f"exit {proc.returncode}"
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            outcome = f"still running {a.grace:g} s after SIGINT"
            kept_running += 1
        was_dropped = "Exception ignored" in err
        dropped += was_dropped
        print(
            f"try {k:2d}: SIGINT after {delay:5.2f} s: {outcome}"
            + ("  (dropped in a callback)" if was_dropped else ""),
            flush=True,
        )
    print(
        f"{dropped} of {a.tries} interrupts dropped by Python; "
        f"{kept_running} processes kept running"
    )
    return 1 if kept_running else 0


if __name__ == "__main__":
    sys.exit(main())
