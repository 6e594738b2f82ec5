"""Train a PPO hover controller: ``python training/train_ppo.py --config PATH [--resume
CHECKPOINT] [--out DIR]`` (the same as ``hawkmoth train``; the logic lives in
:mod:`hawkmoth_gym.training`)."""

from __future__ import annotations

import argparse
import sys

from hawkmoth_gym.atomic import install_interrupt_handler
from hawkmoth_gym.training import add_arguments, run_from_args


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="train_ppo.py", description="Train a PPO hover controller (hawkmoth train)."
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    # as in the CLI: a Ctrl-C that Python drops in a finalizer still stops the next save
    install_interrupt_handler()
    return run_from_args(args)


if __name__ == "__main__":
    sys.exit(main())
