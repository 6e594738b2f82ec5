"""The wheel is all a user needs: installed into a clean virtualenv, run from outside the
repository, ``hawkmoth evaluate --controller ppo`` finds the policy packaged in the wheel,
every shipped policy (``ppo_hover``, ``ppo_flower``, …) is found by name and acts on its
task, and the training configs load by name.

The wheel is the one ``make build`` put in target/wheels (``make test`` builds it first).
Its runtime dependencies are resolved by pip from the wheel's own metadata, pinned to
requirements/dev.txt (from the pip cache or PyPI); the training stack (torch, SB3, ~5 GB) is
borrowed from the project's virtualenv through a ``.pth`` file placed *after* the clean
venv's own site-packages, so hawkmoth_gym itself can only come from the wheel.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "hawkmoth_gym" / "data"
#: what the source tree ships (the wheel must hold the same)
SHIPPED_CONFIGS = sorted(p.stem for p in (DATA / "configs").glob("*.toml"))
SHIPPED_POLICIES = sorted(
    p.name for p in (DATA / "policies").iterdir() if (p / "model.zip").is_file()
)
WHEELS = sorted((REPO / "target" / "wheels").glob("hawkmoth_gym-*.whl"))

pytestmark = [
    pytest.mark.wheel,
    pytest.mark.skipif(
        not WHEELS and not os.environ.get("CI"),
        reason="no wheel in target/wheels (run `make build`)",
    ),
]


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> str:
    out = subprocess.run(
        cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert out.returncode == 0, f"{cmd} failed ({out.returncode}):\n{out.stdout}\n{out.stderr}"
    return out.stdout


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    assert len(WHEELS) == 1, f"expected one wheel in target/wheels, got {WHEELS}"
    root = tmp_path_factory.mktemp("wheel-user")
    venv = root / "venv"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    _run(
        [
            str(py),
            "-m",
            "pip",
            "install",
            "-q",
            str(WHEELS[0]),
            "-c",
            str(REPO / "requirements" / "dev.txt"),
        ],
        root,
        env,
    )
    # the training stack from the project's venv, after the clean venv's own packages
    site = Path(
        subprocess.run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    (site / "zz_training_stack.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = root / "elsewhere"
    work.mkdir()
    return venv, work, env


def test_the_package_and_its_data_come_from_the_wheel(wheel_venv) -> None:
    venv, work, env = wheel_venv
    code = (
        "import json, hawkmoth_gym, hawkmoth_gym.resources as r;"
        "import hawkmoth_gym.stages.controllers as rep;"
        "from hawkmoth_gym.training_config import load_config;"
        "print(json.dumps({'package': hawkmoth_gym.__file__, 'policy': str(r.POLICY),"
        " 'report_policy': str(rep.default_policy_path()), 'configs': r.config_names(),"
        " 'smoke_steps': load_config('smoke')['total_timesteps'],"
        " 'default_seed': load_config('default')['seed']}))"
    )
    info = json.loads(_run([str(venv / "bin" / "python"), "-c", code], work, env))
    assert Path(info["package"]).is_relative_to(venv)
    for key in ("policy", "report_policy"):
        path = Path(info[key])
        assert path.is_relative_to(venv) and path.is_file(), info
        for name in ("vecnormalize.pkl", "meta.json"):
            assert (path.parent / name).is_file()
    assert info["configs"] == SHIPPED_CONFIGS and "flower" in SHIPPED_CONFIGS
    assert info["smoke_steps"] == 2048 and info["default_seed"] == 0


def test_every_shipped_policy_is_in_the_wheel_and_flies_its_task(wheel_venv) -> None:
    """``resources.policy_path(name)`` in the installed wheel finds each policy of the
    source tree; loaded, it acts on its own task's observation (the flower tracker on the
    26 entries of HawkmothFlowerTrack-v0, the hover policy on the hover's 23)."""
    assert {"ppo_hover", "ppo_flower"} <= set(SHIPPED_POLICIES)
    venv, work, env = wheel_venv
    code = (
        "import json, gymnasium as gym, hawkmoth_gym, hawkmoth_gym.resources as r;"
        "from hawkmoth_gym.controllers import PPOController;"
        "out = {};\n"
        "for name in r.policy_names():\n"
        "    path = r.policy_path(name); meta = json.loads((path.parent / 'meta.json')"
        ".read_text()); task = meta['config'].get('task', 'hover');"
        " ids = {'flower': 'HawkmothFlowerTrack-v0', 'cruise': 'HawkmothCruise-v0'};"
        " env = gym.make(ids.get(task, 'HawkmothHover-v0'),"
        " **{k: v for k, v in meta['config']['env'].items() if k == 'action_set'});"
        " obs, _ = env.reset(seed=0); a = PPOController.load(path).act(obs[None]);"
        " out[name] = {'path': str(path), 'task': task, 'obs': len(obs),"
        " 'action': list(a.shape), 'bounded': bool((abs(a) <= 1).all())}\n"
        "print(json.dumps(out))"
    )
    info = json.loads(_run([str(venv / "bin" / "python"), "-c", code], work, env))
    assert sorted(info) == SHIPPED_POLICIES
    for p in info.values():
        assert Path(p["path"]).is_relative_to(venv), p
        assert p["bounded"] and p["action"][0] == 1, p
    assert info["ppo_flower"]["task"] == "flower" and info["ppo_flower"]["obs"] == 26
    assert info["ppo_hover"]["task"] == "hover" and info["ppo_hover"]["obs"] == 23
    assert info["ppo_cruise"]["task"] == "cruise" and info["ppo_cruise"]["obs"] == 27


def test_evaluate_the_packaged_policy_from_outside_the_repo(wheel_venv) -> None:
    venv, work, env = wheel_venv
    out = work / "ppo.json"
    cmd = [str(venv / "bin" / "hawkmoth"), "evaluate", "--controller", "ppo"]
    cmd += ["--episodes-per-level", "1", "--json", str(out)]
    table = _run(cmd, work, env)
    result = json.loads(out.read_text())
    assert result["controller"] == "ppo"
    # the shipped policy holds all six study pulses (README: 6/6), and its table says so
    pulses = [r for r in result["scenarios"] if r["kind"] == "disturbance"]
    assert len(pulses) == 6 and all(r["survived"] for r in pulses), pulses
    assert result["summary"]["survival_rate"] >= 0.9
    assert "longitudinal_1" in table
