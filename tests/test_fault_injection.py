"""Fault injection into every file the project writes (the attack made
permanent): a ``KeyboardInterrupt`` raised *inside the real writer* — half of the
data written, then the interrupt — never leaves a corrupt or missing previous file.

The interrupt is injected below the project's code: every file opened for writing in the
test's output directory is wrapped so that its first ``write`` stores half of the data
and raises. A writer that wrote in place would leave the target truncated; one that goes
through :mod:`hawkmoth_gym.atomic` leaves the previous file byte for byte. Each test
first checks that the injection fired (the command exits 130, or the call raises), so
none can pass by not writing at all.

Covered here, each through the code path users run: the analyses' ``--json`` and
``--plot`` files (``hawkmoth trim``), ``REPORT.md``, ``json/report.json`` and the copied
``first_flight.png`` of ``hawkmoth report``, ``hawkmoth bench --json``, the training's
``meta.json`` / ``training_log.json`` writer. The policy pair and the checkpoint unit are
in ``tests/test_training.py`` (real SB3 models), the primitives of every kind of file in
``tests/test_atomic_io.py``. :func:`test_every_file_writer_goes_through_atomic` holds the
rest: it fails when any module of the package, ``benches/`` or ``examples/`` writes a
file other than through :mod:`hawkmoth_gym.atomic`.
"""

from __future__ import annotations

import ast
import builtins
import io
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from hawkmoth_gym import cli

REPO = Path(__file__).resolve().parents[1]


class _HalfThenInterrupt:
    """A file opened for writing whose first ``write`` stores half of the data (flushed
    to disk) and raises ``KeyboardInterrupt``."""

    def __init__(self, fh, fired: list[str], name: str) -> None:
        self._fh, self._fired, self._name = fh, fired, name

    def write(self, data):
        self._fh.write(data[: len(data) // 2])
        self._fh.flush()
        self._fired.append(self._name)
        raise KeyboardInterrupt(f"injected while writing {self._name}")

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()

    def __iter__(self):
        return iter(self._fh)


def _opened_name(file) -> str | None:
    if isinstance(file, int):
        try:
            return os.readlink(f"/proc/self/fd/{file}")
        except OSError:
            return None
    if isinstance(file, str | bytes | os.PathLike):
        return os.fsdecode(os.path.abspath(os.fspath(file)))
    return None


@contextmanager
def interrupt_writes_of(monkeypatch, directory: Path, target: str) -> Iterator[list[str]]:
    """While active, the first ``write`` to any file opened for writing under
    ``directory`` whose name is ``target`` (or its atomic temporary ``.target.tmp-*``)
    stores half of the data and raises ``KeyboardInterrupt``. Yields the list of the
    files it interrupted."""
    fired: list[str] = []
    real_open = builtins.open
    root = str(directory.resolve())

    def hits(name: str | None) -> bool:
        if name is None or not name.startswith(root + os.sep):
            return False
        base = os.path.basename(name)
        return base == target or base.startswith(f".{target}.tmp-")

    def open_(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        if any(c in mode for c in "wax+") and hits(_opened_name(file)) and not fired:
            return _HalfThenInterrupt(fh, fired, target)
        return fh

    monkeypatch.setattr(builtins, "open", open_)
    monkeypatch.setattr(io, "open", open_)
    try:
        yield fired
    finally:
        monkeypatch.setattr(builtins, "open", real_open)
        monkeypatch.setattr(io, "open", real_open)


def _leftovers(directory: Path) -> list[Path]:
    return [p for p in directory.rglob("*") if ".tmp-" in p.name]


def _snapshot(directory: Path) -> dict[str, bytes]:
    return {
        p.relative_to(directory).as_posix(): p.read_bytes()
        for p in sorted(directory.rglob("*"))
        if p.is_file()
    }


def _loads(path: Path) -> None:
    """The file is a whole file of its kind."""
    if path.suffix == ".json":
        json.loads(path.read_text(encoding="utf-8"))
    elif path.suffix == ".png":
        import matplotlib.image

        assert matplotlib.image.imread(path).ndim == 3
    else:
        path.read_text(encoding="utf-8")


def _other_figure(path: Path, rising: bool = False) -> None:
    """A small PNG unlike any the project draws (a previous file a change would show)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1] if rising else [1, 0])
    fig.savefig(path)
    plt.close(fig)


# --------------------------------------------------------------------------------------
# the analyses' --json and --plot (every stage writes through stages.base.run_command)


@pytest.fixture(scope="module")
def trim_outputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`hawkmoth trim --json OUT/trim.json --plot OUT/figs`, the previous outputs."""
    out = tmp_path_factory.mktemp("trim")
    assert cli.main(["trim", "--json", str(out / "trim.json"), "--plot", str(out / "figs")]) == 0
    assert (out / "trim.json").is_file() and list((out / "figs").glob("*.png"))
    return out


@pytest.mark.parametrize("target", ["trim.json", "trim_orbit_measured.png"])
def test_an_interrupted_analysis_output_keeps_the_previous_file(
    trim_outputs: Path, tmp_path: Path, monkeypatch, target: str
) -> None:
    out = tmp_path / "out"
    import shutil

    shutil.copytree(trim_outputs, out)
    # previous files that differ from what the run writes: a change would show
    (out / "trim.json").write_text('{"previous": true}\n')
    _other_figure(out / "figs" / "trim_orbit_measured.png")
    rel = target if target.endswith(".json") else f"figs/{target}"
    before = _snapshot(out)
    with interrupt_writes_of(monkeypatch, out, target) as fired:
        code = cli.main(["trim", "--json", str(out / "trim.json"), "--plot", str(out / "figs")])
    assert fired == [target] and code == cli.EXIT_INTERRUPTED
    after = _snapshot(out)
    assert after[rel] == before[rel]  # the interrupted file: the previous one, whole
    assert set(after) == set(before)
    for name in after:  # every other file: the previous or the new one, whole
        _loads(out / name)
    assert _leftovers(out) == []


# --------------------------------------------------------------------------------------
# hawkmoth report: REPORT.md, json/report.json, figures/first_flight.png


@pytest.mark.parametrize("target", ["REPORT.md", "report.json", "first_flight.png"])
def test_an_interrupted_report_keeps_the_previous_files(
    tmp_path: Path, monkeypatch, target: str
) -> None:
    from hawkmoth_gym import report

    out = tmp_path / "results"
    (out / "json").mkdir(parents=True)
    (out / "figures").mkdir()
    (out / "REPORT.md").write_text("# the previous report\n")
    (out / "json" / "report.json").write_text('{"previous": true}\n')
    _other_figure(out / "figures" / "first_flight.png")  # the previous copy
    examples_first_flight = out / "first_flight.png"  # what `make demo` wrote since
    _other_figure(examples_first_flight, rising=True)
    rel = {"REPORT.md": "REPORT.md", "report.json": "json/report.json"}.get(
        target, "figures/first_flight.png"
    )
    before = _snapshot(out)
    assert before["figures/first_flight.png"] != before["first_flight.png"]
    # the copy of first_flight.png runs before the trim section, REPORT.md and
    # report.json after every section: none is run for those two
    sections = ("trim",) if target == "first_flight.png" else ()
    root = out / "figures" if target == "first_flight.png" else out
    with interrupt_writes_of(monkeypatch, root, target) as fired:
        with pytest.raises(KeyboardInterrupt):
            report.main(out_dir=out, sections=sections, progress=False)
    assert fired == [target]
    after = _snapshot(out)
    assert after[rel] == before[rel]  # the interrupted file: the previous one, whole
    for name in after:  # every other file: the previous or the new one, whole
        _loads(out / name)
    assert _leftovers(out) == []


# --------------------------------------------------------------------------------------
# hawkmoth bench --json


def test_an_interrupted_bench_json_keeps_the_previous_file(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    """Also: the bench reports the native vector env in each autoreset mode, with its
    paired ratio to SameStep (the figures are in BENCHMARKS.md)."""
    from hawkmoth_gym import bench

    path = tmp_path / "bench.json"
    path.write_text('{"previous": true}\n')
    with interrupt_writes_of(monkeypatch, tmp_path, "bench.json") as fired:
        with pytest.raises(KeyboardInterrupt):
            bench.main(path, sizes=(1,), min_time=0.002, repeats=1, threads=1, progress=False)
    assert fired == ["bench.json"]
    assert path.read_text() == '{"previous": true}\n'
    table = capsys.readouterr().out
    for mode in ("NextStep", "SameStep", "Disabled"):
        (row,) = [line for line in table.splitlines() if f"N = 64, {mode} " in line]
        assert "env-steps/s" in row and "× SameStep (paired median)" in row, row
    assert _leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------
# the training's JSON documents (meta.json, training_log.json, best/eval.json)


@pytest.mark.parametrize("name", ["meta.json", "training_log.json"])
def test_an_interrupted_training_document_keeps_the_previous_file(
    tmp_path: Path, monkeypatch, name: str
) -> None:
    from hawkmoth_gym import training

    path = tmp_path / name
    training._write_json(path, {"previous": True})
    before = path.read_bytes()
    with interrupt_writes_of(monkeypatch, tmp_path, name) as fired:
        with pytest.raises(KeyboardInterrupt):
            training._write_json(path, {"rollouts": list(range(10_000))})
    assert fired == [name]
    assert path.read_bytes() == before and json.loads(before) == {"previous": True}
    assert _leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------
# the injection itself can fail a writer that writes in place


def test_the_injection_catches_a_writer_that_writes_in_place(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "x.json"
    path.write_text('{"previous": true}\n')
    with interrupt_writes_of(monkeypatch, tmp_path, "x.json") as fired:
        with pytest.raises(KeyboardInterrupt):
            path.write_text(json.dumps({"new": list(range(100))}))
    assert fired == ["x.json"]
    with pytest.raises(json.JSONDecodeError):  # truncated: what the atomic writers prevent
        json.loads(path.read_text())


# --------------------------------------------------------------------------------------
# no other writer


#: Calls that write a file: ``open`` in a writing mode, and these attribute calls.
_WRITING_METHODS = frozenset(
    {
        "write_text",
        "write_bytes",
        "savefig",
        "dump",  # json.dump, pickle.dump
        "save",  # torch.save, np.save, model.save, VecNormalize.save
        "savez",
        "savetxt",
        "to_csv",
        "copyfile",
        "copy",
        "copy2",
        "copytree",
        "move",
        "rename",
        "replace",
        "imwrite",
    }
)

#: The places allowed to call them, with the reason: (file, enclosing function).
_ALLOWED = {
    # the atomic writers themselves
    **{("hawkmoth_gym/atomic.py", f): "the atomic primitives" for f in ("*",)},
    # writers handed to atomic.commit_files: they write the unit's temporary file
    ("hawkmoth_gym/checkpoint.py", "model_writer"): "commit_files writer (temporary path)",
    ("hawkmoth_gym/checkpoint.py", "save_pair"): "commit_files writer (temporary path)",
    ("hawkmoth_gym/checkpoint.py", "write"): "commit_files writer (temporary path); "
    "progress.csv gaining a column: reopened for appending after an atomic rewrite",
    ("hawkmoth_gym/checkpoint.py", "__init__"): "progress.csv: opened for appending only "
    "(after an atomic write of the kept rows); a row cut by an interruption is dropped "
    "by the next reader (tests/test_training.py)",
    ("hawkmoth_gym/cruise_eval.py", "write_model"): "commit_files writer (temporary path)",
    ("hawkmoth_gym/checkpoint.py", "_remove_dir"): "an old checkpoint renamed aside, then "
    "removed (never a half-deleted checkpoint under its name)",
}


def _writing_calls(path: Path) -> Iterator[tuple[str, int, str]]:
    """(enclosing function, line, call) of each file-writing call in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    stack: list[str] = []

    def visit(node: ast.AST) -> Iterator[tuple[str, int, str]]:
        named = isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        if named:
            stack.append(getattr(node, "name", stack[-1] if stack else "<lambda>"))
        if isinstance(node, ast.Call):
            fn = node.func
            where = stack[-1] if stack else "<module>"
            if isinstance(fn, ast.Name) and fn.id == "open":
                mode = node.args[1] if len(node.args) > 1 else None
                for kw in node.keywords:
                    if kw.arg == "mode":
                        mode = kw.value
                m = mode.value if isinstance(mode, ast.Constant) else ("?" if mode else "r")
                if any(c in str(m) for c in "wax+?"):
                    yield where, node.lineno, f"open(..., {m!r})"
            elif isinstance(fn, ast.Attribute) and fn.attr in _WRITING_METHODS:
                owner = fn.value
                if isinstance(owner, ast.Name) and owner.id == "atomic":
                    pass  # atomic.write_text(...) and the like
                # dict.copy(), list.copy(), str.replace(): not files
                elif fn.attr in {"copy", "replace"} and not (
                    isinstance(owner, ast.Name) and owner.id in {"shutil", "os"}
                ):
                    pass
                elif fn.attr == "dump" and not (
                    isinstance(owner, ast.Name) and owner.id in {"json", "pickle"}
                ):
                    pass
                else:
                    yield where, node.lineno, f"{ast.unparse(fn)}(...)"
        for child in ast.iter_child_nodes(node):
            yield from visit(child)
        if named:
            stack.pop()

    yield from visit(tree)


def test_every_file_writer_goes_through_atomic() -> None:
    """Every call that writes a file in hawkmoth_gym/, benches/, examples/ and training/
    is in hawkmoth_gym/atomic.py or a writer it is given (:data:`_ALLOWED`); a new
    ``open(..., "w")``, ``savefig``, ``json.dump``, ``shutil.copyfile``, ... fails here."""
    offenders = []
    files = [
        p
        for d in ("hawkmoth_gym", "benches", "examples", "training")
        for p in sorted((REPO / d).rglob("*.py"))
    ]
    assert len(files) > 30
    for path in files:
        rel = path.relative_to(REPO).as_posix()
        for where, line, call in _writing_calls(path):
            if (rel, "*") in _ALLOWED or (rel, where) in _ALLOWED:
                continue
            offenders.append(f"{rel}:{line} in {where}(): {call}")
    assert offenders == [], "files written other than through hawkmoth_gym.atomic:\n" + (
        "\n".join(offenders)
    )


def test_the_scan_finds_a_raw_writer(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text(
        "import json, shutil\n"
        "def f(p, fig, d):\n"
        "    open(p, 'w').write('x')\n"
        "    fig.savefig(p)\n"
        "    json.dump(d, open(p, mode='wb'))\n"
        "    shutil.copyfile(p, p)\n"
        "    d.copy(); 'a'.replace('a', 'b'); open(p).read()\n"
    )
    calls = [c for _, _, c in _writing_calls(src)]
    assert calls == [
        "open(..., 'w')",
        "fig.savefig(...)",
        "json.dump(...)",
        "open(..., 'wb')",
        "shutil.copyfile(...)",
    ]


# --------------------------------------------------------------------------------------
# unwritable output paths and corrupted inputs: one line, exit 2, before any work

SMOKE = REPO / "hawkmoth_gym" / "data" / "configs" / "smoke.toml"
#: The arguments each subcommand needs besides its output options.
_REQUIRED = {
    "evaluate": ["--controller", "lqr"],
    "train": ["--config", str(SMOKE)],
    "grid": ["trim", "--param", "morphology.body_mass=1,2"],
    "sweep": ["--config", str(SMOKE), "--grid", "ppo.learning_rate=1e-3,2e-3"],
}


def _output_options() -> list[tuple[str, str]]:
    """(subcommand, option) for every --json, --plot and --out of the command line."""
    import argparse

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return [
        (name, opt)
        for name, sp in sub.choices.items()
        for a in sp._actions
        for opt in a.option_strings
        if opt in ("--json", "--plot", "--out")
    ]


def test_every_output_option_is_covered() -> None:
    options = _output_options()
    assert len(options) >= 17 and ("train", "--out") in options
    assert {name for name, _ in options} >= {"trim", "report", "bench", "train", "evaluate"}


@pytest.mark.parametrize(("command", "option"), _output_options())
@pytest.mark.parametrize("problem", ["under_a_file", "is_a_directory"])
def test_an_unwritable_output_path_is_one_line_and_exit_2(
    tmp_path: Path, capsys, command: str, option: str, problem: str
) -> None:
    """Every --json/--plot/--out of every subcommand is checked before
    the command does any work; a path that cannot be written is one line naming the
    option, and exit code 2."""
    a_file = tmp_path / "a_file"
    a_file.write_text("not a directory\n")
    if problem == "under_a_file":
        path = a_file / "out.json" if option == "--json" else a_file / "dir"
    elif option == "--json":
        path = tmp_path  # a directory where a file belongs
    else:
        path = a_file  # a file where a directory belongs
    code = cli.main([command, *_REQUIRED.get(command, []), option, str(path)])
    out, err = capsys.readouterr()
    assert code == cli.EXIT_USAGE, (command, option, err)
    assert out == "", (command, option, out[:300])  # nothing ran
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert option in lines[0] and str(path) in lines[0], lines[0]
    assert a_file.read_text() == "not a directory\n"


def test_corrupted_inputs_are_one_line_and_exit_2_from_the_command_line(
    tmp_path: Path, capsys
) -> None:
    """A truncated checkpoint given to `hawkmoth train --resume` and a policy with an
    empty normaliser given to `hawkmoth evaluate`: one line naming the file, exit 2."""
    pytest.importorskip("stable_baselines3")

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from hawkmoth_gym.checkpoint import save_pair
    from hawkmoth_gym.sb3 import make_sb3_vec_env

    vn = VecNormalize(make_sb3_vec_env(2, seed=0, max_wingbeats=4.0))
    model = PPO("MlpPolicy", vn, n_steps=8, batch_size=16, seed=0, device="cpu")
    ck = save_pair(model, vn, tmp_path / "run" / "checkpoints" / "step_0000000016")
    (ck / "model.zip").write_bytes((ck / "model.zip").read_bytes()[:200])
    policy = tmp_path / "policy"
    save_pair(model, vn, policy)
    (policy / "vecnormalize.pkl").write_bytes(b"")
    (policy / "pair.json").unlink()  # no manifest: the file itself must be checked
    cases = [
        (["train", "--config", str(SMOKE), "--resume", str(ck)], "model.zip"),
        (["evaluate", "--controller", str(policy / "model.zip")], "vecnormalize.pkl"),
    ]
    for argv, needle in cases:
        code = cli.main(argv)
        err = capsys.readouterr().err
        assert code == cli.EXIT_USAGE, (argv, err[-2000:])
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err
        assert needle in lines[0] and "CorruptFileError" in lines[0], lines[0]
