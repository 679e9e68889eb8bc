"""`statematch eval --database DB --scenarios DIR [--compare baseline] [--json OUT]`: the quality table."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from engine.cli.options import add_reference_speeds_flag, add_workers_flags


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="score motion matching (and the baseline) on input scenarios")
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenario YAML files, or one file")
    parser.add_argument("--compare", choices=("baseline", "none"), default="baseline",
                        help="also run the state-machine baseline (default) or not")
    parser.add_argument("--json", default=None,
                        help="write {scenario: {raw|baseline|mm: {metric: value}}} here, plus their means under \"(mean)\"")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --json file that is not JSON (never an input)")
    parser.add_argument("--fps", type=float, default=None, help="frame rate to step at (default: each scenario's)")
    add_reference_speeds_flag(parser)
    add_workers_flags(parser, "spread scenarios over N Ray worker processes")
    from engine.cli.progress import add_progress_flags

    add_progress_flags(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.cli.cmd_run import character_settings, load_database
    from engine.cli.progress import counting, progress_bar
    from engine.eval.evaluate import evaluate, format_table, summary_row
    from engine.eval.runner import _json_safe
    from engine.eval.scenario import scenario_files

    if args.workers is not None or args.address is not None:  # same function, one scenario per Ray task
        from engine.distributed.eval import parallel

        evaluate = parallel(evaluate, workers=1 if args.workers is None else args.workers, address=args.address)
    path = Path(args.scenarios)
    files = [path] if path.is_file() else scenario_files(path)
    if args.json:
        from engine.cli.outputs import output_problem, refuse

        problem = output_problem(args.json, "json", inputs=[args.database, *files], force=args.force, option="--json")
        if problem is not None:
            return refuse(problem)
    with progress_bar(args) as bar:
        db = load_database(args.database, progress=bar)
    settings = character_settings(db, reference_speeds=args.reference_speeds)
    with progress_bar(args) as bar:
        table = evaluate(db, files, compare_baseline=args.compare == "baseline", settings=settings, fps=args.fps,
                         progress=counting(bar, len(files)))
        bar(len(files), len(files), "done")
    print(format_table(table), end="")
    if args.json:
        document = {**table, "(mean)": summary_row(table)} if table else table
        from engine.cli.outputs import write_failed
        from engine.core.atomic import atomic_write_text

        try:
            atomic_write_text(args.json, json.dumps(_json_safe(document), indent=2) + "\n")
        except OSError as error:
            return write_failed(args.json, error)
    return 0
