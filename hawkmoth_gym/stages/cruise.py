"""The cruise evaluation as a stage: ``hawkmoth evaluate --task cruise``.

The controllers of ``HawkmothCruise-v0`` (the open loop, the gain-scheduled LQR and its
softer variant, a PPO policy) on the seeded cruise scenarios of
:mod:`hawkmoth_gym.cruise_control` (gust level × seed, each seed its own command profile),
per controller and level the RMS forward-velocity error and the survival
(docs/forward.md). Not a report section: a subcommand option only.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import PolicyMismatchError, config_error
from .base import Stage

#: The controllers ``--controller`` may name for the cruise task, in the table's order, and
#: their keys in the JSON (``PATH.zip``, a saved policy, is keyed ``ppo`` too).
CRUISE_CONTROLLERS: dict[str, str] = {
    "open-loop": "open_loop",
    "lqr": "scheduled_lqr",
    "lqr-soft": "scheduled_lqr_soft",
    "ppo": "ppo",
}
#: Seeded scenarios per gust level by default (32 resolve survival to 1/32).
DEFAULT_SEEDS_PER_LEVEL = 32
#: The first scenario seed by default (seeds ``seed … seed + n − 1``).
DEFAULT_FIRST_SEED = 1000


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth evaluate --task cruise`` runs."""

    #: Controller names (keys of :data:`CRUISE_CONTROLLERS`, or one ``PATH.zip``).
    controllers: tuple[str, ...] = tuple(CRUISE_CONTROLLERS)
    #: Seeded scenarios per gust level.
    seeds_per_level: int = DEFAULT_SEEDS_PER_LEVEL
    #: The first scenario seed.
    seed: int = DEFAULT_FIRST_SEED
    #: Gust levels.
    gusts: tuple[str, ...] = ("none", "moderate")
    #: A progress bar on stderr.
    progress: bool = True


def parse_controllers(value: str) -> tuple[str, ...]:
    """``--controller`` of the cruise task: ``all``, or a comma-separated list of
    ``open-loop``, ``lqr``, ``lqr-soft``, ``ppo`` (the shipped cruise policy) and at most
    one saved policy ``PATH.zip`` (instead of ``ppo``); a :class:`PolicyMismatchError`
    naming ``controller`` otherwise."""
    if value.strip() == "all":
        return tuple(CRUISE_CONTROLLERS)
    names = tuple(v.strip() for v in value.split(",") if v.strip())
    if not names:
        raise PolicyMismatchError(f"--controller: no controller named in {value!r}")
    for n in names:
        if n not in CRUISE_CONTROLLERS and not n.endswith(".zip"):
            raise PolicyMismatchError(
                f"--controller: {n!r} is not a cruise controller; expected 'all' or a "
                f"comma-separated list of {', '.join(CRUISE_CONTROLLERS)} or PATH.zip"
            )
    policies = [n for n in names if n == "ppo" or n.endswith(".zip")]
    if len(policies) > 1:
        raise PolicyMismatchError(f"--controller: at most one policy, got {policies}")
    if len(set(names)) != len(names):
        raise PolicyMismatchError(f"--controller: a controller named twice in {value!r}")
    return names


def _check_policy(model: Any, path: str) -> None:
    """A PPO model whose spaces are not the default cruise env's: PolicyMismatchError."""
    from ..cruise import HawkmothCruiseEnv

    env = HawkmothCruiseEnv()
    try:
        want_obs, want_act = env.observation_space.shape, env.action_space.shape
    finally:
        env.close()
    got_obs = getattr(model.observation_space, "shape", None)
    got_act = getattr(model.action_space, "shape", None)
    if got_obs != want_obs or got_act != want_act:
        raise PolicyMismatchError(
            f"--controller: the policy {path} has observation {got_obs} and action "
            f"{got_act}; the cruise env has {want_obs} and {want_act}"
        )


def _acts(names: Sequence[str]) -> dict[str, Any]:
    from .. import cruise_eval

    policy = None
    for n in names:
        if n == "ppo" or n.endswith(".zip"):
            path = cruise_eval.POLICY_DIR / "model.zip" if n == "ppo" else Path(n)
            if not path.is_file():
                raise FileNotFoundError(f"--controller: no saved policy at {path}")
            policy = cruise_eval.load_policy(path)
            _check_policy(policy, str(path))
    baselines = [CRUISE_CONTROLLERS[n] for n in names if n in CRUISE_CONTROLLERS and n != "ppo"]
    acts = cruise_eval.controllers(policy, baselines)
    # in the order asked for
    return {key: acts[key] for key in (CRUISE_CONTROLLERS.get(n, "ppo") for n in names)}


@dataclass
class CruiseResult:
    """The evaluation's dict (:func:`hawkmoth_gym.cruise_eval.evaluation`) and the
    controllers, for the figure."""

    data: dict[str, Any]
    acts: dict[str, Any] = field(repr=False, default_factory=dict)
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        return {"evaluate_cruise": json.dumps(self.data, indent=1)}

    def table(self) -> str:
        from ..cruise_eval import format_table

        return format_table(self.data)

    def plot(self, out_dir: Path) -> list[Path]:
        from ..cruise_eval import write_figures

        self.figures = write_figures(self.data, self.acts, Path(out_dir))
        return self.figures

    def markdown(self, out_dir: Path) -> list[str]:
        return ["```", self.table(), "```", ""]

    def exit_code(self) -> int:
        return 0


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> CruiseResult:
    """Evaluates ``config.controllers`` on the seeded cruise scenarios.

    Raises:
        PolicyMismatchError: an unknown controller, or a policy of other spaces.
        FileNotFoundError: a policy file that does not exist.
        ImportError: a policy without the training stack installed.
    """
    from ..cruise_eval import evaluation

    if config.seeds_per_level < 1:
        raise config_error(
            "seeds_per_level",
            f"(--episodes-per-level) must be at least 1, got {config.seeds_per_level}",
        )
    if not 0 <= config.seed <= 2**63 - config.seeds_per_level:
        raise config_error("seed", f"(--seed) must be in [0, 2**63 - seeds), got {config.seed}")
    acts = _acts(config.controllers)
    seeds = [config.seed + i for i in range(config.seeds_per_level)]
    policy = [n for n in config.controllers if n == "ppo" or n.endswith(".zip")]
    data = evaluation(
        acts, seeds, config.gusts, progress=config.progress, policy=policy[0] if policy else None
    )
    return CruiseResult(data, acts)


def config_from_args(args: argparse.Namespace) -> Config:
    return Config(
        controllers=parse_controllers(args.controller or "all"),
        seeds_per_level=(
            DEFAULT_SEEDS_PER_LEVEL
            if args.episodes_per_level is None
            else int(args.episodes_per_level)
        ),
        seed=DEFAULT_FIRST_SEED if args.seed is None else int(args.seed),
    )


STAGE = Stage(
    name="evaluate",
    help="the cruise controllers on the seeded cruise scenarios",
    description="hawkmoth evaluate --task cruise",
    run=run,
    config=Config,
    config_from_args=config_from_args,
    command=False,
)

__all__ = [
    "CRUISE_CONTROLLERS",
    "STAGE",
    "Config",
    "CruiseResult",
    "parse_controllers",
    "run",
]
