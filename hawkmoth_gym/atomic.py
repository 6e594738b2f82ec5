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
import glob
import hashlib
import json
import os
import pickle
import shutil
import signal
import stat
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


#: What an existing output target may be (:func:`target_kind`).
REGULAR, DEVICE, ABSENT = "regular", "device", "absent"


def target_kind(path: str | Path, option: str = "output", *, follow_symlinks: bool = False) -> str:
    """What the existing ``path`` is as a write target, or :class:`OutputPathError`
    naming ``option``: :data:`ABSENT` (a new file), :data:`REGULAR` (a plain file this
    process may write: replaced atomically) or :data:`DEVICE` (a character device such as
    ``/dev/null``: written through, never replaced). A directory, a FIFO, a socket, a
    block device, a symbolic link (unless ``follow_symlinks``; then its target is judged)
    or a plain file without write permission is refused: the writer never replaces what
    is not a plain file it may write."""
    path = Path(path)
    try:
        st = os.stat(path) if follow_symlinks else os.lstat(path)
    except FileNotFoundError:  # (with follow_symlinks, a dangling link names a new file)
        return ABSENT
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise OutputPathError(option, path, f"cannot be examined ({reason})") from None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        if not os.access(path, os.W_OK):
            raise OutputPathError(option, path, "exists and is not writable")
        return REGULAR
    if stat.S_ISCHR(mode):
        if not os.access(path, os.W_OK):
            raise OutputPathError(option, path, "is a character device that is not writable")
        return DEVICE
    what = (
        "a directory"
        if stat.S_ISDIR(mode)
        else "a symbolic link (not followed: give the file it names)"
        if stat.S_ISLNK(mode)
        else "a FIFO"
        if stat.S_ISFIFO(mode)
        else "a socket"
        if stat.S_ISSOCK(mode)
        else "a block device"
        if stat.S_ISBLK(mode)
        else "not a regular file"
    )
    raise OutputPathError(option, path, f"is {what}; only a regular file is replaced")


def _write_through(device: Path, data_file: Path, option: str) -> None:
    """Copies ``data_file`` into the character device ``device`` (opened write-only,
    never created or truncated, links not followed), as any program writing to it."""
    flags = os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(device, flags)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise OutputPathError(option, device, f"cannot be opened ({reason})") from None
    try:
        if not stat.S_ISCHR(os.fstat(fd).st_mode):  # replaced since it was examined
            raise OutputPathError(option, device, "changed while being written")
        with open(data_file, "rb") as src:
            for block in iter(lambda: src.read(1 << 20), b""):
                view = memoryview(block)
                while view:
                    view = view[os.write(fd, view) :]
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise OutputPathError(option, device, f"cannot be written ({reason})") from None
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(
    path: str | Path, *, option: str = "output", follow_symlinks: bool = False
) -> Iterator[Path]:
    """Yields a temporary path to write to; on success the file is synced and renamed
    over ``path``, on any exception (``KeyboardInterrupt`` included) it is removed and
    ``path`` is untouched. Parent directories are created.

    Only a regular file this process may write is ever replaced (:func:`target_kind`):
    a character device (``/dev/null``) is written through instead (the data are staged in
    the system's temporary directory), and a directory, FIFO, socket, block device or
    symbolic link is refused with :class:`OutputPathError` naming ``option`` before
    anything is written. With ``follow_symlinks``, a link's target is written (and
    replaced if it is a regular file); the link stays."""
    path = Path(path)
    kind = target_kind(path, option, follow_symlinks=follow_symlinks)
    if follow_symlinks and path.is_symlink():
        path = Path(os.path.realpath(path))
    if kind == DEVICE:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}{_TMP_TAG}")
        os.close(fd)
        staged = Path(name)
        try:
            yield staged
            check_interrupt()
            _write_through(path, staged, option)
        finally:
            with contextlib.suppress(OSError):
                staged.unlink()
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        check_interrupt()
        # examined again right before the rename: what appeared meanwhile is not replaced
        if target_kind(path, option) == DEVICE:
            raise OutputPathError(option, path, "changed while being written")
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def write_bytes(
    path: str | Path, data: bytes, *, option: str = "output", follow_symlinks: bool = False
) -> Path:
    """Writes ``data`` to ``path`` atomically (:func:`atomic_path`: only a regular file
    is replaced, a character device written through, anything else refused naming
    ``option``); returns the path."""
    with atomic_path(path, option=option, follow_symlinks=follow_symlinks) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return Path(path)


def write_text(
    path: str | Path,
    text: str,
    *,
    encoding: str = "utf-8",
    option: str = "output",
    follow_symlinks: bool = False,
) -> Path:
    """Writes ``text`` to ``path`` atomically (``encoding``, no newline translation;
    as :func:`write_bytes`); returns the path."""
    # the keywords only when given: write_bytes(path, data) is the call of the default
    # case (fault-injection tests replace write_bytes by a two-argument writer)
    target: dict[str, Any] = {}
    if option != "output":
        target["option"] = option
    if follow_symlinks:
        target["follow_symlinks"] = True
    return write_bytes(path, text.encode(encoding), **target)


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(
    path: str | Path,
    data: Any,
    *,
    indent: int = 2,
    option: str = "output",
    follow_symlinks: bool = False,
    **dumps: Any,
) -> Path:
    """``json.dumps(data)`` (numpy scalars/arrays and paths converted) plus a newline,
    written atomically (as :func:`write_bytes`); returns the path."""
    dumps.setdefault("default", _json_default)
    text = json.dumps(data, indent=indent, **dumps) + "\n"
    return write_text(path, text, option=option, follow_symlinks=follow_symlinks)


def write_pickle(
    path: str | Path, obj: Any, *, option: str = "output", follow_symlinks: bool = False
) -> Path:
    """``pickle.dump(obj)`` written atomically (as :func:`write_bytes`); returns the path."""
    with atomic_path(path, option=option, follow_symlinks=follow_symlinks) as tmp:
        with open(tmp, "wb") as fh:
            pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return Path(path)


def save_figure(
    fig: Any,
    path: str | Path,
    *,
    option: str = "output",
    follow_symlinks: bool = False,
    **savefig: Any,
) -> Path:
    """``fig.savefig(path, **savefig)`` written atomically (the format from the suffix
    unless ``format`` is given; as :func:`write_bytes`); returns the path."""
    path = Path(path)
    savefig.setdefault("format", path.suffix.lstrip(".") or None)
    with atomic_path(path, option=option, follow_symlinks=follow_symlinks) as tmp:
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
    except (FileNotFoundError, IsADirectoryError, PermissionError, MemoryError):
        raise
    except Exception as err:  # unpickling runs constructors: any failure means not ours
        raise CorruptFileError(path, f"truncated or not a pickle ({err!r:.200})") from None


# --------------------------------------------------------------------------------------
# several files as one unit

Writer = Callable[[Path], None]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _plain_name(name: Any, where: Path) -> str:
    """``name`` if it names a file directly inside its folder (no separator, not ``.``
    or ``..``, no NUL); else :class:`CorruptFileError` naming ``where``: a journal or
    manifest never makes a loader read, rename or delete outside its folder."""
    if (
        not isinstance(name, str)
        or name in ("", ".", "..")
        or "/" in name
        or "\\" in name
        or "\x00" in name
        or os.path.basename(name) != name
    ):
        raise CorruptFileError(where, f"names a file outside its folder: {name!r}")
    return name


def _sha_text(value: Any, where: Path) -> str:
    if not (
        isinstance(value, str) and len(value) == 64 and all(c in "0123456789abcdef" for c in value)
    ):
        raise CorruptFileError(where, f"not a SHA-256 digest: {value!r:.80}")
    return value


def read_journal(pending: Path) -> dict[str, tuple[str, str]]:
    """The commit journal ``pending`` as ``{name: (temporary name, sha256)}``, every name
    a plain file name of its folder and every temporary name one :func:`commit_files`
    makes for it; :class:`CorruptFileError` naming the journal otherwise."""
    try:
        journal = json.loads(pending.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        # the journal is itself written atomically: unreadable means not ours
        raise CorruptFileError(pending, "unreadable commit journal") from None
    files = journal.get("files") if isinstance(journal, dict) else None
    if not isinstance(files, dict) or not files:
        raise CorruptFileError(pending, "unreadable commit journal (no `files` table)")
    out: dict[str, tuple[str, str]] = {}
    for name, entry in files.items():
        name = _plain_name(name, pending)
        if not isinstance(entry, dict):
            raise CorruptFileError(pending, f"entry {name!r} is not a table")
        tmp = _plain_name(entry.get("tmp"), pending)
        if not tmp.startswith(f".{name}{_TMP_TAG}"):
            raise CorruptFileError(pending, f"{tmp!r} is not a temporary file of {name!r}")
        out[name] = (tmp, _sha_text(entry.get("sha256"), pending))
    return out


def read_manifest(path: Path) -> dict[str, str]:
    """The manifest ``path`` (:data:`MANIFEST`) as ``{name: sha256}``, every name a plain
    file name of its folder; :class:`CorruptFileError` naming it otherwise."""
    data = read_json(path)
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, dict):
        raise CorruptFileError(path, "not a manifest (no `files` table)")
    return {_plain_name(n, path): _sha_text(d, path) for n, d in files.items()}


def _final_file(path: Path, where: Path) -> bool:
    """Whether ``path`` is a regular file (False if absent); anything else there (a
    directory, link, FIFO, device) is a :class:`CorruptFileError` naming ``where``."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(st.st_mode):
        raise CorruptFileError(where, f"{path.name} is not a regular file")
    return True


def recover(directory: str | Path, names: tuple[str, ...] | list[str] = ()) -> None:
    """Finishes or discards an interrupted :func:`commit_files` in ``directory``: with a
    journal, the committed files still under their temporary names are renamed into place
    (roll forward); without one, the temporary files of ``names`` and of the manifest's
    files are removed (the previous unit was never touched). Every name the journal or
    the manifest gives must be a plain file of ``directory`` (:class:`CorruptFileError`
    otherwise, before anything is changed)."""
    directory = Path(directory)
    names = [*names, MANIFEST, PENDING]
    pending = directory / PENDING
    if _final_file(pending, pending):
        files = read_journal(pending)
        for name, (tmp_name, _) in files.items():  # checked before anything moves
            _final_file(directory / name, pending)
            _final_file(directory / tmp_name, pending)
        for name, (tmp_name, digest) in files.items():
            final, tmp = directory / name, directory / tmp_name
            if final.is_file() and _sha256(final) == digest:
                continue
            if tmp.is_file() and _sha256(tmp) == digest:
                os.replace(tmp, final)
            else:
                raise CorruptFileError(final, "interrupted save cannot be completed")
        manifest = {"files": {n: d for n, (_, d) in files.items()}}
        write_json(directory / MANIFEST, manifest)
        pending.unlink()
        _fsync_dir(directory)
    manifest_path = directory / MANIFEST
    if manifest_path.is_file():
        with contextlib.suppress(CorruptFileError, OSError):
            names += list(read_manifest(manifest_path))
    for name in set(names):
        if glob.escape(name) != name:  # a name with glob characters is not ours
            continue
        for stray in directory.glob(f".{name}{_TMP_TAG}*"):
            with contextlib.suppress(OSError):
                stray.unlink()


def verify_files(directory: str | Path, names: Iterator[str] | list[str] | tuple = ()) -> None:
    """Runs :func:`recover` on ``directory``, then checks the files of its manifest (if
    any) against their SHA-256 and that each of ``names`` exists: a mismatch, a missing
    file or a manifest naming a file outside the folder is a :class:`CorruptFileError`
    naming it. A directory without a manifest (a policy copied by hand) passes if the
    files exist."""
    directory = Path(directory)
    names = list(names)
    recover(directory, names)
    manifest_path = directory / MANIFEST
    if manifest_path.is_file():
        for name, digest in read_manifest(manifest_path).items():
            p = directory / name
            if not _final_file(p, manifest_path):
                raise CorruptFileError(p, f"missing (listed in {manifest_path.name})")
            if _sha256(p) != digest:
                raise CorruptFileError(
                    p, f"does not match {manifest_path.name} (not written by the same save)"
                )
    for name in names:
        if not (directory / name).is_file():
            raise FileNotFoundError(f"no {name} in {directory}")


def commit_files(
    directory: str | Path, writers: Mapping[str, Writer], *, option: str = "output"
) -> Path:
    """Writes the files ``{name: writer(tmp_path)}`` into ``directory`` as one unit (see
    the module docstring); returns the directory. Each writer writes its file to the path
    it is given. A new directory appears whole or not at all. Names are plain file names;
    an existing file of the unit that is not a regular file (a link, FIFO, directory) is
    an :class:`OutputPathError` naming ``option``, before anything is written."""
    directory = Path(directory)
    if not writers:
        raise ValueError("commit_files: nothing to write")
    if directory.is_symlink() or (directory.exists() and not directory.is_dir()):
        raise OutputPathError(option, directory, "is not a directory (a link is not followed)")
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
    for name in writers:
        _plain_name(name, directory)
        # only a regular file is ever replaced (a link, FIFO or directory there is refused)
        target_kind(directory / name, option)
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
    """Checks that the file ``path`` can be written, before any work: a new file (its
    directory is created if missing, a probe file is created and removed there), a
    regular file it may write, or a writable character device (written through); a
    directory, FIFO, socket, symbolic link or block device is refused
    (:func:`target_kind`). :class:`OutputPathError` naming ``option`` if not."""
    if isinstance(path, str) and not path:
        raise OutputPathError(option, Path(path), "is empty")
    path = Path(path)
    kind = target_kind(path, option)
    if kind == DEVICE:
        return path
    _probe(path.parent, option, path)
    return path


def check_output_dir(path: str | Path, option: str = "--plot") -> Path:
    """Checks that files can be written into the directory ``path`` (created if
    missing); :class:`OutputPathError` if not."""
    if isinstance(path, str) and not path:
        raise OutputPathError(option, Path(path), "is empty")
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
    "read_journal",
    "read_json",
    "read_manifest",
    "read_pickle",
    "recover",
    "save_figure",
    "target_kind",
    "verify_files",
    "write_bytes",
    "write_json",
    "write_pickle",
    "write_text",
]
