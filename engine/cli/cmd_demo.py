"""`statematch demo`: run the product end to end on data it generates itself.

Interim: the procedural clips are generated and measured, the demo database is built from the packaged
manifest (cached in the user cache folder), and the clips are played as a scripted sequence; the run
directory, BVH, glTF and viewer page are written. The packaged state-graph demo replaces the script
once the runtime, graph and montage layers are in.
"""

from __future__ import annotations

import argparse
import webbrowser
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("demo", help="generate the embedded demo data, play it and write a viewer page")
    parser.add_argument("--out", type=Path, default=Path("demo-out"), help="output directory (default demo-out/)")
    parser.add_argument("--fps", type=float, default=60.0, help="frame rate of the generated motion (default 60)")
    parser.add_argument("--open", action="store_true", help="open the viewer page in a web browser afterwards")
    parser.add_argument("--no-cache", action="store_true",
                        help="build the demo database afresh instead of using the user cache folder")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.core.errors import StatematchError
    from engine.viz.demo_sequence import run_demo

    if not args.fps > 0:
        raise StatematchError(f"--fps must be positive, got {args.fps}")
    result = run_demo(args.out, fps=args.fps, cache=not args.no_cache)
    print("statematch demo (interim: scripted procedural performance)")
    for line in result.summary:
        print("  " + line)
    print(f"wrote {', '.join(p.name for p in result.files)} to {result.out}/")
    page = result.files[-1]
    print(f"view it: open {page}" + ("" if args.open else "  (or run with --open)"))
    if args.open:
        webbrowser.open(page.resolve().as_uri())
    return 0
