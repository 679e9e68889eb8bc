"""`statematch graph FILE --format mermaid|dot`: print a deterministic diagram of a gameplay graph."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from engine.core.diagnostics import render_text, sort_diagnostics


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("graph", help="print a Mermaid or Graphviz diagram of a gameplay graph")
    parser.add_argument("file", metavar="FILE", help="graph YAML file")
    parser.add_argument("--format", choices=("mermaid", "dot"), default="mermaid", help="diagram language")
    parser.add_argument("-o", "--out", metavar="OUT", help="write to this file instead of standard output")
    parser.add_argument("--force", action="store_true",
                        help="with -o: replace an existing file that is not a diagram (never an input)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.graph.diagram import to_dot, to_mermaid
    from engine.graph.validate import validate_graph

    if not Path(args.file).is_file():
        print(f"statematch graph: no such file: {args.file}", file=sys.stderr)
        return 2
    report = validate_graph(args.file)
    errors = [d for d in sort_diagnostics(report.diagnostics) if d.severity == "error"]
    if errors or report.index is None:
        sys.stderr.write(render_text(errors, report.sources))
        return 1
    name = report.graph.name or Path(args.file).stem
    text = to_mermaid(report.index, name) if args.format == "mermaid" else to_dot(report.index, name)
    if args.out:
        from engine.cli.outputs import output_problem, refuse, write_failed
        from engine.core.atomic import atomic_write_text

        problem = output_problem(args.out, "diagram", inputs=list(report.sources) + [args.file], force=args.force,
                                 option="-o")
        if problem is not None:
            return refuse(problem)
        try:
            atomic_write_text(args.out, text)
        except OSError as error:
            return write_failed(args.out, error)
    else:
        sys.stdout.write(text)
    return 0
