"""`statematch build MANIFEST -o DB.npz`: build a motion database from a manifest and summarise it."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from engine.cli.progress import ProgressBar, add_progress_flags, progress_bar  # noqa: F401 - ProgressBar re-exported
from engine.core.diagnostics import from_error, render
from engine.core.errors import StatematchError


def report_error(error: StatematchError, fmt: str = "text") -> int:
    """Print a bad-input error as located diagnostics (shared renderer) on stderr; exit status 1."""
    diags = getattr(error, "diagnostics", None)
    if not diags and error.line is not None:
        diags = [from_error(error)]
    if not diags:
        # Nothing to point at in a source file (e.g. a store problem): the message and its hint.
        print(f"error: {error}", file=sys.stderr)
        return 1
    sys.stderr.write(render(diags, fmt, getattr(error, "sources", None)))
    return 1


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("build", help="build a motion database (.npz) from a YAML manifest")
    parser.add_argument("manifest", help="database manifest (YAML)")
    parser.add_argument("-o", "--output", required=True, help="where to write the database store (.npz)")
    add_progress_flags(parser)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--format", choices=("text", "json", "github"), default="text",
                        help="how to print manifest errors (default text)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing output that is not a database store (never an input)")
    parser.set_defaults(func=run)


def build_inputs(manifest: str | Path) -> list[Path]:
    """The files a build reads: the manifest and every source file it resolves to (as far as it resolves)."""
    from engine.database.manifest import load_manifest
    from engine.database.sources import resolve

    found = [Path(manifest)]
    try:
        found.extend(ref.path for ref in resolve(load_manifest(manifest)) if ref.path is not None)
    except StatematchError:
        pass  # the build itself reports the bad manifest, located
    return found


def run(args: argparse.Namespace) -> int:
    from engine.database.build import build_database
    from engine.database.summary import render_summary, summarise

    from engine.cli.outputs import output_problem, refuse, write_failed

    output = Path(args.output)
    problem = output_problem(output, "store", inputs=build_inputs(args.manifest), force=args.force, option="-o")
    if problem is not None:
        return refuse(problem)
    bar = progress_bar(args)
    started = time.perf_counter()
    try:
        db = build_database(args.manifest, progress=bar)
    except StatematchError as error:
        bar.close()
        return report_error(error, args.format)
    bar.close()
    elapsed = time.perf_counter() - started
    try:
        db.save(output)  # atomic: a failed write leaves the old store as it was
    except OSError as error:
        return write_failed(output, error)
    summary = summarise(db, file_bytes=output.stat().st_size)
    summary["build_seconds"] = elapsed
    summary["output"] = str(output)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        sys.stdout.write(render_summary(summary))
        print(f"wrote {output} in {elapsed:.2f} s")
    return 0
