"""The ``hawkmoth`` command line (also ``python -m hawkmoth_gym``).

The subcommands and their options follow the command-line contract of the project
(shared/spec/CLI.md). The analysis subcommands come from the stage registry
(:data:`hawkmoth_gym.stages.STAGES`: each stage's options, ``--json`` and ``--plot``);
``train``, ``report`` and ``bench`` are added here. Each handler takes the parsed
arguments and returns the process exit code.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import HawkmothError, __version__
from .stages import STAGES
from .stages.base import Stage, add_output_options, run_command, takes_model

#: Exit code when the computation failed (e.g. a diverged simulation, a solver that did
#: not converge: a :class:`~hawkmoth_gym.HawkmothError` that is not a user error).
EXIT_ERROR = 1
#: Exit code of a user error (bad option, config, input file, output path): one line on
#: stderr, no traceback. argparse uses the same code for malformed command lines.
EXIT_USAGE = 2
#: Exit code after Ctrl-C (128 + SIGINT), with no partial output file.
EXIT_INTERRUPTED = 130

Handler = Callable[[argparse.Namespace], int]


def _bench(args: argparse.Namespace) -> int:
    from .bench import main as bench_main

    budget = (
        {"min_time": 0.05, "repeats": 1, "sizes": (1, 8, 64)}
        if args.quick
        else {"min_time": args.min_time, "repeats": args.repeats}
    )
    bench_main(json_path=args.json, threads=args.threads, gust=args.gust, **budget)
    return 0


def _train(args: argparse.Namespace) -> int:
    from .training import run_from_args

    return int(run_from_args(args))


def _report(args: argparse.Namespace) -> int:
    from .report import main as report_main

    if args.policy is not None and not Path(args.policy).is_file():
        raise FileNotFoundError(f"--policy: no saved policy at {args.policy}")
    return int(report_main(out_dir=args.out, policy=args.policy, seed=args.seed))


def _stage_handler(stage: Stage) -> Handler:
    if stage.main is not None:
        return stage.main
    return lambda args: run_command(stage, args)


def _count(minimum: int) -> Callable[[str], int]:
    """An ``int`` option of at least ``minimum`` (argparse type)."""

    def parse(value: str) -> int:
        try:
            n = _strict_int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {value!r}") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {n}")
        return n

    return parse


def _seed(value: str) -> int:
    """A seed option: an integer in ``[0, 2**64)`` (argparse type)."""
    n = _count(0)(value)
    if n >= 2**64:
        raise argparse.ArgumentTypeError(f"must be below 2**64, got {n}")
    return n


def _positive_float(value: str) -> float:
    """A finite ``float`` option > 0 (argparse type)."""
    if value.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {value}")
    try:
        x = _strict_float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {value}")
    return x


_DIGITS = re.compile(r"[+-]?\d{1,30}")
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,3})?")


def _strict_int(value: str) -> int:
    """``type=int`` of every option: decimal digits only (``int`` also takes ``1_0`` and
    a number of a million digits)."""
    if not _DIGITS.fullmatch(value.strip()):
        raise ValueError(value)
    return int(value)


def _strict_float(value: str) -> float:
    """``type=float`` of every option: a finite decimal number (``float`` also takes
    ``nan``, ``inf`` and ``1_0``)."""
    x = float(value) if _DECIMAL.fullmatch(value.strip()) else math.nan
    if not math.isfinite(x):
        raise ValueError(value)
    return x


_strict_int.__name__, _strict_float.__name__ = "int", "float"  # argparse's messages


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (the option and what is
    wrong, then where the usage is) and exit code 2, as every other user error; the
    subcommands' parsers are of this class too (``add_subparsers`` takes the parent's).
    Every ``type=int`` / ``type=float`` option parses strictly (:func:`_strict_int`,
    :func:`_strict_float`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register("type", int, _strict_int)
        self.register("type", float, _strict_float)

    def error(self, message: str) -> Any:
        text = " ".join(message.split())
        self.exit(EXIT_USAGE, f"{self.prog}: error: {text} (usage: {self.prog} --help)\n")


def _add_stage(sub: argparse._SubParsersAction, stage: Stage) -> None:
    parser = sub.add_parser(stage.name, help=stage.help, description=stage.description)
    if stage.add_arguments is not None:
        stage.add_arguments(parser)
    add_output_options(parser, model=takes_model(stage))
    parser.set_defaults(handler=_stage_handler(stage))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hawkmoth``, with every subcommand registered."""
    parser = _Parser(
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
        description="Train a PPO hover controller from a TOML config (shipped: default, smoke).",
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
        help="PPO policy .zip to evaluate (default: the one packaged with hawkmoth_gym)",
    )
    report.add_argument("--seed", type=_seed, default=0, help="seed of the evaluation scenarios")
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
        type=_count(1),
        default=None,
        help="threads of the vector env's pool (default: the CPUs available)",
    )
    bench.add_argument(
        "--min-time",
        type=_positive_float,
        default=1.0,
        help="seconds per timing (best of --repeats) (default: %(default)s)",
    )
    bench.add_argument("--repeats", type=_count(1), default=3, help="timings per figure")
    bench.add_argument(
        "--gust", default="none", help="gust level of the environments (default: %(default)s)"
    )
    bench.add_argument(
        "--quick",
        action="store_true",
        help="a small budget (0.05 s per timing, one repeat, N = 1, 8, 64) for smoke tests; "
        "the figures are noisy",
    )
    bench.set_defaults(handler=_bench)

    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that mean the user asked for something impossible (exit 2)."""
    from . import ConfigError, InvalidActionError, InvalidStateError
    from .analyses.tracking import PolicyMismatchError
    from .atomic import CorruptFileError, OutputPathError
    from .training_config import TrainingConfigError

    return (
        ConfigError,
        PolicyMismatchError,
        InvalidActionError,
        InvalidStateError,
        TrainingConfigError,
        CorruptFileError,
        OutputPathError,
        FileNotFoundError,
        IsADirectoryError,
        NotADirectoryError,
        PermissionError,
    )


def check_outputs(args: argparse.Namespace) -> None:
    """Checks that the output paths of ``args`` (``--json`` file, ``--plot`` directory,
    ``report --out``, ``train --out``) can be written, before any work:
    :class:`~hawkmoth_gym.atomic.OutputPathError` naming the option if not."""
    from .atomic import check_output_dir, check_output_file

    if getattr(args, "json", None) is not None:
        check_output_file(args.json, "--json")
    if getattr(args, "plot", None) is not None:
        check_output_dir(args.plot, "--plot")
    if args.command in ("report", "train") and getattr(args, "out", None) is not None:
        check_output_dir(args.out, "--out")


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, HawkmothError):
        return f"{type(err).__name__}: {text}"
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hawkmoth``; returns the process exit code: 0; 1 when a
    computation failed; 2 for a user error (one line on stderr naming the option, field
    or file; no traceback); 130 after Ctrl-C (no partial output file).

    ``argv`` None means the process's own command line: then, once the command is done,
    SIGINT gets its default action, so that a Ctrl-C during interpreter shutdown (where a
    KeyboardInterrupt raised in a finalizer would be dropped and the process exit 0)
    ends the process as interrupted. Called with ``argv`` from Python, the caller's
    SIGINT handler is restored instead."""
    import signal

    from .atomic import clear_interrupt, install_interrupt_handler

    args = build_parser().parse_args(argv)
    # a Ctrl-C Python swallows (raised inside a weakref callback) is still recorded: the
    # next atomic write refuses to commit and the command exits 130
    clear_interrupt()
    previous = install_interrupt_handler()
    try:
        return _run(args)
    finally:
        if previous is not None:  # installed (main thread)
            signal.signal(signal.SIGINT, signal.SIG_DFL if argv is None else previous)


def _run(args: argparse.Namespace) -> int:
    from .atomic import interrupted

    handler: Handler = args.handler
    try:
        check_outputs(args)
        code = handler(args)
    except KeyboardInterrupt:
        print(f"hawkmoth {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _user_errors() as err:
        print(f"hawkmoth {args.command}: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE
    except HawkmothError as err:
        print(f"hawkmoth {args.command}: {_one_line(err)}", file=sys.stderr)
        return EXIT_ERROR
    if interrupted():
        print(f"hawkmoth {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return code


if __name__ == "__main__":
    raise SystemExit(main())
