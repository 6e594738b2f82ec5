"""What every analysis subcommand does with its result: print the table, write the JSON,
write the figures."""

from __future__ import annotations

import unicodedata
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..atomic import write_text


def emit(
    result: dict[str, Any],
    *,
    table: Callable[[dict[str, Any]], str],
    to_json: Callable[[dict[str, Any]], str],
    plot: Callable[[dict[str, Any], Path], list[Path]],
    json_path: Path | str | None = None,
    plot_dir: Path | str | None = None,
) -> None:
    """Prints ``table(result)``; writes ``to_json(result)`` to ``json_path`` and the
    figures of ``plot(result, plot_dir)`` (each only if given), naming what it wrote."""
    print(table(result))
    if json_path is not None:
        write_text(json_path, to_json(result) + "\n")
    if plot_dir is not None:
        for p in plot(result, Path(plot_dir)):
            print(f"  wrote {p}")


def pad(text: str, width: int) -> str:
    """``text`` left-aligned in ``width`` columns (combining marks take none: "c̄")."""
    shown = sum(1 for c in text if not unicodedata.combining(c))
    return text + " " * max(0, width - shown)


def fmt(value: float | None, spec: str = ".2f") -> str:
    """``value`` formatted with ``spec``, or "—" for None."""
    return "—" if value is None else format(value, spec)
