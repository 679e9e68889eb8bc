"""Per-update cost of one motion-matched character at 60 Hz (search every 0.1 s) on the real database.

    python benchmarks/character.py [--database DB.npz|MANIFEST.yaml] [--seconds 30] [--repeats 3] [--json OUT]

Prints mean / p50 / p99 µs per `Character.update` (best of `--repeats` runs) for the default settings
(bvh search, compiled pose kernel when numba is installed) and, measured in the same run, peers: the
brute-force search backend
and the pure-numpy pose pipeline. Goal (issue 5): mean ≤ 150 µs, p99 ≤ 1 ms on the real Bandai database.
`--json OUT` writes `mean_us`, `p99_us` (default settings) and the peers' figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def measure(db, settings, inputs, warmup: int = 120) -> np.ndarray:
    """Seconds per update over the input sequence, after `warmup` untimed frames."""
    from engine.runtime.character import Character
    from timing import update_seconds

    return update_seconds(Character(db, settings=settings), inputs, warmup)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", default=str(REPO / "graphs" / "databases" / "bandai.yaml"),
                        help="database store (.npz) or manifest (.yaml); default: the Bandai manifest")
    parser.add_argument("--seconds", type=float, default=30.0, help="seconds of random-stick input to time")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--repeats", type=int, default=3, help="runs per variant; the one with the lowest mean counts")
    args = parser.parse_args(argv)

    from engine.cli.cmd_run import character_settings, load_database
    from engine.eval.scenario import ScriptedInput, load_scenario

    db = load_database(args.database)
    script = ScriptedInput(load_scenario(REPO / "graphs" / "scenarios" / "random_60s.yaml"))
    frames = int(args.seconds * 60) + 120
    inputs = [script.at(((i + 0.5) / 60) % script.duration).inputs for i in range(frames)]
    base = character_settings(db)
    variants = {
        "default": base,
        "brute_search": replace(base, search_backend="brute"),
        "numpy_pose": replace(base, pose_kernel="numpy"),
    }
    results = {}
    print(f"character update, {db.num_frames} frames in the database, {args.seconds:g} s at 60 Hz")
    print(f"{'variant':<14}{'mean µs':>10}{'p50 µs':>10}{'p99 µs':>10}{'max µs':>10}{'vs default':>12}")
    for name, settings in variants.items():
        # Best of three runs (by mean): the timings of a shared machine only ever err upward.
        t = min((measure(db, settings, inputs) * 1e6 for _ in range(args.repeats)), key=np.mean)
        results[name] = {"mean_us": float(t.mean()), "p50_us": float(np.percentile(t, 50)),
                         "p99_us": float(np.percentile(t, 99)), "max_us": float(t.max())}
    for name, r in results.items():
        ratio = r["mean_us"] / results["default"]["mean_us"]
        print(f"{name:<14}{r['mean_us']:>10.1f}{r['p50_us']:>10.1f}{r['p99_us']:>10.1f}{r['max_us']:>10.1f}{ratio:>11.2f}x")
    out = {"mean_us": results["default"]["mean_us"], "p99_us": results["default"]["p99_us"],
           "frames": db.num_frames, "variants": results}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
