"""`statematch eval --database DB --scenarios DIR [--compare baseline] [--json OUT]`: the quality table."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="score motion matching (and the baseline) on input scenarios")
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenario YAML files, or one file")
    parser.add_argument("--compare", choices=("baseline", "none"), default="baseline",
                        help="also run the state-machine baseline (default) or not")
    parser.add_argument("--json", default=None,
                        help="write {scenario: {raw|baseline|mm: {metric: value}}} here, plus their means under \"(mean)\"")
    parser.add_argument("--fps", type=float, default=None, help="frame rate to step at (default: each scenario's)")
    parser.add_argument("--reference-speeds", action="store_true",
                        help="use the reference gait speeds instead of speeds measured from the database")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.cli.cmd_run import character_settings, load_database
    from engine.eval.evaluate import evaluate, format_table, summary_row
    from engine.eval.runner import _json_safe
    from engine.eval.scenario import scenario_files

    path = Path(args.scenarios)
    files = [path] if path.is_file() else scenario_files(path)
    db = load_database(args.database)
    settings = character_settings(db, reference_speeds=args.reference_speeds)
    table = evaluate(db, files, compare_baseline=args.compare == "baseline", settings=settings, fps=args.fps,
                     progress=lambda name: print(f"eval: {name}", file=sys.stderr))
    print(format_table(table), end="")
    if args.json:
        document = {**table, "(mean)": summary_row(table)} if table else table
        Path(args.json).write_text(json.dumps(_json_safe(document), indent=2) + "\n", encoding="utf-8")
    return 0
