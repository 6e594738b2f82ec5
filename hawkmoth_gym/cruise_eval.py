"""Train and evaluate controllers of ``HawkmothCruise-v0``: the open loop (the trim
schedule), the gain-scheduled LQR and a PPO policy, on seeded scenarios (docs/forward.md).

``python -m hawkmoth_gym.cruise_eval --out DIR`` evaluates the baselines and the shipped
policy (``hawkmoth_gym/data/policies/ppo_cruise``) and writes ``DIR/cruise_eval.json`` (the
table) and ``DIR/cruise_eval.png`` (RMS error and survival per controller and gust
level, and one scenario's command and responses); ``--train-seconds S`` first trains a
new PPO policy for about S seconds of wall time (``--train-out DIR2`` keeps it).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import atomic
from .cruise_control import (
    EVAL_GUSTS,
    EVAL_SEEDS,
    CruiseOpenLoop,
    ScheduledLQRController,
    evaluate_cruise,
)

#: The shipped PPO policy (SB3 zip) and its metadata.
POLICY_DIR = Path(__file__).parent / "data" / "policies" / "ppo_cruise"
#: The environments the policy is trained in: the default cruise task, 3 of the 8 in still
#: air and 5 in moderate gusts (the evaluation's two levels).
TRAIN_GUSTS: tuple[str, ...] = ("none",) * 3 + ("moderate",) * 5
#: PPO settings (SB3): short rollouts over 8 envs, a small network, a narrow initial
#: action noise (the zero action is already the open-loop schedule).
PPO_KWARGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 512,
    "n_epochs": 5,
    "learning_rate": 3e-4,
    "gamma": 0.98,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.5},
}
TRAIN_ENVS = len(TRAIN_GUSTS)
#: The softer LQR's state weights: u and w at Bryson's scale 0.2 U (≈ 0.56 m/s) instead of
#: 0.05 U: less tracking, more margin for the gusts.
SOFT_Q: dict[str, float] = {"u": 1.0 / 0.2**2, "w": 1.0 / 0.2**2}


def train_ppo(
    seconds: float, seed: int = 0, out: Path | None = None, init: Path | None = None
) -> tuple[Any, dict]:
    """PPO on the cruise task for about ``seconds`` of wall time (whole rollouts), from a new
    policy or continuing the one saved in ``init``; returns the model and a record (env
    steps, wall time, and the record of ``init``'s training as ``continued_from``)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from .cruise import make_cruise_sb3_vec_env

    torch.set_num_threads(1)
    per_env = [{"gust": g} for g in TRAIN_GUSTS]
    venv = make_cruise_sb3_vec_env(TRAIN_ENVS, seed=seed, per_env=per_env)
    before: dict[str, Any] | None = None
    if init is None:
        model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **PPO_KWARGS)
    else:
        model = PPO.load(init / "model.zip", env=venv, device="cpu", seed=seed)
        before = json.loads((init / "meta.json").read_text())
    start = time.perf_counter()

    class Budget(BaseCallback):
        def _on_step(self) -> bool:
            return time.perf_counter() - start < seconds

    model.learn(total_timesteps=10**9, callback=Budget(), reset_num_timesteps=init is None)
    wall = time.perf_counter() - start
    record: dict[str, Any] = {
        "env_steps": int(model.num_timesteps),
        "wall_s": wall + (before["wall_s"] if before else 0.0),
        "this_run_wall_s": wall,
        "seed": seed,
        "gusts": list(TRAIN_GUSTS),
        "ppo": PPO_KWARGS,
        "num_envs": TRAIN_ENVS,
        "continued_from": before,
    }
    venv.close()
    if out is not None:

        def write_model(p: Path) -> None:
            model.save(p)

        def write_record(p: Path) -> None:
            atomic.write_json(p, record, indent=1)

        # the policy and its record as one unit (an interrupted save leaves neither)
        atomic.commit_files(
            out,
            {
                "model.zip": write_model,
                "meta.json": write_record,
            },
        )
    return model, record


def ppo_act(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic action of an SB3 model on a batch of observations."""

    def act(obs: np.ndarray) -> np.ndarray:
        a, _ = model.predict(obs, deterministic=True)
        return np.asarray(a, dtype=np.float32)

    return act


def load_policy(path: Path = POLICY_DIR) -> Any:
    """The SB3 PPO model saved in ``path`` (``model.zip``)."""
    from stable_baselines3 import PPO

    return PPO.load(path / "model.zip", device="cpu")


def controllers(policy: Any | None) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """``name -> act`` of the open loop, the scheduled LQR and (if given) the policy."""
    out: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        "open_loop": CruiseOpenLoop(7).act,
        "scheduled_lqr": ScheduledLQRController.from_env_config().act,
        "scheduled_lqr_soft": ScheduledLQRController.from_env_config(Q=SOFT_Q).act,
    }
    if policy is not None:
        out["ppo"] = ppo_act(policy)
    return out


def trace(act: Callable[[np.ndarray], np.ndarray], seed: int, gust: str) -> dict[str, list]:
    """One scenario's command and forward velocity error per control step (for the figure)."""
    from . import _core
    from .cruise import HawkmothCruiseEnv

    env = HawkmothCruiseEnv(gust=gust)
    obs, _ = env.reset(seed=seed)
    unit = _core.Simulator(json.dumps(env.config["model"])).units()["velocity_mps"]
    names = env.obs_names
    i_cmd, i_err = names.index("speed_command"), names.index("velocity_error_x")
    out: dict[str, list] = {"t_s": [], "command_mps": [], "speed_mps": []}
    dt = env._core.control_period_s
    for k in range(1, 100000):
        obs, _, te, tr, _ = env.step(act(obs[None])[0])
        c, e = float(obs[i_cmd]) * unit, float(obs[i_err]) * unit
        out["t_s"].append(k * dt)
        out["command_mps"].append(c)
        out["speed_mps"].append(c + e)
        if te or tr:
            break
    env.close()
    return out


def figure(result: Mapping[str, Any], traces: Mapping[str, Any], path: Path) -> None:
    """RMS error and survival per controller and gust level, and one scenario's traces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = result["table"]
    names = list(table)
    gusts = result["gusts"]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    width = 0.8 / len(names)
    for j, name in enumerate(names):
        xs = np.arange(len(gusts)) + j * width
        ax[0].bar(xs, [table[name][g]["rms_speed_error_mps"] for g in gusts], width, label=name)
        ax[1].bar(xs, [table[name][g]["survival"] for g in gusts], width, label=name)
    for a, title in zip(ax[:2], ("RMS forward-velocity error, m/s", "survival"), strict=True):
        a.set_xticks(np.arange(len(gusts)) + 0.4 - width / 2, gusts)
        a.set_title(title)
    ax[0].legend(fontsize=8)
    longest = max(traces.values(), key=lambda tr: len(tr["t_s"]))
    ax[2].plot(longest["t_s"], longest["command_mps"], "k--", label="command")
    for name, tr in traces.items():
        ax[2].plot(tr["t_s"], tr["speed_mps"], lw=0.8, label=name)
    ax[2].set_xlabel("t, s")
    ax[2].set_ylabel("forward velocity, m/s")
    ax[2].set_title(f"seed {result['seeds'][0]}, gust {gusts[-1]}")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    atomic.save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hawkmoth_gym.cruise_eval", description=__doc__)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--train-seconds", type=float, default=0.0)
    p.add_argument("--train-out", type=Path, default=None)
    p.add_argument("--train-from", type=Path, default=None)
    p.add_argument("--policy", type=Path, default=None)
    p.add_argument("--no-policy", action="store_true")
    p.add_argument("--seeds", type=int, default=len(EVAL_SEEDS))
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {}
    policy = None
    if args.train_seconds > 0:
        policy, record = train_ppo(args.train_seconds, out=args.train_out, init=args.train_from)
    elif not args.no_policy:
        path = args.policy or POLICY_DIR
        if (path / "model.zip").exists():
            policy = load_policy(path)
    acts = controllers(policy)
    seeds = EVAL_SEEDS[: args.seeds]
    t0 = time.perf_counter()
    result = evaluate_cruise(acts, gusts=EVAL_GUSTS, seeds=seeds)
    result["evaluation_wall_s"] = time.perf_counter() - t0
    if record:
        result["training"] = record
    traces = {name: trace(a, seeds[0], EVAL_GUSTS[-1]) for name, a in acts.items()}
    atomic.write_json(args.out / "cruise_eval.json", result, indent=1)
    figure(result, traces, args.out / "cruise_eval.png")
    for name, rows in result["table"].items():
        cells = "  ".join(
            f"{g}: rms {rows[g]['rms_speed_error_mps']:.3f} m/s surv {rows[g]['survival']:.2f}"
            for g in result["gusts"]
        )
        print(f"{name:14s} {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
