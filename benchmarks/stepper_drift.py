"""How far learned models' stepper rollouts drift from the database's own next frames (no torch).

    OPENBLAS_NUM_THREADS=1 python benchmarks/stepper_drift.py --database DB --model M.npz [--model M2.npz ...] \\
        [--count 256] [--seed 0] [--horizons 1 8 15 30 60 90] [--json OUT]

For each model: `engine.learned.drift.rollout_drift` from the same random frames: the mean absolute error
per feature channel and of the latent at each horizon (the stepper's normalised units), and the
height-weighted skate of the decoded rollouts against the decoded true frames per span of horizons
(cm/s; what a learned runtime shows while it plays on without a jump).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--model", action="append", required=True, help="learned model of that database (repeatable)")
    parser.add_argument("--count", type=int, default=256, help="rollouts, from random frames (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="which random frames (default %(default)s)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 8, 15, 30, 60, 90],
                        help="frames after the start to report (default %(default)s)")
    parser.add_argument("--json", default=None, help="write every figure here")
    args = parser.parse_args(argv)

    from engine.cli.cmd_run import load_database
    from engine.learned import load_model
    from engine.learned.drift import rollout_drift
    from engine.learned.model import check_database

    db = load_database(args.database)
    results = {}
    for path in args.model:
        model = load_model(path)
        check_database(model, db, where=path)
        report = rollout_drift(model, db, tuple(args.horizons), args.count, args.seed)
        results[path] = asdict(report)
        print(f"\n{path} ({report.rollouts} rollouts)\n{report.table(float(db.fps))}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
