"""Files shipped inside the package (``hawkmoth_gym/data/``, so in every wheel): the
trained PPO policies and the training configurations.

- ``data/policies/<name>/``: ``model.zip`` (stable-baselines3 PPO), ``vecnormalize.pkl``
  (its observation normalisation), ``meta.json`` (its training record, with the config and
  so its ``task``) and a README. ``ppo_hover`` (``HawkmothHover-v0``) is the one
  ``hawkmoth evaluate --controller ppo`` and ``hawkmoth report`` use; ``ppo_flower`` tracks
  the flower of ``HawkmothFlowerTrack-v0``; ``ppo_hover_abdomen`` and ``ppo_flower_abdomen``
  are the same two with the action set ``abdomen`` (abdomen flexion as a second actuator,
  ``action_set`` in their ``meta.json``). :func:`policy_path` finds one by name,
  :func:`policy_names` lists them.
- ``data/configs/*.toml``: the configurations of ``hawkmoth train`` (``default`` trained the
  shipped policy; ``smoke`` is a seconds-long run); ``hawkmoth train --config NAME`` takes
  one by name.
- ``data/rl_zoo3/hyperparams.yml``: rl-zoo3 hyperparameters (``--conf-file``).

In a source checkout these are the files of the repository (there is one copy of each).
"""

from __future__ import annotations

from pathlib import Path

from .errors import config_error

#: The package's data directory.
DATA_DIR = Path(__file__).resolve().parent / "data"
#: The directory of the shipped policies (one sub-directory each).
POLICIES_DIR = DATA_DIR / "policies"
#: The shipped PPO hover policy's directory.
POLICY_DIR = POLICIES_DIR / "ppo_hover"
#: The shipped PPO hover policy.
POLICY = POLICY_DIR / "model.zip"
#: The training configurations' directory.
CONFIG_DIR = DATA_DIR / "configs"
#: rl-zoo3 hyperparameters for HawkmothHover-v0 (``--conf-file``; docs/ecosystem.md).
RL_ZOO3_HYPERPARAMS = DATA_DIR / "rl_zoo3" / "hyperparams.yml"


def config_names() -> list[str]:
    """Names of the shipped training configurations (``default``, ``smoke``, …)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))


def training_config(value: str | Path) -> Path:
    """``value`` as a training-config path: an existing file as given, else the shipped
    config of that name (``default`` or ``default.toml``). FileNotFoundError naming both
    otherwise."""
    path = Path(value)
    if path.is_file():
        return path
    name = path.name[:-5] if path.name.endswith(".toml") else path.name
    if path.parent == Path("."):
        shipped = CONFIG_DIR / f"{name}.toml"
        if shipped.is_file():
            return shipped
    raise FileNotFoundError(
        f"no training config {str(value)!r}: not a file, and not one of the shipped configs "
        f"({', '.join(config_names())})"
    )


def policy_names() -> list[str]:
    """Names of the shipped policies (``ppo_hover``, ``ppo_flower``, …): the directories of
    ``data/policies`` that hold a ``model.zip``."""
    if not POLICIES_DIR.is_dir():
        return []
    return sorted(p.name for p in POLICIES_DIR.iterdir() if (p / "model.zip").is_file())


def policy_path(name: str = "ppo_hover") -> Path:
    """The ``model.zip`` of the shipped policy ``name`` (``vecnormalize.pkl`` and
    ``meta.json`` lie beside it; ``hawkmoth_gym.controllers.PPOController.load`` takes the
    path). ``ppo_hover`` flies ``HawkmothHover-v0`` (23 observations), ``ppo_flower``
    ``HawkmothFlowerTrack-v0`` (26); the ``*_abdomen`` ones the same tasks with the action
    set ``abdomen`` (25 and 28). Any other name is a :class:`hawkmoth_gym.ConfigError`
    naming the field ``policy`` and listing the shipped ones."""
    names = policy_names()
    if not isinstance(name, str) or name not in names:
        raise config_error(
            "policy", f"no shipped policy {name!r} (shipped: {', '.join(names) or 'none'})"
        )
    return POLICIES_DIR / name / "model.zip"
