"""Model presets and ``--set KEY=VALUE`` overrides of the analyses' ``ModelConfig``.

Every analysis (``trim``, ``damping``, ``modes``, ``floquet``, and ``grid`` over them)
builds its model TOML from its own base (the kinematic set, the step count) and then
applies a :class:`ModelSpec`: first the preset's TOML document, then the overrides, each a
dotted ``ModelConfig`` path (``body.body_angle_deg``, ``kinematics.frequency_hz``) and a
TOML scalar. A path that is not a field of the model raises
:class:`hawkmoth_gym.ConfigError` naming it (``field``); the core then validates the
values.

Presets are TOML files under ``hawkmoth_gym/data/presets/`` (``default.toml`` is empty: the
model of MODEL.md); adding ``study.toml`` there adds ``--preset study``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._core import Simulator
from .errors import config_error as _error

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef, import-not-found]

#: Where the preset documents live (one ``NAME.toml`` per preset).
PRESET_DIR = Path(__file__).resolve().parent / "data" / "presets"

Scalar = bool | int | float | str


def presets() -> dict[str, Path]:
    """The presets, ``{name: path}``, sorted by name."""
    return {p.stem: p for p in sorted(PRESET_DIR.glob("*.toml"))}


def preset_document(name: str) -> dict[str, Any]:
    """The parsed TOML of preset ``name`` (a partial ``ModelConfig``)."""
    table = presets()
    if name not in table:
        raise _error("preset", f"unknown preset {name!r}; expected one of {sorted(table)}")
    with open(table[name], "rb") as fh:
        return tomllib.load(fh)


def parse_value(text: str) -> Scalar:
    """A ``--set`` value as a TOML scalar (``20``, ``0.5``, ``true``, ``"x"``); a bare
    word that is not TOML (``sinusoidal``) is taken as a string."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    if isinstance(value, dict | list):
        raise _error("set", f"{text!r} is not a scalar")
    return value


def parse_set(item: str) -> tuple[str, Scalar]:
    """``"KEY=VALUE"`` → ``(KEY, value)``; raises :class:`ConfigError` (``field="set"``)."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key or not all(key.split(".")):
        raise _error("set", f"expected KEY=VALUE with a dotted ModelConfig path, got {item!r}")
    return key, parse_value(raw.strip())


@dataclass(frozen=True)
class ModelSpec:
    """A preset and overrides of the model (hashable: it keys the analyses' memos)."""

    #: A name of :func:`presets`.
    preset: str = "default"
    #: ``((dotted path, value), …)`` in the order given (a later one wins).
    overrides: tuple[tuple[str, Scalar], ...] = ()

    @classmethod
    def of(cls, preset: str = "default", overrides: Mapping[str, Any] | None = None):
        """A spec from a mapping of overrides."""
        return cls(preset, tuple((overrides or {}).items()))

    def with_overrides(self, extra: Iterable[tuple[str, Scalar]]) -> ModelSpec:
        """This spec with ``extra`` overrides after its own."""
        return ModelSpec(self.preset, (*self.overrides, *tuple(extra)))

    def describe(self) -> dict[str, Any]:
        """What the analyses' JSON records under ``"model"``."""
        return {"preset": self.preset, "overrides": dict(self.overrides)}

    @property
    def is_default(self) -> bool:
        return self.preset == "default" and not self.overrides and not preset_document("default")

    def apply(self, model_toml: str) -> str:
        """``model_toml`` (a partial ``ModelConfig`` document) with the preset and the
        overrides applied: the core's normalised TOML, or ``model_toml`` itself when there
        is nothing to apply (so the default model is bit for bit what it was). The
        merging works on the dict form (the core's JSON), the core writes the TOML."""
        if self.is_default:
            return model_toml
        return Simulator(self.apply_dict(json.loads(Simulator(model_toml).config_json()))).config()

    def apply_dict(self, model: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The ``ModelConfig`` dict ``model`` (default: the default model) with the preset
        and the overrides applied, normalised by the core (every default filled in)."""
        doc = json.loads(Simulator(dict(model) if model else None).config_json())
        _merge(doc, preset_document(self.preset), "")
        for key, value in self.overrides:
            _set_path(doc, key, value)
        return json.loads(Simulator(doc).config_json())


def merge_document(doc: dict[str, Any], patch: Mapping[str, Any]) -> None:
    """Merges the nested tables of ``patch`` into ``doc`` in place (a later value wins)."""
    _merge(doc, patch, "")


def _merge(doc: dict[str, Any], patch: Mapping[str, Any], prefix: str) -> None:
    for key, value in patch.items():
        path = f"{prefix}{key}"
        old = doc.get(key)
        if isinstance(value, Mapping) and isinstance(old, dict):
            # a tagged table (``kind = …``) of another kind is replaced, not merged
            if "kind" in value and old.get("kind") != value["kind"]:
                doc[key] = dict(value)
            else:
                _merge(old, value, f"{path}.")
        else:
            doc[key] = value


def _set_path(doc: dict[str, Any], key: str, value: Scalar) -> None:
    node: Any = doc
    parts = key.split(".")
    for i, part in enumerate(parts):
        here = ".".join(parts[: i + 1])
        if isinstance(node, dict) and part not in node and _core_knows(doc, parts, value):
            # a field the normalised document leaves out at its default (the `abdomen`
            # table): created along the path
            for rest in parts[i:-1]:
                node = node.setdefault(rest, {})
            node[parts[-1]] = value
            return
        if not isinstance(node, dict) or part not in node:
            known = sorted(node) if isinstance(node, dict) else []
            raise _error(key, f"`{here}` is not a field of the model (known here: {known})")
        if i == len(parts) - 1:
            if isinstance(node[part], dict):
                raise _error(key, f"`{here}` is a table, not a value")
            if isinstance(value, float) and not math.isfinite(value):
                raise _error(key, f"must be finite, got {value}")
            node[part] = value
        else:
            node = node[part]


def _core_knows(doc: dict[str, Any], parts: list[str], value: Scalar) -> bool:
    """Whether the core reads the field ``parts`` (absent from ``doc``): a copy of ``doc``
    with it set is not refused as an unknown key (a bad value of a known field is left
    to the final check, which names it)."""
    import copy

    from ._core import HawkmothError

    trial = copy.deepcopy(doc)
    node = trial
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            return False
        node = child
    node[parts[-1]] = value
    try:
        Simulator(json.dumps(trial))  # the core's own form: no TOML round trip
    except HawkmothError as err:
        return "unknown field" not in str(err)
    except (TypeError, ValueError):
        return False
    return True


def dumps(doc: Mapping[str, Any]) -> str:
    """A TOML document of nested tables of scalars and arrays (a partial ``ModelConfig``,
    e.g. a preset), written by the core's TOML library (``Simulator.toml_document``)."""
    return Simulator.toml_document(json.dumps(doc, allow_nan=False))


def add_model_options(parser: argparse.ArgumentParser) -> None:
    """``--preset NAME`` and ``--set KEY=VALUE`` (repeatable)."""
    parser.add_argument(
        "--preset",
        default="default",
        choices=sorted(presets()),
        help="model preset (hawkmoth_gym/data/presets; default: %(default)s)",
    )
    parser.add_argument(
        "--set",
        dest="model_set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override a model field, a dotted ModelConfig path and a TOML scalar "
        "(e.g. body.body_angle_deg=30; repeatable)",
    )


def model_from_args(args: argparse.Namespace) -> ModelSpec:
    """The :class:`ModelSpec` of ``--preset`` / ``--set``."""
    preset = getattr(args, "preset", "default")
    items = getattr(args, "model_set", None) or []
    return ModelSpec(preset, tuple(parse_set(s) for s in items))


#: The model of MODEL.md, no override.
DEFAULT_MODEL = ModelSpec()

__all__ = [
    "DEFAULT_MODEL",
    "PRESET_DIR",
    "ModelSpec",
    "add_model_options",
    "dumps",
    "merge_document",
    "model_from_args",
    "parse_set",
    "parse_value",
    "preset_document",
    "presets",
]
