"""Smoke tests: the installed package imports, carries its version and exception
hierarchy, and its command line answers."""

from __future__ import annotations

import importlib.metadata
import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

import hawkmoth_gym
from hawkmoth_gym import (
    ConfigError,
    HawkmothError,
    InvalidActionError,
    InvalidStateError,
    NotConvergedError,
    SimulationDivergedError,
    _core,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
DIST_NAME = "hawkmoth-gym"
SUBCOMMANDS = ["trim", "damping", "modes", "floquet", "evaluate", "bench"]


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Runs a command with the repo root kept off sys.path (cwd elsewhere)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        list(args), cwd=cwd, env=env, capture_output=True, text=True, timeout=120, check=False
    )


def test_imports_installed_package() -> None:
    """The package under test is the installed distribution, not a shadowing source tree.

    With a wheel install the imported files are the distribution's own files in
    site-packages; with an editable install (`make develop`) the distribution points at the
    source tree through a .pth file, and the source tree then holds the built extension.
    """
    dist = importlib.metadata.distribution(DIST_NAME)
    package_dir = Path(hawkmoth_gym.__file__).resolve().parent
    core_file = Path(_core.__file__).resolve()
    assert core_file.parent == package_dir, "extension module not inside the package"

    files = dist.files or []
    installed = {Path(dist.locate_file(f)).resolve() for f in files}
    editable = any(str(f).endswith(".pth") for f in files)
    if editable:
        assert package_dir == REPO_ROOT / "hawkmoth_gym"
    else:
        assert package_dir / "__init__.py" in installed
        assert core_file in installed
        site = Path(sysconfig.get_paths()["purelib"]).resolve()
        assert package_dir.is_relative_to(site), f"{package_dir} is not in {site}"


def test_version_matches_distribution() -> None:
    assert re.fullmatch(r"\d+\.\d+\.\d+([.-]?\w+)*", hawkmoth_gym.__version__)
    assert hawkmoth_gym.__version__ == _core.__version__
    assert importlib.metadata.version(DIST_NAME) == hawkmoth_gym.__version__


def test_typing_files_ship() -> None:
    package_dir = Path(hawkmoth_gym.__file__).parent
    assert (package_dir / "py.typed").is_file()
    assert (package_dir / "_core.pyi").is_file()


@pytest.mark.parametrize(
    ("cls", "builtin"),
    [
        (ConfigError, ValueError),
        (InvalidActionError, ValueError),
        (InvalidStateError, ValueError),
        (SimulationDivergedError, RuntimeError),
        (NotConvergedError, RuntimeError),
    ],
)
def test_exception_hierarchy(cls: type[Exception], builtin: type[Exception]) -> None:
    assert issubclass(cls, HawkmothError)
    assert issubclass(cls, builtin)
    assert cls.__module__ == "hawkmoth_gym._core"
    assert getattr(_core, cls.__name__) is cls
    assert cls.__doc__


def test_root_exception() -> None:
    assert issubclass(HawkmothError, Exception)
    assert not issubclass(HawkmothError, (ValueError, RuntimeError))
    assert HawkmothError.__module__ == "hawkmoth_gym._core"
    assert set(hawkmoth_gym.__all__) >= {
        "HawkmothError",
        "ConfigError",
        "InvalidActionError",
        "InvalidStateError",
        "SimulationDivergedError",
        "NotConvergedError",
        "__version__",
    }


@pytest.mark.parametrize(
    ("variant", "args", "cls", "attrs"),
    [
        (
            "Config",
            ("wing.mass_mg", "must be > 0"),
            ConfigError,
            {"field": "wing.mass_mg", "reason": "must be > 0"},
        ),
        ("Parse", ("unknown key `foo`",), ConfigError, {"reason": "unknown key `foo`"}),
        (
            "InvalidAction",
            ("action[2]", "not finite"),
            InvalidActionError,
            {"field": "action[2]", "reason": "not finite"},
        ),
        (
            "InvalidState",
            ("state", "length 11, expected 12"),
            InvalidStateError,
            {"field": "state", "reason": "length 11, expected 12"},
        ),
        (
            "NotConverged",
            ("trim", "residual 1e-3"),
            NotConvergedError,
            {"analysis": "trim", "reason": "residual 1e-3"},
        ),
    ],
)
def test_core_errors_map_to_exceptions(
    variant: str, args: tuple[str, ...], cls: type[Exception], attrs: dict[str, str]
) -> None:
    with pytest.raises(cls) as info:
        _core._raise_core_error(variant, *args)
    assert type(info.value) is cls
    for name, value in attrs.items():
        assert getattr(info.value, name) == value
        assert value in str(info.value)


def test_diverged_error_carries_time() -> None:
    with pytest.raises(SimulationDivergedError, match=r"t = 0\.25 s") as info:
        _core._raise_core_error("Diverged", "non-finite body velocity", time_s=0.25)
    assert info.value.time_s == 0.25
    assert info.value.reason == "non-finite body velocity"
    # Raised from Python, the same classes work without the attributes set.
    assert ConfigError("plain").field is None


def test_python_m_help(tmp_path: Path) -> None:
    result = _run(sys.executable, "-m", "hawkmoth_gym", "--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "usage: hawkmoth" in result.stdout
    for command in SUBCOMMANDS:
        assert command in result.stdout


def test_python_m_version(tmp_path: Path) -> None:
    result = _run(sys.executable, "-m", "hawkmoth_gym", "--version", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"hawkmoth {hawkmoth_gym.__version__}"


def test_console_script(tmp_path: Path) -> None:
    script = Path(sysconfig.get_path("scripts")) / "hawkmoth"
    assert script.is_file(), f"console script missing: {script}"
    result = _run(str(script), "--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "usage: hawkmoth" in result.stdout


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_subcommands_registered(command: str, tmp_path: Path) -> None:
    result = _run(sys.executable, "-m", "hawkmoth_gym", command, "--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"usage: hawkmoth {command}" in result.stdout


def test_no_subcommand_is_an_error(tmp_path: Path) -> None:
    result = _run(sys.executable, "-m", "hawkmoth_gym", cwd=tmp_path)
    assert result.returncode == 2
    assert "usage: hawkmoth" in result.stderr


def test_evaluate_rejects_unknown_controller(tmp_path: Path) -> None:
    result = _run(
        sys.executable, "-m", "hawkmoth_gym", "evaluate", "--controller", "pid", cwd=tmp_path
    )
    assert result.returncode == 2
    assert "open-loop" in result.stderr
