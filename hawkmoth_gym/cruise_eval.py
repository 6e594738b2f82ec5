"""Train and evaluate controllers of ``HawkmothCruise-v0``: the open loop (the trim
schedule), the gain-scheduled LQRs and a PPO policy, on seeded scenarios (docs/forward.md).

``python -m hawkmoth_gym.cruise_eval --recipe training/cruise.toml --train-out DIR`` trains
the recipe (``make train-cruise``: the shipped policy ``hawkmoth_gym/data/policies/ppo_cruise``
bit for bit); ``--out EVAL`` then evaluates it against the baselines into
``EVAL/cruise_eval.json`` and ``EVAL/cruise_eval.png``. ``hawkmoth evaluate --task cruise``
(:mod:`hawkmoth_gym.stages.cruise`) evaluates the shipped policy or any other.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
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
#: The softer LQR's state weights: u and w at Bryson's scale 0.2 U (≈ 0.56 m/s) instead of
#: 0.05 U: less tracking, more margin for the gusts.
SOFT_Q: dict[str, float] = {"u": 1.0 / 0.2**2, "w": 1.0 / 0.2**2}
#: The PPO keys a recipe may set (SB3 ``PPO`` keywords) and the policy keys under
#: ``[ppo.policy_kwargs]``.
RECIPE_PPO_KEYS = frozenset(
    {
        "n_steps",
        "batch_size",
        "n_epochs",
        "learning_rate",
        "gamma",
        "gae_lambda",
        "clip_range",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "policy_kwargs",
    }
)
RECIPE_POLICY_KEYS = frozenset({"net_arch", "log_std_init"})


def load_recipe(path: Path) -> dict[str, Any]:
    """The cruise training recipe in the TOML file ``path``, checked: ``seed`` (int),
    ``[env]`` (a nested env configuration applied to every training env, e.g.
    ``reward = {survival = 0.5}``), ``[ppo]`` (SB3 PPO keywords, :data:`RECIPE_PPO_KEYS`)
    and one or more ``[[stages]]`` with ``env_steps`` (> 0) and ``gusts`` (one level per
    env, the same number of envs in every stage). A missing, unknown or badly typed key is
    a :class:`~hawkmoth_gym.errors.TrainingConfigError` naming it."""
    from .errors import TrainingConfigError

    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef, import-not-found]

    try:
        with open(path, "rb") as fh:
            r = tomllib.load(fh)
    except OSError as err:
        raise TrainingConfigError(f"`recipe`: cannot read {path}: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise TrainingConfigError(f"`recipe`: {path} is not TOML: {err}") from err
    unknown = set(r) - {"seed", "env", "ppo", "stages"}
    if unknown:
        raise TrainingConfigError(f"`{sorted(unknown)[0]}`: not a cruise recipe key")
    if not isinstance(r.get("seed"), int) or isinstance(r.get("seed"), bool):
        raise TrainingConfigError(f"`seed` must be an integer, got {r.get('seed')!r}")
    if not isinstance(r.setdefault("env", {}), dict):
        raise TrainingConfigError("`env` must be a table")
    ppo = r.get("ppo")
    if not isinstance(ppo, dict):
        raise TrainingConfigError("`ppo` must be a table")
    for key in ppo:
        if key not in RECIPE_PPO_KEYS:
            raise TrainingConfigError(f"`ppo.{key}`: not a PPO key of the cruise recipe")
    for key in ppo.get("policy_kwargs", {}):
        if key not in RECIPE_POLICY_KEYS:
            raise TrainingConfigError(f"`ppo.policy_kwargs.{key}`: not a policy key")
    stages = r.get("stages")
    if not isinstance(stages, list) or not stages:
        raise TrainingConfigError("`stages` must be a non-empty array of tables")
    n_envs = None
    for i, st in enumerate(stages):
        if not isinstance(st, dict) or set(st) != {"env_steps", "gusts"}:
            raise TrainingConfigError(f"`stages[{i}]` must have exactly env_steps and gusts")
        steps = st["env_steps"]
        if not isinstance(steps, int) or isinstance(steps, bool) or steps <= 0:
            raise TrainingConfigError(f"`stages[{i}].env_steps` must be an integer > 0")
        gusts = st["gusts"]
        if not isinstance(gusts, list) or not gusts or not all(isinstance(g, str) for g in gusts):
            raise TrainingConfigError(f"`stages[{i}].gusts` must be a list of gust levels")
        if n_envs is not None and len(gusts) != n_envs:
            raise TrainingConfigError(
                f"`stages[{i}].gusts`: {len(gusts)} envs, the first stage has {n_envs}"
            )
        n_envs = len(gusts)
    return r


def parameters_sha256(model: Any) -> str:
    """SHA-256 over the policy's parameters (names, shapes and float bytes in order): equal
    for two trainings exactly when they produced the same network bit for bit."""
    import hashlib

    h = hashlib.sha256()
    for name, t in model.policy.state_dict().items():
        a = t.detach().cpu().numpy()
        h.update(name.encode())
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def train_recipe(
    recipe: Mapping[str, Any], out: Path | None = None, progress: bool = False
) -> tuple[Any, dict]:
    """PPO on the cruise task as ``recipe`` (:func:`load_recipe`) says: its stages one after
    the other (stage ``k``'s envs seeded ``seed + 1000 k + i``), each a fixed number of env
    steps (whole rollouts), one torch thread: the same recipe gives the same network bit
    for bit (with the same torch and SB3). ``progress``: a line on stderr every 250 000
    env steps. Returns the model and the training record (written beside ``model.zip`` as
    ``meta.json`` when ``out`` is given)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from .cruise import make_cruise_sb3_vec_env

    class Log(BaseCallback):
        """A line on stderr every ``every`` env steps (reads the counters only: the
        training is the same with it)."""

        def __init__(self, every: int = 250_000) -> None:
            super().__init__()
            self.every, self.next = every, every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next += self.every
                print(
                    f"  {self.num_timesteps} env steps, {time.perf_counter() - start:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            return True

    torch.set_num_threads(1)
    seed = int(recipe["seed"])
    env_cfg = dict(recipe.get("env", {}))
    ppo_kwargs = dict(recipe["ppo"])
    model: Any = None
    start = time.perf_counter()
    stage_records = []
    for k, st in enumerate(recipe["stages"]):
        per_env = [{"gust": g} for g in st["gusts"]]
        venv = make_cruise_sb3_vec_env(
            len(per_env), seed=seed + 1000 * k, config=env_cfg, per_env=per_env
        )
        if model is None:
            model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **ppo_kwargs)
        else:
            model.set_env(venv)
        t0 = time.perf_counter()
        model.learn(
            total_timesteps=int(st["env_steps"]),
            reset_num_timesteps=k == 0,
            callback=Log() if progress else None,
        )
        stage_records.append(
            {
                "gusts": list(st["gusts"]),
                "env_steps_requested": int(st["env_steps"]),
                "env_steps_after": int(model.num_timesteps),
                "wall_s": time.perf_counter() - t0,
            }
        )
        venv.close()
    wall = time.perf_counter() - start
    import stable_baselines3

    record: dict[str, Any] = {
        # what a controller loading the policy needs (PPOController.load): the task, the
        # env options of its evaluation (none: the recipe's [env] shapes the training
        # reward only) and raw observations (no VecNormalize)
        "config": {"task": "cruise", "env": {}},
        "vecnormalize": False,
        "recipe": dict(recipe),
        "env_steps": int(model.num_timesteps),
        "wall_s": wall,
        "stages": stage_records,
        "parameters_sha256": parameters_sha256(model),
        "versions": {
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
        },
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }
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
    """The SB3 PPO model saved in ``path`` (a ``.zip``, or a directory holding
    ``model.zip``), on the CPU with one torch thread (a small MLP: fastest, and its
    actions repeat bit for bit)."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    path = Path(path)
    # the schedules are training state only (a policy trained elsewhere may pickle its own)
    constant = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    zip_path = path if path.suffix == ".zip" else path / "model.zip"
    return PPO.load(zip_path, device="cpu", custom_objects=constant)


#: The baselines :func:`controllers` builds, by name.
BASELINES: tuple[str, ...] = ("open_loop", "scheduled_lqr", "scheduled_lqr_soft")


def controllers(
    policy: Any | None, baselines: Sequence[str] = BASELINES
) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """``name -> act`` of the ``baselines`` (the open loop, the scheduled LQR, the softer
    LQR: :data:`BASELINES`, in their order) and, if given, the policy (``ppo``)."""
    unknown = [b for b in baselines if b not in BASELINES]
    if unknown:
        raise ValueError(f"unknown baselines {unknown}; expected some of {BASELINES}")
    out: dict[str, Callable[[np.ndarray], np.ndarray]] = {}
    for name in BASELINES:
        if name not in baselines:
            continue
        if name == "open_loop":
            out[name] = CruiseOpenLoop(7).act
        elif name == "scheduled_lqr":
            out[name] = ScheduledLQRController.from_env_config().act
        else:
            out[name] = ScheduledLQRController.from_env_config(Q=SOFT_Q).act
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


def evaluation(
    acts: Mapping[str, Callable[[np.ndarray], np.ndarray]],
    seeds: Sequence[int] = EVAL_SEEDS,
    gusts: Sequence[str] = EVAL_GUSTS,
    progress: bool = False,
    policy: str | None = None,
) -> dict[str, Any]:
    """The JSON document of ``hawkmoth evaluate --task cruise``:
    :func:`~hawkmoth_gym.cruise_control.evaluate_cruise` of ``acts`` with ``task`` and
    ``policy`` (the policy's name or path, None without one)."""
    data = evaluate_cruise(acts, gusts=gusts, seeds=seeds, progress=progress)
    return {"task": "cruise", **data, "policy": policy}


def format_table(data: Mapping[str, Any]) -> str:
    """The terminal table of :func:`evaluation`'s document: per controller and level the
    RMS forward-velocity error, the survivors and the mean wingbeats flown."""
    gusts = data["gusts"]
    n = len(data["seeds"])
    head = f"{'controller':20s}" + "".join(
        f"  {g + ': rms m/s':>16s} {'survival':>9s} {'wingbeats':>9s}" for g in gusts
    )
    lines = [f"cruise: {n} seeds per level from {data['seeds'][0]}", head]
    for name, rows in data["table"].items():
        cells = "".join(
            f"  {rows[g]['rms_speed_error_mps']:16.3f} "
            f"{rows[g]['survived']:>4d}/{n:<4d} "
            f"{rows[g]['mean_wingbeats_flown']:9.1f}"
            for g in gusts
        )
        lines.append(f"{name:20s}{cells}")
    paired = [
        (name, rows)
        for name, rows in data["table"].items()
        if all("common_horizon" in rows[g] for g in gusts)
    ]
    if paired:
        ref = paired[0][1][gusts[0]]["common_horizon"]["reference"]
        lines.append(
            f"over the control steps both flew, each episode (rms m/s: controller / {ref})"
        )
        for name, rows in paired:
            cells = "".join(
                f"  {g + ':':>10s} {rows[g]['common_horizon']['rms_speed_error_mps']:.3f}"
                f" / {rows[g]['common_horizon']['reference_rms_speed_error_mps']:.3f}"
                for g in gusts
            )
            lines.append(f"{name:20s}{cells}")
    return "\n".join(lines)


def write_figures(
    data: Mapping[str, Any],
    acts: Mapping[str, Callable[[np.ndarray], np.ndarray]],
    out_dir: Path,
) -> list[Path]:
    """``out_dir/cruise_eval.png`` (:func:`figure`; the traces of the first seed in the last
    gust level, run again here); its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    seed, gust = data["seeds"][0], data["gusts"][-1]
    traces = {name: trace(act, seed, gust) for name, act in acts.items()}
    path = out_dir / "cruise_eval.png"
    figure(data, traces, path)
    return [path]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hawkmoth_gym.cruise_eval --recipe R --train-out DIR [--out EVAL]``: trains
    the recipe into ``DIR`` (``model.zip``, ``meta.json``) and, with ``--out``, evaluates it
    against the baselines as ``hawkmoth evaluate --task cruise --controller all`` does
    (``EVAL/cruise_eval.json`` and ``EVAL/cruise_eval.png``)."""
    p = argparse.ArgumentParser(prog="python -m hawkmoth_gym.cruise_eval", description=__doc__)
    p.add_argument("--recipe", type=Path, required=True, help="the training recipe (TOML)")
    p.add_argument("--train-out", type=Path, required=True, help="the trained policy's dir")
    p.add_argument("--out", type=Path, default=None, help="evaluate it into this dir")
    args = p.parse_args(argv)
    model, record = train_recipe(load_recipe(args.recipe), out=args.train_out, progress=True)
    print(
        f"trained {record['env_steps']} env steps in {record['wall_s']:.0f} s, "
        f"parameters {record['parameters_sha256'][:16]}"
    )
    if args.out is not None:
        acts = controllers(model)
        data = evaluation(acts, progress=True, policy=str(args.train_out / "model.zip"))
        print(format_table(data))
        args.out.mkdir(parents=True, exist_ok=True)
        atomic.write_text(args.out / "cruise_eval.json", json.dumps(data, indent=1))
        for path in write_figures(data, acts, args.out):
            print(f"  wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
