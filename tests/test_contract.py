"""The CLI JSON contract checker (shared/spec/CLI.md) on real and broken documents."""

from __future__ import annotations

import json

import pytest

from hawkmoth_gym import contract
from hawkmoth_gym.analyses import trim


def test_a_real_trim_result_conforms_and_a_broken_one_names_the_key() -> None:
    data = json.loads(json.dumps(trim.public(trim.run_trim())))
    assert contract.missing_keys("trim", data) == []
    del data["peak_to_peak"]["pitch_deg"]
    del data["residual"]
    assert contract.missing_keys("trim", data) == ["residual"]
    data["residual"] = 0.0
    assert contract.missing_keys("trim", data) == ["peak_to_peak.pitch_deg"]


def test_nested_lists_are_checked_entry_by_entry() -> None:
    doc = {
        "controller": "lqr",
        "scenarios": [
            {"name": "a", "survived_wingbeats": 1.0, "survived": False, "rms_position_R": 0.1},
        ],
        "summary": {"survival_rate": 0.0},
    }
    assert contract.missing_keys("evaluate", doc) == [
        "scenarios[0].max_tilt_deg",
        "summary.mean_survived_wingbeats",
    ]
    assert contract.missing_keys("modes", {"modes": {}})[0] == "modes.lateral_1"


def test_an_unknown_subcommand_is_an_error() -> None:
    with pytest.raises(ValueError, match="no JSON contract"):
        contract.missing_keys("fly", {})
