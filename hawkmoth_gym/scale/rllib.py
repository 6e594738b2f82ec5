"""``hawkmoth train --engine rllib``: PPO on RLlib (Ray's RL library), the second training
engine, for one training run spread over many machines.

Needs RLlib in its own virtualenv (``make venv-rllib``, requirements/rllib.txt):
``ray[rllib]==2.60`` pins ``gymnasium==1.2.2`` where the main venv pins 1.4.0.

- Each of ``--env-runners N`` Ray actors (one CPU each) holds one native vector env,
  ``gymnasium.make_vec("hawkmoth_gym:HawkmothHover-v0", num_envs=ppo.n_envs)`` with
  ``gym_env_vectorize_mode="vector_entry_point"`` and NEXT_STEP autoreset: the step
  after an episode ends returns the env's first observation, which is what RLlib's env
  runner expects (no transition is lost; tests/test_ray_rllib.py). The env id names the
  module, so the workers import ``hawkmoth_gym`` (which registers the env) themselves.
- The training config is the SB3 engine's TOML (hawkmoth_gym/data/configs/): ``ppo.n_envs`` envs per
  runner, ``ppo.n_steps`` steps per env per iteration, ``batch_size`` (minibatch),
  ``n_epochs``, ``learning_rate`` (``lr_schedule = "linear"`` → RLlib's piecewise-linear
  schedule to ``learning_rate_final`` over ``total_timesteps``; other kinds constant),
  ``gamma``, ``gae_lambda``, ``clip_range``, ``ent_coef``, ``vf_coef``, ``max_grad_norm``,
  ``net_arch.pi`` (RLlib's default module: separate policy and value networks of that
  size), ``activation``, ``seed``; the curriculum stages switch every runner's env between
  iterations. Not carried over: ``log_std_init``, ``ortho_init``, ``target_kl``,
  VecNormalize (RLlib sees the raw observations and rewards).
- Evaluations use the SB3 engine's fixed scenario set (:func:`hawkmoth_gym.training_common.
  run_evaluation`) with the policy's mean action, so the two engines' scores compare;
  the first one is of the untrained policy (step 0), then every ``eval.freq`` env steps
  (after the iteration that crosses it) and at the end. Each adds a point to the learning
  curve (``learning_curve.json``/``.png``); the first competent one (``[competence]``)
  gives ``time_to_competence_s`` and, with ``competence.stop``, ends the run.
- ``--address``: none → a private loopback Ray on this machine; ``auto`` / ``ray://…``
  as for ``hawkmoth sweep``.

Writes ``OUT/checkpoints/step_<N>/`` (``Algorithm.save_to_path``), ``OUT/final/``,
``OUT/training_log.json`` (per iteration: env steps, RLlib's episode return and length
means; every evaluation), the learning curve and ``OUT/meta.json``.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .. import provenance
from .._core import HawkmothError
from ..atomic import write_json
from ..checkpoint import _remove_dir
from ..training_common import (
    curve_point,
    default_out_dir,
    one_line,
    run_evaluation,
    start_run,
    time_to_competence,
    write_learning_curve,
)
from ..training_config import load_config, next_eval_step, stage_env_options, stage_index
from .cluster import check_address, connect

#: The env id RLlib's workers make (``module:id``: the worker imports the module first).
ENV_ID = "hawkmoth_gym:HawkmothHover-v0"


def import_rllib() -> Any:
    """``ray.rllib.algorithms.ppo``, or an ImportError saying which venv has it."""
    try:
        from ray.rllib.algorithms import ppo
    except ImportError as err:
        raise ImportError(
            "--engine rllib needs RLlib (ray[rllib], which pins gymnasium 1.2.2): run it "
            f"in the venv of `make venv-rllib` (.venv-rllib/bin/hawkmoth) ({err})"
        ) from err
    return ppo


def env_config(cfg: Mapping[str, Any], stage: int) -> dict[str, Any]:
    """The keywords of the runners' ``make_vec`` for curriculum ``stage``."""
    common, per_env = stage_env_options(cfg, stage)
    out: dict[str, Any] = {
        **common,
        "autoreset_mode": "NextStep",
        "num_threads": int(cfg["threads"]["env"]),
    }
    if per_env is not None:
        out["per_env"] = per_env
    return out


def _lr(cfg: Mapping[str, Any]) -> Any:
    ppo = cfg["ppo"]
    if ppo["lr_schedule"] == "linear":
        end = float(ppo["learning_rate_final"])
        return [[0, float(ppo["learning_rate"])], [int(cfg["total_timesteps"]), end]]
    return float(ppo["learning_rate"])


def algorithm_config(cfg: Mapping[str, Any], env_runners: int = 1, stage: int = 0) -> Any:
    """RLlib's ``PPOConfig`` of a training config (see the module docstring)."""
    ppo_mod = import_rllib()
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    ppo = cfg["ppo"]
    arch = ppo["net_arch"]
    hidden = list(arch["pi"]) if isinstance(arch, Mapping) else list(arch)
    n_envs, n_steps = int(ppo["n_envs"]), int(ppo["n_steps"])
    runners = max(1, int(env_runners))
    return (
        ppo_mod.PPOConfig()
        .framework("torch")
        .environment(ENV_ID, env_config=env_config(cfg, stage))
        .env_runners(
            num_env_runners=int(env_runners),
            num_envs_per_env_runner=n_envs,
            rollout_fragment_length=n_steps,
            gym_env_vectorize_mode="vector_entry_point",
            num_cpus_per_env_runner=1,
        )
        .learners(num_learners=0)
        .training(
            lr=_lr(cfg),
            gamma=float(ppo["gamma"]),
            lambda_=float(ppo["gae_lambda"]),
            clip_param=float(ppo["clip_range"]),
            vf_clip_param=float("inf"),
            entropy_coeff=float(ppo["ent_coef"]),
            vf_loss_coeff=float(ppo["vf_coef"]),
            use_kl_loss=False,
            grad_clip=float(ppo["max_grad_norm"]),
            grad_clip_by="global_norm",
            num_epochs=int(ppo["n_epochs"]),
            minibatch_size=int(ppo["batch_size"]),
            train_batch_size_per_learner=n_steps * n_envs * runners,
        )
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=hidden,
                fcnet_activation=str(ppo["activation"]),
                vf_share_layers=False,
            )
        )
        .debugging(seed=int(cfg["seed"]))
    )


class RLlibPolicy:
    """An RLlib module with the ``predict`` of an SB3 model (what
    :func:`hawkmoth_gym.training.run_evaluation` calls): the mean of its Gaussian, clipped
    to the action box."""

    def __init__(self, module: Any) -> None:
        self.module = module

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        import torch

        o = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        with torch.no_grad():
            out = self.module.forward_inference({"obs": o})
        dist = out["action_dist_inputs"].numpy()
        mean = dist[..., : dist.shape[-1] // 2]
        return np.clip(mean, -1.0, 1.0), None


def _switch_env(runner: Any, options: Mapping[str, Any]) -> bool:
    """In an env runner: rebuild its vector env with ``options`` (a curriculum stage)."""
    runner.config.env_config.clear()
    runner.config.env_config.update(options)
    runner.make_env()
    return True


def _iteration_row(result: Mapping[str, Any]) -> dict[str, Any]:
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_LEN_MEAN,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
        NUM_EPISODES,
    )

    runners = result.get(ENV_RUNNER_RESULTS, {})
    row: dict[str, Any] = {
        "iteration": int(result["training_iteration"]),
        "step": int(result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME) or 0),
        "episodes": int(runners.get(NUM_EPISODES) or 0),
    }
    for key, name in ((EPISODE_RETURN_MEAN, "mean_return"), (EPISODE_LEN_MEAN, "mean_length")):
        value = runners.get(key)
        if value is not None and np.isfinite(value):
            row[name] = float(value)
    return row


def train_rllib(
    cfg: Mapping[str, Any],
    out_dir: str | Path,
    *,
    env_runners: int = 1,
    address: str | None = None,
    config_path: str | Path | None = None,
    command: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Trains with RLlib into ``out_dir``; returns the meta data (as ``meta.json``)."""
    import ray

    import_rllib()
    t_start, started, cfg, out = start_run(cfg, out_dir)
    cpu_start = time.process_time()
    total = int(cfg["total_timesteps"])
    ev_freq, ck_freq = int(cfg["eval"]["freq"]), int(cfg["checkpoint"]["freq"])
    keep = int(cfg["checkpoint"]["keep"] or 0)
    log: dict[str, Any] = {
        "iterations": [],
        "evaluations": [],
        "stages": [],
        "best": None,
        "learning_curve": [],
    }
    stop = False
    metric = cfg["eval"]["metric"]
    with connect(address or "local", num_cpus=None):
        algo = algorithm_config(cfg, env_runners).build_algo()
        try:
            stage = 0
            log["stages"].append({"stage": 0, "start_step": 0})
            steps = 0
            next_eval = next_eval_step(cfg, 0)
            next_ckpt = ck_freq if ck_freq > 0 else None
            t_learn = time.perf_counter()
            eval_s = 0.0

            def evaluate(step: int) -> None:
                nonlocal eval_s, stop
                t0 = time.perf_counter()
                scores = run_evaluation(RLlibPolicy(algo.get_module()), None, cfg)
                scores["step"], scores["stage"] = step, stage
                log["evaluations"].append(scores)
                competent = bool(scores["competent"])
                stop = competent and bool(cfg["competence"]["stop"])
                # the best by the metric; a run that stops at competence ends with that model
                if log["best"] is None or stop or scores[metric] > log["best"]["score"]:
                    log["best"] = {
                        "step": step,
                        "score": scores[metric],
                        "metric": metric,
                        "competent": competent,
                    }
                    best_dir = out / "best"
                    if best_dir.exists():
                        shutil.rmtree(best_dir)
                    algo.save_to_path(str(best_dir.resolve()))
                log["learning_curve"].append(
                    curve_point(
                        scores,
                        time.perf_counter() - t_start,
                        time.process_time() - cpu_start,
                        step,
                    )
                )
                eval_s += time.perf_counter() - t0

            if ev_freq > 0:
                evaluate(0)  # the untrained policy: where the learning curve starts
            while steps < total and not stop:
                result = algo.train()
                row = _iteration_row(result)
                steps = row["step"]
                row["stage"] = stage
                log["iterations"].append(row)
                if next_eval is not None and steps >= next_eval:
                    next_eval = next_eval_step(cfg, steps)
                    evaluate(steps)
                if next_ckpt is not None and steps >= next_ckpt:
                    next_ckpt = (steps // ck_freq + 1) * ck_freq
                    algo.save_to_path(str((out / "checkpoints" / f"step_{steps:010d}").resolve()))
                    if keep > 0:
                        for old in sorted((out / "checkpoints").glob("step_*"))[:-keep]:
                            _remove_dir(old)
                new_stage = stage_index(cfg, steps)
                if new_stage != stage and steps < total and not stop:
                    stage = new_stage
                    options = env_config(cfg, stage)
                    algo.env_runner_group.foreach_env_runner(
                        lambda r, o=options: _switch_env(r, o), local_env_runner=True
                    )
                    log["stages"].append({"stage": stage, "start_step": steps})
                write_json(out / "training_log.json", log)
            learn_s = time.perf_counter() - t_learn
            if ev_freq > 0 and (not log["evaluations"] or log["evaluations"][-1]["step"] != steps):
                evaluate(steps)
            final = out / "final"
            if final.exists():
                shutil.rmtree(final)
            algo.save_to_path(str(final.resolve()))
            runners_cpu = ray.cluster_resources().get("CPU")
        finally:
            algo.stop()
    wall = time.perf_counter() - t_start
    meta = {
        "engine": "rllib",
        "command": list(command) if command is not None else list(sys.argv),
        "config_path": None if config_path is None else str(config_path),
        "config": cfg,
        "seed": int(cfg["seed"]),
        **{k: v for k, v in provenance.record().items() if k != "date"},
        "ray": ray.__version__,
        "env_runners": int(env_runners),
        "envs_per_runner": int(cfg["ppo"]["n_envs"]),
        "address": address,
        "cluster_cpus": runners_cpu,
        "started_utc": started.isoformat(timespec="seconds"),
        "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "total_env_steps": steps,
        "iterations": len(log["iterations"]),
        "timing": {
            "wall_clock_s": wall,
            "train_loop_s": learn_s,
            "evaluation_s": eval_s,
            "env_steps_per_s_overall": steps / wall if wall else 0.0,
        },
        **time_to_competence(log["learning_curve"]),
        "competence": cfg["competence"],
        "stopped_at_competence": stop,
        "best": log["best"],
        "final_evaluation": log["evaluations"][-1] if log["evaluations"] else None,
        "files": {
            "final": "final",
            "best": "best",
            "log": "training_log.json",
            "learning_curve": "learning_curve.json",
            "learning_curve_png": "learning_curve.png",
        },
    }
    write_json(out / "training_log.json", log)
    write_learning_curve(out, log["learning_curve"], cfg["competence"])
    write_json(out / "meta.json", meta)
    return meta


def main(
    config_path: str | Path,
    out_dir: str | Path | None = None,
    *,
    env_runners: int = 1,
    address: str | None = None,
    command: Sequence[str] | None = None,
    **overrides: Any,
) -> int:
    """``hawkmoth train --engine rllib``: 0; 2 for a user error; 1 without RLlib.
    ``overrides`` (top-level config keys, e.g. ``seed``) apply over the file's."""
    try:
        cfg = load_config(config_path, **overrides)
        if env_runners < 0:
            raise ValueError(f"--env-runners must be >= 0, got {env_runners}")
        if address is not None:
            check_address(address)
    except (HawkmothError, OSError, ValueError) as err:
        print(f"hawkmoth train: {one_line(err)}", file=sys.stderr)
        return 2
    out = Path(out_dir) if out_dir is not None else default_out_dir(config_path, None)
    try:
        meta = train_rllib(
            cfg,
            out,
            env_runners=env_runners,
            address=address,
            config_path=config_path,
            command=command,
        )
    except ImportError as err:
        print(f"hawkmoth train: {one_line(err)}", file=sys.stderr)
        return 1
    t = meta["timing"]
    print(
        f"trained {meta['total_env_steps']:,} env steps with RLlib ({meta['env_runners']} env "
        f"runner(s) × {meta['envs_per_runner']} envs, {meta['iterations']} iterations) in "
        f"{t['wall_clock_s']:.0f} s: {t['env_steps_per_s_overall']:.0f} steps/s"
    )
    fe = meta["final_evaluation"] or {}
    if fe:
        print(
            f"final evaluation: mean return {fe['mean_return']:.1f}, survived "
            f"{fe['mean_survived_wingbeats']:.1f} wingbeats on average, survival "
            f"{100 * fe['survival_rate']:.0f} % ({fe['episodes']} episodes)"
        )
    print(f"wrote {out / 'final'}, {out / 'training_log.json'}, {out / 'meta.json'}")
    return 0


__all__ = ["ENV_ID", "RLlibPolicy", "algorithm_config", "env_config", "main", "train_rllib"]
