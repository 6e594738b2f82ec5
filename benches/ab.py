"""Side by side runs of two or more wheels, one worker process per wheel (or several): the
workers' measuring loop and the alternated rounds, shared by ``gust_ab.py`` and
``single_ab.py``.

A worker is ``python -c SOURCE`` where SOURCE builds ``work`` (name → a function returning
the units it did) and ends with :data:`MEASURE`: it prints ``ready``, then for each line
``NAME WINDOW`` on its stdin runs ``work[NAME]`` for WINDOW seconds and prints the units per
wall-clock second and per CPU second of the worker (``process_time``: what other jobs'
preemption does not inflate).
"""

from __future__ import annotations

import os
import subprocess
import sys

MEASURE = r"""
import sys as _sys, time as _time
for _fn in work.values():
    _fn()  # warm
print("ready", flush=True)
for _line in _sys.stdin:
    _key, _window = _line.split()
    _fn, _window = work[_key], float(_window)
    _done, _w0, _c0 = 0, _time.perf_counter(), _time.process_time()
    while True:
        _done += _fn()
        _wall = _time.perf_counter() - _w0
        if _wall >= _window:
            break
    print(_done / _wall, _done / (_time.process_time() - _c0), flush=True)
"""

#: Per label, per work name: (wall rate, CPU rate) of each round (the mean over the
#: label's processes).
Rates = dict[str, dict[str, list[tuple[float, float]]]]


class Workers:
    """The worker processes of each label, started at once and waited for."""

    def __init__(self, workers: dict[str, list[tuple[str, str, dict[str, str]]]]) -> None:
        """``workers[label]``: (python, source, environment) of each of its processes."""
        self.pool = {
            label: [
                subprocess.Popen(
                    [python, "-c", source + MEASURE],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    text=True,
                    env=env,
                )
                for python, source, env in procs
            ]
            for label, procs in workers.items()
        }
        for procs in self.pool.values():
            for w in procs:
                assert w.stdout is not None and w.stdout.readline().strip() == "ready"

    def alternate(self, keys: tuple[str, ...], rounds: int, window: float) -> Rates:
        """``rounds`` rounds; in each, every key measured for ``window`` s by every label's
        processes in turn, the order of the labels alternating from round to round."""
        labels = list(self.pool)
        rates: Rates = {lb: {k: [] for k in keys} for lb in labels}
        for r in range(rounds):
            order = labels if r % 2 == 0 else labels[::-1]
            for key in keys:
                got: dict[str, list[tuple[float, float]]] = {lb: [] for lb in labels}
                for k in range(max(len(p) for p in self.pool.values())):
                    for lb in order:
                        w = self.pool[lb][k]
                        assert w.stdin is not None and w.stdout is not None
                        w.stdin.write(f"{key} {window}\n")
                        w.stdin.flush()
                        wall, cpu = (float(x) for x in w.stdout.readline().split())
                        got[lb].append((wall, cpu))
                for lb in labels:
                    n = len(got[lb])
                    rates[lb][key].append(
                        (sum(x[0] for x in got[lb]) / n, sum(x[1] for x in got[lb]) / n)
                    )
        return rates

    def close(self, timeout: float = 60) -> None:
        for procs in self.pool.values():
            for w in procs:
                if w.stdin is not None:
                    w.stdin.close()
                w.wait(timeout=timeout)


def load_line(load0: tuple[float, float, float], load1: tuple[float, float, float]) -> str:
    """The load averages (1 and 5 min) at the start and the end of a run."""
    return (
        f"load average {load0[0]:.2f} / {load0[1]:.2f} at the start, "
        f"{load1[0]:.2f} / {load1[1]:.2f} at the end"
    )


def environment(**extra: str) -> dict[str, str]:
    """This process's environment with ``extra`` set."""
    return dict(os.environ, **extra)


PYTHON = sys.executable
