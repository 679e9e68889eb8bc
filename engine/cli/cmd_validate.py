"""`statematch validate PATHS...`: check gameplay graphs and print located diagnostics.

Exit status: 0 without errors, 1 with errors (warnings count with --strict), 2 for usage errors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from engine.core.diagnostics import has_errors, render, sort_diagnostics, strict, summary


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("validate", help="check gameplay graphs (YAML) and report located diagnostics")
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="graph files, or folders (their *.yaml files); files whose first line names "
                        "database.schema.json or scenario.schema.json are checked as manifests or scenarios")
    parser.add_argument("--database", metavar="DB",
                        help="database store (.npz) or manifest (.yaml: taken from the cache, else built) to check "
                        "tags, channels and montage clips against")
    parser.add_argument("--build", action="store_true",
                        help="build (or take from the cache) each graph's own `database:` manifest, so every "
                        "database check runs")
    parser.add_argument("--format", choices=("text", "json", "github"), default="text", help="output format")
    parser.add_argument("--strict", action="store_true", help="treat warnings as errors")
    parser.set_defaults(func=run)


def graph_files(paths: list[str]) -> tuple[list[Path], list[str]]:
    """The files to check (folders expand to their *.yaml / *.yml, sorted) and the paths that do not exist."""
    files: list[Path] = []
    missing: list[str] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            files.extend(sorted(f for f in path.iterdir() if f.suffix in (".yaml", ".yml") and f.is_file()))
        elif path.exists():
            files.append(path)
        else:
            missing.append(p)
    return files, missing


def declared_schema(path: Path) -> str | None:
    """The schema file a YAML file declares on its first line (`# yaml-language-server: $schema=...`)."""
    if not path.is_file():  # never open a FIFO or device just to peek (it may block or never end)
        return None
    try:
        with path.open(encoding="utf-8", errors="replace") as f:
            first = f.readline(4096)
    except OSError:
        return None
    if not first.startswith("# yaml-language-server:") or "$schema=" not in first:
        return None
    return Path(first.split("$schema=", 1)[1].strip()).name


def is_manifest(path: Path) -> bool:
    """A database manifest declares `database.schema.json` on its first line."""
    return declared_schema(path) == "database.schema.json"


def is_scenario(path: Path) -> bool:
    """An input scenario declares `scenario.schema.json` on its first line."""
    return declared_schema(path) == "scenario.schema.json"


def validate_manifest(path: Path) -> tuple[list, dict[str, str]]:
    """Diagnostics of a database manifest, through the database layer's own loader, then what `build`
    checks before reading any motion: every clip file or glob exists, every `generated:` name is known."""
    from engine.core.diagnostics import from_error
    from engine.core.errors import StatematchError
    from engine.database.manifest import load_manifest
    from engine.database.sources import resolve_entry

    def located(error: StatematchError, code: str) -> tuple[list, dict[str, str]]:
        return list(getattr(error, "diagnostics", None) or [from_error(error, code)]), dict(
            getattr(error, "sources", {}) or {})

    try:
        manifest = load_manifest(path)
    except StatematchError as error:
        return located(error, "D100")
    diags: list = []
    sources: dict[str, str] = {}
    for i, entry in enumerate(manifest.clips):
        try:
            resolve_entry(manifest, i, entry)
        except StatematchError as error:
            found, texts = located(error, "D201")
            diags.extend(found)
            sources.update(texts)
    return diags, sources


def validate_scenario(path: Path) -> tuple[list, dict[str, str]]:
    """Diagnostics of an input scenario, through the scenario loader's model."""
    from engine.eval.scenario import scenario_diagnostics

    return scenario_diagnostics(path)


def run(args: argparse.Namespace) -> int:
    from engine.graph.validate import load_database, validate_graph

    files, missing = graph_files(args.paths)
    if missing:
        print(f"statematch validate: no such file or folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    database = None
    if args.database is not None:
        db, _, problem = load_database(args.database, Path.cwd())
        if problem is not None:
            print(f"statematch validate: {problem}", file=sys.stderr)
            return 2
        database = db
    diags = []
    sources: dict[str, str] = {}
    skipped: dict[str, list[str]] = {}  # check -> the graphs it could not run on
    for f in files:
        if is_manifest(f) or is_scenario(f):
            found, texts = validate_manifest(f) if is_manifest(f) else validate_scenario(f)
            diags.extend(found)
            sources.update(texts)
            continue
        report = validate_graph(f, database=database, check_graph_database=args.build)
        diags.extend(report.diagnostics)
        sources.update(report.sources)
        for check in report.skipped:
            skipped.setdefault(check, []).append(str(f))
    diags = sort_diagnostics(diags)
    if args.strict:
        diags = strict(diags)
    sys.stdout.write(render(diags, args.format, sources))
    if args.format == "text":
        print(f"{len(files)} file{'s' if len(files) != 1 else ''} checked: {summary(diags)}")
    print_skipped(skipped, sys.stdout if args.format == "text" else sys.stderr)
    return 1 if has_errors(diags) else 0


def print_skipped(skipped: dict[str, list[str]], stream) -> None:  # noqa: ANN001 - a text stream
    """Name the checks that could not run (no database known, or only its manifest) and on which graphs."""
    if not skipped:
        return
    by_graphs: dict[tuple[str, ...], list[str]] = {}
    for check, graphs in skipped.items():
        by_graphs.setdefault(tuple(graphs), []).append(check)
    for graphs, checks in by_graphs.items():
        shown = ", ".join(graphs[:3]) + (f" and {len(graphs) - 3} more" if len(graphs) > 3 else "")
        print(f"note: skipped on {shown} (no built database; pass --database DB or --build): "
              + "; ".join(checks), file=stream)
