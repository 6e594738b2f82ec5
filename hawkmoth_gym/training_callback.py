"""The stable-baselines3 callback of :func:`hawkmoth_gym.training_sb3.train`: progress bar,
curriculum, episode statistics, evaluations with the learning curve, the competence stop
and best-model saving, checkpoints and the time split (the output layout is in
:mod:`hawkmoth_gym.training_sb3`'s docstring)."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from .checkpoint import RESUME_FILE, _remove_dir, capture_training_state, save_pair
from .training_common import CURVE_JSON, curve_point, report_metrics, run_evaluation, write_json
from .training_config import log_std_bound, next_eval_step, stage_index, task_config


def make_callback_class() -> type:
    """The callback class (built on first use: stable-baselines3 is imported lazily)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCallback(BaseCallback):
        """Progress bar, curriculum, episode statistics, evaluations with best-model
        saving, checkpoints, and the time split."""

        def __init__(
            self,
            cfg,
            out: Path,
            timed,
            vecnorm,
            log: dict,
            start_stage: int,
            *,
            make_env,
            clocks,
            monitor=None,
            on_report=None,
        ):
            """``make_env(cfg, stage, seed)`` builds a curriculum stage's raw batch;
            ``clocks()`` is the run's (wall, CPU) seconds so far."""
            super().__init__(verbose=0)
            self.make_env, self.clocks = make_env, clocks
            self.stopped_at_competence = False
            self.cfg, self.out, self.timed, self.vecnorm, self.log = cfg, out, timed, vecnorm, log
            self.monitor = monitor
            # chunked reporting (a sweep's Tune trial): the evaluations and the checkpoint
            # made since the last report, handed over between rollouts
            self.on_report = on_report
            self._reported_evals = len(log["evaluations"])
            self._new_checkpoint: Path | None = None
            self.stage = start_stage
            self.bar = None
            self.eval_s = 0.0
            self.checkpoint_s = 0.0
            self.rollout_s = 0.0
            self.learn_s = 0.0
            # the same split in process CPU seconds (all threads; robust to a loaded machine)
            self.eval_cpu_s = self.checkpoint_cpu_s = self.rollout_cpu_s = self.learn_cpu_s = 0.0
            self._in_rollout_extra_cpu = 0.0
            self._c_rollout = self._c_learn = 0.0
            self._in_rollout_extra = 0.0
            self._t_rollout: float | None = None
            self._t_learn: float | None = None
            self._episodes: list[tuple[float, float]] = []
            self._wb_per_step = 0.5
            self._max_wb = 150.0
            self.best = log.get("best")
            self._next_eval: int | None = None
            self._next_ckpt = None

        # timing helpers
        def _on_training_start(self) -> None:
            n = self.model.num_timesteps
            ev, ck = self.cfg["eval"]["freq"], self.cfg["checkpoint"]["freq"]
            self._next_eval = next_eval_step(self.cfg, n) if ev > 0 else None
            self._next_ckpt = (n // ck + 1) * ck if ck > 0 else None
            cfg_env = json.loads(self._env_config())
            from .controllers import control_period_wingbeats

            self._wb_per_step = control_period_wingbeats(cfg_env)
            self._max_wb = float(cfg_env["termination"]["max_wingbeats"])
            if self.cfg["progress_bar"]:
                from tqdm.auto import tqdm

                self.bar = tqdm(
                    total=self.cfg["total_timesteps"],
                    initial=n,
                    unit="step",
                    unit_scale=True,
                    dynamic_ncols=True,
                    desc="train",
                    mininterval=1.0,
                )

        def _env_config(self) -> str:
            from .config import build_config

            return build_config(task_config(self.cfg), **self.cfg["env"])

        def _on_rollout_start(self) -> None:
            now, cpu = time.perf_counter(), time.process_time()
            if self._t_learn is not None:
                self.learn_s += now - self._t_learn
                self.learn_cpu_s += cpu - self._c_learn
                self._t_learn = None
            self._maybe_checkpoint()
            self.report()
            stage = stage_index(self.cfg, self.model.num_timesteps)
            if stage != self.stage:
                self._switch_stage(stage)
            self._bound_log_std()
            self._t_rollout, self._c_rollout = time.perf_counter(), time.process_time()
            self._in_rollout_extra = self._in_rollout_extra_cpu = 0.0
            self._episodes = []

        def _bound_log_std(self) -> None:
            """Clamps the policy's log std to ``ppo.log_std_final``'s bound at this step
            (:func:`hawkmoth_gym.training_config.log_std_bound`); a no-op without it."""
            bound = log_std_bound(self.cfg, int(self.model.num_timesteps))
            log_std = getattr(self.model.policy, "log_std", None)
            if bound is None or log_std is None:
                return
            import torch

            with torch.no_grad():
                log_std.clamp_(max=bound)

        def _switch_stage(self, stage: int) -> None:
            seed = self.cfg["seed"] + 100_000 * stage + self.model.num_timesteps
            self.timed.swap(self.make_env(self.cfg, stage, seed))
            model: Any = self.model  # its rollout state is PPO's, not the base class's
            model._last_obs = model.env.reset()
            model._last_episode_starts = np.ones(model.env.num_envs, dtype=bool)
            self.stage = stage
            self.log["stages"].append(
                {
                    "stage": stage,
                    "gust": self.cfg["curriculum"]["stages"][stage][1],
                    "start_step": int(self.model.num_timesteps),
                }
            )

        def _on_step(self) -> bool:
            n_envs = self.training_env.num_envs
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self._episodes.append((float(ep["r"]), float(ep["l"]) * self._wb_per_step))
            if self.bar is not None:
                self.bar.update(n_envs)
            n = self.model.num_timesteps
            if self._next_eval is not None and n >= self._next_eval:
                self._next_eval = next_eval_step(self.cfg, n)
                self._evaluate()
            # False ends learn() here: the model is the one just found competent
            return not self.stopped_at_competence

        def _maybe_checkpoint(self) -> None:
            # between rollouts only: after the gradient update, before the next rollout
            # (and its curriculum switch), the state a resume can rebuild exactly
            n = self.model.num_timesteps
            if self._next_ckpt is not None and n >= self._next_ckpt:
                ck = self.cfg["checkpoint"]["freq"]
                self._next_ckpt = (n // ck + 1) * ck
                self._checkpoint()

        def _on_rollout_end(self) -> None:
            now, cpu = time.perf_counter(), time.process_time()
            if self._t_rollout is not None:
                self.rollout_s += now - self._t_rollout - self._in_rollout_extra
                self.rollout_cpu_s += cpu - self._c_rollout - self._in_rollout_extra_cpu
            self._t_rollout = None
            self._t_learn, self._c_learn = now, cpu
            eps = self._episodes
            entry: dict[str, Any] = {
                "step": int(self.model.num_timesteps),
                "stage": self.stage,
                "episodes": len(eps),
            }
            if eps:
                r = np.array([e[0] for e in eps])
                ln = np.array([e[1] for e in eps])
                entry.update(
                    mean_return=float(r.mean()),
                    mean_length_wingbeats=float(ln.mean()),
                    full_length_share=float(np.mean(ln >= self._max_wb - 1e-6)),
                )
                if self.bar is not None:
                    self.bar.set_postfix(
                        ep_wb=f"{ln.mean():.1f}", ret=f"{r.mean():.1f}", stage=self.stage
                    )
            self.log["rollouts"].append(entry)

        def _evaluate(self) -> None:
            t0, c0 = time.perf_counter(), time.process_time()
            scores = run_evaluation(self.model, self.vecnorm, self.cfg)
            scores["step"] = int(self.model.num_timesteps)
            scores["stage"] = self.stage
            self.log["evaluations"].append(scores)
            metric = self.cfg["eval"]["metric"]
            competent = bool(scores["competent"])
            stop = competent and bool(self.cfg["competence"]["stop"])
            # the best by the metric; a run that stops at competence ends with that model
            if self.best is None or stop or scores[metric] > self.best["score"]:
                self.best = {
                    "step": scores["step"],
                    "score": scores[metric],
                    "metric": metric,
                    "competent": competent,
                }
                self.log["best"] = self.best
                save_pair(self.model, self.vecnorm, self.out / "best", {"eval.json": scores})
            self.stopped_at_competence = stop
            self.logger.record("eval/mean_return", scores["mean_return"])
            self.logger.record("eval/mean_survived_wingbeats", scores["mean_survived_wingbeats"])
            self.logger.record("eval/survival_rate", scores["survival_rate"])
            self.logger.record("eval/competent", float(competent))
            wall, cpu = self.clocks()
            self.log["learning_curve"].append(
                curve_point(scores, wall, cpu, int(self.model.num_timesteps))
            )
            write_json(self.out / "training_log.json", self.log)
            # the figure once at the end (train); the points after every evaluation
            write_json(self.out / CURVE_JSON, self.log["learning_curve"])
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            self.eval_s += dt
            self.eval_cpu_s += dc
            if self._t_rollout is not None:
                self._in_rollout_extra += dt
                self._in_rollout_extra_cpu += dc

        def _checkpoint(self) -> None:
            t0, c0 = time.perf_counter(), time.process_time()
            n = int(self.model.num_timesteps)
            d = self.out / "checkpoints" / f"step_{n:010d}"
            wall, cpu = self.clocks()
            extra: dict[str, Any] = {
                "state.json": {
                    "num_timesteps": n,
                    "stage": self.stage,
                    "wall_s": wall,
                    "cpu_s": cpu,
                },
                "training_log.json": self.log,
            }
            if self.monitor is not None:
                extra[RESUME_FILE] = capture_training_state(
                    self.model, self.timed, self.monitor, self.vecnorm
                )
            save_pair(self.model, self.vecnorm, d, extra)
            self._new_checkpoint = d
            keep = self.cfg["checkpoint"]["keep"]
            if keep and keep > 0:
                all_ckpts = sorted((self.out / "checkpoints").glob("step_*"))
                for old in all_ckpts[:-keep]:
                    _remove_dir(old)
            # checkpoints a crash left half-built (never visible under their own name)
            for stale in (self.out / "checkpoints").glob(".step_*.tmp-*"):
                shutil.rmtree(stale, ignore_errors=True)
            write_json(self.out / "training_log.json", self.log)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            self.checkpoint_s += dt
            self.checkpoint_cpu_s += dc
            if self._t_rollout is not None:
                self._in_rollout_extra += dt
                self._in_rollout_extra_cpu += dc

        def report(self, final: bool = False) -> None:
            """Hands the evaluations and the checkpoint made since the last call to
            ``on_report(metrics, checkpoint_dir)`` (nothing new, no call unless
            ``final``): one call per new evaluation, the checkpoint with the last of
            them; ``metrics`` is :func:`report_metrics` of the evaluation."""
            if self.on_report is None:
                return
            evals = self.log["evaluations"]
            new = evals[self._reported_evals :]
            self._reported_evals = len(evals)
            ckpt, self._new_checkpoint = self._new_checkpoint, None
            if not new and (ckpt is not None or final):
                new = evals[-1:]  # a checkpoint (or the end) without a new evaluation
            if not new and (ckpt is not None or final):
                new = [{"step": int(self.model.num_timesteps), "stage": self.stage}]
            for i, scores in enumerate(new):
                last = i == len(new) - 1
                metrics = report_metrics(scores, int(self.model.num_timesteps))
                if final and last:
                    metrics["last_report"] = True
                self.on_report(metrics, ckpt if last else None)

        def _on_training_end(self) -> None:
            if self._t_learn is not None:
                self.learn_s += time.perf_counter() - self._t_learn
                self.learn_cpu_s += time.process_time() - self._c_learn
                self._t_learn = None
            self._maybe_checkpoint()
            if self.bar is not None:
                self.bar.close()
                self.bar = None

    return TrainingCallback
