"""Atomic writes (hawkmoth_gym/atomic.py) under fault injection: an exception, a
KeyboardInterrupt or a hard crash (``os._exit``) at every step of a write leaves the
previous file (or unit of files) loadable, never a truncated file or a mixed pair."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hawkmoth_gym import HawkmothError, atomic
from hawkmoth_gym.atomic import (
    MANIFEST,
    PENDING,
    CorruptFileError,
    OutputPathError,
    check_output_dir,
    check_output_file,
    commit_files,
    read_json,
    read_pickle,
    save_figure,
    verify_files,
    write_bytes,
    write_json,
    write_pickle,
    write_text,
)

FAULTS = [KeyboardInterrupt, RuntimeError, OSError]


class Boom(Exception):
    pass


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".tmp-" in p.name)


# --------------------------------------------------------------------------------------
# single files: each kind the project writes


def _write_kind(kind: str, path: Path, version: int) -> None:
    if kind == "text":  # REPORT.md, CSV
        write_text(path, f"# report {version}\n" + "line\n" * 1000)
    elif kind == "bytes":
        write_bytes(path, bytes([version]) * 100_000)
    elif kind == "json":  # analysis JSON, bench JSON, meta.json, training_log.json
        write_json(path, {"version": version, "x": np.arange(5.0) * version})
    elif kind == "pickle":  # normaliser, resume state
        write_pickle(path, {"version": version, "a": np.full(1000, version)})
    elif kind == "figure":
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, version])
        save_figure(fig, path, dpi=50)
        plt.close(fig)


def _read_kind(kind: str, path: Path) -> int:
    if kind == "text":
        return int(path.read_text().splitlines()[0].split()[-1])
    if kind == "bytes":
        data = path.read_bytes()
        assert len(data) == 100_000 and len(set(data)) == 1
        return data[0]
    if kind == "json":
        return read_json(path)["version"]
    if kind == "pickle":
        return read_pickle(path)["version"]
    import matplotlib.image

    img = matplotlib.image.imread(path)  # a complete PNG
    assert img.ndim == 3
    return int(path.with_suffix(".version").read_text())


KINDS = ["text", "bytes", "json", "pickle", "figure"]
SUFFIX = {"text": ".md", "bytes": ".bin", "json": ".json", "pickle": ".pkl", "figure": ".png"}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
def test_an_interrupted_write_keeps_the_previous_file(
    tmp_path: Path, monkeypatch, kind: str, fault: type, where: str
) -> None:
    path = tmp_path / f"out{SUFFIX[kind]}"
    _write_kind(kind, path, 1)
    path.with_suffix(".version").write_text("1")
    before = path.read_bytes()

    real_open, real_fsync = open, os.fsync

    class HalfWriter:
        """A file whose writes stop half-way with the fault."""

        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            self.fh.flush()
            raise fault("injected")

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    def bad_open(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        if "w" in mode and ".tmp-" in str(file):
            return HalfWriter(fh)
        return fh

    def bad_fsync(fd):
        real_fsync(fd)
        raise fault("injected")

    def bad_replace(src, dst):
        raise fault("injected")

    if where == "write":
        monkeypatch.setattr("builtins.open", bad_open)
        if kind == "figure":  # matplotlib opens the file itself: fail inside savefig

            def bad_savefig(self, fname, **kw):
                Path(fname).write_bytes(b"\x89PNG\r\n\x1a\n half")
                raise fault("injected")

            import matplotlib.figure

            monkeypatch.setattr(matplotlib.figure.Figure, "savefig", bad_savefig)
    elif where == "fsync":
        monkeypatch.setattr(os, "fsync", bad_fsync)
    else:
        monkeypatch.setattr(os, "replace", bad_replace)
    with pytest.raises(fault):
        _write_kind(kind, path, 2)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert _read_kind(kind, path) == 1
    assert _leftovers(tmp_path) == []
    # and the next write goes through
    _write_kind(kind, path, 3)
    path.with_suffix(".version").write_text("3")
    assert _read_kind(kind, path) == 3


def _crash_script(body: str) -> str:
    return textwrap.dedent(
        """
        import os, sys
        from pathlib import Path
        from hawkmoth_gym import atomic
        target = Path(sys.argv[1])
        calls = {"n": 0}
        crash_at = int(sys.argv[2])
        real_replace, real_fsync = os.replace, os.fsync
        def counted(real):
            def f(*a, **k):
                calls["n"] += 1
                if calls["n"] == crash_at:
                    os._exit(17)  # a hard crash: no cleanup, no finally
                return real(*a, **k)
            return f
        os.replace = counted(real_replace)
        os.fsync = counted(real_fsync)
        """
    ) + textwrap.dedent(body)


@pytest.mark.parametrize("crash_at", [1, 2, 3])
def test_a_hard_crash_during_a_write_keeps_the_previous_file(tmp_path: Path, crash_at) -> None:
    path = tmp_path / "REPORT.md"
    write_text(path, "old report\n")
    script = _crash_script("atomic.write_text(target, 'new report\\n' * 10000)\n")
    r = subprocess.run(
        [sys.executable, "-c", script, str(path), str(crash_at)], check=False, cwd=tmp_path
    )
    text = path.read_text()
    if r.returncode == 17:
        assert text in ("old report\n", "new report\n" * 10000)
    else:
        assert r.returncode == 0 and text == "new report\n" * 10000


def test_written_files_get_the_usual_permissions(tmp_path: Path) -> None:
    p = write_text(tmp_path / "a.txt", "x")
    plain = tmp_path / "b.txt"
    plain.write_text("x")
    assert (p.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)


def test_a_recorded_interrupt_stops_the_next_write(tmp_path: Path) -> None:
    path = write_text(tmp_path / "REPORT.md", "old\n")
    atomic._interrupted.set()  # a Ctrl-C that Python swallowed in a weakref callback
    try:
        with pytest.raises(KeyboardInterrupt):
            write_text(path, "partial\n")
        assert path.read_text() == "old\n"
    finally:
        atomic.clear_interrupt()
    write_text(path, "new\n")
    assert path.read_text() == "new\n"


# --------------------------------------------------------------------------------------
# several files as one unit


def _unit(version: int) -> dict:
    return {
        "model.zip": lambda p: p.write_bytes(bytes([version]) * 50_000),
        "vecnormalize.pkl": lambda p: p.write_bytes(pickle.dumps({"version": version})),
    }


def _unit_version(directory: Path) -> int:
    verify_files(directory, ["model.zip", "vecnormalize.pkl"])
    m = (directory / "model.zip").read_bytes()
    assert len(m) == 50_000 and len(set(m)) == 1
    v = pickle.loads((directory / "vecnormalize.pkl").read_bytes())["version"]
    assert m[0] == v, "a model beside another save's normaliser"
    return v


def _count_calls(monkeypatch, fault: type | None, at: int) -> dict:
    """Counts the file-system steps of a commit (writes, fsyncs, renames, unlinks) and
    raises ``fault`` at step ``at``."""
    calls = {"n": 0}
    for mod, name in [(os, "replace"), (os, "fsync"), (os, "rename"), (Path, "unlink")]:
        real = getattr(mod, name)

        def wrapped(*a, _real=real, **k):
            calls["n"] += 1
            if fault is not None and calls["n"] == at:
                raise fault("injected")
            return _real(*a, **k)

        monkeypatch.setattr(mod, name, wrapped)
    return calls


def test_commit_steps_are_counted(tmp_path: Path, monkeypatch) -> None:
    commit_files(tmp_path / "d", _unit(1))
    calls = _count_calls(monkeypatch, None, 0)
    commit_files(tmp_path / "d", _unit(2))
    assert 8 <= calls["n"] < 15  # the fault tests below walk every one of them
    monkeypatch.undo()
    assert _unit_version(tmp_path / "d") == 2


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("at", range(1, 16))
def test_an_interrupted_commit_loads_one_whole_unit(
    tmp_path: Path, monkeypatch, fault: type, at: int
) -> None:
    d = tmp_path / "best"
    commit_files(d, _unit(1))
    _count_calls(monkeypatch, fault, at)
    try:
        commit_files(d, _unit(2))
        finished = True
    except fault:
        finished = False
    monkeypatch.undo()
    v = _unit_version(d)  # recovers, then checks the pair against its manifest
    assert v == 2 if finished else v in (1, 2)
    assert not (d / PENDING).exists() and _leftovers(d) == []
    commit_files(d, _unit(3))
    assert _unit_version(d) == 3


@pytest.mark.parametrize("fault", FAULTS)
def test_an_interrupted_writer_keeps_the_previous_unit(tmp_path: Path, fault: type) -> None:
    d = tmp_path / "run"
    commit_files(d, _unit(1))

    def half(p: Path) -> None:
        p.write_bytes(b"\x02" * 1000)
        raise fault("in torch.save")

    for bad in ("model.zip", "vecnormalize.pkl"):
        writers = _unit(2)
        writers[bad] = half
        with pytest.raises(fault):
            commit_files(d, writers)
        assert _unit_version(d) == 1
        assert _leftovers(d) == []


@pytest.mark.parametrize("crash_at", range(1, 14))
def test_a_hard_crash_during_a_commit_loads_one_whole_unit(tmp_path: Path, crash_at) -> None:
    d = tmp_path / "best"
    commit_files(d, _unit(1))
    script = _crash_script(
        """
        import pickle
        v = 2
        atomic.commit_files(target, {
            "model.zip": lambda p: p.write_bytes(bytes([v]) * 50_000),
            "vecnormalize.pkl": lambda p: p.write_bytes(pickle.dumps({"version": v})),
        })
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", script, str(d), str(crash_at)], check=False, cwd=tmp_path
    )
    assert r.returncode in (0, 17)
    v = _unit_version(d)
    assert v == 2 if r.returncode == 0 else v in (1, 2)
    assert not (d / PENDING).exists() and _leftovers(d) == []


def test_a_new_directory_appears_whole_or_not_at_all(tmp_path: Path, monkeypatch) -> None:
    d = tmp_path / "checkpoints" / "step_0000001024"

    def half(p: Path) -> None:
        p.write_bytes(b"x")
        raise KeyboardInterrupt

    writers = _unit(1)
    writers["vecnormalize.pkl"] = half
    with pytest.raises(KeyboardInterrupt):
        commit_files(d, writers)
    assert not d.exists()
    assert list((tmp_path / "checkpoints").iterdir()) == []
    commit_files(d, _unit(1))
    assert _unit_version(d) == 1 and (d / MANIFEST).is_file()


def test_a_mixed_pair_is_a_typed_error_naming_the_file(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    commit_files(a, _unit(1))
    commit_files(b, _unit(2))
    (a / "vecnormalize.pkl").write_bytes((b / "vecnormalize.pkl").read_bytes())
    with pytest.raises(CorruptFileError, match=r"vecnormalize\.pkl.*does not match") as err:
        verify_files(a, ["model.zip", "vecnormalize.pkl"])
    assert err.value.path == a / "vecnormalize.pkl"
    assert isinstance(err.value, HawkmothError)


def test_truncated_json_and_pickle_are_typed_errors(tmp_path: Path) -> None:
    p = write_json(tmp_path / "state.json", {"num_timesteps": 5})
    p.write_text('{"num_tim')
    with pytest.raises(CorruptFileError, match=r"state\.json"):
        read_json(p)
    q = write_pickle(tmp_path / "vecnormalize.pkl", {"a": np.zeros(100)})
    q.write_bytes(q.read_bytes()[:20])
    with pytest.raises(CorruptFileError, match=r"vecnormalize\.pkl"):
        read_pickle(q)
    q.write_bytes(b"")
    with pytest.raises(CorruptFileError, match=r"vecnormalize\.pkl"):
        read_pickle(q)


# --------------------------------------------------------------------------------------
# output paths checked before the work


def test_unwritable_output_paths_are_typed_errors(tmp_path: Path) -> None:
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(OutputPathError, match=r"--json .*file\.txt/out\.json"):
        check_output_file(f / "out.json")  # a parent that is a file
    with pytest.raises(OutputPathError, match="is a directory"):
        check_output_file(tmp_path, "--json")
    with pytest.raises(OutputPathError, match="--plot"):
        check_output_dir(f)
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(OutputPathError, match="cannot be written"):
                check_output_file(ro / "x.json")
            with pytest.raises(OutputPathError, match="cannot be written"):
                check_output_dir(ro / "figs")
        finally:
            ro.chmod(0o700)
    assert check_output_file(tmp_path / "new" / "x.json") == tmp_path / "new" / "x.json"
    assert check_output_dir(tmp_path / "figs").is_dir()
    assert not any(p.name.startswith(".hawkmoth-probe") for p in tmp_path.rglob("*"))


def test_manifest_lists_the_unit(tmp_path: Path) -> None:
    d = commit_files(tmp_path / "u", _unit(4))
    m = json.loads((d / MANIFEST).read_text())
    assert set(m["files"]) == {"model.zip", "vecnormalize.pkl"}
    assert all(len(h) == 64 for h in m["files"].values())


def _cli(*argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    # run outside the source tree: its package (no compiled core) must not shadow the
    # installed one
    return subprocess.run(
        [sys.executable, "-m", "hawkmoth_gym", *argv],
        cwd=tempfile.gettempdir(),
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )


def test_cli_user_errors_are_one_line_and_exit_2_before_any_work(tmp_path: Path) -> None:
    """An unwritable --json/--plot printed a raw traceback after the
    analysis ran; every user error is one line on stderr and exit code 2."""
    f = tmp_path / "a_file"
    f.write_text("x")
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("[ppo]\nlearning_rat = 1\n")
    cases = [
        (["trim", "--json", str(f / "trim.json")], "--json"),
        (["floquet", "--plot", str(f)], "--plot"),
        (["damping", "--json", str(tmp_path)], "is a directory"),
        (["report", "--out", str(f)], "--out"),
        (["bench", "--json", str(f / "b.json")], "--json"),
        (["evaluate", "--controller", str(tmp_path / "none.zip")], "none.zip"),
        (["train", "--config", str(bad_toml), "--out", str(tmp_path / "t")], "learning_rat"),
        (["train", "--config", str(tmp_path / "missing.toml")], "missing.toml"),
        (["report", "--policy", str(tmp_path / "p.zip"), "--out", str(tmp_path)], "p.zip"),
    ]
    for argv, needle in cases:
        r = _cli(*argv)
        err = r.stderr.strip()
        assert r.returncode == 2, (argv, r.stderr)
        assert len(err.splitlines()) == 1 and "Traceback" not in err, (argv, err)
        assert needle in err, (argv, err)
        assert r.stdout == "", (argv, r.stdout[:300])  # nothing ran


def test_cli_rejects_absurd_counts_before_any_work() -> None:
    for argv in (
        ["evaluate", "--controller", "open-loop", "--episodes-per-level", "-1"],
        ["bench", "--threads", "0"],
        ["bench", "--min-time", "nan"],
        ["bench", "--repeats", "0"],
    ):
        r = _cli(*argv)
        assert r.returncode == 2 and r.stdout == "", argv
        assert "must be" in r.stderr and "Traceback" not in r.stderr, argv


def test_a_sigint_during_the_renames_is_delivered_after_the_commit(
    tmp_path: Path, monkeypatch
) -> None:
    import signal

    d = tmp_path / "best"
    commit_files(d, _unit(1))
    real_replace = os.replace
    calls = {"n": 0}

    def replace_and_ctrl_c(a, b):
        calls["n"] += 1
        real_replace(a, b)
        if calls["n"] == 2:  # after the journal and the first file
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(os, "replace", replace_and_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        commit_files(d, _unit(2))
    monkeypatch.undo()
    assert not (d / PENDING).exists()  # the renames ran to the end, then Ctrl-C
    assert _unit_version(d) == 2
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
