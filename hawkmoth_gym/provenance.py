"""Where and with what a result was made: the machine, the git commit, the versions.

One record for every output that says where it came from — ``hawkmoth bench --json``,
the report's ``json/report.json`` and REPORT.md header, and a training run's
``meta.json``::

    {"machine": machine(), "git": git(), "versions": versions(), "date": utc_now()}

Nothing here raises: a value that cannot be found is ``None``.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from . import __version__

#: The distributions whose versions a record names (the package itself comes first).
VERSIONED: tuple[str, ...] = ("numpy", "gymnasium", "matplotlib", "torch", "stable-baselines3")


def machine() -> dict[str, Any]:
    """CPU model (``/proc/cpuinfo`` where it exists), logical cores, the cores this
    process may use, the Python version and the platform string."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable: int | None = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def repo_root() -> Path:
    """The checkout the package lives in (source tree or editable install), else the
    current directory (an installed wheel: the checkout, if any, is where one runs)."""
    here = Path(__file__).resolve().parent.parent
    return here if (here / ".git").exists() or (here / "training").is_dir() else Path.cwd()


def git(where: str | Path | None = None) -> dict[str, Any]:
    """``{"commit", "dirty"}`` of the git work tree containing ``where`` (default
    :func:`repo_root`); ``dirty``: tracked files differ from the commit. Both ``None``
    outside a work tree or without git."""
    root = Path(where) if where is not None else repo_root()

    def run(*args: str) -> str | None:
        try:
            out = subprocess.run(
                ["git", "-C", str(root), *args],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip()

    commit = run("rev-parse", "HEAD")
    status = run("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit or None, "dirty": None if status is None else bool(status)}


def versions() -> dict[str, str | None]:
    """hawkmoth-gym, Python and :data:`VERSIONED` (``None``: not installed), read from the
    installed distributions' metadata — nothing is imported."""
    out: dict[str, str | None] = {"hawkmoth_gym": __version__, "python": platform.python_version()}
    for dist in VERSIONED:
        try:
            out[dist.replace("-", "_")] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist.replace("-", "_")] = None
    return out


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (``2026-12-15T21:35:04+00:00``)."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def record(where: str | Path | None = None) -> dict[str, Any]:
    """``{"machine", "git", "versions", "date"}`` (git of ``where``, see :func:`git`)."""
    return {"machine": machine(), "git": git(where), "versions": versions(), "date": utc_now()}


__all__ = ["VERSIONED", "git", "machine", "record", "repo_root", "utc_now", "versions"]
