"""The layering contract of the package ([tool.importlinter] in pyproject.toml, checked by
``make lint``): it holds for the source tree, and a planted import cycle breaks it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"

pytestmark = pytest.mark.skipif(
    not LINT_IMPORTS.exists(), reason="import-linter is not installed (requirements/dev.txt)"
)


def _copy(tmp_path: Path) -> Path:
    """The package's Python sources and pyproject.toml under ``tmp_path``."""
    shutil.copytree(
        REPO_ROOT / "hawkmoth_gym",
        tmp_path / "hawkmoth_gym",
        ignore=lambda _d, names: (
            [n for n in names if not (n.endswith(".py") or Path(_d, n).is_dir())]
            + ["__pycache__", "data"]
        ),
    )
    shutil.copy(REPO_ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def _lint(root: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(root), "NO_COLOR": "1"}
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", str(root / "pyproject.toml"), "--no-cache"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _plant(root: Path, module: str, line: str) -> None:
    path = root / "hawkmoth_gym" / module
    text = path.read_text(encoding="utf-8")
    marker = "from __future__ import annotations\n"
    assert marker in text, module
    path.write_text(text.replace(marker, marker + line + "\n", 1), encoding="utf-8")


def test_the_source_tree_keeps_the_contract(tmp_path: Path) -> None:
    run = _lint(_copy(tmp_path))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2 kept, 0 broken" in run.stdout


def test_a_planted_cycle_breaks_it(tmp_path: Path) -> None:
    """markdown (a bottom layer) importing report (which imports markdown): both the
    layers and the no-cycle contract fail, naming the planted import."""
    root = _copy(tmp_path)
    _plant(root, "markdown.py", "from . import report  # planted")
    run = _lint(root)
    assert run.returncode != 0
    assert "0 kept, 2 broken" in run.stdout, run.stdout
    assert "hawkmoth_gym.markdown -> hawkmoth_gym.report" in run.stdout


def test_a_planted_cycle_between_two_analyses_breaks_it(tmp_path: Path) -> None:
    """Within a layer too: two analyses importing each other (signals <- damping)."""
    root = _copy(tmp_path)
    _plant(root, "analyses/signals.py", "from . import damping  # planted")
    run = _lint(root)
    assert run.returncode != 0
    assert "no import cycle between sibling modules or packages BROKEN" in run.stdout, run.stdout
