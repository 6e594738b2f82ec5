"""The shipped cruise policy (hawkmoth_gym/data/policies/ppo_cruise, trained by
training/cruise.toml) against every baseline on the seeded evaluation scenarios of
``hawkmoth evaluate --task cruise`` (32 seeds per level, docs/forward.md): at both gust
levels it survives at least as often as the open loop, the scheduled LQR and the softer
LQR, and tracks the commanded speed with a lower RMS error than each of them over the
control steps both flew in each episode (an open loop that falls after 36 / 12 wingbeats on
average is judged on those wingbeats only by the plain RMS, so the plain RMS is compared only
against the LQRs, which fly most of the horizon)."""

from __future__ import annotations

import pytest

from hawkmoth_gym.cruise_control import EVAL_GUSTS, EVAL_SEEDS, evaluate_cruise
from hawkmoth_gym.cruise_eval import BASELINES, POLICY_DIR, controllers, load_policy

pytestmark = pytest.mark.full

pytest.importorskip("stable_baselines3")


@pytest.mark.skipif(not (POLICY_DIR / "model.zip").exists(), reason="no shipped cruise policy")
def test_the_shipped_policy_beats_every_baseline_at_both_levels() -> None:
    acts = controllers(load_policy())
    assert len(EVAL_SEEDS) == 32
    table = evaluate_cruise(acts, gusts=EVAL_GUSTS, seeds=EVAL_SEEDS)["table"]
    ppo = table["ppo"]
    for g in EVAL_GUSTS:
        for name in BASELINES:
            rows = table[name][g]
            assert ppo[g]["survived"] >= rows["survived"], (g, name, ppo[g], rows)
            common = rows["common_horizon"]
            assert common["reference"] == "ppo"
            assert common["reference_rms_speed_error_mps"] < common["rms_speed_error_mps"], (
                g,
                name,
                common,
            )
            if name != "open_loop":
                assert ppo[g]["rms_speed_error_mps"] < rows["rms_speed_error_mps"], (g, name)
    # and it flies every still-air scenario to the time limit
    assert ppo["none"]["survived"] == len(EVAL_SEEDS)
