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

from engine.core import quat  # noqa: E402
from engine.database.store import load_database  # noqa: E402
from engine.runtime.intent import IntentSettings  # noqa: E402

STARTS = ((5, 10, 25, 35, 50), (60, 75, 90, 95, 97, 99))  # percentiles of the low and the high cluster's start


def forward_speeds(db) -> tuple[np.ndarray, np.ndarray]:
    """(N,) ground speed of every database frame in its own root frame, and (N,) whether it moves forward
    (the selection `from_database` clusters: over 0.3 m/s, forward within about 37°)."""
    velocity = quat.inv_rotate(np.asarray(db.root_rotations, dtype=np.float64),
                               np.asarray(db.root_velocities, dtype=np.float64))
    speed = np.hypot(velocity[:, 0], velocity[:, 2])
    return speed, (speed > 0.3) & (velocity[:, 2] > 0.8 * speed)


def k_medians(speeds: np.ndarray, lo: float, hi: float) -> tuple[float, float, float]:
    """The two-cluster k-medians of `from_database` from (lo, hi): its fixed point and total absolute deviation."""
    for _ in range(100):
        split = speeds < 0.5 * (lo + hi)
        if split.all() or not split.any():
            break
        new = float(np.median(speeds[split])), float(np.median(speeds[~split]))
        if new == (lo, hi):
            break
        lo, hi = new
    split = speeds < 0.5 * (lo + hi)
    return lo, hi, float(np.abs(speeds[split] - lo).sum() + np.abs(speeds[~split] - hi).sum())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--database", required=True)
    args = parser.parse_args(argv)
    db = load_database(args.database)
    gaits = IntentSettings.from_database(db).gaits
    print("gaits read (forward m/s): " + ", ".join(f"{k} {g.forward:.2f}" for k, g in gaits.items()))
    speed, forward = forward_speeds(db)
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
