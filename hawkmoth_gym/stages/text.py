"""Text helpers of the stages' terminal tables."""

from __future__ import annotations

import unicodedata


def pad(text: str, width: int) -> str:
    """``text`` left-aligned in ``width`` columns (combining marks take none: "c̄")."""
    shown = sum(1 for c in text if not unicodedata.combining(c))
    return text + " " * max(0, width - shown)


def fmt(value: float | None, spec: str = ".2f") -> str:
    """``value`` formatted with ``spec``, or "—" for None."""
    return "—" if value is None else format(value, spec)
