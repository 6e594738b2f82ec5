"""The stable-baselines3 engine of ``hawkmoth train`` (the default): PPO hover controllers
on the native batch.

:func:`train` trains from a loaded config (see ``hawkmoth_gym/data/configs/default.toml``
for every key and its meaning) and writes::

    OUT/model.zip           the final policy (the competent one when the run stopped there)
    OUT/vecnormalize.pkl    its observation/return statistics (VecNormalize)
    OUT/best/model.zip      the best policy at the periodic evaluations by ``eval.metric``
                            (the competent one when the run stopped there)
    OUT/best/vecnormalize.pkl, OUT/best/eval.json
    OUT/checkpoints/step_<N>/{model.zip, vecnormalize.pkl, state.json, resume.pkl,
                              training_log.json, pair.json}   (for --resume)
    OUT/meta.json           command, config, seed, git commit, wall-clock, env steps,
                            time split (env stepping / policy / learning / evaluation),
                            time_to_competence_s (None when not reached)
    OUT/training_log.json   per-rollout episode statistics and every evaluation
    OUT/learning_curve.json, OUT/learning_curve.png   (hawkmoth_gym.training_common)
    OUT/logs/progress.csv   SB3's logger (losses, ...); TensorBoard when importable

The environments: ``HawkmothSB3VecEnv`` (one Rust batch) → a timing wrapper (measures
the time spent stepping the simulator) → ``VecMonitor`` (raw episode returns) →
``VecNormalize``. A curriculum over gust levels switches the batch at rollout boundaries
(the VecNormalize statistics carry over). Evaluation runs the current policy on a fixed,
seeded scenario set in a separate batch, normalising observations with the training
statistics without updating them (:func:`hawkmoth_gym.training_common.run_evaluation`).

Saves are atomic (:mod:`hawkmoth_gym.atomic`, :mod:`hawkmoth_gym.checkpoint`): a policy's
``model.zip`` and ``vecnormalize.pkl`` are committed as one unit, so an interrupted save
leaves the previous pair loadable. Checkpoints are taken between rollouts (after a gradient
update) and hold the full training state (``resume.pkl``: the episode random streams and
actions of every env, the VecNormalize return accumulator, the monitor's running episodes,
the python, numpy and torch random states): a run resumed from one ends bit for bit where
the uninterrupted run ends. ``--resume`` into the run's directory appends to
``logs/progress.csv``; the learning curve's clocks continue from the checkpoint's.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from .atomic import CorruptFileError, read_json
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
from .training_common import (
    CURVE_JSON,
    CURVE_PNG,
    default_out_dir,
    provenance_record,
    start_run,
    time_to_competence,
    write_json,
    write_learning_curve,
)
from .training_config import (
    Schedule,
    TrainingConfigError,
    env_id,
    stage_env_options,
    stage_index,
    task_config,
)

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
            self.step_cpu_s = 0.0  # process CPU s (the simulator's threads included)
            self.steps = 0

        def reset(self):
            t0, c0 = time.perf_counter(), time.process_time()
            obs = self.venv.reset()
            self.step_time_s += time.perf_counter() - t0
            self.step_cpu_s += time.process_time() - c0
            return obs

        def step_async(self, actions):
            t0, c0 = time.perf_counter(), time.process_time()
            self.venv.step_async(actions)
            self.step_time_s += time.perf_counter() - t0
            self.step_cpu_s += time.process_time() - c0

        def step_wait(self):
            t0, c0 = time.perf_counter(), time.process_time()
            out = self.venv.step_wait()
            self.step_time_s += time.perf_counter() - t0
            self.step_cpu_s += time.process_time() - c0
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
    new evaluation (:func:`hawkmoth_gym.training_common.report_metrics`) and the
    checkpoint taken since the previous call (``None`` if none), and once more at the end
    with the final evaluation and ``metrics["last_report"] = True`` (how ``hawkmoth
    sweep`` reports to Ray Tune). It runs outside every random stream: the training does
    not depend on it."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    t_start, started, cfg, out = start_run(cfg, out_dir)
    cpu_start = time.process_time()
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass  # already set in this process

    ppo = cfg["ppo"]
    seed = int(cfg["seed"])
    log_path = out / "training_log.json"
    log: dict[str, Any] = {
        "stages": [],
        "rollouts": [],
        "evaluations": [],
        "best": None,
        "learning_curve": [],
    }
    # the clocks of the learning curve: a resumed run continues the checkpoint's
    clock_offset = {"wall_s": 0.0, "cpu_s": 0.0}

    start_steps = 0
    resume_model = resume_vn = None
    resume_state: dict[str, Any] | None = None
    stage_saved: int | None = None
    if resume is not None:
        resume_model, resume_vn = _resolve_resume(resume)
        ckpt = resume_model.parent
        if (ckpt / "state.json").is_file():
            start_steps, stage_saved = read_state(ckpt / "state.json")
            st = read_json(ckpt / "state.json")
            for key in clock_offset:
                value = st.get(key, 0.0)
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise CorruptFileError(ckpt / "state.json", f"`{key}` is not a number")
                clock_offset[key] = float(value)
        # the log as it was at the checkpoint, else the run directory's
        for candidate in (ckpt / "training_log.json", log_path):
            if candidate.is_file():
                log = read_training_log(candidate)
                break
        log.setdefault("learning_curve", [])
        if not isinstance(log["learning_curve"], list):
            raise CorruptFileError(log_path, "`learning_curve` is not a list")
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

    def clocks() -> tuple[float, float]:
        """(wall, CPU) seconds of the run so far, resumed runs included."""
        return (
            clock_offset["wall_s"] + time.perf_counter() - t_start,
            clock_offset["cpu_s"] + time.process_time() - cpu_start,
        )

    callback = Callback(
        cfg,
        out,
        timed,
        vecnorm,
        log,
        stage,
        make_env=make_train_env,
        clocks=clocks,
        monitor=monitored,
        on_report=on_report,
    )
    remaining = max(0, int(cfg["total_timesteps"]) - start_steps)
    setup_s = time.perf_counter() - t_start
    t_learn = time.perf_counter()
    if remaining == 0:
        callback.init_callback(model)  # no learn() call: the final evaluation needs it
    if remaining > 0:
        try:
            model.learn(
                total_timesteps=remaining,
                callback=callback,
                reset_num_timesteps=resume is None,
                progress_bar=False,
            )
        except KeyboardInterrupt:
            # the curve so far, drawn (its points are already on disk)
            if log["learning_curve"]:
                write_learning_curve(out, log["learning_curve"], cfg["competence"])
            raise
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
    cpu = time.process_time() - cpu_start
    timing = {
        "wall_clock_s": wall,
        "cpu_s": cpu,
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
        # the split in process CPU s (all threads): what a loaded machine does not inflate
        "cpu_split_s": {
            "env_step": timed.step_cpu_s,
            "policy_and_rollout_overhead": max(0.0, callback.rollout_cpu_s - timed.step_cpu_s),
            "gradient_update": callback.learn_cpu_s,
            "evaluation": callback.eval_cpu_s,
            "checkpoint": callback.checkpoint_cpu_s,
        },
        "env_steps_per_s_overall": env_steps_run / wall if wall else 0.0,
        "env_steps_per_s_per_cpu_s": env_steps_run / cpu if cpu else 0.0,
        "env_steps_per_s_in_env": env_steps_run / env_s if env_s else 0.0,
    }
    meta = {
        "command": list(command) if command is not None else list(sys.argv),
        "config_path": None if config_path is None else str(config_path),
        "config": cfg,
        "task": cfg["task"],
        "env_id": env_id(cfg),
        "seed": seed,
        **{k: v for k, v in provenance_record(config_path).items() if k != "date"},
        "started_utc": started.isoformat(timespec="seconds"),
        "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "total_env_steps": int(model.num_timesteps),
        "env_steps_this_run": env_steps_run,
        "resumed_from": None if resume is None else str(resume),
        "timing": timing,
        # wall-clock / CPU s since the start (resumed runs included) and env steps at the
        # first evaluation meeting the [competence] criterion; None when never met
        **time_to_competence(log["learning_curve"]),
        "competence": cfg["competence"],
        "stopped_at_competence": callback.stopped_at_competence,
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
            "learning_curve": CURVE_JSON,
            "learning_curve_png": CURVE_PNG,
        },
    }
    if not (out / "best" / "model.zip").is_file():  # no evaluation ran: best = final
        save_pair(model, vecnorm, out / "best")
    write_json(log_path, log)
    write_learning_curve(out, log["learning_curve"], cfg["competence"])
    write_json(out / "meta.json", meta)
    timed.close()
    callback.report(final=True)
    return meta


__all__ = ["make_train_env", "train"]
