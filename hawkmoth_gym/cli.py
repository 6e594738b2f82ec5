"""The ``hawkmoth`` command line (also ``python -m hawkmoth_gym``).

The subcommands and their options follow the command-line contract of the project
(shared/spec/CLI.md). The analysis subcommands come from the stage registry
(:data:`hawkmoth_gym.stages.STAGES`: each stage's options, ``--json`` and ``--plot``);
``train``, ``report`` and ``bench`` are added here. Each handler takes the parsed
arguments and returns the process exit code.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from . import ConfigError, HawkmothError, __version__
from .stages import STAGES
from .stages.base import Stage, add_output_options, run_command, takes_model

#: Exit code when the core raised a :class:`~hawkmoth_gym.HawkmothError`.
EXIT_ERROR = 1
#: Exit code of invalid input (a ConfigError: an unknown --set key, …), as argparse's.
EXIT_USAGE = 2

Handler = Callable[[argparse.Namespace], int]


def _bench(args: argparse.Namespace) -> int:
    from .bench import main as bench_main

    bench_main(
        json_path=args.json,
        threads=args.threads,
        min_time=args.min_time,
        repeats=args.repeats,
        gust=args.gust,
    )
    return 0


def _train(args: argparse.Namespace) -> int:
    from .training import run_from_args

    return int(run_from_args(args))


def _report(args: argparse.Namespace) -> int:
    from .report import main as report_main

    return int(report_main(out_dir=args.out, policy=args.policy, seed=args.seed))


def _stage_handler(stage: Stage) -> Handler:
    if stage.main is not None:
        return stage.main
    return lambda args: run_command(stage, args)


def _add_stage(sub: argparse._SubParsersAction, stage: Stage) -> None:
    parser = sub.add_parser(stage.name, help=stage.help, description=stage.description)
    if stage.add_arguments is not None:
        stage.add_arguments(parser)
    add_output_options(parser, model=takes_model(stage))
    parser.set_defaults(handler=_stage_handler(stage))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hawkmoth``, with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="hawkmoth",
        description=(
            "Flight dynamics of the hovering hawkmoth Manduca sexta: hover trim, passive "
            "damping, disturbance modes, Floquet stability, PPO training, controller evaluation, "
            "the report and simulator throughput."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    for stage in STAGES:
        if stage.command:
            _add_stage(sub, stage)

    train = sub.add_parser(
        "train",
        help="train a PPO hover controller (stable-baselines3)",
        description="Train a PPO hover controller from a TOML config (training/configs/).",
    )
    from .training import add_arguments as add_training_arguments

    add_training_arguments(train)
    train.set_defaults(handler=_train)

    report = sub.add_parser(
        "report",
        help="run every analysis and the controller evaluation, write results/REPORT.md",
        description=(
            "Trim, damping, modes, Floquet, cycle-averaged model and the open-loop / LQR / "
            "PPO evaluation, with tables and figures, into OUT/REPORT.md."
        ),
    )
    report.add_argument(
        "--out", type=Path, default=Path("results"), help="output directory (default: %(default)s)"
    )
    report.add_argument(
        "--policy",
        type=Path,
        default=None,
        help="PPO policy .zip to evaluate (default: the shipped training/policies/ one)",
    )
    report.add_argument("--seed", type=int, default=0, help="seed of the evaluation scenarios")
    report.set_defaults(handler=_report)

    from .scale import grid as grid_cmd
    from .scale import sweep as sweep_cmd

    for name, module, help_text, description in (
        (
            "grid",
            grid_cmd,
            "an analysis over a grid of model parameters (in-process or on Ray)",
            "A parametric study: trim, floquet, damping or modes at every combination of "
            "--param KEY=START:STOP:STEP model overrides, with a stability map.",
        ),
        (
            "sweep",
            sweep_cmd,
            "PPO training over a grid of config settings (in-process or Ray Tune)",
            "A seed / hyperparameter sweep of `hawkmoth train`: one trial per setting and "
            "sample, a summary table, JSON and figures.",
        ),
    ):
        command = sub.add_parser(name, help=help_text, description=description)
        module.add_arguments(command)
        command.set_defaults(handler=module.main)

    bench = sub.add_parser(
        "bench",
        help="throughput of the simulator and the environments on this machine",
        description="Throughput of the simulator and the environments on this machine.",
    )
    bench.add_argument(
        "--json",
        metavar="PATH",
        type=Path,
        help="also write the machine-readable result to PATH",
    )
    bench.add_argument(
        "--threads",
        type=int,
        default=None,
        help="threads of the vector env's pool (default: the CPUs available)",
    )
    bench.add_argument(
        "--min-time",
        type=float,
        default=1.0,
        help="seconds per timing (best of --repeats) (default: %(default)s)",
    )
    bench.add_argument("--repeats", type=int, default=3, help="timings per figure")
    bench.add_argument(
        "--gust", default="none", help="gust level of the environments (default: %(default)s)"
    )
    bench.set_defaults(handler=_bench)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hawkmoth``; returns the process exit code."""
    args = build_parser().parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except HawkmothError as err:
        print(f"hawkmoth {args.command}: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_USAGE if isinstance(err, ConfigError) else EXIT_ERROR


if __name__ == "__main__":
    raise SystemExit(main())
