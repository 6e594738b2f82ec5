"""The shipped cruise policy (hawkmoth_gym/data/policies/ppo_cruise) against the baselines on
the seeded evaluation scenarios of hawkmoth_gym/cruise_eval.py (docs/forward.md): at every
gust level it survives at least as often as the open loop and the gain-scheduled LQR, with a
lower RMS forward-velocity error where they survive as often; in moderate gusts it also
survives more often than the softer LQR and tracks better. (In still air the softer LQR
survives more scenarios: docs/forward.md says so; it is not asserted either way.)"""

from __future__ import annotations

import pytest

from hawkmoth_gym.cruise_control import EVAL_GUSTS, EVAL_SEEDS, evaluate_cruise
from hawkmoth_gym.cruise_eval import POLICY_DIR, controllers, load_policy

pytestmark = pytest.mark.full

pytest.importorskip("stable_baselines3")


@pytest.mark.skipif(not (POLICY_DIR / "model.zip").exists(), reason="no shipped cruise policy")
def test_the_shipped_policy_beats_the_scheduled_lqr_and_the_open_loop() -> None:
    acts = controllers(load_policy())
    table = evaluate_cruise(acts, gusts=EVAL_GUSTS, seeds=EVAL_SEEDS)["table"]
    ppo = table["ppo"]
    for g in EVAL_GUSTS:
        for name in ("open_loop", "scheduled_lqr"):
            rows = table[name][g]
            assert ppo[g]["survival"] >= rows["survival"], (g, name, ppo[g], rows)
            if rows["survival"] == ppo[g]["survival"]:
                assert ppo[g]["rms_speed_error_mps"] < rows["rms_speed_error_mps"], (g, name)
    soft = table["scheduled_lqr_soft"]["moderate"]
    assert ppo["moderate"]["survival"] > soft["survival"]
    assert ppo["moderate"]["rms_speed_error_mps"] < soft["rms_speed_error_mps"]
