"""`statematch build MANIFEST -o DB.npz`: build a motion database from a manifest and summarise it."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TextIO

from engine.core.diagnostics import from_error, render
from engine.core.errors import StatematchError


class ProgressBar:
    """A one-line text progress bar redrawn in place (only when the stream is a terminal or forced)."""

    def __init__(self, stream: TextIO, *, width: int = 30, enabled: bool | None = None) -> None:
        self.stream = stream
        self.width = width
        self.enabled = stream.isatty() if enabled is None else enabled
        self.start = time.perf_counter()
        self.drawn = False

    def __call__(self, done: int, total: int, label: str) -> None:
        if not self.enabled:
            return
        share = done / total if total else 1.0
        filled = int(round(share * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        shown = label if len(label) <= 40 else "..." + label[-37:]
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r[{bar}] {done}/{total} {elapsed:5.1f}s {shown:<40}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()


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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--progress", action="store_true", help="show the progress bar even when not a terminal")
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
    bar = ProgressBar(sys.stderr, enabled=False if args.quiet else (True if args.progress else None))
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
