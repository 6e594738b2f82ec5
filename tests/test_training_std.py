"""The training's exploration bound (``ppo.log_std_final``) and the reward's survival term
(``env.reward__survival``) the fast recipe uses: the bound's schedule, its config checks,
that a run keeps the policy's log std under it, and the term's reward."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym.training_config import TrainingConfigError, load_config, log_std_bound

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "hawkmoth_gym" / "data" / "configs" / "smoke.toml"


def test_the_bound_falls_linearly_from_the_initial_log_std_and_holds_at_the_end() -> None:
    cfg = load_config(SMOKE, ppo={"log_std_init": -1.0, "log_std_final": -3.0})
    n = cfg["total_timesteps"]
    assert log_std_bound(cfg, 0) == -1.0
    assert log_std_bound(cfg, n // 2) == pytest.approx(-2.0, abs=1e-12)
    assert log_std_bound(cfg, n) == -3.0
    assert log_std_bound(cfg, 10 * n) == -3.0
    # off by default: no bound
    assert log_std_bound(load_config(SMOKE), n) is None


@pytest.mark.parametrize("bad", ["low", True, math.inf, math.nan])
def test_a_bound_that_is_not_a_finite_number_is_refused(bad) -> None:
    with pytest.raises(TrainingConfigError, match=r"ppo\.log_std_final"):
        load_config(SMOKE, ppo={"log_std_final": bad})


def test_a_run_keeps_the_log_std_under_the_bound(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3", reason="training needs stable-baselines3")
    torch = pytest.importorskip("torch", reason="training needs torch")
    import zipfile

    from hawkmoth_gym.training import main as train_main

    out = tmp_path / "run"
    threads = torch.get_num_threads()
    try:
        # the bound at the last rollout (1024 of 2048 steps): -1 + (-4 + 1) / 2 = -2.5
        code = train_main(
            SMOKE, out, command=["test"], ppo={"log_std_init": -1.0, "log_std_final": -4.0}
        )
    finally:
        torch.set_num_threads(threads)
    assert code == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["config"]["ppo"]["log_std_final"] == -4.0
    with zipfile.ZipFile(out / "model.zip") as z, z.open("policy.pth") as f:
        state = torch.load(f, map_location="cpu")
    # clamped to -2.5 before the last rollout; its two epochs of updates (lr ≤ 3e-4,
    # Adam steps of about lr each) move it by far less than 0.05 more
    assert float(state["log_std"].max()) <= -2.5 + 0.05


def test_the_survival_term_adds_a_constant_to_every_step() -> None:
    from hawkmoth_gym.env import HawkmothHoverEnv

    plain = HawkmothHoverEnv(gust="moderate", max_wingbeats=5)
    bonus = HawkmothHoverEnv(gust="moderate", max_wingbeats=5, reward__survival=0.25)
    plain.reset(seed=4)
    bonus.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(8):
        a = rng.uniform(-0.3, 0.3, plain.action_space.shape)
        o1, r1, *_ = plain.step(a)
        o2, r2, *_ = bonus.step(a)
        np.testing.assert_array_equal(o1, o2)  # the flight is the same
        # the same bounded reward in (0, 1], 0.25 on top (float addition: exact to 1 ulp)
        assert r2 == pytest.approx(r1 + 0.25, rel=0, abs=1e-15)
    # the default leaves the configuration as it was (and its fingerprint)
    assert "survival" not in plain.config["reward"]
