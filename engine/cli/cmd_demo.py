"""`statematch demo`: a gameplay graph driving motion matching with a montage on top, run headless.

By default the packaged demo graph (idle / walk / run / crouch, a wave montage on a trigger) runs its
packaged scenario over the procedural demo database (built from the packaged manifest in well under a
second, then cached); `--graph`, `--database` / `--manifest` and `--scenario` run the same on your own
files. Prints a short summary and writes DIR/index.html (the viewer), motion.bvh, motion.glb,
metrics.json, events.jsonl and frames.npz.
"""

from __future__ import annotations

import argparse
import webbrowser
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("demo", help="run the packaged demo graph (or yours) headless and write a viewer page")
    parser.add_argument("--out", type=Path, default=Path("demo-out"), help="output directory (default demo-out/)")
    parser.add_argument("--graph", type=Path, default=None, help="gameplay graph YAML (default: the packaged demo graph)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--database", default=None,
                        help="database store (.npz) or manifest (.yaml) (default: the graph's own `database:`; "
                        "the cached demo database for the packaged graph)")
    source.add_argument("--manifest", default=None, help="database manifest (.yaml) to build (cached) and run against")
    parser.add_argument("--scenario", type=Path, default=None,
                        help="input scenario YAML (default: the packaged demo scenario; required with --graph)")
    parser.add_argument("--fps", type=float, default=None, help="step rate in Hz (default: the scenario's)")
    parser.add_argument("--learned", default=None,
                        help="learned motion-matching model (.npz from `statematch learn`) to run instead of pose lookup; "
                        "the lookup run goes to DIR/lookup/ and the viewer shows the two side by side")
    parser.add_argument("--open", action="store_true", help="open the viewer page in a web browser afterwards")
    parser.add_argument("--force", action="store_true",
                        help="replace files in --out that are not of the kind demo writes (never an input)")
    parser.add_argument("--no-cache", action="store_true",
                        help="build the demo database afresh instead of using the user cache folder")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.core.errors import ScenarioError
    from engine.viz.demo import run_demo

    if args.fps is not None and not args.fps > 0:
        raise ScenarioError(f"--fps must be positive, got {args.fps}", hint="e.g. --fps 60")
    from engine.cli.outputs import DEMO_OUTPUTS, folder_problem, refuse

    problem = folder_problem(args.out, DEMO_OUTPUTS, inputs=[args.graph, args.scenario, args.database, args.manifest],
                             force=args.force)
    if problem is None and args.learned:  # the lookup run it is shown beside goes to DIR/lookup/
        from engine.cli.outputs import RUN_OUTPUTS

        problem = folder_problem(args.out / "lookup", RUN_OUTPUTS, force=args.force)
    if problem is not None:
        return refuse(problem)
    result = run_demo(args.out, graph=args.graph, database=args.database or args.manifest, scenario=args.scenario,
                      fps=args.fps, cache=not args.no_cache, learned=args.learned)
    print("statematch demo")
    for line in result.summary:
        print("  " + line)
    print(f"wrote {', '.join(p.name for p in result.files)} to {result.out}/")
    page = result.out / "index.html"
    print(f"view it: open {page}" + ("" if args.open else "  (or run with --open)"))
    if args.open:
        webbrowser.open(page.resolve().as_uri())
    return 0
