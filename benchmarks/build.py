"""Database build speed and store size on the Bandai Namco manifest (~80,000 frames with mirroring).

    python benchmarks/build.py [--manifest graphs/databases/bandai.yaml] [--repeats N] [--json OUT]

BVH parsing is timed on its own and excluded from the headline: the build is timed with every source
clip already parsed (build_database's `cache`). The in-process peer is the same per-frame work done
clip by clip (FK inside `extract_root` plus a second FK for the features, per-clip velocities, features
and contacts), i.e. the straightforward unbatched pipeline. Times are the median of N runs.
Goal (issue 3): >= 20,000 frames/s end to end after BVH parsing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from engine.database.build import build_database  # noqa: E402
from engine.database.features import raw_features  # noqa: E402
from engine.database.manifest import load_manifest  # noqa: E402
from engine.database.model import MotionDatabase  # noqa: E402
from engine.database.sources import load_source, prepare, resolve  # noqa: E402
from timing import median_seconds  # noqa: E402

DEFAULT_MANIFEST = REPO / "graphs" / "databases" / "bandai.yaml"


def mocap_root() -> Path:
    return Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO.parent / "shared" / "data" / "mocap"))


def parse_all(manifest) -> tuple[dict, float]:
    """Parse every source once; (cache for build_database, seconds)."""
    cache: dict = {}
    start = time.perf_counter()
    for ref in resolve(manifest):
        load_source(manifest, ref, cache)
    return cache, time.perf_counter() - start


def per_clip_reference(manifest, cache: dict, db: MotionDatabase) -> int:
    """The unbatched pipeline: root, FK, velocities, features and contacts clip by clip. Returns frames."""
    from engine.motion.contacts import foot_contacts
    from engine.motion.kinematics import linear_velocities
    from engine.motion.mirror import mirror_clip
    from engine.motion.root import extract_root

    roles = db.header["roles"]
    skeleton = db.skeleton
    layout = db.feature_layout
    feet = [skeleton.index(roles[r]) for r in ("left_foot", "left_toe", "right_foot", "right_toe") if r in roles]
    frames = 0
    for ref in resolve(manifest):
        clip, digest = load_source(manifest, ref, cache)
        source = prepare(manifest, ref, clip, digest)
        entry = manifest.clips[ref.entry]
        variants = {"none": [source.clip], "mirrored": [mirror_clip(source.clip)],
                    "both": [source.clip, mirror_clip(source.clip)]}[entry.mirror]
        for c in variants:
            root = extract_root(c, roles)
            _, pos = c.global_transforms()
            vel = {c2.bone: linear_velocities(pos[:, skeleton.index(c2.bone)], c.fps)
                   for c2 in layout.channels if c2.kind == "bone_velocity"}
            raw_features(layout, skeleton, fps=c.fps, ranges=np.array([[0, c.num_frames]]), global_positions=pos,
                         bone_velocities=vel, root_positions=root.positions, root_rotations=root.rotations,
                         root_directions=root.directions, root_velocities=root.velocities)
            foot_contacts(pos[:, feet], c.fps)
            frames += c.num_frames
    return frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manifest", default=str(DEFAULT_MANIFEST), help="manifest to build (default: Bandai)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per measurement (median), default 3")
    parser.add_argument("--json", metavar="OUT", help="write the figures as JSON to OUT")
    args = parser.parse_args(argv)
    command = "python benchmarks/build.py " + " ".join(argv if argv is not None else sys.argv[1:])
    print(f"$ {command.strip()}")
    if Path(args.manifest).resolve() == DEFAULT_MANIFEST.resolve() and not mocap_root().is_dir():
        print(f"skipped: real mocap not found at {mocap_root()}")
        return 0

    manifest = load_manifest(args.manifest)
    cache, parse_s = parse_all(manifest)
    db = build_database(manifest, cache=cache)  # warm-up (imports, first-touch allocations)
    frames = db.num_frames
    build_s = median_seconds(lambda: build_database(manifest, cache=cache), args.repeats)
    reference_s = median_seconds(lambda: per_clip_reference(manifest, cache, db), max(1, args.repeats - 1))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "db.npz"
        save_s = median_seconds(lambda: db.save(path), args.repeats)
        load_s = median_seconds(lambda: MotionDatabase.load(path), args.repeats)
        stored = path.stat().st_size
    source_frames = sum(c.num_frames for c, _ in cache.values())
    figures = {
        "manifest": str(args.manifest),
        "frames": frames,
        "ranges": db.num_ranges,
        "features": db.num_features,
        "parse_s": parse_s,
        "parse_frames_per_s": source_frames / parse_s,
        "build_s": build_s,
        "frames_per_s": frames / build_s,
        "per_clip_reference_frames_per_s": frames / reference_s,
        "speedup_vs_per_clip": reference_s / build_s,
        "end_to_end_with_parsing_frames_per_s": frames / (build_s + parse_s),
        "store_bytes": stored,
        "bytes_per_frame": stored / frames,
        "save_s": save_s,
        "load_s": load_s,
    }
    print(f"database: {frames} frames in {db.num_ranges} ranges, {db.num_features} features, {db.skeleton.num_joints} joints")
    print(f"BVH parsing (excluded): {parse_s:.2f} s for {source_frames} source frames "
          f"({figures['parse_frames_per_s']:,.0f} frames/s)")
    print(f"build after parsing:    {build_s:.2f} s = {figures['frames_per_s']:,.0f} frames/s (goal >= 20,000)")
    print(f"per-clip reference:     {reference_s:.2f} s = {figures['per_clip_reference_frames_per_s']:,.0f} frames/s "
          f"-> batched build is {figures['speedup_vs_per_clip']:.2f}x")
    print(f"with parsing:           {figures['end_to_end_with_parsing_frames_per_s']:,.0f} frames/s")
    print(f"store: {stored:,} bytes = {figures['bytes_per_frame']:.0f} bytes/frame; save {save_s:.2f} s, load {load_s:.2f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
