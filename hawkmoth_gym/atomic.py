"""Atomic file writes: an interrupted write never leaves a corrupt or missing file.

Every file hawkmoth-gym writes goes through this module:

- :func:`write_text`, :func:`write_bytes`, :func:`write_json`, :func:`write_pickle` and
  :func:`save_figure` write into a temporary file in the target's directory, flush and
  ``fsync`` it, and only then ``os.replace`` it over the target (atomic on POSIX and
  Windows within one file system). An exception, a ``KeyboardInterrupt`` or a crash at
  any point leaves either the previous file or the new one, never a truncated one.
- :func:`commit_files` writes several files of one directory as **one unit** (a policy's
  ``model.zip`` and ``vecnormalize.pkl``, a checkpoint): all are written to temporary
  files first; then a journal ``pair.json.pending`` naming them with their SHA-256 is
  written atomically (the commit point); then they are renamed into place and the journal
  becomes the manifest ``pair.json``. Before the commit point the previous files are
  untouched; after it, :func:`recover` (run by every loader, :func:`verify_files`)
  finishes the renames. Loading therefore never pairs a new model with an old normaliser.
  A directory that does not exist yet is built under a temporary name and renamed into
  place whole.
- The commit steps run with SIGINT deferred (:func:`deferred_interrupts`), and
  :func:`check_interrupt` refuses to commit once an interrupt was recorded by
  :func:`install_interrupt_handler` (the CLI installs it): a Ctrl-C that Python swallowed
  (raised inside a weakref callback or ``__del__``) still stops the next write.

Errors: :class:`CorruptFileError` (a file that cannot be loaded or does not match its
manifest; names the file) and :class:`OutputPathError` (an output path that cannot be
written; names the option and the path), both :class:`~hawkmoth_gym.HawkmothError`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from .errors import CorruptFileError, OutputPathError

#: The manifest of a unit written by :func:`commit_files` (file name → SHA-256).
MANIFEST = "pair.json"
#: The journal of a unit being committed (becomes :data:`MANIFEST`).
PENDING = MANIFEST + ".pending"
_TMP_TAG = ".tmp-"
# files get the mode a plain open() would give them (mkstemp makes them 0600)
_UMASK = os.umask(0o022)
os.umask(_UMASK)


# --------------------------------------------------------------------------------------
# interrupts

_interrupted = threading.Event()


def _record_interrupt(signum: int, frame: Any) -> None:
    _interrupted.set()
    raise KeyboardInterrupt


def install_interrupt_handler() -> Any:
    """SIGINT raises ``KeyboardInterrupt`` as usual and is also *recorded*, so that a
    Ctrl-C Python swallowed (an exception inside a weakref callback or ``__del__`` is
    only printed) still stops the next atomic write and the command (:func:`interrupted`).
    Returns the previous handler. Main thread only; elsewhere a no-op returning None."""
    if threading.current_thread() is threading.main_thread():
        return signal.signal(signal.SIGINT, _record_interrupt)
    return None


def interrupted() -> bool:
    """Whether a SIGINT was recorded since :func:`install_interrupt_handler` (or the last
    :func:`clear_interrupt`)."""
    return _interrupted.is_set()


def clear_interrupt() -> None:
    """Forgets a recorded SIGINT."""
    _interrupted.clear()


def check_interrupt() -> None:
    """Raises ``KeyboardInterrupt`` if a SIGINT was recorded: nothing is committed after
    the user asked to stop."""
    if _interrupted.is_set():
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """SIGINT (and SIGTERM) arriving inside the block are delivered when it ends: the few
    renames of a commit run to completion. Main thread only; elsewhere signals cannot
    reach Python code anyway."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[tuple[int, Any]] = []
    old: dict[int, Any] = {}

    def hold(signum: int, frame: Any) -> None:
        received.append((signum, frame))

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            old[sig] = signal.signal(sig, hold)
        except (ValueError, OSError):  # pragma: no cover - platform without the signal
            pass
    try:
        yield
    finally:
        for num, previous in old.items():
            signal.signal(num, previous)
        for signum, frame in received:
            previous = old.get(signum)
            if callable(previous):
                previous(signum, frame)
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signum)


# --------------------------------------------------------------------------------------
# single files


def _fsync_dir(directory: Path) -> None:
    if os.name != "posix":  # pragma: no cover - directories cannot be opened on Windows
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _tmp_name(path: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=f".{path.name}{_TMP_TAG}", dir=path.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_UMASK)
    return Path(name)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yields a temporary path beside ``path`` to write to; on success the file is
    synced and renamed over ``path``, on any exception (``KeyboardInterrupt`` included)
    it is removed and ``path`` is untouched. Parent directories are created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        check_interrupt()
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Writes ``text`` to ``path`` atomically (``encoding``, no newline translation);
    returns the path."""
    return write_bytes(path, text.encode(encoding))


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path: str | Path, data: Any, *, indent: int = 2, **dumps: Any) -> Path:
    """``json.dumps(data)`` (numpy scalars/arrays and paths converted) plus a newline,
    written atomically; returns the path."""
    dumps.setdefault("default", _json_default)
    return write_text(path, json.dumps(data, indent=indent, **dumps) + "\n")


def write_pickle(path: str | Path, obj: Any) -> Path:
    """``pickle.dump(obj)`` written atomically; returns the path."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return Path(path)


def save_figure(fig: Any, path: str | Path, **savefig: Any) -> Path:
    """``fig.savefig(path, **savefig)`` written atomically (the format from the suffix
    unless ``format`` is given); returns the path."""
    path = Path(path)
    savefig.setdefault("format", path.suffix.lstrip(".") or None)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **savefig)
    return path


def read_json(path: str | Path) -> Any:
    """The JSON document at ``path``; :class:`CorruptFileError` naming it if it is not
    valid JSON (``FileNotFoundError`` if it is missing)."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as err:
        raise CorruptFileError(path, f"not valid JSON ({err})") from None


def read_pickle(path: str | Path) -> Any:
    """The pickle at ``path`` (only files the project wrote: pickles run code);
    :class:`CorruptFileError` naming it if it is truncated or unreadable."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except (EOFError, pickle.UnpicklingError, AttributeError, ImportError, IndexError) as err:
        raise CorruptFileError(path, f"truncated or not a pickle ({err!r})") from None


# --------------------------------------------------------------------------------------
# several files as one unit

Writer = Callable[[Path], None]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def recover(directory: str | Path, names: tuple[str, ...] | list[str] = ()) -> None:
    """Finishes or discards an interrupted :func:`commit_files` in ``directory``: with a
    journal, the committed files still under their temporary names are renamed into place
    (roll forward); without one, the temporary files of ``names`` and of the manifest's
    files are removed (the previous unit was never touched)."""
    directory = Path(directory)
    names = [*names, MANIFEST, PENDING]
    pending = directory / PENDING
    if pending.is_file():
        try:
            journal = json.loads(pending.read_text(encoding="utf-8"))
            files = journal["files"]
        except (OSError, ValueError, KeyError, TypeError):
            # the journal is itself written atomically: unreadable means not ours
            raise CorruptFileError(pending, "unreadable commit journal") from None
        for name, entry in files.items():
            final, tmp = directory / name, directory / entry["tmp"]
            if final.is_file() and _sha256(final) == entry["sha256"]:
                continue
            if tmp.is_file() and _sha256(tmp) == entry["sha256"]:
                os.replace(tmp, final)
            else:
                raise CorruptFileError(final, "interrupted save cannot be completed")
        manifest = {"files": {n: e["sha256"] for n, e in files.items()}}
        write_json(directory / MANIFEST, manifest)
        pending.unlink()
        _fsync_dir(directory)
    manifest_path = directory / MANIFEST
    if manifest_path.is_file():
        with contextlib.suppress(OSError, ValueError, AttributeError):
            names += list(json.loads(manifest_path.read_text(encoding="utf-8"))["files"])
    for name in set(names):
        for stray in directory.glob(f".{name}{_TMP_TAG}*"):
            with contextlib.suppress(OSError):
                stray.unlink()


def verify_files(directory: str | Path, names: Iterator[str] | list[str] | tuple = ()) -> None:
    """Runs :func:`recover` on ``directory``, then checks the files of its manifest (if
    any) against their SHA-256 and that each of ``names`` exists: a mismatch or a missing
    file is a :class:`CorruptFileError` naming it. A directory without a manifest (a
    policy copied by hand) passes if the files exist."""
    directory = Path(directory)
    recover(directory, list(names))
    manifest_path = directory / MANIFEST
    if manifest_path.is_file():
        manifest = read_json(manifest_path)
        for name, digest in dict(manifest.get("files", {})).items():
            p = directory / name
            if not p.is_file():
                raise CorruptFileError(p, f"missing (listed in {manifest_path.name})")
            if _sha256(p) != digest:
                raise CorruptFileError(
                    p, f"does not match {manifest_path.name} (not written by the same save)"
                )
    for name in names:
        if not (directory / name).is_file():
            raise FileNotFoundError(f"no {name} in {directory}")


def commit_files(directory: str | Path, writers: Mapping[str, Writer]) -> Path:
    """Writes the files ``{name: writer(tmp_path)}`` into ``directory`` as one unit (see
    the module docstring); returns the directory. Each writer writes its file to the path
    it is given. A new directory appears whole or not at all."""
    directory = Path(directory)
    if not writers:
        raise ValueError("commit_files: nothing to write")
    if not directory.exists():
        directory.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(
            tempfile.mkdtemp(prefix=f".{directory.name}{_TMP_TAG}", dir=directory.parent)
        )
        os.chmod(staging, 0o777 & ~_UMASK)
        try:
            for name, writer in writers.items():
                writer(staging / name)
                with open(staging / name, "rb+") as fh:
                    os.fsync(fh.fileno())
            manifest = {"files": {n: _sha256(staging / n) for n in writers}}
            write_json(staging / MANIFEST, manifest)
            _fsync_dir(staging)
            check_interrupt()
            with deferred_interrupts():
                os.rename(staging, directory)  # fails if it appeared meanwhile
                _fsync_dir(directory.parent)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        return directory
    recover(directory, list(writers))
    tmps: dict[str, Path] = {}
    try:
        for name, writer in writers.items():
            tmp = _tmp_name(directory / name)
            tmps[name] = tmp
            writer(tmp)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        journal = {"files": {n: {"tmp": t.name, "sha256": _sha256(t)} for n, t in tmps.items()}}
        check_interrupt()
        with deferred_interrupts():
            write_json(directory / PENDING, journal)  # the commit point
            for name, tmp in tmps.items():
                os.replace(tmp, directory / name)
            manifest = {"files": {n: e["sha256"] for n, e in journal["files"].items()}}
            # the manifest lists this unit only: files of an earlier unit not in it stay
            write_json(directory / MANIFEST, manifest)
            (directory / PENDING).unlink()
            _fsync_dir(directory)
    except BaseException:
        if not (directory / PENDING).exists():  # not committed: drop the new files
            for tmp in tmps.values():
                with contextlib.suppress(OSError):
                    tmp.unlink()
        raise
    return directory


# --------------------------------------------------------------------------------------
# output paths checked before the work


def check_output_file(path: str | Path, option: str = "--json") -> Path:
    """Checks that the file ``path`` can be written (its directory is created if missing,
    a probe file is created and removed there); :class:`OutputPathError` if not."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(option, path, "is a directory")
    _probe(path.parent, option, path)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(option, path, "exists and is not writable")
    return path


def check_output_dir(path: str | Path, option: str = "--plot") -> Path:
    """Checks that files can be written into the directory ``path`` (created if
    missing); :class:`OutputPathError` if not."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(option, path, "exists and is not a directory")
    _probe(path, option, path)
    return path


def _probe(directory: Path, option: str, shown: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=".hawkmoth-probe-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise OutputPathError(option, shown, f"cannot be written ({reason})") from None


__all__ = [
    "MANIFEST",
    "PENDING",
    "CorruptFileError",
    "OutputPathError",
    "atomic_path",
    "check_interrupt",
    "check_output_dir",
    "check_output_file",
    "clear_interrupt",
    "commit_files",
    "deferred_interrupts",
    "install_interrupt_handler",
    "interrupted",
    "read_json",
    "read_pickle",
    "recover",
    "save_figure",
    "verify_files",
    "write_bytes",
    "write_json",
    "write_pickle",
    "write_text",
]
