"""The cruise training recipe (training/cruise.toml, ``make train-cruise``): checked keys,
and the same recipe trains the same network bit for bit."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hawkmoth_gym.cruise_eval import POLICY_DIR, load_recipe, train_recipe
from hawkmoth_gym.errors import TrainingConfigError

RECIPE = Path(__file__).resolve().parents[1] / "training" / "cruise.toml"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "r.toml"
    p.write_text(text)
    return p


GOOD = """seed = 0
[ppo]
n_steps = 16
batch_size = 32
n_epochs = 1
policy_kwargs = { net_arch = [8], log_std_init = -1.5 }
[[stages]]
env_steps = 64
gusts = ["none", "moderate"]
"""


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (GOOD.replace("seed = 0", "seed = 0.5"), "seed"),
        ("bogus = 1\n" + GOOD, "bogus"),
        (GOOD.replace("n_epochs = 1", "n_epochs = 1\nverbose = 2"), "ppo.verbose"),
        (GOOD.replace("log_std_init", "ortho_init = false, log_std_init"), "ppo.policy_kwargs"),
        (GOOD.replace("env_steps = 64", "env_steps = 0"), "stages[0].env_steps"),
        (GOOD.replace('gusts = ["none", "moderate"]', "gusts = []"), "stages[0].gusts"),
        (GOOD + '[[stages]]\nenv_steps = 64\ngusts = ["none"]\n', "stages[1].gusts"),
        (GOOD.replace("[[stages]]\nenv_steps = 64\n", "[[stages]]\n"), "stages[0]"),
        (GOOD.split("[[stages]]")[0], "stages"),
        ("seed = 0\n[[stages]]\nenv_steps = 1\ngusts = ['none']\n", "ppo"),
        ("seed = [", "recipe"),
    ],
)
def test_a_bad_recipe_names_its_key(tmp_path: Path, text: str, field: str) -> None:
    with pytest.raises(TrainingConfigError, match=re.escape(f"`{field}")):
        load_recipe(_write(tmp_path, text))


def test_the_shipped_recipe_loads() -> None:
    r = load_recipe(RECIPE)
    assert r["stages"] and all(len(s["gusts"]) == len(r["stages"][0]["gusts"]) for s in r["stages"])


def test_the_shipped_policy_is_the_shipped_recipe() -> None:
    """The policy's training record holds the recipe it was trained with: training/cruise.toml
    as it is (a changed recipe without a retrained policy fails here)."""
    meta = json.loads((POLICY_DIR / "meta.json").read_text())
    assert meta["recipe"] == load_recipe(RECIPE)
    assert meta["env_steps"] >= sum(s["env_steps"] for s in meta["recipe"]["stages"])


def test_the_same_recipe_trains_the_same_network(tmp_path: Path) -> None:
    """Two trainings of one recipe (two stages, a reward override) give the same parameters to
    the last bit; another seed gives others (the hash sees the difference)."""
    pytest.importorskip("stable_baselines3")
    text = GOOD.replace("seed = 0", "seed = 0\n[env]\nreward = { survival = 0.5 }") + (
        '[[stages]]\nenv_steps = 32\ngusts = ["moderate", "moderate"]\n'
    )
    recipe = load_recipe(_write(tmp_path, text))
    _, a = train_recipe(recipe, out=tmp_path / "a")
    _, b = train_recipe(recipe)
    assert a["parameters_sha256"] == b["parameters_sha256"]
    assert a["env_steps"] == 96 and [s["env_steps_after"] for s in a["stages"]] == [64, 96]
    saved = json.loads((tmp_path / "a" / "meta.json").read_text())
    assert saved["parameters_sha256"] == a["parameters_sha256"]
    assert (tmp_path / "a" / "model.zip").is_file()
    other = dict(recipe, seed=1)
    _, c = train_recipe(other)
    assert c["parameters_sha256"] != a["parameters_sha256"]
