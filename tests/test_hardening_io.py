"""The atomic writer replaces only what is ours, and a unit's journal or manifest never
makes a loader touch a file outside its folder (hawkmoth_gym/atomic.py).

Every test works on paths under ``tmp_path``: a character device there is made with
``mknod`` (root only; skipped otherwise), so a writer that wrongly replaced a device would
replace that node, never ``/dev/null``. The one test that writes to ``/dev/null`` itself
runs only after the same check has passed on such a node."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from hawkmoth_gym import HawkmothError
from hawkmoth_gym.atomic import (
    MANIFEST,
    PENDING,
    CorruptFileError,
    OutputPathError,
    check_output_file,
    commit_files,
    recover,
    save_figure,
    verify_files,
    write_bytes,
    write_json,
    write_pickle,
    write_text,
)

WRITERS = {
    "text": lambda p, **kw: write_text(p, "hello\n", **kw),
    "bytes": lambda p, **kw: write_bytes(p, b"\x00\x01", **kw),
    "json": lambda p, **kw: write_json(p, {"a": 1}, **kw),
    "pickle": lambda p, **kw: write_pickle(p, {"a": 1}, **kw),
}


def _null_device(tmp_path: Path) -> Path:
    """A character device with /dev/null's numbers under ``tmp_path`` (needs root)."""
    node = tmp_path / "null"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except (PermissionError, AttributeError, OSError) as err:
        pytest.skip(f"cannot make a device node here ({err})")
    return node


def _fifo(tmp_path: Path) -> Path:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    return fifo


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_a_character_device_is_written_through_never_replaced(tmp_path: Path, kind) -> None:
    node = _null_device(tmp_path)
    WRITERS[kind](node)
    assert stat.S_ISCHR(os.lstat(node).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]  # no temporary file


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_a_fifo_a_symlink_and_a_directory_are_refused_and_kept(tmp_path: Path, kind) -> None:
    fifo = _fifo(tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    link = tmp_path / "link.json"
    link.symlink_to(victim)
    folder = tmp_path / "folder"
    folder.mkdir()
    for target, what in ((fifo, "FIFO"), (link, "symbolic link"), (folder, "directory")):
        with pytest.raises(OutputPathError, match=what) as info:
            WRITERS[kind](target, option="--json")
        assert isinstance(info.value, HawkmothError)
        assert "--json" in str(info.value)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert os.path.islink(link) and os.readlink(link) == str(victim)
    assert victim.read_text() == "precious\n" and folder.is_dir()
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


def test_a_symlink_is_followed_only_when_asked(tmp_path: Path) -> None:
    victim = tmp_path / "real.txt"
    victim.write_text("old\n")
    link = tmp_path / "link.txt"
    link.symlink_to(victim)
    write_text(link, "new\n", follow_symlinks=True)
    assert os.path.islink(link) and victim.read_text() == "new\n"


def test_a_figure_is_never_saved_over_a_fifo(tmp_path: Path) -> None:
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fifo = tmp_path / "figure.png"
    os.mkfifo(fifo)
    fig = plt.figure()
    try:
        with pytest.raises(OutputPathError, match="FIFO"):
            save_figure(fig, fifo)
    finally:
        plt.close(fig)


def test_a_device_that_cannot_take_the_data_is_one_typed_error(tmp_path: Path) -> None:
    full = tmp_path / "full"
    try:
        os.mknod(full, stat.S_IFCHR | 0o666, os.makedev(1, 7))  # /dev/full's numbers
    except (PermissionError, OSError) as err:
        pytest.skip(f"cannot make a device node here ({err})")
    with pytest.raises(OutputPathError, match="No space left"):
        write_text(full, "x" * 10)
    assert stat.S_ISCHR(os.lstat(full).st_mode)


def test_check_output_file_judges_the_target_before_any_work(tmp_path: Path) -> None:
    fifo = _fifo(tmp_path)
    link = tmp_path / "l.json"
    link.symlink_to(tmp_path / "elsewhere.json")
    for bad, what in ((fifo, "FIFO"), (link, "symbolic link"), (tmp_path, "directory")):
        with pytest.raises(OutputPathError, match=what):
            check_output_file(bad, "--json")
    with pytest.raises(OutputPathError, match="empty"):
        check_output_file("", "--json")
    assert check_output_file(os.devnull, "--json") == Path(os.devnull)


def test_a_unit_never_replaces_a_link_among_its_files(tmp_path: Path) -> None:
    unit = tmp_path / "unit"
    commit_files(unit, {"a.bin": lambda p: p.write_bytes(b"1")})
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (unit / "b.bin").symlink_to(victim)
    with pytest.raises(OutputPathError, match="symbolic link"):
        commit_files(unit, {"a.bin": lambda p: p.write_bytes(b"2"), "b.bin": lambda p: None})
    assert victim.read_text() == "precious\n" and (unit / "a.bin").read_bytes() == b"1"


def test_the_cli_leaves_a_device_a_device_and_refuses_a_fifo(tmp_path: Path) -> None:
    node = _null_device(tmp_path)  # proves the writer writes through before /dev/null
    write_json(node, {"probe": True})
    assert stat.S_ISCHR(os.lstat(node).st_mode)
    fifo = _fifo(tmp_path)
    cli = [sys.executable, "-m", "hawkmoth_gym", "trim", "--json"]
    r = subprocess.run([*cli, str(fifo)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == "", r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "FIFO" in r.stderr
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    before = os.stat(os.devnull)
    assert stat.S_ISCHR(before.st_mode)
    r = subprocess.run(
        [*cli, os.devnull], capture_output=True, text=True, timeout=600, cwd=tmp_path
    )
    after = os.stat(os.devnull)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    assert after.st_ino == before.st_ino
    assert r.returncode == 0, r.stderr


# --------------------------------------------------------------------------------------
# recovery confined to its folder


def _unit(tmp_path: Path) -> Path:
    unit = tmp_path / "a" / "b" / "unit"
    commit_files(unit, {"model.zip": lambda p: p.write_bytes(b"m")})
    return unit


@pytest.mark.parametrize(
    "name, tmp",
    [
        ("../../../victim.txt", ".model.zip.tmp-x"),
        ("model.zip", "../../../victim.txt"),
        ("/abs/victim.txt", ".x.tmp-1"),
        ("..", ".model.zip.tmp-1"),
        ("model.zip", "other-file"),
        ("a\\b", ".a\\b.tmp-1"),
    ],
)
def test_a_journal_naming_a_file_outside_its_folder_is_refused(
    tmp_path: Path, name: str, tmp: str
) -> None:
    unit = _unit(tmp_path)
    staged = unit / ".model.zip.tmp-x"
    staged.write_bytes(b"evil")
    import hashlib

    digest = hashlib.sha256(b"evil").hexdigest()
    journal = {"files": {name: {"tmp": tmp, "sha256": digest}}}
    (unit / PENDING).write_text(json.dumps(journal))
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    with pytest.raises(CorruptFileError, match=r"outside its folder|temporary file"):
        verify_files(unit, ["model.zip"])
    assert not (tmp_path / "victim.txt").exists()
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    "text",
    [
        "",
        "[]",
        '{"files": []}',
        '{"files": {"model.zip": 3}}',
        '{"files": {"model.zip": {"tmp": 3}}}',
        '{"files": {"model.zip": {"tmp": ".model.zip.tmp-1", "sha256": null}}}',
        "\xff\xfe",
    ],
)
def test_a_garbage_journal_or_manifest_is_a_corrupt_file_error(tmp_path: Path, text) -> None:
    for name in (PENDING, MANIFEST):
        unit = _unit(tmp_path / name)
        (unit / name).write_bytes(text.encode("latin-1"))
        with pytest.raises(CorruptFileError) as info:
            verify_files(unit, ["model.zip"])
        assert info.value.path.name == name


def test_a_manifest_naming_a_file_outside_its_folder_is_refused(tmp_path: Path) -> None:
    unit = _unit(tmp_path)
    outside = tmp_path / "a" / ".victim.txt.tmp-keep"
    outside.write_text("keep")
    (unit / MANIFEST).write_text(json.dumps({"files": {"../victim.txt": "0" * 64}}))
    recover(unit)  # the strays of a bad name are not searched for
    assert outside.read_text() == "keep"
    with pytest.raises(CorruptFileError, match="outside its folder"):
        verify_files(unit)
