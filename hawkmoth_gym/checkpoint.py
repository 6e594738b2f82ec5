"""Saving, loading and resuming a training run: the policy unit (``model.zip`` +
``vecnormalize.pkl``, committed as one unit), typed load errors, the resume state that
makes a resumed run bit for bit the uninterrupted one, and the appending CSV logger.
Used by :mod:`hawkmoth_gym.training` (see its docstring for the file layout) and
:class:`hawkmoth_gym.controllers.PPOController`."""

from __future__ import annotations

import json
import pickle
import random
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import (
    CorruptFileError,
    _json_default,
    commit_files,
    read_json,
    read_pickle,
    verify_files,
)

#: The two files of a saved policy (written and loaded as one unit).
MODEL_FILE, NORMALIZER_FILE = "model.zip", "vecnormalize.pkl"


def save_pair(
    model: Any,
    vecnorm: Any,
    directory: Path,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """``model.zip`` and ``vecnormalize.pkl`` (and the JSON documents / pickles of
    ``extra``: name → data, ``*.json`` as JSON, anything else pickled) into ``directory``
    as one unit (:func:`hawkmoth_gym.atomic.commit_files`): an interrupted save leaves the
    previous unit loadable, and a loader never sees a new model beside an old
    normaliser."""

    def model_writer(p: Path) -> None:
        with open(p, "wb") as fh:
            model.save(fh)

    writers: dict[str, Any] = {
        MODEL_FILE: model_writer,
        NORMALIZER_FILE: lambda p: vecnorm.save(str(p)),
    }
    for name, data in (extra or {}).items():
        writers[name] = _data_writer(name, data)
    return commit_files(Path(directory), writers)


def _data_writer(name: str, data: Any):
    def write(p: Path) -> None:
        if name.endswith(".json"):
            p.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
        else:
            with open(p, "wb") as fh:
                pickle.dump(data, fh, protocol=pickle.HIGHEST_PROTOCOL)

    return write


def check_pair(directory: Path) -> tuple[Path, Path]:
    """The model and normaliser paths of the unit in ``directory``, after finishing an
    interrupted save and checking the files against the unit's manifest
    (:class:`~hawkmoth_gym.atomic.CorruptFileError` naming a file that does not match)."""
    directory = Path(directory)
    verify_files(directory, [MODEL_FILE, NORMALIZER_FILE])
    return directory / MODEL_FILE, directory / NORMALIZER_FILE


def _finite_array(value: Any, what: str, path: Path) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CorruptFileError(path, f"{what} is not numeric ({type(value).__name__})") from None
    if not np.isfinite(array).all():
        raise CorruptFileError(path, f"{what} holds a non-finite value")
    return array


def _running_stats(rms: Any, what: str, path: Path, shape: tuple[int, ...] | None) -> None:
    """A RunningMeanStd: finite mean, finite variance >= 0 of one shape (``shape`` if
    given), a finite count > 0."""
    for attr in ("mean", "var", "count"):
        if not hasattr(rms, attr):
            raise CorruptFileError(path, f"{what} has no {attr}")
    mean = _finite_array(rms.mean, f"{what}.mean", path)
    var = _finite_array(rms.var, f"{what}.var", path)
    count = _finite_array(rms.count, f"{what}.count", path)
    if mean.shape != var.shape:
        raise CorruptFileError(path, f"{what}: mean {mean.shape} and var {var.shape} differ")
    if shape is not None and mean.shape != tuple(shape):
        raise CorruptFileError(
            path, f"{what}.mean has shape {mean.shape}, the observations {tuple(shape)}"
        )
    if (var < 0).any():
        raise CorruptFileError(path, f"{what}.var holds a negative value")
    if count.shape != () or not count > 0:
        raise CorruptFileError(path, f"{what}.count must be one number > 0, got {count}")


def check_normalizer(vecnorm: Any, path: Path, obs_shape: tuple[int, ...] | None = None) -> Any:
    """``vecnorm`` (a loaded ``VecNormalize``) if its statistics can normalise: the
    observation statistics finite, variances >= 0, counts > 0, their shape
    ``obs_shape`` (when given: the env's or the policy's observation shape), the return
    statistics likewise (scalars), ``clip_obs`` / ``clip_reward`` / ``epsilon`` finite and
    > 0 and ``gamma`` in [0, 1]. Anything else is a
    :class:`~hawkmoth_gym.atomic.CorruptFileError` naming ``path`` (a NaN mean was
    committed as a run's final model, and ``evaluate`` then crashed on it)."""
    path = Path(path)
    if not hasattr(vecnorm, "obs_rms") or not hasattr(vecnorm, "normalize_obs"):
        raise CorruptFileError(path, f"not a VecNormalize (a {type(vecnorm).__name__})")
    if getattr(vecnorm, "norm_obs", True):
        _running_stats(vecnorm.obs_rms, "obs_rms", path, obs_shape)
    if getattr(vecnorm, "norm_reward", False) or hasattr(vecnorm, "ret_rms"):
        _running_stats(vecnorm.ret_rms, "ret_rms", path, ())
    for attr in ("clip_obs", "clip_reward", "epsilon"):
        value = getattr(vecnorm, attr, 1.0)
        if not (isinstance(value, (int, float, np.number)) and np.isfinite(value) and value > 0):
            raise CorruptFileError(path, f"{attr} must be a finite number > 0, got {value!r:.40}")
    gamma = getattr(vecnorm, "gamma", 0.99)
    if not (isinstance(gamma, (int, float, np.number)) and 0 <= gamma <= 1):
        raise CorruptFileError(path, f"gamma must lie in [0, 1], got {gamma!r:.40}")
    return vecnorm


def read_normalizer(path: Path, obs_shape: tuple[int, ...] | None = None) -> Any:
    """The ``VecNormalize`` pickled at ``path``, checked (:func:`check_normalizer`); a
    truncated, foreign or corrupt file is a
    :class:`~hawkmoth_gym.atomic.CorruptFileError` naming it."""
    return check_normalizer(read_pickle(path), path, obs_shape)


def load_normalizer(path: Path, venv: Any) -> Any:
    """``VecNormalize.load(path, venv)``, the statistics checked against ``venv``'s
    observations (:func:`check_normalizer`); a truncated, foreign or corrupt file is a
    :class:`~hawkmoth_gym.atomic.CorruptFileError` naming it."""
    vecnorm = read_normalizer(path, getattr(venv.observation_space, "shape", None))
    if not hasattr(vecnorm, "set_venv"):
        raise CorruptFileError(path, f"not a VecNormalize (a {type(vecnorm).__name__})")
    try:
        vecnorm.set_venv(venv)
    except (ValueError, AssertionError, AttributeError) as err:
        raise CorruptFileError(path, f"does not fit the environments ({err})") from None
    return vecnorm


def read_state(path: Path) -> tuple[int, int | None]:
    """``(num_timesteps, stage)`` of a checkpoint's ``state.json``: an integer >= 0 and an
    integer >= 0 or null; :class:`~hawkmoth_gym.atomic.CorruptFileError` naming it
    otherwise."""
    st = read_json(path)

    def count(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 0

    if not isinstance(st, dict) or not count(st.get("num_timesteps")):
        raise CorruptFileError(path, "no integer num_timesteps >= 0")
    stage = st.get("stage")
    if stage is not None and not count(stage):
        raise CorruptFileError(path, f"stage must be an integer >= 0, got {stage!r:.40}")
    return st["num_timesteps"], stage


def read_training_log(path: Path) -> dict[str, Any]:
    """A ``training_log.json``: a table whose ``stages``, ``rollouts`` and
    ``evaluations`` are lists (missing ones empty) and ``best`` a table or null;
    :class:`~hawkmoth_gym.atomic.CorruptFileError` naming it otherwise."""
    log = read_json(path)
    if not isinstance(log, dict):
        raise CorruptFileError(path, f"not a training log (a JSON {type(log).__name__})")
    for key in ("stages", "rollouts", "evaluations"):
        log.setdefault(key, [])
        if not isinstance(log[key], list):
            raise CorruptFileError(path, f"`{key}` is not a list")
    log.setdefault("best", None)
    if log["best"] is not None and not isinstance(log["best"], dict):
        raise CorruptFileError(path, "`best` is not a table")
    return log


def read_resume_state(path: Path) -> dict[str, Any]:
    """A checkpoint's ``resume.pkl`` (:func:`capture_training_state`), checked for the
    keys and kinds :func:`restore_training_state` uses;
    :class:`~hawkmoth_gym.atomic.CorruptFileError` naming it otherwise."""
    state = read_pickle(path)
    if not isinstance(state, dict) or "env" not in state:
        raise CorruptFileError(path, "not a resume state")
    if state.get("version") != _RESUME_VERSION:
        raise CorruptFileError(path, f"resume state version {state.get('version')!r:.40}")
    n = state.get("num_timesteps")
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise CorruptFileError(path, f"num_timesteps must be an integer >= 0, got {n!r:.40}")
    rng, mon = state.get("rng"), state.get("monitor")
    if not isinstance(rng, dict) or not {"python", "numpy", "torch"} <= rng.keys():
        raise CorruptFileError(path, "no random states")
    if (
        not isinstance(mon, dict)
        or not {
            "episode_returns",
            "episode_lengths",
            "episode_count",
        }
        <= mon.keys()
    ):
        raise CorruptFileError(path, "no monitor state")
    for key in ("last_obs", "last_episode_starts", "vecnormalize_returns"):
        if key not in state:
            raise CorruptFileError(path, f"no {key}")
        _finite_array(state[key], key, path)
    for key in ("episode_returns", "episode_lengths"):
        _finite_array(mon[key], f"monitor.{key}", path)
    return state


def load_model(path: Path, **kwargs: Any) -> Any:
    """``PPO.load(path, **kwargs)``; a truncated or foreign file is a
    :class:`~hawkmoth_gym.atomic.CorruptFileError` naming it."""
    import zipfile
    import zlib

    from stable_baselines3 import PPO

    try:  # the archive is checked first: SB3 reports a damaged one by odd exceptions
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            names = set(zf.namelist())
        if bad is not None:
            raise CorruptFileError(path, f"damaged member {bad!r}")
        if not {"data", "policy.pth"} <= names:
            raise CorruptFileError(path, "not an SB3 model archive (no data / policy.pth)")
    except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as err:
        if isinstance(err, FileNotFoundError):
            raise
        raise CorruptFileError(path, f"not a loadable SB3 model ({err})") from None
    try:
        return PPO.load(str(path), **kwargs)
    except (FileNotFoundError, MemoryError):
        raise
    except Exception as err:  # a member SB3 cannot read (garbage JSON, a torch file)
        raise CorruptFileError(path, f"not a loadable SB3 model ({err!r:.200})") from None


# --------------------------------------------------------------------------------------
# exact resume: the random streams and running state a checkpoint must carry

RESUME_FILE = "resume.pkl"
_RESUME_VERSION = 2  # 2: the envs as the core's snapshots (1 replayed their actions)


def capture_training_state(model: Any, timed: Any, monitor: Any, vecnorm: Any) -> dict:
    """Everything beyond ``model.zip`` and ``vecnormalize.pkl`` that the next rollout
    depends on (taken between rollouts)."""
    import torch

    return {
        "version": _RESUME_VERSION,
        "num_timesteps": int(model.num_timesteps),
        "rng": {
            "python": random.getstate(),
            "numpy": np.random.get_state(),  # noqa: NPY002 - SB3 draws from the legacy global
            "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        },
        "env": timed.venv.snapshot(),
        "last_obs": np.array(model._last_obs, copy=True),
        "last_episode_starts": np.array(model._last_episode_starts, copy=True),
        "vecnormalize_returns": np.array(vecnorm.returns, copy=True),
        "monitor": {
            "episode_returns": np.array(monitor.episode_returns, copy=True),
            "episode_lengths": np.array(monitor.episode_lengths, copy=True),
            "episode_count": int(monitor.episode_count),
        },
        # what the last update recorded and the next rollout's log row will show
        "logger": _pending_log_values(model),
    }


def _pending_log_values(model: Any) -> dict[str, dict]:
    lg = model.logger
    return {
        "name_to_value": dict(lg.name_to_value),
        "name_to_count": dict(lg.name_to_count),
        "name_to_excluded": dict(lg.name_to_excluded),
    }


def _restore_log_values(model: Any, values: Mapping[str, Mapping] | None) -> None:
    if not values:
        return
    lg = model.logger
    for attr in ("name_to_value", "name_to_count", "name_to_excluded"):
        getattr(lg, attr).update(values.get(attr, {}))


def restore_training_state(
    state: Mapping[str, Any], path: Path, model: Any, timed: Any, monitor: Any, vecnorm: Any
) -> None:
    """Puts a freshly loaded run back into :func:`capture_training_state`'s state; the
    random states last (loading the model seeds them)."""
    import torch

    if state.get("version") != _RESUME_VERSION:
        raise CorruptFileError(path, f"resume state version {state.get('version')!r}")
    from . import HawkmothError

    try:
        raw = timed.venv.restore(state["env"])
    except HawkmothError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as err:
        reason = f"the environments' state cannot be restored ({err!r:.200})"
        raise CorruptFileError(path, reason) from None
    # the replayed batch must show what the normaliser saw last (VecNormalize.old_obs)
    old = getattr(vecnorm, "old_obs", None)
    if old is not None and np.shape(old) == raw.shape and not np.array_equal(old, raw):
        raise CorruptFileError(path, "the episodes do not replay to the saved observations")
    n_envs = raw.shape[0]
    shapes = {
        "vecnormalize_returns": (n_envs,),
        "last_obs": raw.shape,
        "last_episode_starts": (n_envs,),
    }
    for key, shape in shapes.items():
        if np.shape(state[key]) != shape:
            raise CorruptFileError(path, f"{key} has shape {np.shape(state[key])}, not {shape}")
    vecnorm.returns = np.array(state["vecnormalize_returns"], copy=True)
    mon = state["monitor"]
    monitor.episode_returns = np.array(mon["episode_returns"], copy=True)
    monitor.episode_lengths = np.array(mon["episode_lengths"], copy=True)
    monitor.episode_count = int(mon["episode_count"])
    model._last_obs = np.array(state["last_obs"], copy=True)
    model._last_episode_starts = np.array(state["last_episode_starts"], copy=True)
    rng = state["rng"]
    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    torch.set_rng_state(rng["torch"])
    if rng.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(rng["cuda"])


def _remove_dir(path: Path) -> None:
    """Removes a directory so that it disappears at once (renamed aside first): an
    interrupted removal never leaves a half-deleted checkpoint under its name."""
    aside = path.with_name(f".{path.name}.tmp-removing")
    try:
        path.rename(aside)
    except OSError:
        return
    shutil.rmtree(aside, ignore_errors=True)


def _complete_lines(p: Path) -> list[str]:
    """The lines of ``p`` that end in a newline (a row cut by an interruption is not)."""
    if not p.is_file():
        return []
    lines = p.read_text(encoding="utf-8").splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    return lines


def _csv_logger_format(path: Path, append: bool, start_step: int) -> Any:
    """SB3's CSV writer on ``path``; with ``append``, the rows of an earlier run up to
    ``start_step`` are kept (the header too) and new rows follow them.

    The file is only ever appended to or replaced whole: the kept rows, and the whole
    file again when a new column appears (SB3 rewrites it in place then), are written
    atomically (:func:`hawkmoth_gym.atomic.write_text`); each new row is appended and
    flushed. An interruption therefore leaves the rows written so far and at most one cut
    last row, which the next reader (a resume) drops."""
    from stable_baselines3.common.logger import CSVOutputFormat, filter_excluded_keys

    from .atomic import write_text

    class AppendingCSV(CSVOutputFormat):
        def __init__(self, filename: str) -> None:
            import csv
            import io

            p = self.path = Path(filename)
            keys: list[str] = []
            rows: list[list[str]] = []
            if append:
                parsed = list(csv.reader(_complete_lines(p)))
                if parsed:
                    keys, rows = parsed[0], parsed[1:]
                if "time/total_timesteps" in keys:
                    k = keys.index("time/total_timesteps")
                    rows = [r for r in rows if len(r) > k and _int_or(r[k]) <= start_step]
            buf = io.StringIO(newline="")
            if keys:
                writer = csv.writer(buf, lineterminator="\n")
                writer.writerow(keys)
                writer.writerows(rows)
            write_text(p, buf.getvalue())
            self.file = open(p, "a", encoding="utf-8", newline="")  # appends only
            self.keys = keys
            self.separator = ","
            self.quotechar = '"'

        def write(
            self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0
        ) -> None:
            extra_keys = filter_excluded_keys(key_values, key_excluded, "csv").keys() - set(
                self.keys
            )
            if extra_keys:  # the header and every row gain the columns: replace whole
                self.file.close()
                lines = _complete_lines(self.path)
                self.keys.extend(extra_keys)
                pad = self.separator * len(extra_keys)
                text = self.separator.join(self.keys) + "\n"
                text += "".join(line[:-1] + pad + "\n" for line in lines[1:])
                write_text(self.path, text)
                self.file = open(self.path, "a", encoding="utf-8", newline="")
            super().write(key_values, key_excluded, step)

    return AppendingCSV(str(path))


def _int_or(text: str, default: int = -1) -> int:
    try:
        return int(float(text))
    except ValueError:
        return default


def _logger(folder: Path, formats: list[str], append: bool, start_step: int) -> Any:
    from stable_baselines3.common.logger import Logger, make_output_format

    folder.mkdir(parents=True, exist_ok=True)
    outputs = [
        _csv_logger_format(folder / "progress.csv", append, start_step)
        if f == "csv"
        else make_output_format(f, str(folder))
        for f in formats
    ]
    return Logger(folder=str(folder), output_formats=outputs)
