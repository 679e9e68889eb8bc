"""How `IntentSettings.from_database` reads a store's gait speeds, and why (docs/quality.md, "Acceleration on one
style, tenth pass"): the gaits it reads, each clip's forward-moving frames and their median speed, and the
fixed points of its two-cluster k-medians from a grid of starts with their total absolute deviation (the lowest
is the k-medians' own optimum; a store whose starts all reach one fixed point has a clear walk / run split).

    python benchmarks/gait_clusters.py --database stores/bandai-normal.npz
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from engine.database.store import load_database  # noqa: E402
from engine.runtime.intent import IntentSettings, moving_frames, two_medians  # noqa: E402

STARTS = ((5, 10, 25, 35, 50), (60, 75, 90, 95, 97, 99))  # percentiles of the low and the high cluster's start
EXPLORE_ITERATIONS = 100  # this exploration's own cap on `two_medians`' rounds (from_database stops at 20)


def k_medians(speeds: np.ndarray, lo: float, hi: float) -> tuple[float, float, float]:
    """`from_database`'s two-cluster k-medians (intent.two_medians) from (lo, hi), run up to
    EXPLORE_ITERATIONS rounds: its fixed point and total absolute deviation."""
    lo, hi = two_medians(speeds, lo, hi, iterations=EXPLORE_ITERATIONS)
    split = speeds < 0.5 * (lo + hi)
    return lo, hi, float(np.abs(speeds[split] - lo).sum() + np.abs(speeds[~split] - hi).sum())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--database", required=True)
    args = parser.parse_args(argv)
    db = load_database(args.database)
    gaits = IntentSettings.from_database(db).gaits
    print("gaits read (forward m/s): " + ", ".join(f"{k} {g.forward:.2f}" for k, g in gaits.items()))
    speed, forward, _, _ = moving_frames(db)  # (the frames from_database clusters)
    print(f"forward-moving frames: {int(forward.sum())}")
    for i, (start, stop) in enumerate(np.asarray(db.ranges)):
        moving = forward[start:stop]
        median = f"{np.median(speed[start:stop][moving]):.2f} m/s" if moving.any() else "-"
        print(f"  {db.range_names[i]}: {stop - start} frames, {int(moving.sum())} forward, median {median}")
    fwd = speed[forward]
    points = {}
    for a in STARTS[0]:
        for b in STARTS[1]:
            lo, hi, deviation = k_medians(fwd, *np.percentile(fwd, [a, b]))
            points.setdefault((round(lo, 2), round(hi, 2)), (deviation, []))[1].append(f"{a}/{b}")
    for (lo, hi), (deviation, starts) in sorted(points.items(), key=lambda item: item[1][0]):
        print(f"fixed point walk {lo:.2f} / run {hi:.2f} m/s: deviation {deviation:.1f}, from {len(starts)} starts")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
