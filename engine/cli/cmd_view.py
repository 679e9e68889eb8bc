"""`statematch view RUN_DIR`: write RUN_DIR/index.html, a self-contained page that plays the run."""

from __future__ import annotations

import argparse
import webbrowser
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("view", help="write the browser viewer page for a run directory")
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a directory written by `run --out` or `demo`")
    parser.add_argument("--out", type=Path, default=None, help="page to write (default RUN_DIR/index.html)")
    parser.add_argument("--title", default=None, help="title shown in the page (default: the directory name)")
    parser.add_argument("--compare", type=Path, default=None,
                        help="a second run directory shown beside the first (e.g. the baseline)")
    parser.add_argument("--open", action="store_true", help="open the page in a web browser afterwards")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.viz.viewer import write_viewer

    page = write_viewer(args.run_dir, args.out, title=args.title, compare=args.compare)
    print(f"wrote {page}")
    if args.open:
        webbrowser.open(page.resolve().as_uri())
    return 0
