"""``hawkmoth train``: PPO hover controllers with stable-baselines3 on the native batch.

(Over 800 lines: the config, the callback and ``train`` share one run's state and read
best together; saving, loading and resuming live in :mod:`hawkmoth_gym.checkpoint`.)

``main(config_path, out_dir, resume)`` trains from a TOML config (see
``hawkmoth_gym/data/configs/default.toml`` for every key and its meaning) and writes::

    OUT/model.zip           the final policy
    OUT/vecnormalize.pkl    its observation/return statistics (VecNormalize)
    OUT/best/model.zip      the best policy at the periodic evaluations
    OUT/best/vecnormalize.pkl, OUT/best/eval.json
    OUT/checkpoints/step_<N>/{model.zip, vecnormalize.pkl, state.json, resume.pkl,
                              training_log.json, pair.json}   (for --resume)
    OUT/meta.json           command, config, seed, git commit, wall-clock, env steps,
                            time split (env stepping / policy / learning / evaluation)
    OUT/training_log.json   per-rollout episode statistics and every evaluation
    OUT/logs/progress.csv   SB3's logger (losses, ...); TensorBoard when importable

The environments: ``HawkmothSB3VecEnv`` (one Rust batch) → a timing wrapper (measures
the time spent stepping the simulator) → ``VecMonitor`` (raw episode returns) →
``VecNormalize``. A curriculum over gust levels switches the batch at rollout boundaries
(the VecNormalize statistics carry over). Evaluation runs the current policy on a fixed,
seeded scenario set in a separate batch, normalising observations with the training
statistics without updating them (:func:`hawkmoth_gym.evaluate.run_scenarios`).

Saves are atomic (:mod:`hawkmoth_gym.atomic`, :mod:`hawkmoth_gym.checkpoint`): a policy's
``model.zip`` and ``vecnormalize.pkl`` are committed as one unit, so an interrupted save
leaves the previous pair loadable. Checkpoints are taken between rollouts (after a gradient
update) and hold the full training state (``resume.pkl``: the episode random streams and
actions of every env, the VecNormalize return accumulator, the monitor's running episodes,
the python, numpy and torch random states): a run resumed from one ends bit for bit where
the uninterrupted run ends. ``--resume`` into the run's directory appends to
``logs/progress.csv``.
"""

from __future__ import annotations

import copy
import importlib.util
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from . import HawkmothError, provenance
from .atomic import CorruptFileError
from .atomic import write_json as _atomic_write_json
from .checkpoint import (
    MODEL_FILE,
    NORMALIZER_FILE,  # noqa: F401 - re-exported with save_pair
    RESUME_FILE,
    _logger,
    _restore_log_values,
    check_pair,
    load_model,
    load_normalizer,
    read_resume_state,
    read_state,
    read_training_log,
    restore_training_state,
    save_pair,
)
from .training_callback import make_callback_class
from .training_config import (
    Schedule,
    TrainingConfigError,
    env_id,
    load_config,
    stage_env_options,
    stage_index,
    task_config,
)

# --------------------------------------------------------------------------------------
# run metadata


def _provenance(config_path: str | Path | None) -> dict[str, Any]:
    """Machine, versions and the git commit of the config's repository (else of the
    package's checkout; :mod:`hawkmoth_gym.provenance`)."""
    record = provenance.record()
    if config_path is not None:
        info = provenance.git(Path(config_path).resolve().parent)
        if info["commit"]:
            record["git"] = info
    return record


def _write_json(path: Path, data: Any) -> None:
    _atomic_write_json(path, data)


# --------------------------------------------------------------------------------------
# environments and callbacks (stable-baselines3 imported lazily)


def _sb3() -> tuple[Any, Any]:
    """SB3's callback and wrapper base classes, imported when training starts."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnvWrapper

    return BaseCallback, VecEnvWrapper


def _make_timed_vec_env_class():
    _, VecEnvWrapper = _sb3()

    # the base class is imported when training starts: a run-time value to the checker
    class TimedVecEnv(VecEnvWrapper):  # type: ignore[valid-type, misc]
        """Times the simulator's ``reset``/``step`` calls; its inner batch can be swapped
        (curriculum) without touching the wrappers outside it."""

        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self.venv: Any = venv
            self.step_time_s = 0.0
            self.steps = 0

        def reset(self):
            t0 = time.perf_counter()
            obs = self.venv.reset()
            self.step_time_s += time.perf_counter() - t0
            return obs

        def step_async(self, actions):
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            self.step_time_s += time.perf_counter() - t0

        def step_wait(self):
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            self.step_time_s += time.perf_counter() - t0
            self.steps += self.num_envs
            return out

        def swap(self, venv: Any) -> None:
            if venv.num_envs != self.num_envs or venv.observation_space != self.observation_space:
                raise ValueError("the new batch must have the same size and spaces")
            old, self.venv = self.venv, venv
            old.close()

    return TimedVecEnv


def make_train_env(cfg: Mapping[str, Any], stage: int, seed: int) -> Any:
    """The raw SB3 batch of curriculum ``stage``, of the config's ``task`` (the hover, or
    the flower: :func:`hawkmoth_gym.training_config.task_config`)."""
    from .sb3 import make_sb3_vec_env

    common, per_env = stage_env_options(cfg, stage)
    return make_sb3_vec_env(
        cfg["ppo"]["n_envs"],
        config=task_config(cfg),
        seed=seed,
        num_threads=cfg["threads"]["env"],
        per_env=per_env,
        **common,
    )


class _LivePolicy:
    """The model being trained as a controller: training statistics, no update."""

    name = "ppo (training)"

    def __init__(self, model: Any, vecnorm: Any) -> None:
        self.model, self.vecnorm = model, vecnorm

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        if self.vecnorm is not None:
            o = self.vecnorm.normalize_obs(o)
        a, _ = self.model.predict(o, deterministic=True)
        return np.clip(a, -1.0, 1.0)

    def reset(self) -> None:
        pass


def eval_scenarios(cfg: Mapping[str, Any]) -> list[Any]:
    """The fixed scenario set of the periodic evaluations."""
    from .evaluate import STUDY_DISTURBANCES, Scenario

    ev = cfg["eval"]
    out = []
    if ev["disturbances"]:
        out += [Scenario(d, "none", ev["seed"], d) for d in STUDY_DISTURBANCES]
    for li, level in enumerate(ev["gust"]):
        for k in range(ev["episodes"]):
            out.append(Scenario(f"gust_{level}_{k:02d}", level, ev["seed"] + 1000 * li + k))
    return out


def run_evaluation(model: Any, vecnorm: Any, cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Evaluates the policy on :func:`eval_scenarios` of the config's task (observations
    normalised with the training statistics, not updated). Returns the scores; on the
    flower task the position error is the tracking error (against the moving flower), so
    ``mean_rms_position_R`` and ``mean_rms_position_R_<gust>`` are RMS tracking errors."""
    from .evaluate import run_scenarios

    env_opts = {k: v for k, v in cfg["env"].items() if k != "gust"}
    res = run_scenarios(
        _LivePolicy(model, vecnorm),
        eval_scenarios(cfg),
        config=task_config(cfg),
        env_overrides=env_opts,
        max_wingbeats=cfg["eval"]["max_wingbeats"],
        threads=cfg["threads"]["env"],
    )
    ret = [r.episode_return for r in res]
    out = {
        "mean_return": float(np.mean(ret)),
        "mean_survived_wingbeats": float(np.mean([r.survived_wingbeats for r in res])),
        "survival_rate": float(np.mean([r.survived for r in res])),
        "mean_rms_position_R": float(np.mean([r.rms_position_R for r in res])),
        "episodes": len(res),
        "per_scenario": {
            r.scenario.name: {
                "survived_wingbeats": r.survived_wingbeats,
                "return": r.episode_return,
                "ended_by": r.ended_by,
            }
            for r in res
            if r.scenario.kind == "disturbance"
        },
    }
    for level in cfg["eval"]["gust"]:
        g = [r for r in res if r.scenario.kind == "gust" and r.scenario.gust == level]
        if g:
            out[f"survival_rate_{level}"] = float(np.mean([r.survived for r in g]))
            out[f"mean_rms_position_R_{level}"] = float(np.mean([r.rms_position_R for r in g]))
    out["task"] = cfg.get("task", "hover")
    return out


def _policy_kwargs(ppo: Mapping[str, Any]) -> dict[str, Any]:
    import torch

    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}[ppo["activation"]]
    arch = ppo["net_arch"]
    if isinstance(arch, Mapping):
        arch = {"pi": list(arch["pi"]), "vf": list(arch["vf"])}
    else:
        arch = list(arch)
    return {
        "net_arch": arch,
        "activation_fn": act,
        "log_std_init": float(ppo["log_std_init"]),
        "ortho_init": bool(ppo["ortho_init"]),
    }


def _resolve_resume(resume: str | Path) -> tuple[Path, Path]:
    p = Path(resume)
    directory = p if p.is_dir() else p.parent
    if not p.is_dir() and p.name != MODEL_FILE:
        raise FileNotFoundError(f"--resume: expected a checkpoint directory or its model.zip: {p}")
    try:
        return check_pair(directory)
    except FileNotFoundError as err:
        raise FileNotFoundError(f"--resume: {err}") from None


def start_run(
    cfg: Mapping[str, Any], out_dir: str | Path
) -> tuple[float, datetime, dict[str, Any], Path]:
    """The start of a training run, for either engine: the wall clock (``perf_counter``, s)
    and UTC time, a private copy of ``cfg``, the created ``out_dir``; torch's intra-op
    threads set from ``cfg["threads"]["torch"]``."""
    import torch

    t_start = time.perf_counter()
    started = datetime.now(timezone.utc)
    own = copy.deepcopy(dict(cfg))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(own["threads"]["torch"]))
    return t_start, started, own, out


def train(
    cfg: Mapping[str, Any],
    out_dir: str | Path,
    resume: str | Path | None = None,
    *,
    config_path: str | Path | None = None,
    command: Sequence[str] | None = None,
    on_report: Any = None,
) -> dict[str, Any]:
    """Trains with the (loaded) config ``cfg`` into ``out_dir``; returns the meta data.

    ``on_report(metrics, checkpoint_dir)``, if given, is called between rollouts with each
    new evaluation (:func:`report_metrics`) and the checkpoint taken since the previous
    call (``None`` if none), and once more at the end with the final evaluation and
    ``metrics["last_report"] = True`` (how ``hawkmoth sweep`` reports to Ray Tune). It runs
    outside every random stream: the training does not depend on it."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    t_start, started, cfg, out = start_run(cfg, out_dir)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass  # already set in this process

    ppo = cfg["ppo"]
    seed = int(cfg["seed"])
    log_path = out / "training_log.json"
    log: dict[str, Any] = {"stages": [], "rollouts": [], "evaluations": [], "best": None}

    start_steps = 0
    resume_model = resume_vn = None
    resume_state: dict[str, Any] | None = None
    stage_saved: int | None = None
    if resume is not None:
        resume_model, resume_vn = _resolve_resume(resume)
        ckpt = resume_model.parent
        if (ckpt / "state.json").is_file():
            start_steps, stage_saved = read_state(ckpt / "state.json")
        # the log as it was at the checkpoint, else the run directory's
        for candidate in (ckpt / "training_log.json", log_path):
            if candidate.is_file():
                log = read_training_log(candidate)
                break
        if (ckpt / RESUME_FILE).is_file():
            resume_state = read_resume_state(ckpt / RESUME_FILE)
    # a checkpoint holds the stage it was taken in (the next rollout switches if due)
    stage = stage_saved if stage_saved is not None else stage_index(cfg, start_steps)
    TimedVecEnv = _make_timed_vec_env_class()
    env_seed = seed if resume is None else seed + 100_000 * stage + start_steps
    timed = TimedVecEnv(make_train_env(cfg, stage, env_seed))
    monitored = VecMonitor(timed)
    norm = cfg["normalize"]
    if resume_vn is not None:
        vecnorm = load_normalizer(resume_vn, monitored)
        vecnorm.training = True
    else:
        vecnorm = VecNormalize(
            monitored,
            norm_obs=norm["norm_obs"],
            norm_reward=norm["norm_reward"],
            clip_obs=norm["clip_obs"],
            clip_reward=norm["clip_reward"],
            gamma=ppo["gamma"],
        )
    lr = Schedule(ppo["lr_schedule"], ppo["learning_rate"], ppo["learning_rate_final"])
    if resume_model is not None:
        model = load_model(
            resume_model,
            env=vecnorm,
            device=cfg["device"],
            custom_objects={"learning_rate": lr, "lr_schedule": lr},
            force_reset=resume_state is None,
        )
        start_steps = int(model.num_timesteps)
        if resume_state is not None:
            if int(resume_state["num_timesteps"]) != start_steps:
                raise CorruptFileError(
                    resume_model.parent / RESUME_FILE,
                    f"taken at step {resume_state['num_timesteps']}, the model at {start_steps}",
                )
            # every random stream and running state as at the checkpoint: exact resume
            restore_training_state(
                resume_state,
                resume_model.parent / RESUME_FILE,
                model,
                timed,
                monitored,
                vecnorm,
            )
        else:
            # a policy without a resume state (best/, a final model, older checkpoints):
            # fresh episodes and random streams seeded from this point
            model.set_random_seed(env_seed)
            stage_now = stage_index(cfg, start_steps)
            if stage_now != stage:  # state.json missing: rebuild for the model's step count
                stage = stage_now
                timed.swap(make_train_env(cfg, stage, seed + 100_000 * stage + start_steps))
    else:
        batch = ppo["batch_size"]
        if (ppo["n_steps"] * ppo["n_envs"]) % batch:
            raise TrainingConfigError(
                f"ppo.batch_size ({batch}) must divide n_steps × n_envs "
                f"({ppo['n_steps'] * ppo['n_envs']})"
            )
        model = PPO(
            "MlpPolicy",
            vecnorm,
            learning_rate=lr,
            n_steps=ppo["n_steps"],
            batch_size=batch,
            n_epochs=ppo["n_epochs"],
            gamma=ppo["gamma"],
            gae_lambda=ppo["gae_lambda"],
            clip_range=ppo["clip_range"],
            ent_coef=ppo["ent_coef"],
            vf_coef=ppo["vf_coef"],
            max_grad_norm=ppo["max_grad_norm"],
            target_kl=ppo["target_kl"],
            policy_kwargs=_policy_kwargs(ppo),
            seed=seed,
            device=cfg["device"],
            verbose=0,
        )
    stages = cfg["curriculum"]["stages"]
    entry = {
        "stage": stage,
        "gust": stages[stage][1] if stages else cfg["env"].get("gust", "moderate"),
        "start_step": start_steps,
    }
    if resume is not None:
        entry["resumed_from"] = str(resume)
    log["stages"].append(entry)
    formats = ["csv"]
    tensorboard = importlib.util.find_spec("tensorboard") is not None
    if tensorboard:
        formats.append("tensorboard")
    # resumed into the run's own directory: continue its progress.csv
    same_dir = resume is not None and default_out_dir(None, resume).resolve() == out.resolve()
    model.set_logger(_logger(out / "logs", formats, same_dir, start_steps))
    if resume_state is not None:
        _restore_log_values(model, resume_state.get("logger"))

    Callback = make_callback_class()
    callback = Callback(
        cfg, out, timed, vecnorm, log, stage, monitor=monitored, on_report=on_report
    )
    remaining = max(0, int(cfg["total_timesteps"]) - start_steps)
    setup_s = time.perf_counter() - t_start
    t_learn = time.perf_counter()
    if remaining == 0:
        callback.init_callback(model)  # no learn() call: the final evaluation needs it
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callback,
            reset_num_timesteps=resume is None,
            progress_bar=False,
        )
    learn_wall = time.perf_counter() - t_learn
    # a final evaluation (the best model is chosen among all of them) and the final model
    t_final = time.perf_counter()
    if cfg["eval"]["freq"] > 0 and (
        not log["evaluations"] or log["evaluations"][-1]["step"] != model.num_timesteps
    ):
        callback._evaluate()
    save_pair(model, vecnorm, out)
    final_s = time.perf_counter() - t_final
    wall = time.perf_counter() - t_start
    env_steps_run = int(model.num_timesteps) - start_steps
    env_s = timed.step_time_s
    policy_s = max(0.0, callback.rollout_s - env_s)
    other_s = max(
        0.0, wall - env_s - policy_s - callback.learn_s - callback.eval_s - callback.checkpoint_s
    )
    timing = {
        "wall_clock_s": wall,
        "setup_s": setup_s,
        "learn_call_s": learn_wall,
        "env_step_s": env_s,
        "policy_and_rollout_overhead_s": policy_s,
        "gradient_update_s": callback.learn_s,
        "evaluation_s": callback.eval_s,
        "final_evaluation_and_save_s": final_s,
        "checkpoint_s": callback.checkpoint_s,
        "other_s": other_s,
        "share": {
            "env_step": env_s / wall if wall else 0.0,
            "policy_and_rollout_overhead": policy_s / wall if wall else 0.0,
            "gradient_update": callback.learn_s / wall if wall else 0.0,
            "evaluation": callback.eval_s / wall if wall else 0.0,
        },
        "env_steps_per_s_overall": env_steps_run / wall if wall else 0.0,
        "env_steps_per_s_in_env": env_steps_run / env_s if env_s else 0.0,
    }
    meta = {
        "command": list(command) if command is not None else list(sys.argv),
        "config_path": None if config_path is None else str(config_path),
        "config": cfg,
        "task": cfg["task"],
        "env_id": env_id(cfg),
        "seed": seed,
        **{k: v for k, v in _provenance(config_path).items() if k != "date"},
        "started_utc": started.isoformat(timespec="seconds"),
        "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "total_env_steps": int(model.num_timesteps),
        "env_steps_this_run": env_steps_run,
        "resumed_from": None if resume is None else str(resume),
        "timing": timing,
        "threads": {"torch": torch.get_num_threads(), "env": cfg["threads"]["env"]},
        "tensorboard": tensorboard,
        "curriculum": log["stages"],
        "best": log.get("best"),
        "final_evaluation": log["evaluations"][-1] if log["evaluations"] else None,
        "files": {
            "model": "model.zip",
            "vecnormalize": "vecnormalize.pkl",
            "best": "best/model.zip",
            "log": "training_log.json",
        },
    }
    if not (out / "best" / "model.zip").is_file():  # no evaluation ran: best = final
        save_pair(model, vecnorm, out / "best")
    _write_json(log_path, log)
    _write_json(out / "meta.json", meta)
    timed.close()
    callback.report(final=True)
    return meta


#: The evaluation scores :func:`train`'s ``on_report`` hands over (scalars only).
REPORT_KEYS = (
    "mean_return",
    "survival_rate",
    "mean_survived_wingbeats",
    "mean_rms_position_R",
    "episodes",
    "stage",
)


def report_metrics(scores: Mapping[str, Any], env_steps: int) -> dict[str, Any]:
    """An evaluation's scalar scores (:data:`REPORT_KEYS`, ``survival_rate_<gust>``), the
    step it was taken at (``eval_step``) and the env steps trained so far."""
    out: dict[str, Any] = {"env_steps": int(env_steps)}
    if "step" in scores:
        out["eval_step"] = int(scores["step"])
    for k, v in scores.items():
        if k in REPORT_KEYS or k.startswith("survival_rate_"):
            out[k] = v
    return out


def default_out_dir(config_path: str | Path | None, resume: str | Path | None) -> Path:
    """``--out`` default: the run directory of a resumed checkpoint, else
    ``runs/<config name>``."""
    if resume is not None:
        p = Path(resume)
        p = p.parent if p.suffix == ".zip" else p
        if p.parent.name == "checkpoints":
            return p.parent.parent
        return p
    stem = Path(config_path).stem if config_path else "default"
    return Path("runs") / stem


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
        print(f"hawkmoth train: {_one_line(err)}", file=sys.stderr)
        return 2
    out = Path(out_dir) if out_dir is not None else default_out_dir(config_path, resume)
    try:
        meta = train(cfg, out, resume, config_path=config_path, command=command)
    except (HawkmothError, FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"hawkmoth train: {_one_line(err)}", file=sys.stderr)
        return 2
    except ImportError as err:
        print(f"hawkmoth train: {_one_line(err)}", file=sys.stderr)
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
    if meta["best"]:
        print(
            f"best at step {meta['best']['step']:,}: {meta['best']['metric']} "
            f"{meta['best']['score']:.2f}"
        )
    print(
        f"wrote {out / 'model.zip'}, {out / 'vecnormalize.pkl'}, {out / 'best'}, "
        f"{out / 'meta.json'}"
    )
    return 0


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if isinstance(err, HawkmothError) else text


def add_arguments(parser: Any) -> None:
    """The options of ``hawkmoth train`` (for the CLI's sub-parser)."""
    parser.add_argument(
        "--config",
        type=Path,
        required=True,
        metavar="PATH|NAME",
        help="training configuration (TOML file), or the name of a shipped one "
        "(hawkmoth_gym/data/configs = training/configs: default, flower, smoke)",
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
    if getattr(args, "engine", "sb3") == "rllib":
        if args.resume is not None:
            print("hawkmoth train: --resume is for --engine sb3 only", file=sys.stderr)
            return 2
        from .scale.rllib import main as rllib_main

        return rllib_main(args.config, args.out, env_runners=args.env_runners, address=args.address)
    return main(args.config, args.out, args.resume)
