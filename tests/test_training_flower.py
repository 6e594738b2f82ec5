"""Training on the flower task: a config's ``task`` selects
``HawkmothFlowerTrack-v0`` for the training batches and the periodic evaluation; bad
values are typed errors naming the key; a short flower training under a seed is
reproducible bit for bit and resumes exactly; shipped policies are found by name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym import ConfigError
from hawkmoth_gym.training_config import TrainingConfigError, env_id, load_config

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "hawkmoth_gym" / "data" / "configs"
SMOKE = CONFIGS / "smoke.toml"


def test_the_task_key_selects_the_env_and_is_checked(tmp_path: Path) -> None:
    assert load_config(SMOKE)["task"] == "hover"
    cfg = load_config(CONFIGS / "flower.toml")
    assert cfg["task"] == "flower" and env_id(cfg) == "HawkmothFlowerTrack-v0"
    # the same file through training/configs (a symlink to the package data)
    assert load_config(REPO / "training" / "configs" / "flower.toml") == cfg
    assert load_config("flower") == cfg
    with pytest.raises(TrainingConfigError, match=r"`task`.*'flowers'"):
        load_config(SMOKE, task="flowers")
    with pytest.raises(TrainingConfigError, match=r"`task`"):
        load_config(SMOKE, task=["flower"])
    # flower options on the hover task would silently turn it into the flower task
    with pytest.raises(TrainingConfigError, match=r"env\.flower__signal"):
        load_config(SMOKE, env={"flower__signal": "sine"})
    # the flower options reach the env's own validation, before any training
    with pytest.raises(ConfigError, match=r"flower\.signal"):
        load_config(SMOKE, task="flower", env={"flower__signal": "sines"})
    ok = load_config(SMOKE, task="flower", env={"flower__signal": "sine"})
    assert ok["env"]["flower__signal"] == "sine"
    bad = tmp_path / "bad.toml"
    bad.write_text('task = "flower"\n[env]\nflower__frequency_hz = -1.0\n')
    with pytest.raises(ConfigError, match=r"flower\.frequency_hz"):
        load_config(bad)


class _ZeroModel:
    """A 'policy' that always commands the trim (zero action)."""

    def __init__(self, action_dim: int) -> None:
        self.action_dim = action_dim

    def predict(self, obs, deterministic=True):
        return np.zeros((len(obs), self.action_dim), dtype=np.float32), None


def test_the_periodic_evaluation_runs_on_the_flower_task() -> None:
    """With the trim action in calm air the moth stays near its start at first, while the
    flower moves: on the flower task the error is against the flower (the default stimulus
    starts 0.30 R from the head), on the hover it is the moth's own drift."""
    from hawkmoth_gym.training import run_evaluation

    base = {
        "eval": {"gust": ["none"], "episodes": 1, "disturbances": False},
        "competence": {"enabled": False},  # the default criterion needs severe gusts
    }
    scores = {}
    for task in ("hover", "flower"):
        cfg = load_config(SMOKE, task=task, **base)
        cfg["eval"]["max_wingbeats"] = 3.0  # before the open-loop drift grows
        scores[task] = run_evaluation(_ZeroModel(7), None, cfg)
        assert scores[task]["task"] == task and scores[task]["episodes"] == 1
    hover, flower = scores["hover"], scores["flower"]
    assert hover["survival_rate"] == flower["survival_rate"] == 1.0
    assert hover["mean_rms_position_R"] < 0.1
    assert 0.2 < flower["mean_rms_position_R"] < 0.4
    assert flower["mean_rms_position_R_none"] == flower["mean_rms_position_R"]


def _assert_same(same_training_run, a: Path, b: Path) -> None:
    """The same run bit for bit (conftest's check) and the same training log."""
    same_training_run(a, b)
    la = json.loads((a / "training_log.json").read_text())
    lb = json.loads((b / "training_log.json").read_text())
    assert la["evaluations"] == lb["evaluations"] and la["rollouts"] == lb["rollouts"]


def test_a_seeded_flower_training_is_reproducible_and_resumes_exactly(
    tmp_path: Path, monkeypatch, same_training_run, model_tensors
) -> None:
    """Two runs of the same flower config and seed end with bit-identical parameters,
    optimiser state, normaliser statistics and evaluation logs; a run interrupted after
    its checkpoint and resumed ends the same (the flower's phase is part of the saved
    state); another seed differs."""
    pytest.importorskip("stable_baselines3", reason="training needs stable-baselines3")
    torch = pytest.importorskip("torch", reason="training needs torch")
    from stable_baselines3 import PPO

    from hawkmoth_gym import sb3
    from hawkmoth_gym.training import main as train_main

    threads = torch.get_num_threads()
    flower = {"task": "flower", "checkpoint": {"freq": 1024, "keep": 3}}
    a, b, c, cut = (tmp_path / n for n in ("a", "b", "c", "cut"))
    try:
        assert train_main(SMOKE, a, command=["test"], **flower) == 0
        assert train_main(SMOKE, b, command=["test"], **flower) == 0
        meta = json.loads((a / "meta.json").read_text())
        assert meta["task"] == "flower" and meta["env_id"] == "HawkmothFlowerTrack-v0"
        assert meta["total_env_steps"] == 2048
        # the policy was trained on the flower's 26 observations (the hover has 23)
        assert PPO.load(str(a / "model.zip"), device="cpu").observation_space.shape == (26,)
        evals = json.loads((a / "training_log.json").read_text())["evaluations"]
        assert evals and all(e["task"] == "flower" for e in evals)
        _assert_same(same_training_run, a, b)

        real = sb3.HawkmothSB3VecEnv.step_wait
        count = {"steps": 0}

        def interrupting(self):
            count["steps"] += self.num_envs
            if count["steps"] > 1024 + 8 * 20:
                raise KeyboardInterrupt
            return real(self)

        monkeypatch.setattr(sb3.HawkmothSB3VecEnv, "step_wait", interrupting)
        assert train_main(SMOKE, cut, command=["test"], **flower) == 130
        monkeypatch.undo()
        ckpt = cut / "checkpoints" / "step_0000001024"
        assert train_main(SMOKE, cut, ckpt, command=["test"], **flower) == 0
        _assert_same(same_training_run, a, cut)

        assert train_main(SMOKE, c, command=["test"], seed=1, **flower) == 0
        ta, tc = model_tensors(a / "model.zip"), model_tensors(c / "model.zip")
        assert any(not torch.equal(ta[k], tc[k]) for k in ta)
    finally:
        torch.set_num_threads(threads)


def test_shipped_policies_are_found_by_name() -> None:
    from hawkmoth_gym import resources

    names = resources.policy_names()
    assert "ppo_hover" in names
    for name in names:
        path = resources.policy_path(name)
        assert path.name == "model.zip" and path.is_file()
        for beside in ("meta.json", "README.md"):
            assert (path.parent / beside).is_file(), (name, beside)
        # a normaliser beside it, unless its record says it was trained without one
        if json.loads((path.parent / "meta.json").read_text()).get("vecnormalize", True):
            assert (path.parent / "vecnormalize.pkl").is_file(), name
    assert resources.policy_path() == resources.POLICY
    with pytest.raises(ConfigError, match="ppo_nonesuch") as err:
        resources.policy_path("ppo_nonesuch")
    assert err.value.field == "policy"
    assert "ppo_hover" in str(err.value)
