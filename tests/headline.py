"""The report's headline numbers (tests/data/headline_numbers.toml): reading, checking and
updating them.

Each entry of the file is one line, ``"path" = { value = …, abs|rel = …, why = "…" }``,
under the table of the report's JSON file it is read from (``[trim]`` is
``json/trim.json``); ``path`` is the ``/``-separated path inside that document (list
indices are numbers). A number passes when ``|run − value| <= abs`` (or ``<= rel·|value|``);
a boolean or integer must be equal; a complex value ``[re, im]`` whose path ends in a list
index is a Floquet multiplier: the run must have a multiplier in that list within ``abs``
of it (the nearest one, so a reordering of a conjugate pair or of two close magnitudes is
not a change). ``why`` says what the tolerance means physically.

The tolerances are far above the rounding of one build against another (the exact
repeatability of a run is tested separately, bit for bit, in the determinism tests) and
below any change of the physics: a numerical change that keeps the physics (another
integrator step, a faster FFT) passes, a planted sign error in the aerodynamics does not
(tests/test_report.py checks both).

A change meant to move a headline number (a new trim reference for the damping, a new
integrator, a newly shipped policy) updates the file on purpose, one line per number::

    .venv/bin/python tests/headline.py            # run the quick report, print old vs new
    .venv/bin/python tests/headline.py --write    # … and write the new values
    .venv/bin/python tests/headline.py --report DIR [--write]   # an existing report's json/

It prints every entry with its stored value, the run's, the difference and the tolerance,
and marks those beyond tolerance; ``--write`` rewrites only the ``value`` of each line
(tolerances and reasons stay), and the commit says which numbers moved and why.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pyproject.toml requires tomli there
    import tomli as tomllib

HEADLINE = Path(__file__).resolve().parent / "data" / "headline_numbers.toml"
#: Settings of the quick report the numbers are taken from (tests/test_report.py).
SEED = 0
#: Random-gust episodes per level of the quick report's evaluations: their headline numbers
#: are means over these episodes, and the file's tolerances are 4 σ of such a mean across
#: scenario seeds (measured over 20 seeds; two episodes left the means to chance).
EPISODES = 16
#: The files written only with the training stack and a shipped policy.
PPO_FILES = frozenset({"evaluate_ppo", "tracking_ppo"})
#: The files that depend only on the model (trim, damping, Floquet): what a run of a
#: changed model (:func:`model_documents`) recomputes.
MODEL_FILES = frozenset({"trim", "damping", "floquet"})


@dataclass(frozen=True)
class Entry:
    """One headline number."""

    file: str
    path: str
    value: Any
    abs_tol: float | None
    rel_tol: float | None
    why: str

    @property
    def name(self) -> str:
        return f"{self.file}:{self.path}"

    @property
    def tolerance(self) -> float:
        """The absolute tolerance of this entry (0 for exact values)."""
        if self.abs_tol is not None:
            return self.abs_tol
        if self.rel_tol is not None:
            return self.rel_tol * abs(self.value)
        return 0.0


@dataclass(frozen=True)
class Outcome:
    """An entry against a run."""

    entry: Entry
    got: Any
    difference: float | None
    ok: bool
    note: str = ""


def load(path: Path = HEADLINE) -> list[Entry]:
    """The entries of the headline file, in file order; raises ValueError on a malformed
    entry (no tolerance for a number, no reason, an unknown field)."""
    return load_text(path.read_text(encoding="utf-8"), str(path))


def load_text(text: str, path: str = "headline numbers") -> list[Entry]:
    """:func:`load` of the file's text."""
    doc = tomllib.loads(text)
    entries = []
    for file, table in doc.items():
        if not isinstance(table, dict):
            raise ValueError(f"{path}: top-level {file!r} must be a table of a report file")
        for key, spec in table.items():
            where = f"{path}: [{file}] {key!r}"
            if not isinstance(spec, dict) or set(spec) - {"value", "abs", "rel", "why"}:
                raise ValueError(f"{where}: expected {{ value, abs | rel, why }}")
            if not str(spec.get("why", "")).strip():
                raise ValueError(f"{where}: no reason (`why`) for its tolerance")
            value = spec.get("value")
            exact = isinstance(value, bool | int) and not isinstance(value, float)
            if exact and ("abs" in spec or "rel" in spec):
                raise ValueError(f"{where}: an exact value takes no tolerance")
            if not exact and ("abs" in spec) == ("rel" in spec):
                raise ValueError(f"{where}: give exactly one of `abs` and `rel`")
            if isinstance(value, list) and not (len(value) == 2 and "abs" in spec):
                raise ValueError(f"{where}: a complex value is [re, im] with an `abs`")
            entries.append(
                Entry(file, key, value, spec.get("abs"), spec.get("rel"), str(spec["why"]))
            )
    return entries


def lookup(document: Any, path: str) -> Any:
    """The value at ``path`` (``a/b/0/c``) of a JSON document; KeyError if absent."""
    node = document
    for part in path.split("/"):
        if isinstance(node, list):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(path)
    return node


def _complex(z: Any) -> complex:
    if isinstance(z, dict):
        return complex(z["re"], z["im"])
    return complex(z[0], z[1])


def check(entry: Entry, documents: Mapping[str, Any]) -> Outcome:
    """``entry`` against the documents of a run (``{file stem: parsed JSON}``)."""
    try:
        doc = documents[entry.file]
        if isinstance(entry.value, list):  # a multiplier: the nearest of its list
            parent, _, _index = entry.path.rpartition("/")
            candidates = [_complex(z) for z in lookup(doc, parent)]
            want = _complex(entry.value)
            got = min(candidates, key=lambda z: abs(z - want))
            d = abs(got - want)
            return Outcome(entry, [got.real, got.imag], d, d <= entry.tolerance)
        got = lookup(doc, entry.path)
    except (KeyError, IndexError, ValueError, TypeError) as err:
        return Outcome(entry, None, None, False, f"not in the run ({type(err).__name__})")
    if isinstance(entry.value, bool) or isinstance(entry.value, int):
        return Outcome(entry, got, None, type(got) is type(entry.value) and got == entry.value)
    if not isinstance(got, int | float) or isinstance(got, bool) or not math.isfinite(got):
        return Outcome(entry, got, None, False, "not a finite number")
    d = abs(float(got) - float(entry.value))
    if entry.path.endswith("phase_deg"):  # an angle: +180° and −180° are one
        d = abs((d + 180.0) % 360.0 - 180.0)
    return Outcome(entry, got, d, d <= entry.tolerance)


def compare(
    entries: Iterable[Entry], documents: Mapping[str, Any], files: Iterable[str] | None = None
) -> list[Outcome]:
    """Every entry of ``files`` (default: every file) against the run's documents."""
    chosen = None if files is None else set(files)
    return [check(e, documents) for e in entries if chosen is None or e.file in chosen]


def failures(outcomes: Iterable[Outcome]) -> list[Outcome]:
    return [o for o in outcomes if not o.ok]


def _fmt(x: Any) -> str:
    if isinstance(x, list):
        return f"{x[0]:.5g}{x[1]:+.5g}i"
    if isinstance(x, float):
        return f"{x:.6g}"
    return repr(x)


def table(outcomes: Iterable[Outcome]) -> str:
    """Old against new, one line per entry, ``EXCEEDS`` where beyond tolerance."""
    rows = [("entry", "stored", "run", "|diff|", "tolerance", "")]
    for o in outcomes:
        diff = "" if o.difference is None else f"{o.difference:.3g}"
        exact = o.entry.abs_tol is None and o.entry.rel_tol is None
        tol = "exact" if exact else f"{o.entry.tolerance:.3g}"
        flag = "" if o.ok else ("EXCEEDS " + o.note).strip()
        rows.append((o.entry.name, _fmt(o.entry.value), _fmt(o.got), diff, tol, flag))
    widths = [max(len(r[k]) for r in rows) for k in range(5)]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r[:5], widths, strict=True)) + "  " + r[5]
        for r in rows
    )


def message(bad: list[Outcome]) -> str:
    """The failure message of a headline check."""
    return (
        f"{len(bad)} headline number(s) beyond tolerance (tests/data/headline_numbers.toml):\n"
        + table(bad)
        + "\n\nIf the change is meant, update them on purpose: "
        ".venv/bin/python tests/headline.py --write (and say why in the commit)."
    )


def report_documents(out: Path) -> dict[str, Any]:
    """The parsed ``json/*.json`` of a report written into ``out``."""
    return {
        p.stem: json.loads(p.read_text(encoding="utf-8"))
        for p in sorted((Path(out) / "json").glob("*.json"))
    }


def run_quick_report(out: Path, policy: Path | None = None) -> None:
    """The quick report the headline numbers are taken from, into ``out``."""
    from hawkmoth_gym import report

    code = report.main(
        out_dir=out,
        policy=policy,
        seed=SEED,
        episodes_per_level=EPISODES,
        quick=True,
        progress=False,
    )
    if code != 0:
        errors = json.loads((Path(out) / "json" / "report.json").read_text())["errors"]
        raise RuntimeError(f"the report failed: {errors}")


def model_documents(model: Any) -> dict[str, Any]:
    """The trim, damping and Floquet documents of ``model`` (a
    :class:`hawkmoth_gym.model.ModelSpec`), each stage run alone as ``hawkmoth trim |
    damping | floquet --preset/--set`` would (no figures, no disturbance responses)."""
    from hawkmoth_gym.stages import damping, floquet, trim

    docs: dict[str, Any] = {}
    runs = (
        (trim, trim.Config(model=model)),
        (damping, damping.Config(model=model, progress=False)),
        (floquet, floquet.Config(model=model, progress=False, with_modes=False)),
    )
    for module, config in runs:
        result = module.run(config, {})
        for stem, text in result.documents().items():
            if stem in MODEL_FILES:
                docs[stem] = json.loads(text)
    return docs


def _toml_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, list):
        return "[" + ", ".join(_toml_value(float(v)) for v in x) + "]"
    if isinstance(x, float):
        return repr(float(f"{x:.6g}"))
    return repr(x)


def rewrite(text: str, outcomes: Iterable[Outcome]) -> str:
    """``text`` (the headline file) with each entry's ``value`` set to the run's."""
    lines = text.splitlines(keepends=True)
    section = None
    new = {(o.entry.file, o.entry.path): o.got for o in outcomes if o.got is not None}
    for k, line in enumerate(lines):
        head = re.match(r'\[\s*"?([^"\]]+)"?\s*\]\s*$', line)
        if head:
            section = head.group(1)
            continue
        m = re.match(r'(\s*"([^"]+)"\s*=\s*\{\s*value\s*=\s*)(\[[^\]]*\]|[^,]+)(,.*)', line, re.S)
        if m and (section, m.group(2)) in new:
            got = new[(section, m.group(2))]
            lines[k] = m.group(1) + _toml_value(got) + m.group(4)
    return "".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--report", type=Path, help="an existing report directory (its json/)")
    parser.add_argument("--write", action="store_true", help="write the run's values")
    args = parser.parse_args(argv)
    entries = load()
    if args.report is None:
        with tempfile.TemporaryDirectory() as tmp:
            run_quick_report(Path(tmp))
            documents = report_documents(Path(tmp))
    else:
        documents = report_documents(args.report)
    missing = sorted({e.file for e in entries} - set(documents))
    if missing:
        print(f"error: the run wrote no {missing} (the PPO files need the training stack)")
        return 1
    outcomes = compare(entries, documents)
    print(table(outcomes))
    bad = failures(outcomes)
    print(f"\n{len(bad)} of {len(outcomes)} beyond tolerance")
    if args.write:
        HEADLINE.write_text(rewrite(HEADLINE.read_text(encoding="utf-8"), outcomes))
        print(f"wrote {HEADLINE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
