"""`statematch view RUN_DIR`: write RUN_DIR/index.html, a self-contained page that plays the run."""

from __future__ import annotations

import argparse
import webbrowser
from pathlib import Path

from engine.cli.outputs import RUN_OUTPUTS

RUN_FILES = (*RUN_OUTPUTS, "motion.glb")
"""A run folder's files (`run --out`'s, plus the demo's motion.glb): the page never overwrites them."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("view", help="write the browser viewer page for a run directory")
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a directory written by `run --out` or `demo`")
    parser.add_argument("--out", type=Path, default=None, help="page to write (default RUN_DIR/index.html)")
    parser.add_argument("--title", default=None, help="title shown in the page (default: the directory name)")
    parser.add_argument("--compare", type=Path, default=None,
                        help="a second run directory shown beside the first (e.g. the baseline)")
    parser.add_argument("--database", default=None,
                        help="the store/manifest the run played: ranks the candidates of searches recorded without them")
    parser.add_argument("--open", action="store_true", help="open the page in a web browser afterwards")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --out file that is not an HTML page (never an input)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.cli.outputs import output_problem, refuse, write_failed
    from engine.viz.viewer import write_viewer

    if args.run_dir.exists() and not args.run_dir.is_dir():
        return refuse(f"RUN_DIR {args.run_dir} is not a folder; give a folder written by `run --out` or `demo`")
    target = args.out if args.out is not None else args.run_dir / "index.html"
    # What the page is made from, and the run's other outputs: never overwritten by the page.
    inputs = [folder / name for folder in (args.run_dir, args.compare) if folder is not None
              for name in RUN_FILES if (folder / name).exists()]
    if not (args.run_dir / "frames.npz").is_file():
        write_viewer(args.run_dir, args.out, title=args.title, compare=args.compare)  # raises the error naming what the folder lacks
    problem = output_problem(target, "html", inputs=inputs, force=args.force, option="--out")
    if problem is not None:
        return refuse(problem)
    db = None
    if args.database is not None:
        from engine.cli.cmd_run import load_database

        db = load_database(args.database)
    try:
        page = write_viewer(args.run_dir, args.out, title=args.title, compare=args.compare, database=db)
    except OSError as error:
        return write_failed(target, error)
    print(f"wrote {page}")
    if args.open:
        webbrowser.open(page.resolve().as_uri())
    return 0
