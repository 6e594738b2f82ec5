"""Environment configuration: keyword overrides → the validated JSON ``EnvConfig`` of the core.

Every field of the core's ``EnvConfig`` (see ``rust/env/config.rs``) can be set. Keywords are
top-level fields (``gust="severe"``, ``blend_fraction=0.3``), nested fields joined with a
double underscore (``reward__position=2.0``, ``model__wing__mass_mg=50``), or one of the
shortcuts below. Unknown keys raise :class:`hawkmoth_gym.ConfigError` naming the key.

``model_preset="study"`` starts the model from a preset of :mod:`hawkmoth_gym.model`
(``hawkmoth_gym/data/presets/NAME.toml``); ``config["model"]`` and the ``model__*``
keywords then apply on top of it.
"""

from __future__ import annotations

import copy
import json
import math
import operator
from typing import Any

from ._core import BatchEnv
from .errors import config_error, config_type_error
from .model import merge_document, preset_document
from .trajectory import resolve_trajectory_file

#: Short keyword → path in the ``EnvConfig``.
SHORTCUTS: dict[str, tuple[str, ...]] = {
    "frequency_hz": ("model", "kinematics", "frequency_hz"),
    "steps_per_wingbeat": ("model", "integration", "steps_per_wingbeat"),
    "gravity": ("model", "physics", "gravity"),
    "max_wingbeats": ("termination", "max_wingbeats"),
    "max_tilt_deg": ("termination", "max_tilt_deg"),
    "max_position_error_r": ("termination", "max_position_error_r"),
    "latency_wingbeats": ("sensors", "latency_wingbeats"),
}


def _set(tree: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    node = tree
    for key in path[:-1]:
        child = node.setdefault(key, {})
        if not isinstance(child, dict):
            child = {}
            node[key] = child
        node = child
    node[path[-1]] = value


#: The former private name of :func:`hawkmoth_gym.errors.config_error` (kept importable).
_config_error = config_error


def check_seed(seed: Any, field: str = "seed") -> int:
    """``seed`` as an int in ``[0, 2**64)`` (a Python or numpy integer; not a bool), else
    :class:`hawkmoth_gym.ConfigError` naming ``field`` (the core's own seed check, made
    before Gymnasium's seeding raises its own, untyped error)."""
    if isinstance(seed, bool):
        raise config_type_error(field, f"must be an integer, got {seed!r}")
    try:
        value = operator.index(seed)
    except TypeError:
        raise config_type_error(
            field, f"must be an integer, got {seed!r} ({type(seed).__name__})"
        ) from None
    if not 0 <= value < 2**64:
        raise config_error(field, f"must be an integer in [0, 2**64), got {value}")
    return value


def _check_finite(tree: Any, path: str = "") -> None:
    """JSON has no NaN/inf: name a non-finite number here instead of a parse error."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            _check_finite(value, f"{path}.{key}" if path else str(key))
    elif isinstance(tree, (list, tuple)):
        for i, value in enumerate(tree):
            _check_finite(value, f"{path}[{i}]")
    elif isinstance(tree, float) and not math.isfinite(tree):
        raise config_error(path, f"must be finite, got {tree}")


def _control_period(value: Any) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, str, dict)):
        raise config_type_error(
            "control_period", f"must be 'half_stroke', 'wingbeat' or a step count, got {value!r}"
        )
    if isinstance(value, int):
        return {"steps": value}
    return value


def build_config(config: dict[str, Any] | None = None, **overrides: Any) -> str:
    """The normalised JSON ``EnvConfig`` of ``config`` (a nested dict) with ``overrides``.

    A ``flower.trajectory_file`` (``flower__trajectory_file=PATH``) is replaced by the
    file's samples (:func:`hawkmoth_gym.flower.load_trajectory`). Raises
    :class:`hawkmoth_gym.ConfigError` for unknown keys or invalid values.
    """
    return BatchEnv.normalise_config(json.dumps(config_tree(config, **overrides)))


def config_tree(config: dict[str, Any] | None = None, **overrides: Any) -> dict[str, Any]:
    """The ``EnvConfig`` tree of ``config`` with ``overrides`` (see the module), checked on
    the Python side (shortcut values, finite numbers) but not yet by the core: what the
    environments hand to the core, which validates it as it builds them."""
    tree: dict[str, Any] = copy.deepcopy(config) if config else {}
    preset = overrides.pop("model_preset", tree.pop("model_preset", None))
    if preset is not None:
        model = preset_document(str(preset))
        merge_document(model, tree.get("model") or {})
        tree["model"] = model
    for key, value in overrides.items():
        if key == "sensor_noise":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise config_type_error(
                    "sensor_noise", f"must be a number (observation units), got {value!r}"
                )
            for name in (
                "velocity_noise",
                "angular_velocity_noise",
                "attitude_noise",
                "position_noise",
            ):
                _set(tree, ("sensors", name), float(value))
            continue
        if key == "control_period":
            value = _control_period(value)
        if key in SHORTCUTS:
            path = SHORTCUTS[key]
        else:
            path = tuple(key.split("__"))
        _set(tree, path, value)
    if "control_period" in tree:
        tree["control_period"] = _control_period(tree["control_period"])
    flower = tree.get("flower")
    if isinstance(flower, dict) and "trajectory_file" in flower:
        resolve_trajectory_file(flower)  # the file's samples (hawkmoth_gym.trajectory)
    _check_finite(tree)
    return tree


def default_config() -> dict[str, Any]:
    """The default ``EnvConfig`` as a nested dict."""
    return json.loads(BatchEnv.default_config())
