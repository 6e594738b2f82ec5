"""The report's numbers against a stored digest of them (tests/data/report_digest.json).

One quick ``hawkmoth report`` (every analysis at full size, :data:`EPISODES` random-gust
episodes per level, seed 0, the shipped PPO policy when the training stack is installed)
is compared with the digest written from the code of 2026-12-15: every number of every
``json/*.json``, the figures written and the text of REPORT.md. A redesign that claims
"outputs unchanged" must pass it unchanged; a change of the physics or of an analysis
that is meant to move the numbers rewrites the digest on purpose::

    .venv/bin/python tests/test_report_digest.py --write

and says so in its commit.

Left out, because they depend on the machine or the moment, not on the analyses: wall
times (``elapsed_s``, ``wall_time_s`` and report.json's stage times), the package version,
the machine, git and date of report.json, file paths (the policy), and in REPORT.md the
date / machine / commit lines, the paths shown and the run-time section.

Tolerance of a number ``a`` against the stored ``b``: ``|a - b| <= RTOL * scale + ATOL``,
``scale`` the largest magnitude of the array ``b`` belongs to (the whole matrix for ``A``,
``B``, the monodromy, an eigenvector), else ``|b|``.

- :data:`RTOL` = 1e-9: the sensitivity kernels (Jacobians, monodromy, cycle-averaged
  model) move from Python to Rust and must agree with today's to 1e-10; 1e-9 leaves a
  factor ten for what that 1e-10 becomes downstream (eigenvalues of a well-conditioned
  spectrum, LQR gains, closed-loop trajectories over 150 wingbeats), and is still five
  orders of magnitude below anything the report prints (3-4 significant figures).
- :data:`ATOL` = 1e-12: values that are rounding noise (a mean velocity of 1e-16 U, a
  residual of 1e-16, a multiplier that equals 1 within 1e-13) change with any
  re-ordering of a floating-point sum; every quantity here is non-dimensional (U, R, U/c̄,
  wingbeats, degrees, Hz of order 30), so 1e-12 is far below a meaningful digit.
- REPORT.md: the text between numbers must match exactly; a printed number may move by
  one unit of its last printed digit (a rounding edge) or by :data:`ATOL`.

Integers, booleans, strings and ``None`` must match exactly. The PPO evaluation runs the
policy with one torch thread (as the report does), which repeats bit for bit on one
machine; on a CPU with other vector units float32 inference may round differently, and
that file's test says so when it fails.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hawkmoth_gym import report

DIGEST = Path(__file__).resolve().parent / "data" / "report_digest.json"
#: The shipped policy of this checkout (the report's default looks beside the package, which
#: for the installed wheel is site-packages).
POLICY = Path(__file__).resolve().parents[1] / report.DEFAULT_POLICY
#: Settings of the digest run.
SEED = 0
EPISODES = 2
RTOL = 1e-9
ATOL = 1e-12
#: Keys left out at any depth of the JSON files (machine- or moment-dependent).
VOLATILE_KEYS = frozenset({"elapsed_s", "wall_time_s", "version", "policy"})
#: The files of json/ the report writes (what each subcommand's --json writes, and more).
FILES = (
    "trim",
    "damping",
    "modes",
    "linear",
    "floquet",
    "evaluate_open-loop",
    "evaluate_lqr",
    "evaluate_ppo",
    "report",
)
#: The keys of report.json that describe the run rather than the machine.
REPORT_KEYS = ("seed", "quick", "episodes_per_level", "sections", "errors", "files")

_NUMBER = re.compile(r"[-−]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:e[-+]?\d+)?")


def _has_policy() -> bool:
    if importlib.util.find_spec("stable_baselines3") is None:
        return False
    return POLICY.is_file()


def run_digest_report(out: Path) -> None:
    """The report the digest is made of, into ``out``."""
    policy = POLICY if _has_policy() else out / "no_policy.zip"
    code = report.main(
        out_dir=out,
        policy=policy,
        seed=SEED,
        episodes_per_level=EPISODES,
        quick=True,
        progress=False,
    )
    assert code == 0, f"the report failed: {json.loads((out / 'json/report.json').read_text())}"


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in VOLATILE_KEYS}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _markdown(out: Path) -> list[str]:
    """REPORT.md without the machine- and moment-dependent lines."""
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    text = text.split("\n## Run time\n", 1)[0]
    lines = []
    for line in text.splitlines():
        if line.startswith(("- date: ", "- machine: ", "- hawkmoth-gym ")):
            continue
        line = re.sub(r"--json [^`\s]*bench\.json", "--json OUT/bench.json", line)
        line = re.sub(r"`[^`]*training/policies/", "`training/policies/", line)
        lines.append(line)
    return lines


def collect(out: Path) -> dict[str, Any]:
    """The digest of a report written into ``out``."""
    files = {}
    for path in sorted((out / "json").glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        if path.stem == "report":
            data = {k: data[k] for k in REPORT_KEYS}
        files[path.stem] = _strip(data)
    return {
        "settings": {"seed": SEED, "episodes_per_level": EPISODES, "ppo": "evaluate_ppo" in files},
        "figures": sorted(p.name for p in (out / "figures").glob("*.png")),
        "json": files,
        "markdown": _markdown(out),
    }


def _scale(b: list[Any]) -> float:
    """The largest magnitude of the numbers of a (nested) list, 0 if it has none."""
    m = 0.0
    for x in b:
        if isinstance(x, list):
            m = max(m, _scale(x))
        elif isinstance(x, float | int) and not isinstance(x, bool) and math.isfinite(x):
            m = max(m, abs(float(x)))
    return m


def differences(a: Any, b: Any, path: str = "", scale: float | None = None) -> Iterator[str]:
    """Where ``a`` (this run) differs from ``b`` (the digest), one line each."""
    if isinstance(b, dict):
        if not isinstance(a, dict):
            yield f"{path}: expected an object, got {type(a).__name__}"
            return
        for k in b.keys() - a.keys():
            yield f"{path}/{k}: missing"
        for k in a.keys() - b.keys():
            yield f"{path}/{k}: not in the digest"
        for k in b.keys() & a.keys():
            yield from differences(a[k], b[k], f"{path}/{k}")
        return
    if isinstance(b, list):
        if not isinstance(a, list) or len(a) != len(b):
            n = len(a) if isinstance(a, list) else type(a).__name__
            yield f"{path}: expected a list of {len(b)}, got {n}"
            return
        s = _scale(b) if scale is None else scale
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            yield from differences(x, y, f"{path}[{k}]", s)
        return
    if isinstance(b, float) and isinstance(a, float | int) and not isinstance(a, bool):
        if math.isnan(b) or math.isinf(b):
            if not (a == b or (math.isnan(b) and math.isnan(a))):
                yield f"{path}: {a!r} != {b!r}"
            return
        tol = RTOL * (abs(b) if scale is None else max(scale, abs(b))) + ATOL
        if not abs(a - b) <= tol:
            yield f"{path}: {a!r} != {b!r} (|diff| {abs(a - b):.3g} > tolerance {tol:.3g})"
        return
    if type(a) is not type(b) or a != b:
        yield f"{path}: {a!r} != {b!r}"


def _printed_tolerance(token: str) -> float:
    """One unit of the last printed digit of a number of REPORT.md."""
    mantissa, _, exponent = token.replace(",", "").partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def _as_float(token: str) -> float:
    return float(token.replace(",", "").replace("−", "-"))


def markdown_differences(lines: list[str], stored: list[str]) -> Iterator[str]:
    """Where REPORT.md's text differs from the digest's, one line each."""
    if len(lines) != len(stored):
        yield f"REPORT.md has {len(lines)} lines, the digest {len(stored)}"
    for k, (line, ref) in enumerate(zip(lines, stored, strict=False), 1):
        if line == ref:
            continue
        texts, refs = _NUMBER.split(line), _NUMBER.split(ref)
        nums, ref_nums = _NUMBER.findall(line), _NUMBER.findall(ref)
        ok = texts == refs and len(nums) == len(ref_nums)
        if ok:
            for x, y in zip(nums, ref_nums, strict=True):
                tol = _printed_tolerance(y) * (1 + 1e-9) + ATOL
                if abs(_as_float(x) - _as_float(y)) > tol:
                    ok = False
        if not ok:
            yield f"REPORT.md line {k}:\n  got      {line}\n  expected {ref}"


@pytest.fixture(scope="module")
def digest_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("digest")
    run_digest_report(out)
    return collect(out)


@pytest.fixture(scope="module")
def stored() -> dict[str, Any]:
    return json.loads(DIGEST.read_text(encoding="utf-8"))


def _report(problems: list[str], what: str) -> None:
    if problems:
        shown = "\n".join(problems[:40])
        more = f"\n… and {len(problems) - 40} more" if len(problems) > 40 else ""
        pytest.fail(
            f"{what} differs from tests/data/report_digest.json in {len(problems)} place(s):\n"
            f"{shown}{more}\nIf the change is meant, rewrite the digest: "
            ".venv/bin/python tests/test_report_digest.py --write",
            pytrace=False,
        )


@pytest.mark.parametrize("name", FILES)
def test_the_json_numbers_equal_the_digest(
    name: str, digest_run: dict[str, Any], stored: dict[str, Any]
) -> None:
    if name == "evaluate_ppo" and not digest_run["settings"]["ppo"]:
        pytest.skip("no shipped policy or no training stack: the PPO evaluation was not run")
    if name not in digest_run["json"]:
        pytest.fail(f"json/{name}.json was not written")
    problems = list(differences(digest_run["json"][name], stored["json"][name], name))
    if name == "evaluate_ppo" and problems:
        problems.append(
            "(the PPO policy's float32 inference repeats bit for bit on one machine; "
            "another CPU may round it differently)"
        )
    _report(problems, f"json/{name}.json")


def test_no_json_file_came_or_went(digest_run: dict[str, Any], stored: dict[str, Any]) -> None:
    expected = set(stored["json"])
    assert expected == set(FILES)
    if not digest_run["settings"]["ppo"]:
        expected.discard("evaluate_ppo")
    assert set(digest_run["json"]) == expected


def test_the_figures_equal_the_digest(digest_run: dict[str, Any], stored: dict[str, Any]) -> None:
    assert digest_run["figures"] == stored["figures"]


def test_the_report_text_equals_the_digest(
    digest_run: dict[str, Any], stored: dict[str, Any]
) -> None:
    if not digest_run["settings"]["ppo"]:
        pytest.skip("no shipped policy or no training stack: REPORT.md compares without PPO")
    _report(list(markdown_differences(digest_run["markdown"], stored["markdown"])), "REPORT.md")


def test_the_comparison_can_fail(stored: dict[str, Any]) -> None:
    """The comparison itself: a change beyond the tolerance is found, noise is not."""
    trim = stored["json"]["trim"]
    moved = json.loads(json.dumps(trim))
    moved["frequency_hz"] *= 1 + 1e-8
    assert len(list(differences(moved, trim))) == 1
    moved["frequency_hz"] = trim["frequency_hz"] * (1 + 1e-11)
    moved["mean_velocity"]["u"] = trim["mean_velocity"]["u"] + 1e-13
    assert list(differences(moved, trim)) == []
    moved["converged"] = not trim["converged"]
    assert len(list(differences(moved, trim))) == 1
    md = stored["markdown"]
    k = next(i for i, line in enumerate(md) if "Newton" in line)
    changed = list(md)
    changed[k] = changed[k].replace("Newton", "Gauss")
    assert len(list(markdown_differences(changed, md))) == 1


def main(argv: list[str]) -> int:
    if argv != ["--write"]:
        print("usage: tests/test_report_digest.py --write", file=sys.stderr)
        return 2
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        run_digest_report(Path(tmp))
        digest = collect(Path(tmp))
    if not digest["settings"]["ppo"]:
        print("error: write the digest with the training stack and the shipped policy")
        return 1
    DIGEST.parent.mkdir(parents=True, exist_ok=True)
    DIGEST.write_text(json.dumps(digest, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {DIGEST}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
