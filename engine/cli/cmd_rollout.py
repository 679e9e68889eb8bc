"""`statematch rollout --out DIR (--graph G | --database DB)... [--scenarios PATH]... [--random N]`:
a motion dataset of characters × scenarios, as resumable shards with a manifest (engine.distributed.rollout)."""

from __future__ import annotations

import argparse
import sys

from engine.cli.options import add_workers_flags
from engine.cli.progress import add_progress_flags, progress_bar


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("rollout", help="generate a motion dataset: characters × scenarios as BVH/npz shards")
    parser.add_argument("--out", required=True, help="dataset folder (manifest.json and shards/); a rerun resumes it")
    parser.add_argument("--graph", action="append", default=[], help="a gameplay graph character (repeatable)")
    parser.add_argument("--database", action="append", default=[],
                        help="a plain motion-matched character on this store/manifest (repeatable); with --graph "
                             "and no other database, the graphs run on it instead of their own `database:`")
    parser.add_argument("--scenarios", action="append", default=[],
                        help="a scenario file or a folder of them (repeatable)")
    parser.add_argument("--random", type=int, default=0, help="also this many seeded random-stick scenarios")
    parser.add_argument("--random-duration", type=float, default=30.0, help="seconds of each random scenario")
    parser.add_argument("--characters", type=int, default=1,
                        help="characters per graph/database, each but the first at a seeded random start facing")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random scenarios and start facings")
    parser.add_argument("--fps", type=float, default=None, help="step rate in Hz (default: each scenario's)")
    add_workers_flags(parser, "run shards on N Ray worker processes")
    add_progress_flags(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.core.errors import StatematchError
    from engine.distributed import rollout as ro

    if not args.graph and not args.database:
        raise StatematchError("rollout needs at least one character", hint="pass --graph G.yaml or --database DB.npz")
    if args.random < 0 or not args.random_duration > 0:
        raise StatematchError("--random must be >= 0 and --random-duration positive")
    if args.workers is not None:
        from engine.distributed import require_ray
        from engine.distributed.session import check_workers

        require_ray()
        check_workers(args.workers)
    scenarios = ro.scenarios_from(args.scenarios)
    scenarios += ro.random_scenarios(args.random, seed=args.seed, duration=args.random_duration,
                                     fps=args.fps or 30.0)
    if not scenarios:
        raise StatematchError("rollout needs at least one scenario", hint="pass --scenarios PATH or --random N")
    graph_db = args.database[0] if args.graph and len(args.database) == 1 else None
    sources = [("graph", g) for g in args.graph]
    if graph_db is None:
        sources += [("database", d) for d in args.database]
    chars = ro.characters(sources, variants=args.characters, seed=args.seed)
    specs = ro.plan(chars, scenarios, fps=args.fps, database=graph_db)
    with progress_bar(args, unit="shard") as bar:
        def shard_done(name: str, done: int, total: int) -> None:
            if bar.enabled:
                bar(done, total, name)
            elif not args.quiet:  # off a terminal (logs, CI): one line per shard instead of a bar
                print(f"rollout: {done}/{total} {name}", file=sys.stderr)

        report = ro.rollout(specs, args.out, workers=args.workers, address=args.address, seed=args.seed,
                            progress=shard_done)
    print(f"rollout: {len(report.written)} shard(s) written, {len(report.skipped)} already done -> {report.manifest}")
    return 0
