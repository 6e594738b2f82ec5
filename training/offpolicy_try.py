"""An off-policy try of the fast recipe's table (docs/training.md): ``python
training/offpolicy_try.py --algo sac|tqc|crossq [--config fast] [--seed 0] [--wall 300]
[--out DIR]``.

Trains stable-baselines3's SAC (or sb3-contrib's TQC / CrossQ) on the same native batch,
reward, normalisation, curriculum stage mix and evaluation set as the config's PPO run
(:func:`hawkmoth_gym.training_sb3.make_train_env`, the config's last curriculum stage
from the start), evaluates every ``--eval-every`` env steps on the config's scenarios
with its ``[competence]`` criterion (:func:`hawkmoth_gym.training_common.run_evaluation`),
and stops when competent or after ``--wall`` seconds. Writes ``OUT/curve.json`` (one point
per evaluation: wall and CPU s, env steps, survival and RMS per level, pulses). Not a
supported training path (``hawkmoth train`` is PPO): a measurement for the table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from hawkmoth_gym.training_common import curve_point, run_evaluation
from hawkmoth_gym.training_config import load_config
from hawkmoth_gym.training_sb3 import make_train_env


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="offpolicy_try.py", description=__doc__)
    ap.add_argument("--algo", choices=("sac", "tqc", "crossq"), default="sac")
    ap.add_argument("--config", default="fast")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wall", type=float, default=300.0, help="wall-clock budget, s")
    ap.add_argument("--eval-every", type=int, default=50_000, help="env steps")
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--gradient-steps", type=int, default=4, help="per vector step")
    ap.add_argument("--batch-size", type=int, default=512)
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--out", default="results/offpolicy")
    args = ap.parse_args(argv)

    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    cfg = load_config(args.config)
    cfg["seed"] = args.seed
    cfg["ppo"]["n_envs"] = args.n_envs
    stage = max(0, len(cfg["curriculum"]["stages"]) - 1)
    env = VecNormalize(
        VecMonitor(make_train_env(cfg, stage, args.seed)),
        norm_obs=True,
        norm_reward=False,
        gamma=cfg["ppo"]["gamma"],
    )
    kwargs = {
        "learning_rate": 3e-4,
        "buffer_size": 1_000_000,
        "batch_size": args.batch_size,
        "gamma": cfg["ppo"]["gamma"],
        "train_freq": 1,
        "gradient_steps": args.gradient_steps,
        "learning_starts": 5_000,
        "policy_kwargs": {"net_arch": [args.width, args.width]},
        "seed": args.seed,
        "device": "cpu",
        "verbose": 0,
    }
    if args.algo == "sac":
        model = SAC("MlpPolicy", env, tau=0.005, **kwargs)
    else:
        import sb3_contrib

        cls = {"tqc": sb3_contrib.TQC, "crossq": sb3_contrib.CrossQ}[args.algo]
        model = cls("MlpPolicy", env, **kwargs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    curve: list[dict] = []
    t0, c0 = time.perf_counter(), time.process_time()
    while True:
        model.learn(args.eval_every, reset_num_timesteps=False)
        scores = run_evaluation(model, env, cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        point = curve_point(scores, wall, cpu, int(model.num_timesteps))
        curve.append(point)
        (out / "curve.json").write_text(json.dumps(curve, indent=1))
        rms = " ".join(f"{k}={v:.3f}" for k, v in point["rms_R"].items())
        surv = " ".join(f"{k}={v:.2f}" for k, v in point["survival"].items())
        print(f"{point['env_steps']:>8} wall {wall:6.0f} cpu {cpu:6.0f} surv {surv} rms {rms}")
        if point["competent"] or wall > args.wall:
            break
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
