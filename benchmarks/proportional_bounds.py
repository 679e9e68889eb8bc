"""The foot lock's two acceleration bounds in proportion to the raw clips' acceleration p99, emulated per
scenario (docs/quality.md, "Acceleration on one style, tenth pass"): each scenario runs with `engage_decel` =
A x and `release_accel` = B x its played clips' raw p99 (the `threshold` of `benchmarks/acc_causes.py --json`
from a shipped run), and the rows are the means over the scenarios of `statematch eval`'s mm and raw columns.
An upper bound on what a per-clip scale in the lock would give, not a runtime setting: the runtime does not
know a run's played clips ahead.

    python benchmarks/acc_causes.py --database STORE --json CAUSES
    python benchmarks/proportional_bounds.py --database STORE --causes CAUSES --ratios 0,0 0.7,0.85

(0,0: the shipped bounds.) Prints skate (÷ raw), skid p95 (raw), the acceleration p99 ratio and jumps per second.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lock_sweep import lock_means  # noqa: E402

from engine.database.store import load_database  # noqa: E402
from engine.eval.scenario import load_scenario, scenario_paths  # noqa: E402
from engine.runtime.footlock import FootLockSettings  # noqa: E402

KEYS = ("foot_skate_cm_s", "raw_foot_skate_cm_s", "touchdown_skid_m_s", "raw_touchdown_skid_m_s", "acc_p99_ratio",
        "jumps_per_s")


def proportional_means(db, paths: list[Path], thresholds: dict[str, float], engage: float,
                       release: float) -> dict[str, float]:
    """Means over the scenarios with the bounds at (engage, release) x each scenario's raw p99 (0, 0: shipped)."""
    rows = []
    for path in paths:
        name = load_scenario(path).name
        if name not in thresholds:
            raise SystemExit(f"--causes has no threshold for scenario {name!r}: run acc_causes on the same scenarios")
        lock = (FootLockSettings(engage_decel=engage * thresholds[name], release_accel=release * thresholds[name])
                if engage > 0.0 else FootLockSettings())
        rows.append(lock_means(db, [path], lock))
    return {k: float(np.mean([r[k] for r in rows if r[k] is not None])) for k in KEYS}


def ratio_pair(text: str) -> tuple[float, float]:
    """One --ratios pair "A,B" as (engage, release): both 0 (the shipped bounds) or both > 0."""
    try:
        engage, release = (float(x) for x in text.split(","))
    except ValueError:
        raise SystemExit(f"--ratios {text!r}: expected A,B (two numbers)") from None
    if (engage, release) != (0.0, 0.0) and not (engage > 0.0 and release > 0.0):
        raise SystemExit("--ratios A,B: both 0 (shipped) or both > 0")
    return engage, release


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenarios or one file")
    parser.add_argument("--causes", required=True, help="benchmarks/acc_causes.py --json output of a shipped run")
    parser.add_argument("--ratios", nargs="+", default=["0,0", "0.7,0.85"],
                        help="A,B pairs: engage_decel and release_accel as fractions of the raw p99")
    args = parser.parse_args(argv)
    pairs = [(pair, *ratio_pair(pair)) for pair in args.ratios]  # (checked before the database is read)
    db = load_database(args.database)
    thresholds = {name: row["threshold"] for name, row in json.loads(Path(args.causes).read_text()).items()}
    paths = scenario_paths(args.scenarios)
    for pair, engage, release in pairs:
        m = proportional_means(db, paths, thresholds, engage, release)
        print(f"{pair}: skate ÷ raw {m['foot_skate_cm_s'] / m['raw_foot_skate_cm_s']:.3f}, skid p95 "
              f"{m['touchdown_skid_m_s']:.3f} (raw {m['raw_touchdown_skid_m_s']:.3f}), acc p99 ratio "
              f"{m['acc_p99_ratio']:.3f}, jumps/s {m['jumps_per_s']:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
