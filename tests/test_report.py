"""``hawkmoth report``: one quick run into a temporary directory (every analysis at full
size, :data:`EPISODES` random-gust episodes per level, seed 0, the shipped PPO policy when
the training stack is installed), then its REPORT.md, figures and JSON: their form, and
their headline numbers against tests/data/headline_numbers.toml (tests/headline.py).

The headline numbers are the physics of the report — the trim, the passive damping, the
Floquet multipliers, survival and RMS error per gust level, tracking gain and phase —
each with a tolerance chosen for its physical meaning. A numerical change that keeps the
physics passes them (here: the analyses at another RK4 step size), a planted sign error in
the aerodynamics does not (here: the rotational force reversed). That a run repeats bit
for bit is a separate matter, tested as such (:func:`test_the_model_analyses_repeat_bit_for_bit`
and the env and vector-env determinism tests).
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import pytest

from hawkmoth_gym import contract, markdown, report
from hawkmoth_gym.analyses.modes import MODE_NAMES
from hawkmoth_gym.stages import controllers as controllers_stage

# the CLI contract (shared/spec/CLI.md)
TRIM_KEYS = contract.TRIM
DAMPING_KEYS = contract.DAMPING
DAMPING_RUN_KEYS = contract.DAMPING_RUN
DAMPING_T_HALF_KEYS = contract.DAMPING_T_HALF
MODE_KEYS = contract.MODE
FLOQUET_MODE_KEYS = contract.FLOQUET_MODE
EVALUATE_KEYS = contract.EVALUATE
SCENARIO_KEYS = contract.EVALUATE_SCENARIO
SUMMARY_KEYS = contract.EVALUATE_SUMMARY

FIGURE_LINK = re.compile(r"\]\((figures/[^)\s]+\.png)\)")


#: The shipped policy (package data: the installed wheel's copy).
REPO_ROOT = Path(__file__).resolve().parents[1]
POLICY = controllers_stage.default_policy_path()


def _load_headline() -> Any:
    """tests/headline.py (the tests are no package: loaded by path)."""
    path = Path(__file__).resolve().parent / "headline.py"
    spec = importlib.util.spec_from_file_location("hawkmoth_headline", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


headline = _load_headline()
#: Settings of the quick report (those the headline numbers were taken from).
SEED = headline.SEED
EPISODES = headline.EPISODES
#: The files of json/ the report writes (what each subcommand's --json writes, and more).
FILES = (
    "trim",
    "damping",
    "modes",
    "linear",
    "floquet",
    "trim_study",
    "damping_study",
    "modes_study",
    "floquet_study",
    "linear_study",
    "evaluate_open-loop",
    "evaluate_lqr",
    "evaluate_ppo",
    "tracking_open-loop",
    "tracking_lqr",
    "tracking_ppo",
    "abdomen",
    "report",
)
#: The files of the shipped PPO policies (written only with the training stack).
PPO_FILES = headline.PPO_FILES


def _has_policy() -> bool:
    if importlib.util.find_spec("stable_baselines3") is None:
        return False
    return POLICY.is_file()


def run_quick_report(out: Path) -> None:
    """The quick report of this file, into ``out``."""
    headline.run_quick_report(out, POLICY if _has_policy() else out / "no_policy.zip")


def _load(out: Path, name: str) -> dict:
    return json.loads((out / "json" / name).read_text(encoding="utf-8"))


def _tables(text: str) -> list[list[str]]:
    """The blocks of consecutive lines starting with '|'."""
    blocks: list[list[str]] = []
    current: list[str] = []
    for line in text.splitlines():
        if line.startswith("|"):
            current.append(line)
        elif current:
            blocks.append(current)
            current = []
    if current:
        blocks.append(current)
    return blocks


def _cells(line: str) -> int:
    assert line.startswith("|") and line.endswith("|"), line
    return len(re.split(r"(?<!\\)\|", line)) - 2


def test_the_report_has_every_section(quick_report: Path) -> None:
    out = quick_report
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    assert text.startswith("# hawkmoth-gym report\n")
    positions = []
    for heading in report.HEADINGS:
        line = f"\n## {heading}\n"
        assert line in text, heading
        positions.append(text.index(line))
    assert positions == sorted(positions)
    for name in MODE_NAMES:
        assert f"\n### {name}\n" in text
    assert "Headline: `moderate` gusts" in text
    assert f"seed of the evaluation scenarios: {SEED}" in text
    # no bench.json in the output directory: said, and it does not fail the run
    assert "No `bench.json`" in text
    if _has_policy():
        assert "| **ppo** |" in text and "### Training record of the PPO policy" in text
    else:
        assert "**ppo**: left out" in text
    assert "failed" not in text.lower()


def test_every_figure_is_referenced_and_exists(quick_report: Path) -> None:
    out = quick_report
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    linked = set(FIGURE_LINK.findall(text))
    assert linked
    for rel in linked:
        assert (out / rel).is_file(), rel
    written = {p.relative_to(out).as_posix() for p in (out / "figures").glob("*.png")}
    assert written == linked
    expected = {
        "figures/trim_orbit_measured.png",
        *(f"figures/damping_{d}.png" for d in "uvwpqr"),
        *(f"figures/modes_{m}.png" for m in MODE_NAMES),
        *(f"figures/modes_phases_{m}.png" for m in MODE_NAMES),
        "figures/floquet_multipliers.png",
        "figures/floquet_eigenvectors.png",
        *(f"figures/response_{m}.png" for m in MODE_NAMES),
        "figures/survival_vs_gust.png",
        "figures/trajectories.png",
        "figures/tracking_bode.png",
        "figures/abdomen_tracking_bode.png",
    }
    assert expected <= linked


def test_the_markdown_tables_are_well_formed(quick_report: Path) -> None:
    out = quick_report
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    lines = text.splitlines()
    tables = _tables(text)
    assert len(tables) >= 15
    for block in tables:
        n = _cells(block[0])
        assert n >= 2
        assert re.fullmatch(r"\|(:?-{3,}:?\|)+", block[1]), block[1]
        assert _cells(block[1]) == n
        for row in block[2:]:
            assert _cells(row) == n, row
        # a blank line before every table (else GitHub reads it as paragraph text)
        k = lines.index(block[0])
        assert k == 0 or lines[k - 1] == ""


def test_the_json_follows_the_cli_contract(quick_report: Path) -> None:
    out = quick_report
    trim = _load(out, "trim.json")
    assert TRIM_KEYS <= set(trim) and trim["converged"]
    assert not any(k.startswith("_") for k in trim)

    damping = _load(out, "damping.json")
    assert DAMPING_KEYS <= set(damping) and damping["units"] == "wingbeats"
    assert set(damping["t_half"]) == DAMPING_T_HALF_KEYS
    assert all(DAMPING_RUN_KEYS <= set(r) for r in damping["runs"])
    assert "traces" not in damping

    modes = _load(out, "modes.json")
    assert list(modes["modes"]) == list(MODE_NAMES)
    for m in modes["modes"].values():
        assert MODE_KEYS <= set(m)
        for entry in m["short_window"].values():
            assert (entry["t_half"] is None) != (entry["t_double"] is None)

    floquet = _load(out, "floquet.json")
    assert {"multipliers", "modes"} <= set(floquet)
    assert all({"re", "im"} == set(z) for z in floquet["multipliers"])
    assert all(FLOQUET_MODE_KEYS <= set(m) for m in floquet["modes"])
    # what `hawkmoth floquet` adds from the disturbance responses
    assert floquet["comparison_with_modes"] and set(floquet["modes_summary"]) == set(MODE_NAMES)

    for name in ("open-loop", "lqr"):
        ev = _load(out, f"evaluate_{name}.json")
        assert EVALUATE_KEYS <= set(ev) and ev["controller"] == name
        assert SUMMARY_KEYS <= set(ev["summary"])
        assert all(SCENARIO_KEYS <= set(s) for s in ev["scenarios"])
        assert ev["settings"]["episodes_per_level"] == EPISODES
        assert ev["settings"]["seed"] == SEED
        assert [s["name"] for s in ev["scenarios"][:6]] == list(MODE_NAMES)
    assert (out / "json" / "evaluate_ppo.json").exists() == _has_policy()
    # and the one checker of the contract agrees on every file
    for sub, name in (
        ("trim", "trim"),
        ("damping", "damping"),
        ("modes", "modes"),
        ("floquet", "floquet"),
        ("evaluate", "evaluate_open-loop"),
        ("evaluate", "evaluate_lqr"),
    ):
        assert contract.missing_keys(sub, _load(out, f"{name}.json")) == [], name

    meta = _load(out, "report.json")
    assert meta["errors"] == {}
    assert meta["policy"] == (str(POLICY) if _has_policy() else None)
    assert {"machine", "git", "versions", "date"} <= set(meta)
    assert set(meta["stage_times_s"]) >= set(report.SECTIONS)
    for rel in meta["files"].values():
        assert (out / rel).is_file()


def test_headline_from_the_json_results(quick_report: Path) -> None:
    out = quick_report
    evals = {n: _load(out, f"evaluate_{n}.json") for n in ("open-loop", "lqr")}
    table = controllers_stage.headline(evals).splitlines()
    assert len(table) == 4  # header, delimiter, two controllers
    assert "moderate gusts" in table[0]
    assert table[2].startswith("| **open-loop** |") and table[3].startswith("| **lqr** |")
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    if not _has_policy():
        assert controllers_stage.headline(evals, "moderate") in text


def test_throughput_from_bench_json_and_a_partial_report(tmp_path: Path) -> None:
    bench = {
        "rk4_steps_per_s_single": 548515.2,
        "env_steps_per_s_single": 17994.5,
        "vec_env_steps_per_s": {"64": 48883.0},
        "threads": 2,
        "sync_vector_env_steps_per_s": {"8": 11276.0},
        "native_over_sync": 3.18,
        "rk4_step_us": 1.823,
        "rk4_steps_per_env_step": 20,
        "machine": {"cpu": "Test CPU"},
        "date": "2026-01-01 00:00 UTC",
    }
    (tmp_path / "bench.json").write_text(json.dumps(bench))
    assert report.main(out_dir=tmp_path, sections=(), progress=False) == 0
    text = (tmp_path / "REPORT.md").read_text(encoding="utf-8")
    assert "| RK4 step, one thread (Rust) | 549,000 steps/s | 1.82 µs per step |" in text
    assert "| native vector env, N = 64 | 48,900 env-steps/s | 2 threads |" in text
    for heading in report.HEADINGS:
        assert f"\n## {heading}\n" in text
    assert text.count("Not run in this report") == len(report.SECTIONS)
    with pytest.raises(ValueError, match="unknown section"):
        report.main(out_dir=tmp_path, sections=("trim", "nope"))


def test_number_formatting() -> None:
    assert markdown.sig(7.498844) == "7.50"
    assert markdown.sig(17.79) == "17.8"
    assert markdown.sig(150.00000000000279) == "150"
    assert markdown.sig(0.04939) == "0.0494"
    assert markdown.sig(-1.84e-16) == "-1.84e-16"
    assert markdown.sig(9.996) == "10.0"
    assert markdown.sig(548515.2) == "549,000"
    assert markdown.sig(None) == "—" and markdown.sig(True) == "yes" and markdown.sig(0.0) == "0"
    assert markdown.cplx(1.03848, 0.38255, 4, pair=True) == "1.038 ± 0.3826i"
    assert markdown.cplx(0.1, -0.35) == "0.100 − 0.350i"
    assert markdown.times_cell({"t_half": 4.6048, "t_double": None}) == "½ 4.60"
    assert markdown.times_cell({"t_half": None, "t_double": 3.149}) == "×2 3.15"


def test_a_missing_policy_is_left_out_with_a_note(tmp_path: Path) -> None:
    config = controllers_stage.Config(policy=tmp_path / "no_such_policy" / "model.zip")
    team = controllers_stage.lineup(config)
    assert set(team.controllers) == {"open-loop", "lqr"}
    assert team.policy is None and team.meta is None
    (note,) = [n for n in team.notes if n.startswith("- **ppo**")]
    assert "left out" in note and "the given policy" in note and "does not exist" in note


def test_the_cli_and_the_report_are_built_from_the_stage_registry() -> None:
    from hawkmoth_gym import cli
    from hawkmoth_gym.stages import REPORT_STAGES, STAGES, stage, trim

    assert stage("trim") is trim.STAGE
    with pytest.raises(KeyError, match="no stage 'fly'"):
        stage("fly")

    assert report.SECTIONS == tuple(s.name for s in REPORT_STAGES)
    assert report.HEADINGS[1:-1] == tuple(s.heading for s in REPORT_STAGES)
    parser = cli.build_parser()
    commands = [s for s in STAGES if s.command]
    assert {s.name for s in commands} >= {"trim", "damping", "modes", "floquet", "evaluate"}
    for st in commands:
        extra = ["--controller", "lqr"] if st.name == "evaluate" else []
        args = parser.parse_args([st.name, *extra, "--json", "x.json", "--plot", "figs"])
        assert args.json == Path("x.json") and args.plot == Path("figs")
        assert st.config_from_args is not None
        config = st.config_from_args(args)
        assert isinstance(config, st.config)
        # every stage's Config has defaults for every field: the report builds them bare
        st.config()


def test_provenance_names_this_checkout_and_its_versions() -> None:
    import subprocess

    import numpy as np

    from hawkmoth_gym import __version__, provenance

    record = provenance.record(REPO_ROOT)
    assert set(record) == {"machine", "git", "versions", "date"}
    head = subprocess.run(
        ["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    if head:  # a git checkout (not an unpacked source archive)
        assert record["git"]["commit"] == head and isinstance(record["git"]["dirty"], bool)
    assert record["versions"]["hawkmoth_gym"] == __version__
    assert record["versions"]["numpy"] == np.__version__
    assert record["machine"]["cores"] >= record["machine"]["usable_cores"] >= 1
    assert provenance.git(Path("/")) == {"commit": None, "dirty": None}


# --- the headline numbers -----------------------------------------------------------


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The quick report, shared by every test of this file."""
    out = tmp_path_factory.mktemp("report")
    run_quick_report(out)
    return out


@pytest.fixture(scope="module")
def entries() -> list[Any]:
    return headline.load()


#: The rotational force's coefficient of the default model, C_rot = π (0.75 − x̂0) with the
#: pitch axis at x̂0 = 0.25 of the chord (rust/aero/coefficients.rs, the `theory` kind).
C_ROT = math.pi * (0.75 - 0.25)


def _model_with(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, **presets: str) -> None:
    """Adds presets (``name = TOML text``) beside the shipped ones, for this test only."""
    from hawkmoth_gym import model

    for p in model.PRESET_DIR.glob("*.toml"):
        (tmp_path / p.name).write_bytes(p.read_bytes())
    for name, text in presets.items():
        (tmp_path / f"{name}.toml").write_text(text, encoding="utf-8")
    monkeypatch.setattr(model, "PRESET_DIR", tmp_path)


def test_the_headline_file_is_well_formed(entries: list[Any]) -> None:
    names = [e.name for e in entries]
    assert len(names) == len(set(names))
    assert {e.file for e in entries} <= set(FILES)
    # every kind of headline number is there
    assert {"trim", "damping", "floquet", "evaluate_lqr", "tracking_lqr"} <= {
        e.file for e in entries
    }
    assert sum(isinstance(e.value, list) for e in entries) == 8  # the Floquet multipliers
    for e in entries:
        assert len(e.why) > 20, e.name
        assert math.isfinite(e.tolerance) and e.tolerance >= 0.0, e.name


@pytest.mark.parametrize("name", sorted({e.file for e in headline.load()}))
def test_the_headline_numbers_hold(name: str, quick_report: Path, entries: list[Any]) -> None:
    if name in PPO_FILES and not _has_policy():
        pytest.skip("no shipped policy or no training stack: the PPO evaluation was not run")
    documents = headline.report_documents(quick_report)
    bad = headline.failures(headline.compare(entries, documents, [name]))
    if bad:
        note = ""
        if name in PPO_FILES:
            note = (
                "\n(the PPO policy's float32 inference repeats bit for bit on one machine; "
                "another CPU may round it differently)"
            )
        pytest.fail(headline.message(bad) + note, pytrace=False)


def test_the_headline_check_can_fail(quick_report: Path, entries: list[Any]) -> None:
    """A change beyond a tolerance is found, one within it is not; a conjugate pair in the
    other order and a phase across ±180° are no change."""
    documents = headline.report_documents(quick_report)
    assert headline.failures(headline.compare(entries, documents, ["trim", "floquet"])) == []
    moved = json.loads(json.dumps(documents))
    moved["trim"]["trim"]["frequency_hz"] += 0.06  # tolerance 0.05 Hz
    bad = headline.failures(headline.compare(entries, moved, ["trim"]))
    assert [o.entry.path for o in bad] == ["trim/frequency_hz"]
    moved["trim"]["trim"]["frequency_hz"] -= 0.02
    moved["trim"]["converged"] = False
    bad = headline.failures(headline.compare(entries, moved, ["trim"]))
    assert [o.entry.path for o in bad] == ["converged"]
    mults = moved["floquet"]["multipliers"]
    mults.reverse()  # order is no change
    assert headline.failures(headline.compare(entries, moved, ["floquet"])) == []
    mults[0]["re"] += 0.03  # the 0.084 multiplier moves by 0.03
    bad = headline.failures(headline.compare(entries, moved, ["floquet"]))
    assert [o.entry.path for o in bad] == ["multipliers/7"]
    tracking = headline.Entry("t", "phase_deg", 179.0, 3.0, None, "a phase near the cut")
    assert headline.check(tracking, {"t": {"phase_deg": -179.5}}).ok
    assert not headline.check(tracking, {"t": {"phase_deg": -176.0}}).ok
    absent = headline.check(tracking, {"t": {}})
    assert not absent.ok and "not in the run" in absent.note
    # the update rewrites the values and nothing else
    text = headline.HEADLINE.read_text(encoding="utf-8")
    outcomes = headline.compare(entries, moved, ["trim"])
    new = headline.rewrite(text, outcomes)
    changed = [(a, b) for a, b in zip(text.splitlines(), new.splitlines(), strict=True) if a != b]
    assert len(changed) == 2  # the frequency and the flag
    assert "value = false" in changed[0][1] or "value = false" in changed[1][1]
    reread = {e.name: e for e in headline.load_text(new)}
    assert reread["trim:trim/frequency_hz"].value == pytest.approx(
        moved["trim"]["trim"]["frequency_hz"], rel=1e-6
    )
    assert reread["trim:trim/frequency_hz"].why == next(
        e.why for e in entries if e.name == "trim:trim/frequency_hz"
    )


@pytest.fixture(scope="module")
def finer_steps() -> dict[str, Any]:
    """The model analyses at 200 RK4 steps per wingbeat instead of 160 (the integration
    error of a wingbeat falls by (160/200)⁴: every number moves in its last digits)."""
    from hawkmoth_gym.model import ModelSpec

    return headline.model_documents(ModelSpec.of(overrides={"integration.steps_per_wingbeat": 200}))


def test_a_numerical_change_that_keeps_the_physics_passes(
    finer_steps: dict[str, Any], quick_report: Path, entries: list[Any]
) -> None:
    """Another RK4 step size is a numerical change of the trim, the damping and the Floquet
    analysis: it moves their numbers far beyond rounding (what a golden master compared to
    1e-9 rejects), and passes the headline numbers."""
    documents = headline.report_documents(quick_report)
    assert finer_steps["trim"]["steps_per_wingbeat"] == 200
    assert documents["trim"]["steps_per_wingbeat"] == 160
    a, b = finer_steps["trim"]["trim"]["frequency_hz"], documents["trim"]["trim"]["frequency_hz"]
    assert abs(a - b) > 1e-9 * b
    bad = headline.failures(headline.compare(entries, finer_steps, headline.MODEL_FILES))
    assert bad == [], headline.message(bad)


def test_a_sign_error_in_the_aerodynamics_fails(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, entries: list[Any]
) -> None:
    """The rotational force with its sign reversed (C_rot = −π/2 instead of +π/2, one
    coefficient of the blade-element model): the headline numbers catch it in the trim,
    the damping and the Floquet multipliers alike."""
    from hawkmoth_gym.model import ModelSpec

    _model_with(
        monkeypatch,
        tmp_path,
        reversed_rotation=(
            f'[aero.rotational_coefficient]\nkind = "constant"\nvalue = {-C_ROT!r}\n'
        ),
    )
    docs = headline.model_documents(ModelSpec.of("reversed_rotation"))
    bad = headline.failures(headline.compare(entries, docs, headline.MODEL_FILES))
    assert {o.entry.file for o in bad} == set(headline.MODEL_FILES), headline.table(bad)


def test_the_model_analyses_repeat_bit_for_bit(finer_steps: dict[str, Any]) -> None:
    """Determinism, separately from the physics: the same model run again gives the same
    documents, bit for bit, wall times aside (the trim memo cleared, so that it is solved
    again here)."""
    from hawkmoth_gym.analyses import trim
    from hawkmoth_gym.model import ModelSpec

    trim.hover_reference.cache_clear()
    again = headline.model_documents(
        ModelSpec.of(overrides={"integration.steps_per_wingbeat": 200})
    )
    assert _timeless(again) == _timeless(finer_steps)


def _timeless(value: Any) -> str:
    """``value`` as JSON without its wall times (``elapsed_s``, ``wall_time_s``)."""

    def strip(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in ("elapsed_s", "wall_time_s")}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    return json.dumps(strip(value), sort_keys=True)
