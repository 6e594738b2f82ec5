"""``hawkmoth train``: the command line over the two training engines.

- :mod:`hawkmoth_gym.training_sb3` (``--engine sb3``, the default): PPO with
  stable-baselines3 in this process, resumable bit for bit; its docstring lists the files
  a run writes.
- :mod:`hawkmoth_gym.scale.rllib` (``--engine rllib``): PPO on RLlib, in the venv of
  ``make venv-rllib``.
- :mod:`hawkmoth_gym.training_common`: what both share (evaluation, the competence
  criterion, the learning curve); :mod:`hawkmoth_gym.training_config`: the config.

``main(config_path, out_dir, resume)`` trains from a TOML config (a path, or the name of a
shipped one in ``hawkmoth_gym/data/configs``) and prints a summary with the time to
competence.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ._core import HawkmothError
from .checkpoint import check_pair, save_pair
from .scale.rllib import main as rllib_main
from .training_common import (
    default_out_dir,
    one_line,
    report_metrics,
    run_evaluation,
    write_json,
)
from .training_config import TrainingConfigError, load_config
from .training_sb3 import make_train_env, train

#: The atomic JSON writer of a run's documents (:func:`hawkmoth_gym.training_common.write_json`).
_write_json = write_json


def main(
    config_path: str | Path | None,
    out_dir: str | Path | None = None,
    resume: str | Path | None = None,
    *,
    command: Sequence[str] | None = None,
    **overrides: Any,
) -> int:
    """``hawkmoth train --config PATH [--resume CHECKPOINT] [--out DIR]``: trains, prints a
    summary, returns the exit code: 0; 2 for a user error (a config, a missing or
    corrupted file: one line naming it); 1 when the training stack is not installed;
    130 after Ctrl-C (naming the checkpoint to resume from)."""
    try:
        cfg = load_config(config_path, **overrides)
    except (HawkmothError, OSError, ValueError) as err:
        print(f"hawkmoth train: {one_line(err)}", file=sys.stderr)
        return 2
    out = Path(out_dir) if out_dir is not None else default_out_dir(config_path, resume)
    try:
        meta = train(cfg, out, resume, config_path=config_path, command=command)
    except (HawkmothError, FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"hawkmoth train: {one_line(err)}", file=sys.stderr)
        return 2
    except ImportError as err:
        print(f"hawkmoth train: {one_line(err)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        ckpts = sorted((out / "checkpoints").glob("step_*"))
        hint = f"; resume exactly with --resume {ckpts[-1]}" if ckpts else ""
        print(f"hawkmoth train: interrupted{hint}", file=sys.stderr)
        return 130
    t = meta["timing"]
    fe = meta["final_evaluation"] or {}
    print(
        f"trained {meta['env_steps_this_run']:,} env steps (total {meta['total_env_steps']:,}) "
        f"in {t['wall_clock_s']:.0f} s: {t['env_steps_per_s_overall']:.0f} steps/s; time in "
        f"env stepping {100 * t['share']['env_step']:.0f} %, policy/rollout "
        f"{100 * t['share']['policy_and_rollout_overhead']:.0f} %, gradient updates "
        f"{100 * t['share']['gradient_update']:.0f} %, evaluation "
        f"{100 * t['share']['evaluation']:.0f} %"
    )
    if fe:
        print(
            f"final evaluation: mean return {fe['mean_return']:.1f}, survived "
            f"{fe['mean_survived_wingbeats']:.1f} wingbeats on average, survival "
            f"{100 * fe['survival_rate']:.0f} % ({fe['episodes']} episodes)"
        )
    ttc = meta["time_to_competence_s"]
    if ttc is not None:
        print(
            f"competent after {ttc:.0f} s wall-clock ({meta['cpu_s_to_competence']:.0f} s CPU), "
            f"{meta['env_steps_to_competence']:,} env steps"
        )
    else:
        print("competence criterion not met (time_to_competence_s = null)")
    if meta["best"]:
        print(
            f"best at step {meta['best']['step']:,}: {meta['best']['metric']} "
            f"{meta['best']['score']:.2f}"
        )
    print(
        f"wrote {out / 'model.zip'}, {out / 'vecnormalize.pkl'}, {out / 'best'}, "
        f"{out / 'meta.json'}, {out / 'learning_curve.png'}"
    )
    return 0


def add_arguments(parser: Any) -> None:
    """The options of ``hawkmoth train`` (for the CLI's sub-parser)."""
    parser.add_argument(
        "--config",
        type=Path,
        required=True,
        metavar="PATH|NAME",
        help="training configuration (TOML file), or the name of a shipped one "
        "(hawkmoth_gym/data/configs = training/configs: default, fast, flower, smoke, ...)",
    )
    parser.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="CHECKPOINT",
        help="continue from a checkpoint directory or its model.zip",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: runs/<config name>, or the resumed run's directory)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="N",
        help="training seed (default: the config's `seed`)",
    )
    parser.add_argument(
        "--engine",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3: stable-baselines3 in this process (default); rllib: RLlib on Ray, "
        "from the venv of `make venv-rllib` (hawkmoth_gym.scale.rllib)",
    )
    parser.add_argument(
        "--env-runners",
        type=int,
        default=1,
        metavar="N",
        help="rllib: Ray actors sampling, each with one vector env of ppo.n_envs (default 1)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="rllib: local (default), auto or ray://HOST:PORT",
    )


def run_from_args(args: Any) -> int:
    """Handler of ``hawkmoth train`` for parsed arguments."""
    seed = getattr(args, "seed", None)
    overrides: dict[str, Any] = {} if seed is None else {"seed": int(seed)}
    if getattr(args, "engine", "sb3") == "rllib":
        if args.resume is not None:
            print("hawkmoth train: --resume is for --engine sb3 only", file=sys.stderr)
            return 2
        return rllib_main(
            args.config,
            args.out,
            env_runners=args.env_runners,
            address=args.address,
            **overrides,
        )
    return main(args.config, args.out, args.resume, **overrides)


__all__ = [
    "TrainingConfigError",
    "add_arguments",
    "check_pair",
    "default_out_dir",
    "load_config",
    "main",
    "make_train_env",
    "report_metrics",
    "run_evaluation",
    "run_from_args",
    "save_pair",
    "train",
]
