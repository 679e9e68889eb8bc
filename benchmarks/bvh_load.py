"""BVH load speed: `load_bvh` vs a plain per-line pure-Python parser, on the two LaFAN1 takes.

    python benchmarks/bvh_load.py [--repeats N] [--json OUT]

Both parsers produce the same thing (metres, quaternions (w, x, y, z) per joint and frame); the
reference is checked against ours before timing so the ratio compares equal work. Times are the
median of N runs measured in this process. Goal (issue 2): >= 5x the baseline, < 0.5 s for 7,184 frames.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from engine.motion.bvh import load_bvh  # noqa: E402
from timing import median_seconds  # noqa: E402

TAKES = ("lafan1-bvhtools-nc/test.bvh", "lafan1-bvhtools-nc/test2.bvh")


def mocap_root() -> Path:
    return Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO.parent / "shared" / "data" / "mocap"))


# ------------------------------------------------------------------------------------------ reference


def _axis_quat(axis: str, degrees: float) -> tuple[float, float, float, float]:
    half = math.radians(degrees) * 0.5
    s, c = math.sin(half), math.cos(half)
    return (c, s, 0.0, 0.0) if axis == "x" else (c, 0.0, s, 0.0) if axis == "y" else (c, 0.0, 0.0, s)


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def reference_load(path: Path, scale: float = 0.01):
    """Straightforward per-line parser: hierarchy, then float() per value and per-frame Euler -> quat.

    Returns (rotations, positions) as nested lists [frame][joint] of 4- and 3-tuples (absolute
    translation channels; the LaFAN1 takes need nothing else).
    """
    joints = []  # (offset, channels)
    stack = []
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        parts = lines[i].split()
        i += 1
        if not parts:
            continue
        key = parts[0].upper()
        if key in ("ROOT", "JOINT"):
            joints.append([None, []])
            stack.append(len(joints) - 1)
        elif key == "END":
            stack.append(None)
        elif key == "OFFSET" and stack[-1] is not None:
            joints[stack[-1]][0] = tuple(float(v) * scale for v in parts[1:4])
        elif key == "CHANNELS":
            joints[stack[-1]][1] = [c.lower() for c in parts[2:]]
        elif key == "}":
            stack.pop()
        elif key == "MOTION":
            break
    i += 2  # Frames:, Frame Time:
    rotations, positions = [], []
    for line in lines[i:]:
        values = [float(v) for v in line.split()]
        if not values:
            continue
        frame_rot, frame_pos = [], []
        k = 0
        for offset, channels in joints:
            pos = list(offset)
            q = (1.0, 0.0, 0.0, 0.0)
            for ch in channels:
                if ch.endswith("position"):
                    pos["xyz".index(ch[0])] = values[k] * scale
                else:
                    q = _qmul(q, _axis_quat(ch[0], values[k]))
                k += 1
            frame_rot.append(q)
            frame_pos.append(tuple(pos))
        rotations.append(frame_rot)
        positions.append(frame_pos)
    return rotations, positions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per parser and file (median is reported)")
    parser.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    args = parser.parse_args(argv)

    root = mocap_root()
    paths = [root / t for t in TAKES]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        print(f"mocap files not found: {', '.join(missing)} (set STATEMATCH_MOCAP_DIR)", file=sys.stderr)
        return 2

    rows = []
    for path in paths:
        clip = load_bvh(path)
        rot, pos = reference_load(path)
        # Same work, same answer: the reference must agree with ours before its time means anything.
        ref_rot, ref_pos = np.array(rot), np.array(pos)
        assert ref_rot.shape == clip.local_rotations.shape
        assert np.allclose(np.abs(np.sum(ref_rot * clip.local_rotations, axis=-1)), 1.0, atol=1e-9)
        assert np.allclose(ref_pos, clip.local_positions, atol=1e-9)
        ours = median_seconds(lambda: load_bvh(path), args.repeats)
        base = median_seconds(lambda: reference_load(path), max(1, min(args.repeats, 3)))
        rows.append({"file": str(path.relative_to(root)), "frames": clip.num_frames, "seconds": ours,
                     "baseline_seconds": base, "speedup": base / ours})

    print(f"{'file':34s} {'frames':>7s} {'ours s':>8s} {'frames/s':>10s} {'base s':>8s} {'frames/s':>10s} {'speedup':>8s}")
    for r in rows:
        print(f"{r['file']:34s} {r['frames']:7d} {r['seconds']:8.3f} {r['frames'] / r['seconds']:10.0f} "
              f"{r['baseline_seconds']:8.3f} {r['frames'] / r['baseline_seconds']:10.0f} {r['speedup']:7.1f}x")
    frames = sum(r["frames"] for r in rows)
    ours_total = sum(r["seconds"] for r in rows)
    base_total = sum(r["baseline_seconds"] for r in rows)
    largest = max(rows, key=lambda r: r["frames"])
    summary = {
        "frames_per_s": frames / ours_total,
        "baseline_frames_per_s": frames / base_total,
        "speedup": base_total / ours_total,
        "seconds_largest": largest["seconds"],
        "repeats": args.repeats,
        "files": rows,
    }
    print(f"total: {summary['frames_per_s']:.0f} frames/s vs baseline {summary['baseline_frames_per_s']:.0f} "
          f"frames/s -> {summary['speedup']:.1f}x (goal >= 5x); {largest['frames']}-frame take "
          f"{largest['seconds']:.3f} s (goal < 0.5 s)")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
