"""The ``evaluate`` stage: one controller on the seeded scenario set
(:mod:`hawkmoth_gym.evaluate`), against the open loop in the figures."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import evaluate as analysis
from ..evaluate import EPISODES_PER_LEVEL, MAX_WINGBEATS
from .base import Stage, run_command


@dataclass(frozen=True)
class Config:
    """What ``hawkmoth evaluate`` runs."""

    #: ``open-loop``, ``lqr`` or a saved PPO policy ``PATH.zip``
    #: (:func:`hawkmoth_gym.controllers.make_controller`).
    controller: str = "open-loop"
    #: Seeded random-gust episodes per gust level.
    episodes_per_level: int = EPISODES_PER_LEVEL
    #: Seed of the scenario set.
    seed: int = 0
    #: Episode length, wingbeats.
    max_wingbeats: float = MAX_WINGBEATS
    #: Threads of the batch (default: the CPUs available).
    threads: int | None = None
    #: Also run the open loop on the same scenarios, for the figures.
    figures: bool = False
    #: A progress bar on stderr.
    progress: bool = True


@dataclass
class Result:
    """The controller's :class:`~hawkmoth_gym.evaluate.Evaluation`, and the open loop's
    when the figures compare with it."""

    evaluation: analysis.Evaluation
    others: dict[str, analysis.Evaluation] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        name = self.evaluation.controller
        return {f"evaluate_{name}": json.dumps(self.evaluation.to_json(), indent=2)}

    def _all(self) -> dict[str, analysis.Evaluation]:
        return {self.evaluation.controller: self.evaluation, **self.others}

    def table(self) -> str:
        text = analysis.format_table(self.evaluation)
        if self.others:
            text += "\n\n" + analysis.comparison_table(self._all())
        return text

    def plot(self, out_dir: Path) -> list[Path]:
        self.figures = analysis.write_figures(self._all(), out_dir)
        return self.figures

    def markdown(self, out_dir: Path) -> list[str]:
        return ["```", self.table(), "```", ""]

    def exit_code(self) -> int:
        return 0


def one_thread_for_torch() -> None:
    """A PPO policy is a small MLP: one torch thread is fastest (and repeats bit for bit)."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def run(config: Config = Config(), inputs: Mapping[str, Any] | None = None) -> Result:
    """Evaluates ``config.controller`` (and the open loop, with ``config.figures``).

    Raises:
        FileNotFoundError: a policy file that does not exist.
        ImportError: a policy without the training stack installed.
    """
    from ..controllers import OpenLoopController, make_controller

    ctrl = make_controller(config.controller)
    one_thread_for_torch()
    scenarios = analysis.scenario_set(config.episodes_per_level, config.seed)
    settings: dict[str, Any] = {
        "scenarios": scenarios,
        "episodes_per_level": config.episodes_per_level,
        "seed": config.seed,
        "max_wingbeats": config.max_wingbeats,
        "threads": config.threads,
    }
    ev = analysis.evaluate_controller(ctrl, config.controller, progress=config.progress, **settings)
    others = {}
    if config.figures and config.controller != "open-loop":
        others["open-loop"] = analysis.evaluate_controller(
            OpenLoopController(), "open-loop", **settings
        )
    return Result(ev, others)


#: The controller names of the hover task (``--task hover``).
HOVER_CONTROLLERS: tuple[str, ...] = ("open-loop", "lqr", "ppo")


def _controller(value: str) -> str:
    """``--controller`` of ``evaluate``: ``open-loop``, ``lqr``, ``ppo`` (the policy
    packaged with the wheel) or a policy ``PATH.zip``; for ``--task cruise`` also
    ``lqr-soft``, ``all`` and a comma-separated list (checked per task by :func:`main`)."""
    from .cruise import CRUISE_CONTROLLERS

    names = [v.strip() for v in value.split(",")] if "," in value else [value]
    known = {*HOVER_CONTROLLERS, *CRUISE_CONTROLLERS, "all"}
    if names and all(n in known or (n.endswith(".zip") and n != ".zip") for n in names):
        return value
    raise argparse.ArgumentTypeError(
        f"expected 'open-loop', 'lqr', 'ppo' or a saved policy PATH.zip (cruise: also "
        f"'lqr-soft', 'all' or a comma-separated list), got {value!r}"
    )


#: Most seeded episodes per gust level (the scenario list is built before the first).
MAX_EPISODES_PER_LEVEL = 100_000


def _episodes(value: str) -> int:
    """``--episodes-per-level``: an integer in [0, MAX_EPISODES_PER_LEVEL]."""
    text = value.strip()
    # decimal digits only (int() also takes "1_0"), and never a 10**26-digit conversion
    if not (text.lstrip("+-").isdigit() and len(text) <= 20):
        if text.lstrip("+-").isdigit():
            raise argparse.ArgumentTypeError(
                f"must be at most {MAX_EPISODES_PER_LEVEL}, got {text[:30]}…"
            )
        raise argparse.ArgumentTypeError(f"expected an integer, got {value[:40]!r}")
    n = int(text)
    if not 0 <= n <= MAX_EPISODES_PER_LEVEL:
        raise argparse.ArgumentTypeError(
            f"must be at least 0 and at most {MAX_EPISODES_PER_LEVEL}, got {value.strip()[:30]}"
        )
    return n


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--task",
        choices=("hover", "cruise"),
        default="hover",
        help="hover: the hover scenarios (disturbance sets and random gusts); cruise: "
        "HawkmothCruise-v0's seeded command profiles in still air and moderate gusts "
        "(default: %(default)s)",
    )
    parser.add_argument(
        "--controller",
        type=_controller,
        default=None,
        metavar="open-loop|lqr|ppo|PATH.zip",
        help="the controller to evaluate: open loop, LQR, the shipped PPO policy (ppo), or "
        "a saved PPO policy (required for the hover task); with --task cruise also "
        "lqr-soft, a comma-separated list, or all (the default there)",
    )
    parser.add_argument(
        "--episodes-per-level",
        type=_episodes,
        default=None,
        help=f"seeded episodes per gust level (default: {EPISODES_PER_LEVEL}; cruise: 32)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the scenario set (default: 0; cruise: the first scenario seed, 1000)",
    )


def config_from_args(args: argparse.Namespace) -> Config:
    return Config(
        controller=args.controller,
        episodes_per_level=(
            EPISODES_PER_LEVEL if args.episodes_per_level is None else args.episodes_per_level
        ),
        seed=0 if args.seed is None else args.seed,
        figures=args.plot is not None,
    )


def main(args: argparse.Namespace) -> int:
    """``hawkmoth evaluate``: exit code 2 (a user error) for a missing policy, 1 without
    the training stack, each with the reason on one line of stderr. ``--task cruise``
    runs :mod:`hawkmoth_gym.stages.cruise` instead."""
    from .cruise import STAGE as CRUISE

    task = getattr(args, "task", "hover")
    if task == "hover":
        c = args.controller
        if c is None or "," in c or (c not in HOVER_CONTROLLERS and not c.endswith(".zip")):
            got = "none" if c is None else repr(c)
            print(
                f"hawkmoth evaluate: --controller: the hover task takes one of open-loop, "
                f"lqr, ppo or PATH.zip, got {got}",
                file=sys.stderr,
            )
            return 2
    try:
        return run_command(CRUISE if task == "cruise" else STAGE, args)
    except FileNotFoundError as err:
        print(f"hawkmoth evaluate: {err}", file=sys.stderr)
        return 2
    except ImportError as err:
        print(f"hawkmoth evaluate: {err}", file=sys.stderr)
        return 1


STAGE = Stage(
    name="evaluate",
    help="open-loop against closed-loop stability on the same scenarios",
    description=(
        "Run a controller on the six disturbance sets and on seeded random-gust "
        "episodes at each gust level; --task cruise: the cruise controllers on "
        "HawkmothCruise-v0's seeded command profiles (docs/forward.md)."
    ),
    run=run,
    config=Config,
    add_arguments=add_arguments,
    config_from_args=config_from_args,
    main=main,
)
