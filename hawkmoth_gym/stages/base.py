"""The interface every stage implements, and what runs one from the command line.

A stage is one analysis as the command line and the report see it: a frozen ``Config``,
``run(config, inputs) -> Result``, and a result that renders itself — the terminal table,
the JSON documents, the figures and its REPORT.md section. ``inputs`` holds the results
of earlier stages of the same run (by stage name) that this one can reuse instead of
recomputing (the Floquet stage takes the modes' responses, the controllers the linear
model); a stage run alone computes what it needs.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from .. import atomic


class Result(Protocol):
    """What a stage's ``run`` returns."""

    #: The figures written by :meth:`plot` (empty before).
    figures: list[Path]

    def documents(self) -> dict[str, str]:
        """The JSON documents, ``{file stem: text}``: what ``--json`` writes (the first)
        and what the report writes into ``json/``."""
        ...

    def table(self) -> str:
        """The table the subcommand prints."""
        ...

    def plot(self, out_dir: Path) -> list[Path]:
        """Writes the figures into ``out_dir``, returns (and keeps) their paths."""
        ...

    def markdown(self, out_dir: Path) -> list[str]:
        """The REPORT.md section below its heading (figure links relative to
        ``out_dir``)."""
        ...

    def exit_code(self) -> int:
        """The subcommand's exit code for this result (0: success)."""
        ...


def _success(data: Mapping[str, Any]) -> int:
    return 0


@dataclass(frozen=True)
class Renderers:
    """How an analysis whose result is one JSON-ready dict renders it (see
    :class:`AnalysisResult`)."""

    #: The JSON document's file stem (``json/<document>.json`` in the report).
    document: str
    to_json: Callable[[dict[str, Any]], str]
    table: Callable[[dict[str, Any]], str]
    #: ``plot(data, out_dir) -> paths``.
    plot: Callable[[dict[str, Any], Path], list[Path]]
    #: ``markdown(data, figures, out_dir) -> lines``.
    markdown: Callable[[Mapping[str, Any], Sequence[Path], Path], list[str]]
    exit_code: Callable[[Mapping[str, Any]], int] = _success


@dataclass
class AnalysisResult:
    """A :class:`Result` held as the analysis's dict ``data``, rendered by ``renderers``."""

    data: dict[str, Any]
    renderers: Renderers = field(repr=False)
    figures: list[Path] = field(default_factory=list)

    def documents(self) -> dict[str, str]:
        return {self.renderers.document: self.renderers.to_json(self.data)}

    def table(self) -> str:
        return self.renderers.table(self.data)

    def plot(self, out_dir: Path) -> list[Path]:
        self.figures = self.renderers.plot(self.data, Path(out_dir))
        return self.figures

    def markdown(self, out_dir: Path) -> list[str]:
        return self.renderers.markdown(self.data, self.figures, out_dir)

    def exit_code(self) -> int:
        return self.renderers.exit_code(self.data)


@dataclass(frozen=True)
class Stage:
    """One entry of the registry (:data:`hawkmoth_gym.stages.STAGES`)."""

    #: The subcommand and the report's section key.
    name: str
    #: ``hawkmoth --help`` line and the subcommand's description.
    help: str
    description: str
    #: ``run(config, inputs) -> Result``.
    run: Callable[..., Result]
    #: ``Config`` of the stage (a frozen dataclass; every field has a default).
    config: type
    #: Adds the stage's own options to its subparser (``--json`` / ``--plot`` come from
    #: :func:`add_output_options`), and builds a ``Config`` from the parsed arguments.
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None
    config_from_args: Callable[[argparse.Namespace], Any] | None = None
    #: The level-2 heading of its REPORT.md section; ``None``: not a report section.
    heading: str | None = None
    #: A ``hawkmoth`` subcommand of its own.
    command: bool = True
    #: Earlier stages whose results it reuses when they are in ``inputs``.
    needs: tuple[str, ...] = ()
    #: The subcommand's handler when :func:`run_command` is not enough.
    main: Callable[[argparse.Namespace], int] | None = None


def write_text(path: Path, text: str) -> Path:
    """Writes ``text`` (ending in one newline) to ``path`` atomically
    (:func:`hawkmoth_gym.atomic.write_text`), creating its directory."""
    return atomic.write_text(path, text.rstrip("\n") + "\n")


def write_outputs(
    json_path: Path | None,
    document: Callable[[], str],
    plot_dir: Path | None,
    plot: Callable[[Path], Iterable[Path]],
) -> None:
    """The outputs of one command, committed as one result: the JSON text is made first
    (so that it cannot fail after the figures), then the figures are written into
    ``plot_dir`` (each printed), and the JSON is written to ``json_path`` last. An
    interrupt or an error while the figures are written therefore leaves no new JSON: a
    ``--json`` written by the command always has its figures beside it."""
    text = document() if json_path is not None else None
    if plot_dir is not None:
        for p in plot(plot_dir):
            print(f"  wrote {p}")
    if json_path is not None and text is not None:
        write_text(json_path, text)


def takes_model(stage: Stage) -> bool:
    """Whether ``stage``'s ``Config`` has a ``model`` (:class:`hawkmoth_gym.model.ModelSpec`):
    its subcommand then takes ``--preset`` and ``--set``."""
    return dataclasses.is_dataclass(stage.config) and "model" in {
        f.name for f in dataclasses.fields(stage.config)
    }


def add_output_options(parser: argparse.ArgumentParser, model: bool = False) -> None:
    """``--json PATH`` and ``--plot DIR``: what every analysis subcommand writes; with
    ``model``, also ``--preset NAME`` and ``--set KEY=VALUE``
    (:func:`hawkmoth_gym.model.add_model_options`)."""
    if model:
        from ..model import add_model_options

        add_model_options(parser)
    parser.add_argument(
        "--json",
        metavar="PATH",
        type=Path,
        help="also write the machine-readable result to PATH",
    )
    parser.add_argument(
        "--plot",
        metavar="DIR",
        type=Path,
        help="write the figures of this analysis as PNG files into DIR",
    )


def run_command(stage: Stage, args: argparse.Namespace) -> int:
    """``hawkmoth <stage>``: runs it, prints its table, writes its first JSON document to
    ``--json`` and its figures into ``--plot`` (each if given); its exit code."""
    if stage.config_from_args is None:
        raise TypeError(f"stage {stage.name!r} has no command-line configuration")
    config = stage.config_from_args(args)
    result = stage.run(config, {})
    print(result.table())
    write_outputs(
        getattr(args, "json", None),
        lambda: next(iter(result.documents().values())),
        getattr(args, "plot", None),
        result.plot,
    )
    return result.exit_code()


__all__ = [
    "AnalysisResult",
    "Renderers",
    "Result",
    "Stage",
    "add_output_options",
    "run_command",
    "takes_model",
    "write_outputs",
    "write_text",
]
