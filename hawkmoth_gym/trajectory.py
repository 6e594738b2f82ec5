"""Flower trajectory files: a sampled flower motion read from a CSV, ``.npy`` or ``.npz``
file into the ``flower`` section of an environment configuration (a leaf module: numpy and
the core only).

:func:`load_trajectory` reads the file; :func:`resolve_trajectory_file` replaces a
``trajectory_file`` key of a ``flower`` section by the file's samples. Every size is
bounded before the data are read: a file must be a regular file, a CSV at most
:data:`MAX_CSV_BYTES`, an array's shape (read from the ``.npy`` header, or from each
``.npz`` member's header) at most :data:`MAX_SAMPLES` samples of a real numeric dtype,
and the bytes the header promises must be there. A bad file is a
:class:`hawkmoth_gym.ConfigError` naming ``flower.trajectory_file`` (unreadable, wrong
shape, too large) or ``flower.times_s[i]`` / ``flower.positions_r[i]`` (a bad value);
the message names the file and line, never the content of the file (a link to another
file does not show it).
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import zipfile
from typing import IO, Any

import numpy as np

from ._core import LIMITS, BatchEnv, ConfigError

#: The field a bad trajectory file is reported under.
TRAJECTORY_FIELD = "flower.trajectory_file"

#: Most samples a trajectory may hold (the core's ``MAX_FLOWER_SAMPLES``, read from it).
MAX_SAMPLES = int(LIMITS["max_flower_samples"])

#: Largest CSV read (bytes): 1,000,000 rows of two numbers with room for comments.
MAX_CSV_BYTES = 128 * MAX_SAMPLES

# a decimal number as a CSV holds it (Python's float() also takes "1_0" and " 1 ")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.I)


def _error(field: str, reason: str) -> ConfigError:
    err = ConfigError(f"invalid configuration `{field}`: {reason}")
    err.field, err.reason = field, reason
    return err


def _number(cell: str) -> float | None:
    return float(cell) if _NUMBER.fullmatch(cell) else None


def _read_csv(path: str, handle: IO[str]) -> np.ndarray:
    """Rows of ``time, position`` (comma- or whitespace-separated); blank lines and
    ``#`` comments skipped; the first row may be a header (not numbers); a UTF-8 byte
    order mark is not part of the first cell."""
    rows: list[tuple[float, float]] = []
    first = True
    for number, line in enumerate(handle, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        cells = [c.strip() for c in text.split(",")] if "," in text else text.split()
        values = [_number(c) for c in cells]
        if any(v is None for v in values):
            if first:
                first = False
                continue  # the header
            raise _error(
                TRAJECTORY_FIELD, f"{path}:{number}: not two decimal numbers (time s, position R)"
            )
        first = False
        if len(values) != 2:
            raise _error(
                TRAJECTORY_FIELD,
                f"{path}:{number}: expected 2 columns (time s, position R), got {len(values)}",
            )
        rows.append((values[0], values[1]))  # type: ignore[arg-type]
        if len(rows) > MAX_SAMPLES:
            raise _error(TRAJECTORY_FIELD, f"{path}: more than {MAX_SAMPLES} samples")
    if not rows:
        raise _error(TRAJECTORY_FIELD, f"{path}: no samples")
    return np.asarray(rows, dtype=np.float64)


def _npy_header(path: str, fh: IO[bytes], what: str, size: int | None) -> tuple[tuple, np.dtype]:
    """Shape and dtype from the ``.npy`` header of ``fh`` (its data not read), checked: a
    real numeric dtype, at most :data:`MAX_SAMPLES` rows, and (``size``: the bytes of the
    array file) the data the header promises present."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, _fortran, dtype = fmt.read_array_header_1_0(fh, max_header_size=10_000)
        elif version in ((2, 0), (3, 0)):
            shape, _fortran, dtype = fmt.read_array_header_2_0(fh, max_header_size=10_000)
        else:  # pragma: no cover - read_magic refuses other versions
            raise ValueError(f"version {version}")
    except (ValueError, OSError, EOFError, SyntaxError, TypeError) as err:
        raise _error(TRAJECTORY_FIELD, f"{path}: {what}: not a numpy array file ({err})") from None
    if dtype.hasobject or dtype.kind not in "iuf":
        raise _error(
            TRAJECTORY_FIELD,
            f"{path}: {what}: must hold real numbers, got dtype {dtype}",
        )
    if not shape or shape[0] > MAX_SAMPLES:
        raise _error(
            TRAJECTORY_FIELD,
            f"{path}: {what}: shape {shape}: at most {MAX_SAMPLES} samples",
        )
    if size is not None:
        need = fh.tell() + math.prod(shape) * dtype.itemsize
        if size < need:
            raise _error(TRAJECTORY_FIELD, f"{path}: {what}: truncated ({size} of {need} bytes)")
    return shape, dtype


def _read_npy(path: str) -> tuple[np.ndarray, np.ndarray]:
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        shape, _dtype = _npy_header(path, fh, "the array", size)
        if len(shape) != 2 or shape[1] != 2:
            raise _error(
                TRAJECTORY_FIELD,
                f"{path}: an .npy needs shape (n, 2) (time s, position R), got {shape}",
            )
        fh.seek(0)
        array = np.load(fh, allow_pickle=False)
    return array[:, 0], array[:, 1]


def _read_npz(path: str) -> tuple[np.ndarray, np.ndarray]:
    out = []
    try:
        with zipfile.ZipFile(path) as zf:
            members = {info.filename: info for info in zf.infolist()}
            missing = [k for k in ("times_s", "positions_r") if f"{k}.npy" not in members]
            if missing:
                names = sorted(n.removesuffix(".npy") for n in members)
                raise _error(
                    TRAJECTORY_FIELD,
                    f"{path}: an .npz needs arrays `times_s` and `positions_r`, "
                    f"missing {missing} (has {names[:10]})",
                )
            for key in ("times_s", "positions_r"):
                info = members[f"{key}.npy"]
                with zf.open(info) as fh:  # the header first: sizes before any data
                    shape, _dtype = _npy_header(path, fh, key, info.file_size)
                if len(shape) != 1:
                    raise _error(
                        f"flower.{key}",
                        f"{path}: must be a 1-D array of numbers, got shape {shape}",
                    )
                with zf.open(info) as fh:
                    out.append(np.load(fh, allow_pickle=False))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, OSError) as err:
        if isinstance(err, ConfigError):
            raise
        raise _error(TRAJECTORY_FIELD, f"{path}: not a readable .npz ({err})") from None
    return out[0], out[1]


def _regular_file(name: str) -> int:
    """The size of the regular file ``name``; ConfigError naming the trajectory field
    saying what it is otherwise (missing, a directory, a FIFO, a device, …)."""
    try:
        st = os.stat(name)
    except FileNotFoundError:
        raise _error(TRAJECTORY_FIELD, f"no such file: {name}") from None
    except OSError as err:
        raise _error(TRAJECTORY_FIELD, f"{name}: cannot read ({err.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        what = (
            "a directory"
            if stat.S_ISDIR(st.st_mode)
            else "a FIFO"
            if stat.S_ISFIFO(st.st_mode)
            else "a device"
            if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
            else "not a regular file"
        )
        raise _error(TRAJECTORY_FIELD, f"{name}: is {what}, not a trajectory file")
    return st.st_size


def load_trajectory(
    path: str | os.PathLike[str], *, axis: str | None = None, repeat: bool = False
) -> dict[str, Any]:
    """The ``flower`` section of a sampled flower trajectory read from ``path``.

    ``path`` is a CSV (two columns, time in s and the displacement along the flower's
    axis in R; a header line, blank lines and ``#`` comments allowed; decimal numbers
    only), an ``.npy`` of shape ``(n, 2)`` (the same columns) or an ``.npz`` with 1-D
    arrays ``times_s`` and ``positions_r`` (real numbers; not complex, not objects). The
    result, ``{"signal": "samples", "times_s": [...], "positions_r": [...]}`` (with
    ``axis`` and ``repeat`` if given), goes to the env as ``config={"flower": section}``.
    Between samples the flower moves linearly; after the last it stays there, or with
    ``repeat=True`` the trajectory loops (period: the last time). Times must start at 0
    and increase strictly, positions lie in [−10, 10] R, at most 1,000,000 samples (a
    larger array is refused from its header, before its data are read); a bad file is a
    :class:`hawkmoth_gym.ConfigError` naming ``flower.trajectory_file`` (unreadable, not
    a regular file, wrong shape or dtype) or ``flower.times_s[i]`` /
    ``flower.positions_r[i]`` (a bad value).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise _error(TRAJECTORY_FIELD, f"must be a path, got {type(path).__name__}")
    name = os.fspath(path)
    if not isinstance(name, str):
        raise _error(TRAJECTORY_FIELD, "must be a text path")
    size = _regular_file(name)
    suffix = os.path.splitext(name)[1].lower()
    try:
        if suffix == ".npy":
            times, positions = _read_npy(name)
        elif suffix == ".npz":
            times, positions = _read_npz(name)
        else:
            if size > MAX_CSV_BYTES:
                raise _error(
                    TRAJECTORY_FIELD, f"{name}: {size} bytes, more than a CSV of {MAX_SAMPLES} rows"
                )
            with open(name, encoding="utf-8-sig") as handle:
                table = _read_csv(name, handle)
            times, positions = table[:, 0], table[:, 1]
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or type(err).__name__
        raise _error(TRAJECTORY_FIELD, f"{name}: cannot read ({reason})") from None
    for field, values in (("flower.times_s", times), ("flower.positions_r", positions)):
        if values.ndim != 1 or values.dtype.kind not in "iuf":
            raise _error(
                field, f"{name}: must be a 1-D array of numbers, got {values.dtype} {values.shape}"
            )
    section: dict[str, Any] = {
        "signal": "samples",
        "times_s": times.astype(np.float64).tolist(),
        "positions_r": positions.astype(np.float64).tolist(),
    }
    if axis is not None:
        section["axis"] = axis
    if repeat:
        section["repeat"] = True
    check_section(section)
    return section


def check_section(section: dict[str, Any]) -> None:
    """The core's checks of a ``samples`` section (field names ``flower.times_s[i]`` …);
    non-finite values are named here (JSON cannot carry them to the core)."""
    for field in ("times_s", "positions_r"):
        values = np.asarray(section[field], dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            i = int(bad[0])
            raise _error(f"flower.{field}[{i}]", f"must be finite, got {values[i]}")
    BatchEnv.normalise_config(json.dumps({"flower": section}))


def resolve_trajectory_file(flower: dict[str, Any]) -> None:
    """Replaces a ``trajectory_file`` key of ``flower`` (in place) by the file's samples.
    A ``signal`` other than ``samples`` beside it is a ConfigError naming
    ``flower.signal`` (the file would be ignored)."""
    path = flower.pop("trajectory_file", None)
    if path is None:
        return
    signal = flower.get("signal", "samples")
    if signal != "samples":
        raise _error(
            "flower.signal",
            f"a trajectory_file gives the `samples` signal, got signal={signal!r}",
        )
    if not isinstance(path, (str, os.PathLike)):
        raise _error(TRAJECTORY_FIELD, f"must be a path, got {path!r:.80}")
    section = load_trajectory(path)
    for key in ("signal", "times_s", "positions_r"):
        flower[key] = section[key]


__all__ = [
    "MAX_CSV_BYTES",
    "MAX_SAMPLES",
    "TRAJECTORY_FIELD",
    "check_section",
    "load_trajectory",
    "resolve_trajectory_file",
]
