"""``hawkmoth report``: one quick run into a temporary directory (analyses at full size,
two gust episodes per level, no PPO policy), then its REPORT.md, figures and JSON."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

from hawkmoth_gym import contract, report
from hawkmoth_gym.analyses.modes import MODE_NAMES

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


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory) -> tuple[Path, int]:
    out = tmp_path_factory.mktemp("report")
    code = report.main(
        out_dir=out,
        policy=out / "no_such_policy" / "model.zip",
        seed=3,
        quick=True,
        progress=False,
    )
    return out, code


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


def test_the_report_has_every_section(quick_report: tuple[Path, int]) -> None:
    out, code = quick_report
    assert code == 0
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
    assert "seed of the evaluation scenarios: 3" in text
    # no bench.json in the output directory, no policy: both said, neither fails the run
    assert "No `bench.json`" in text
    assert "**ppo**: left out" in text and "does not exist" in text
    assert "failed" not in text.lower()


def test_every_figure_is_referenced_and_exists(quick_report: tuple[Path, int]) -> None:
    out, _ = quick_report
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
        "figures/floquet_multipliers.png",
        "figures/floquet_eigenvectors.png",
        *(f"figures/response_{m}.png" for m in MODE_NAMES),
        "figures/survival_vs_gust.png",
        "figures/trajectories.png",
    }
    assert expected <= linked


def test_the_markdown_tables_are_well_formed(quick_report: tuple[Path, int]) -> None:
    out, _ = quick_report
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


def test_the_json_follows_the_cli_contract(quick_report: tuple[Path, int]) -> None:
    out, _ = quick_report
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
        assert ev["settings"]["episodes_per_level"] == report.QUICK_EPISODES
        assert ev["settings"]["seed"] == 3
        assert [s["name"] for s in ev["scenarios"][:6]] == list(MODE_NAMES)
    assert not (out / "json" / "evaluate_ppo.json").exists()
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
    assert meta["errors"] == {} and meta["policy"] is None
    assert set(meta["stage_times_s"]) >= set(report.SECTIONS)
    for rel in meta["files"].values():
        assert (out / rel).is_file()


def test_headline_from_the_json_results(quick_report: tuple[Path, int]) -> None:
    out, _ = quick_report
    evals = {n: _load(out, f"evaluate_{n}.json") for n in ("open-loop", "lqr")}
    table = report.headline(evals).splitlines()
    assert len(table) == 4  # header, delimiter, two controllers
    assert "moderate gusts" in table[0]
    assert table[2].startswith("| **open-loop** |") and table[3].startswith("| **lqr** |")
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    assert report.headline(evals, "moderate") in text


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
    assert report.sig(7.498844) == "7.50"
    assert report.sig(17.79) == "17.8"
    assert report.sig(150.00000000000279) == "150"
    assert report.sig(0.04939) == "0.0494"
    assert report.sig(-1.84e-16) == "-1.84e-16"
    assert report.sig(9.996) == "10.0"
    assert report.sig(548515.2) == "549,000"
    assert report.sig(None) == "—" and report.sig(True) == "yes" and report.sig(0.0) == "0"
    assert report.cplx(1.03848, 0.38255, 4, pair=True) == "1.038 ± 0.3826i"
    assert report.cplx(0.1, -0.35) == "0.100 − 0.350i"
    assert report.times_cell({"t_half": 4.6048, "t_double": None}) == "½ 4.60"
    assert report.times_cell({"t_half": None, "t_double": 3.149}) == "×2 3.15"


def _shipped_policy() -> Path | None:
    if importlib.util.find_spec("stable_baselines3") is None:
        return None
    path = report.default_policy_path()
    return path if path.is_file() else None


@pytest.mark.skipif(_shipped_policy() is None, reason="no shipped policy or no training stack")
def test_the_shipped_policy_joins_the_comparison(tmp_path: Path) -> None:
    code = report.main(out_dir=tmp_path, sections=("controllers",), quick=True, progress=False)
    assert code == 0
    ev = json.loads((tmp_path / "json" / "evaluate_ppo.json").read_text())
    assert ev["controller"] == "ppo" and SUMMARY_KEYS <= set(ev["summary"])
    text = (tmp_path / "REPORT.md").read_text(encoding="utf-8")
    assert "| **ppo** |" in text
    if (report.default_policy_path().parent / "meta.json").is_file():
        assert "### Training record of the PPO policy" in text
