"""`statematch tune DB|MANIFEST|GRAPH [--scenarios PATH]... [--trials N] [--budget-s S] [--seed K] [--workers N]`:
tune channel weights and runtime settings against the measured quality (engine.distributed.tune)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from engine.cli.options import add_reference_speeds_flag, add_workers_flags
from engine.cli.progress import add_progress_flags, progress_bar


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("tune", help="tune channel weights and runtime settings against the quality metrics")
    parser.add_argument("target", help="database store (.npz), manifest (.yaml) or gameplay graph (.yaml)")
    parser.add_argument("--database", default=None, help="with a graph: run it on this store/manifest instead of its own")
    parser.add_argument("--scenarios", action="append", default=[],
                        help="scenario file or folder to score on (repeatable; default graphs/scenarios)")
    parser.add_argument("--trials", type=int, default=20, help="candidates to try, the defaults included")
    parser.add_argument("--budget-s", type=float, default=300.0, help="wall-clock seconds; no trial starts after")
    parser.add_argument("--seed", type=int, default=0, help="seed of the candidates (same seed, same trials)")
    parser.add_argument("--fps", type=float, default=30.0, help="step rate of the trials in Hz")
    parser.add_argument("--max-tracking-m", type=float, default=None,
                        help="constraint: mean tracking error at most this (default 1.25 x the defaults')")
    parser.add_argument("--out", default="tune-out", help="folder for best/*.yaml and trials.csv/json")
    add_reference_speeds_flag(parser)
    add_workers_flags(parser, "run trials as Ray Tune trials on N workers")
    add_progress_flags(parser)
    parser.set_defaults(func=run)


def _target(path: str, database: str | None):
    """(graph path or None, database) of the command's target."""
    from engine.cli.cmd_run import load_database
    from engine.core.errors import StatematchError
    from engine.core.yamlio import load_yaml

    p = Path(path)
    if p.suffix.lower() in (".yaml", ".yml"):
        data = load_yaml(p).data
        if isinstance(data, dict) and "states" in data:
            from engine.runtime.engine import Engine

            return str(p), Engine.load(p, database=load_database(database) if database else None).db
        if not (isinstance(data, dict) and "clips" in data):
            raise StatematchError(f"{p} is neither a gameplay graph (`states:`) nor a database manifest (`clips:`)",
                                  path=str(p), hint="pass a graph, a manifest or a store (.npz)")
    if database is not None:
        raise StatematchError("--database goes with a graph target only")
    return None, load_database(p)


def run(args: argparse.Namespace) -> int:
    from engine.cli.cmd_run import character_settings
    from engine.core.errors import StatematchError
    from engine.distributed import rollout as ro
    from engine.distributed import tuned
    from engine.distributed.trials import Target, scenario_forms
    from engine.distributed.tune import tune
    from engine.distributed.tune_space import candidates, parameters

    if args.trials < 1:
        raise StatematchError(f"--trials must be >= 1, got {args.trials}")
    if not args.fps > 0:
        raise StatematchError(f"--fps must be positive, got {args.fps}")
    if args.workers is not None:
        from engine.distributed import require_ray
        from engine.distributed.session import check_workers

        require_ray()
        check_workers(args.workers)
    graph, db = _target(args.target, args.database)
    scenarios = ro.scenarios_from(args.scenarios or ["graphs/scenarios"])
    if not scenarios:
        raise StatematchError("tune needs at least one scenario", hint="pass --scenarios FILE_OR_FOLDER")
    base = character_settings(db, reference_speeds=args.reference_speeds)
    params = parameters(db, base)
    target = Target(db, graph, base, scenario_forms(scenarios), float(args.fps))

    trials = candidates(params, args.trials, args.seed)
    with progress_bar(args, unit="trial") as bar:
        finished = [0]

        def report(trial) -> None:
            s = trial.score
            state = f"objective {s.objective:.4f}" if s.feasible else f"infeasible: {s.violation}"
            finished[0] += 1
            if bar.enabled:
                bar(finished[0], len(trials), f"trial {trial.index} {state}")
            elif not args.quiet:  # off a terminal (logs, CI): one line per trial instead of a bar
                print(f"tune: trial {trial.index:3d} {state} ({trial.seconds:.1f} s)", file=sys.stderr)

        result = tune(target, params, trials, budget_s=args.budget_s, workers=args.workers, address=args.address,
                      max_tracking_m=args.max_tracking_m, progress=report)
    out = Path(args.out)
    paths = tuned.write_best(result, db, out / "best")
    csv_path, _ = tuned.write_trials(result, out)
    best = result.best
    print(f"tune: {len(result.trials)} trial(s) run, {result.skipped} not run within the budget; "
          f"defaults 1.0000, best trial {best.index} objective {best.score.objective:.4f}")
    for name, ratio in best.score.ratios.items():
        print(f"  {name:<20} x{ratio:.3f} of the defaults")
    print(f"best settings: {paths['search'].parent}/ (search.yaml, weights.yaml, features.yaml, character.yaml); "
          f"trials: {csv_path}")
    return 0
