"""`statematch inspect DB.npz`: the summary of a database store (same as `build` prints)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from engine.core.errors import StatematchError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("inspect", help="summarise a motion database store (.npz)")
    parser.add_argument("database", help="database store written by `statematch build`")
    parser.add_argument("--manifest", help="also check that the store was built from this manifest")
    parser.add_argument("--check-sources", action="store_true",
                        help="with --manifest: also check the source files are unchanged (re-hashes them)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--no-clusters", action="store_true", help="skip clustering (faster on big databases)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.cli.cmd_build import report_error
    from engine.database.model import MotionDatabase
    from engine.database.summary import render_summary, summarise

    path = Path(args.database)
    try:
        db = MotionDatabase.load(path, manifest=args.manifest, check_sources=args.check_sources)
    except StatematchError as error:
        return report_error(error)
    summary = summarise(db, file_bytes=path.stat().st_size, clusters=not args.no_clusters)
    summary["schema_hash"] = db.header.get("schema_hash", "")
    summary["manifest_path"] = db.header.get("manifest_path")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        sys.stdout.write(render_summary(summary))
        print(f"built from {summary['manifest_path'] or 'an unnamed manifest'} (schema {summary['schema_hash'][:12]})")
    return 0
