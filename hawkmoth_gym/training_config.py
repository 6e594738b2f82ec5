"""The configuration of ``hawkmoth train``: every key with its default, the TOML loader
that checks them, the learning-rate schedule and the gust curriculum.

``hawkmoth_gym/data/configs/default.toml`` (package data, :mod:`hawkmoth_gym.resources`)
documents every key; :func:`load_config` merges a file (or a shipped config by name) over
:data:`DEFAULTS` (an unknown key or a bad value is a :class:`TrainingConfigError` naming the
key, raised before any training starts). ``task`` selects the environment (:data:`TASKS`:
``hover`` or ``flower``, the latter with its ``env.flower__*`` options).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import HawkmothError, TrainingConfigError

#: Every config key with its default (a config may only set these).
DEFAULTS: dict[str, Any] = {
    "task": "hover",
    "seed": 0,
    "total_timesteps": 3_000_000,
    "device": "cpu",
    "progress_bar": True,
    "threads": {"torch": 1, "env": 1},
    "env": {},
    # env options for the training envs of one gust level, on top of `env` (keys: gust
    # levels; values: tables of env options, e.g. severe = { reward__survival = 1.0 });
    # the evaluation envs take `env` alone
    "env_by_gust": {},
    "ppo": {
        "n_envs": 32,
        "n_steps": 256,
        "batch_size": 2048,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "learning_rate_final": 3e-4,
        "lr_schedule": "constant",
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "target_kl": None,
        "log_std_init": 0.0,
        # an upper bound on the policy's log std, lowered linearly from log_std_init at
        # the start to this at total_timesteps (applied before every rollout); None: off
        "log_std_final": None,
        "activation": "tanh",
        "ortho_init": True,
        "net_arch": {"pi": [64, 64], "vf": [64, 64]},
    },
    "normalize": {
        "norm_obs": True,
        "norm_reward": True,
        "clip_obs": 10.0,
        "clip_reward": 10.0,
    },
    "eval": {
        "freq": 100_000,
        "episodes": 8,
        "gust": ["none", "light", "moderate", "severe"],
        "disturbances": True,
        "seed": 1_000_000,
        "max_wingbeats": 150.0,
        "metric": "mean_return",
        # from this fraction of total_timesteps on, evaluate every late_freq env steps
        # instead (the competence check runs at each evaluation); None: off
        "late_from": None,
        "late_freq": 25_000,
    },
    "checkpoint": {"freq": 250_000, "keep": 2},
    "curriculum": {"stages": []},
    # when an evaluation counts as a competent hover controller (training_common.competence)
    "competence": {
        "enabled": True,
        "stop": True,
        "min_survival": {"severe": 1.0},
        "max_rms_R": {"moderate": 0.1},
        "disturbances": True,
    },
}

_METRICS = ("mean_return", "mean_survived_wingbeats", "survival_rate")
#: The tasks a config may train (``task = "..."``) and their Gymnasium ids.
TASKS: dict[str, str] = {"hover": "HawkmothHover-v0", "flower": "HawkmothFlowerTrack-v0"}
_FREE_TABLES = ("env", "env_by_gust")  # tables whose keys the env (or load_config) checks
#: Tables a config replaces as a whole (their keys are gust levels, checked by load_config).
_REPLACED = ("ppo.net_arch", "competence.min_survival", "competence.max_rms_R")


# --------------------------------------------------------------------------------------
# configuration


def _merge(defaults: Mapping[str, Any], given: Mapping[str, Any], path: str = "") -> dict:
    out = copy.deepcopy(dict(defaults))
    for key, value in given.items():
        where = f"{path}.{key}" if path else key
        if key not in defaults:
            raise TrainingConfigError(
                f"unknown config key `{where}` (known: {', '.join(sorted(defaults))})"
            )
        d = defaults[key]
        if isinstance(d, dict) and key not in _FREE_TABLES and where not in _REPLACED:
            if not isinstance(value, Mapping):
                raise TrainingConfigError(f"`{where}` must be a table")
            out[key] = _merge(d, value, where)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _curriculum(stages: Any) -> list[tuple[float, Any]]:
    out: list[tuple[float, Any]] = []
    for i, st in enumerate(stages or []):
        if isinstance(st, Mapping):
            frac, gust = st.get("start"), st.get("gust")
        elif isinstance(st, Sequence) and not isinstance(st, str) and len(st) == 2:
            frac, gust = st
        else:
            raise TrainingConfigError(
                f"curriculum.stages[{i}] must be [start_fraction, gust] or "
                "{start = ..., gust = ...}"
            )
        if not isinstance(frac, (int, float)) or not 0.0 <= float(frac) < 1.0:
            raise TrainingConfigError(f"curriculum.stages[{i}]: start must lie in [0, 1)")
        if not (isinstance(gust, str) or (isinstance(gust, Sequence) and gust)):
            raise TrainingConfigError(
                f"curriculum.stages[{i}]: gust must be a level or a list of levels"
            )
        out.append((float(frac), gust if isinstance(gust, str) else list(gust)))
    if out:
        fracs = [f for f, _ in out]
        if fracs != sorted(fracs) or len(set(fracs)) != len(fracs):
            raise TrainingConfigError("curriculum.stages: start fractions must increase")
        if fracs[0] != 0.0:
            raise TrainingConfigError("curriculum.stages: the first stage must start at 0")
    return out


def load_config(path: str | Path | None = None, **overrides: Any) -> dict[str, Any]:
    """The training config of the TOML file ``path`` merged over :data:`DEFAULTS`
    (unknown keys are errors). ``overrides`` are applied on top as top-level tables."""
    given: dict[str, Any] = {}
    if path is not None:
        try:
            import tomllib
        except ModuleNotFoundError:  # pragma: no cover - Python 3.10
            import tomli as tomllib  # type: ignore[no-redef, import-not-found]
        from .resources import training_config

        with open(training_config(path), "rb") as fh:
            try:
                given = tomllib.load(fh)
            except tomllib.TOMLDecodeError as err:
                raise TrainingConfigError(f"{path}: not valid TOML ({err})") from None
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(given.get(key), Mapping):
            given[key] = {**given[key], **value}
        else:
            given[key] = value
    cfg = _merge(DEFAULTS, given)
    ppo = cfg["ppo"]
    for key in ("n_envs", "n_steps", "batch_size", "n_epochs"):
        if not isinstance(ppo[key], int) or ppo[key] < 1:
            raise TrainingConfigError(f"`ppo.{key}` must be a positive integer")
    if not isinstance(cfg["total_timesteps"], int) or cfg["total_timesteps"] < 1:
        raise TrainingConfigError("`total_timesteps` must be a positive integer")
    final = ppo["log_std_final"]
    if final is not None and (
        isinstance(final, bool) or not isinstance(final, (int, float)) or not math.isfinite(final)
    ):
        raise TrainingConfigError("`ppo.log_std_final` must be a finite number")
    if ppo["lr_schedule"] not in ("constant", "linear", "cosine"):
        raise TrainingConfigError("`ppo.lr_schedule` must be constant, linear or cosine")
    if ppo["activation"] not in ("tanh", "relu", "elu"):
        raise TrainingConfigError("`ppo.activation` must be tanh, relu or elu")
    if not isinstance(cfg["task"], str) or cfg["task"] not in TASKS:
        known = ", ".join(f"{k!r} ({v})" for k, v in TASKS.items())
        raise TrainingConfigError(f"`task` must be one of {known}, got {cfg['task']!r}")
    if cfg["task"] != "flower":
        for key in cfg["env"]:
            if key == "flower" or key.startswith("flower__"):
                raise TrainingConfigError(
                    f'`env.{key}`: flower options need task = "flower" (task is {cfg["task"]!r})'
                )
    _check_late_eval(cfg["eval"])
    if cfg["eval"]["metric"] not in _METRICS:
        raise TrainingConfigError(f"`eval.metric` must be one of {', '.join(_METRICS)}")
    cfg["curriculum"]["stages"] = [[f, g] for f, g in _curriculum(cfg["curriculum"].get("stages"))]
    if isinstance(cfg["eval"]["gust"], str):
        cfg["eval"]["gust"] = [cfg["eval"]["gust"]]
    _check_competence(cfg)
    # the env options must be valid (fail before any training)
    from .config import build_config

    build_config(task_config(cfg), **cfg["env"])
    _check_env_by_gust(cfg)
    return cfg


def _check_env_by_gust(cfg: Mapping[str, Any]) -> None:
    """``env_by_gust``: tables of env options keyed by the curriculum's gust levels, each
    valid on top of ``env``."""
    from .config import build_config

    by = cfg["env_by_gust"]
    if not isinstance(by, Mapping):
        raise TrainingConfigError("`env_by_gust` must be a table of gust levels")
    levels: set[str] = set()
    for _, gust in cfg["curriculum"]["stages"]:
        levels.update([gust] if isinstance(gust, str) else gust)
    if not cfg["curriculum"]["stages"]:
        levels.add(str(cfg["env"].get("gust", "")))
    for level, options in by.items():
        where = f"env_by_gust.{level}"
        if level not in levels:
            raise TrainingConfigError(
                f"`{where}`: no training env flies {level!r} gusts (the curriculum's "
                f"levels: {sorted(levels)})"
            )
        if not isinstance(options, Mapping):
            raise TrainingConfigError(f"`{where}` must be a table of env options")
        if "gust" in options:
            raise TrainingConfigError(f"`{where}.gust`: the level is the table's key")
        try:
            build_config(task_config(cfg), **{**cfg["env"], "gust": level, **options})
        except HawkmothError as err:
            raise TrainingConfigError(f"`{where}`: {err}") from None


def _check_late_eval(ev: Mapping[str, Any]) -> None:
    """``eval.late_from`` / ``eval.late_freq``: a fraction in [0, 1) (or absent) and a
    positive number of env steps."""
    late, freq = ev["late_from"], ev["late_freq"]
    if late is not None and (
        isinstance(late, bool) or not isinstance(late, (int, float)) or not 0.0 <= late < 1.0
    ):
        raise TrainingConfigError(f"`eval.late_from` must be a fraction in [0, 1), got {late!r}")
    if isinstance(freq, bool) or not isinstance(freq, int) or freq < 1:
        raise TrainingConfigError(f"`eval.late_freq` must be a positive integer, got {freq!r}")


def next_eval_step(cfg: Mapping[str, Any], steps: int) -> int | None:
    """The env step of the first periodic evaluation after ``steps`` (``None`` when
    ``eval.freq`` is 0): the next multiple of ``eval.freq``, and with ``eval.late_from``
    the next multiple of ``eval.late_freq`` at or past that fraction of
    ``total_timesteps``, whichever comes first."""
    ev = cfg["eval"]
    freq = int(ev["freq"])
    if freq <= 0:
        return None
    nxt = (steps // freq + 1) * freq
    if ev.get("late_from") is None:
        return nxt
    late = int(ev["late_freq"])
    start = max(steps + 1, math.ceil(float(ev["late_from"]) * int(cfg["total_timesteps"])))
    return min(nxt, -(-start // late) * late)


def _check_competence(cfg: Mapping[str, Any]) -> None:
    """The ``[competence]`` table against the evaluation it is judged on."""
    comp, ev = cfg["competence"], cfg["eval"]
    for key in ("enabled", "stop", "disturbances"):
        if not isinstance(comp[key], bool):
            raise TrainingConfigError(f"`competence.{key}` must be true or false")
    for table, lo, hi in (("min_survival", 0.0, 1.0), ("max_rms_R", 0.0, math.inf)):
        if not isinstance(comp[table], Mapping):
            raise TrainingConfigError(f"`competence.{table}` must be a table of gust levels")
        for level, bound in comp[table].items():
            where = f"competence.{table}.{level}"
            if isinstance(bound, bool) or not isinstance(bound, (int, float)):
                raise TrainingConfigError(f"`{where}` must be a number")
            if not lo <= float(bound) <= hi or math.isnan(float(bound)):
                raise TrainingConfigError(f"`{where}` must lie in [{lo}, {hi}], got {bound}")
            if comp["enabled"] and level not in ev["gust"]:
                raise TrainingConfigError(
                    f"`{where}`: the evaluation does not fly {level!r} gusts (eval.gust = "
                    f"{list(ev['gust'])}); add it there, or set competence.enabled = false"
                )
    if comp["enabled"] and comp["disturbances"] and not ev["disturbances"]:
        raise TrainingConfigError(
            "`competence.disturbances`: the evaluation flies no study pulses "
            "(eval.disturbances = false)"
        )


def env_id(cfg: Mapping[str, Any]) -> str:
    """The Gymnasium id of the config's ``task`` (``HawkmothHover-v0`` by default)."""
    return TASKS[cfg.get("task", "hover")]


def log_std_bound(cfg: Mapping[str, Any], steps: int) -> float | None:
    """The upper bound on the policy's log std after ``steps`` env steps: linear from
    ``ppo.log_std_init`` at 0 to ``ppo.log_std_final`` at ``total_timesteps`` (held
    there after), or ``None`` without ``ppo.log_std_final``."""
    ppo = cfg["ppo"]
    if ppo.get("log_std_final") is None:
        return None
    frac = min(1.0, max(0.0, steps / max(1, int(cfg["total_timesteps"]))))
    start, end = float(ppo["log_std_init"]), float(ppo["log_std_final"])
    return start + (end - start) * frac


def task_config(cfg: Mapping[str, Any]) -> dict[str, Any] | None:
    """The base env configuration (nested dict) the config's ``task`` starts from, before
    the ``env`` options: ``None`` (the hover) or a default ``flower`` section
    (:func:`hawkmoth_gym.flower.with_flower`; ``env.flower__*`` keys set its fields)."""
    if cfg.get("task", "hover") == "flower":
        from .flower import with_flower

        return with_flower(None)
    return None


class Schedule:
    """Learning-rate schedule of SB3's ``progress_remaining`` (1 → 0), picklable."""

    def __init__(self, kind: str, start: float, end: float) -> None:
        self.kind, self.start, self.end = kind, float(start), float(end)

    def __call__(self, progress_remaining: float) -> float:
        p = min(max(1.0 - float(progress_remaining), 0.0), 1.0)  # fraction done
        if self.kind == "linear":
            return self.start + (self.end - self.start) * p
        if self.kind == "cosine":
            return self.end + 0.5 * (self.start - self.end) * (1.0 + math.cos(math.pi * p))
        return self.start

    def __repr__(self) -> str:
        return f"Schedule({self.kind!r}, {self.start}, {self.end})"


def stage_index(cfg: Mapping[str, Any], num_timesteps: int) -> int:
    """The curriculum stage in force after ``num_timesteps`` (0 without a curriculum)."""
    stages = cfg["curriculum"]["stages"]
    frac = num_timesteps / cfg["total_timesteps"]
    idx = 0
    for i, (start, _) in enumerate(stages):
        if frac >= start:
            idx = i
    return idx


def stage_env_options(cfg: Mapping[str, Any], stage: int) -> tuple[dict, list[dict] | None]:
    """(common overrides, per-env overrides) of curriculum ``stage``: a list of gust
    levels is spread over the environments in turn; ``env_by_gust`` adds its options to
    the envs of each level."""
    common = dict(cfg["env"])
    by = cfg.get("env_by_gust") or {}
    stages = cfg["curriculum"]["stages"]
    if not stages:
        common.update(by.get(common.get("gust"), {}))
        return common, None
    gust = stages[stage][1]
    if isinstance(gust, str):
        common["gust"] = gust
        common.update(by.get(gust, {}))
        return common, None
    n = cfg["ppo"]["n_envs"]
    common.pop("gust", None)
    levels = [gust[i % len(gust)] for i in range(n)]
    return common, [{"gust": g, **by.get(g, {})} for g in levels]


__all__ = [
    "DEFAULTS",
    "TASKS",
    "Schedule",
    "TrainingConfigError",
    "env_id",
    "load_config",
    "log_std_bound",
    "next_eval_step",
    "stage_env_options",
    "stage_index",
    "task_config",
]
