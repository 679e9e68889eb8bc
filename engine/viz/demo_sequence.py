"""The interim demo performance: procedural clips stitched into one scripted run, written as a run
directory with BVH, glTF and the viewer page."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.core import quat
from engine.motion.bvh import save_bvh
from engine.motion.clip import Clip
from engine.motion.resample import trim_clip
from engine.motion.root import extract_root
from engine.motion.synth import CLIP_NAMES, generate_clip
from engine.motion.synth.quality import foot_skate
from engine.motion.synth.sequence import stitch_clips
from engine.viz.demo_database import demo_database
from engine.viz.gltf import save_glb
from engine.viz.rundir import write_run_dir
from engine.viz.viewer import write_viewer

CUT_SEARCH_S = 0.6
"""Seconds around a segment's scripted start searched for the best-matching pose to cut to."""
TRAJECTORY_TIMES = (1 / 3, 2 / 3, 1.0)
"""Seconds ahead of each frame at which the scripted path is drawn as the desired trajectory."""


@dataclass(frozen=True)
class Segment:
    """One piece of the script: seconds [start, stop) of a procedural clip, shown as `state`."""

    clip: str
    start: float
    stop: float
    state: str


SCRIPT: tuple[Segment, ...] = (
    Segment("idle", 0.0, 1.5, "idle"),
    Segment("wave", 0.0, 4.0, "idle"),
    Segment("walk_start", 0.0, 2.5, "walk"),
    Segment("walk_forward", 0.6, 2.6, "walk"),
    Segment("walk_turn_left_wide", 0.0, 3.0, "walk"),
    Segment("crouch_walk", 0.5, 3.5, "crouch"),
    Segment("walk_turn_right_tight", 0.5, 2.5, "walk"),
    Segment("run_start", 1.2, 4.0, "run"),
    Segment("run_turn_right_tight", 0.0, 2.5, "run"),
    Segment("run_stop", 0.0, 4.0, "run"),
)
"""Ordered so that neighbouring segments share a stance (cuts between standing poses with different
foot placements would slide the feet while the seam is inertialized)."""


@dataclass(frozen=True)
class DemoResult:
    out: Path
    files: tuple[Path, ...]
    metrics: dict
    summary: tuple[str, ...]


def run_demo(out: str | Path, *, fps: float = 60.0, script: tuple[Segment, ...] = SCRIPT, cache: bool = True) -> DemoResult:
    """Generate every procedural clip, measure it, build (or load the cached) demo database, play
    `script` and write the run directory `out`."""
    out = Path(out)
    demo_db = demo_database(cache=cache)
    db = demo_db.db
    started = time.perf_counter()
    library = {name: generate_clip(name, fps=fps) for name in CLIP_NAMES}
    generation_s = time.perf_counter() - started
    skates = {name: foot_skate(clip) for name, clip in library.items()}
    generated_frames = sum(c.num_frames for c in library.values())

    pieces = _cut_pieces(library, script, fps)
    performance, ranges = stitch_clips(pieces)
    performance = performance.with_motion(performance.local_rotations, performance.local_positions, name="demo")
    arrays, events = _run_arrays(performance, ranges, script)

    root = arrays["root_positions"]
    step = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1)
    states = [s.state for s in script]
    visited = [st for i, st in enumerate(states) if i == 0 or st != states[i - 1]]
    metrics = {
        "kind": "interim procedural demo (scripted clip sequence; no state graph or search yet)",
        "fps": fps,
        "frames": performance.num_frames,
        "duration_s": performance.duration,
        "distance_m": float(step.sum()),
        "mean_speed_m_s": float(step.sum() / max(performance.duration, 1e-9)),
        "states_visited": visited,
        "segments": len(script),
        "cuts": len(script) - 1,
        "generated_clips": len(library),
        "generated_frames": generated_frames,
        "generation_s": generation_s,
        "database": {
            "frames": db.num_frames,
            "ranges": db.num_ranges,
            "tags": len(db.tag_names),
            "features": db.num_features,
            "from_cache": demo_db.from_cache,
            "seconds": demo_db.seconds,
        },
        "foot_skate_cm_s": {
            "generated_mean": float(np.mean(list(skates.values()))),
            "generated_max": float(max(skates.values())),
            "performance": foot_skate(performance),
        },
    }
    out.mkdir(parents=True, exist_ok=True)
    write_run_dir(out, arrays, events, metrics)
    bvh = out / "motion.bvh"
    save_bvh(performance, bvh)
    glb = save_glb([performance, *(library[n] for n in CLIP_NAMES)], out / "motion.glb")
    page = write_viewer(out, title="statematch demo")
    summary = (
        f"generated {len(library)} procedural clips ({generated_frames} frames, "
        f"{generated_frames / fps:.1f} s of motion) in {generation_s:.2f} s",
        f"foot skate of the generated clips: mean {metrics['foot_skate_cm_s']['generated_mean']:.3f} cm/s, "
        f"max {metrics['foot_skate_cm_s']['generated_max']:.3f} cm/s",
        f"performance: {len(script)} segments, {performance.num_frames} frames ({performance.duration:.1f} s), "
        f"{metrics['distance_m']:.1f} m travelled, states {' -> '.join(visited)}",
        f"foot skate of the performance (cuts inertialized): {metrics['foot_skate_cm_s']['performance']:.2f} cm/s",
        f"demo database: {db.num_frames} frames in {db.num_ranges} ranges, {len(db.tag_names)} tags, "
        f"{db.num_features}-D features, "
        + (f"loaded from the cache in {demo_db.seconds:.2f} s" if demo_db.from_cache
           else f"built in {demo_db.seconds:.2f} s" + (f" (cached at {demo_db.path})" if demo_db.path else "")),
    )
    files = (bvh, glb, out / "frames.npz", out / "events.jsonl", out / "metrics.json", page)
    return DemoResult(out, files, metrics, summary)


def _pose_features(clip: Clip) -> np.ndarray:
    """(F, D) foot and hand positions in the root frame plus their velocities (scaled to metres per 0.1 s)."""
    root = extract_root(clip)
    names = ("LeftFoot", "RightFoot", "LeftToe", "RightToe", "LeftHand", "RightHand", "Hips")
    g = clip.global_positions()[:, [clip.skeleton.index(n) for n in names]]
    local = quat.inv_rotate(root.rotations[:, None], g - root.positions[:, None])
    velocity = np.gradient(local, axis=0) * clip.fps * 0.1
    return np.concatenate([local.reshape(len(g), -1), velocity.reshape(len(g), -1)], axis=1)


def _cut_pieces(library: dict[str, Clip], script: tuple[Segment, ...], fps: float) -> list[Clip]:
    """Trim each scripted segment, moving its start (by up to CUT_SEARCH_S) to the frame whose pose best
    matches the end of the previous piece: a cut at a matching gait phase barely needs blending."""
    pieces: list[Clip] = []
    for seg in script:
        clip = library[seg.clip]
        start, length = int(round(seg.start * fps)), int(round((seg.stop - seg.start) * fps))
        if pieces:
            window = int(round(CUT_SEARCH_S * fps))
            lo, hi = max(start - window, 0), min(start + window, clip.num_frames - length)
            if hi > lo:
                target = _pose_features(pieces[-1])[-1]
                costs = np.sum((_pose_features(clip)[lo : hi + 1] - target) ** 2, axis=1)
                start = lo + int(np.argmin(costs))
        pieces.append(trim_clip(clip, start, min(start + length, clip.num_frames)))
    return pieces


def _run_arrays(clip: Clip, ranges: np.ndarray, script: tuple[Segment, ...]) -> tuple[dict, list[dict]]:
    """The run-directory arrays and events of a stitched performance."""
    n = clip.num_frames
    t = np.arange(n) / clip.fps
    root = extract_root(clip)
    segment = np.zeros(n, dtype=np.int32)
    for i, (a, b) in enumerate(ranges):
        segment[a:b] = i
    state = np.array([script[i].state for i in segment])
    ahead = np.clip(np.arange(n)[:, None] + np.round(np.array(TRAJECTORY_TIMES) * clip.fps).astype(int), 0, n - 1)
    cuts = np.zeros(n, dtype=bool)
    cuts[ranges[1:, 0]] = True
    arrays = {
        "t": t,
        "joint_names": np.array(clip.skeleton.names),
        "parents": clip.skeleton.parents,
        "global_positions": clip.global_positions().astype(np.float32),
        "root_positions": root.positions,
        "root_yaw": quat.yaw(root.rotations),
        "desired_trajectory": root.positions[ahead],
        "range_index": segment,
        "state": state,
        "searched": cuts,
        "jumped": cuts,
    }
    events: list[dict] = []
    for i, (a, _) in enumerate(ranges):
        seg = script[i]
        if i == 0 or script[i - 1].state != seg.state:
            if i:
                events.append({"t": float(t[a]), "frame": int(a), "type": "state_exited", "state": script[i - 1].state})
            events.append({"t": float(t[a]), "frame": int(a), "type": "state_entered", "state": seg.state})
        if i:
            events.append({"t": float(t[a]), "frame": int(a), "type": "jump", "clip": seg.clip})
        if seg.clip == "wave":
            for offset, kind, extra in ((0.0, "montage_started", {}), (2.0, "notify", {"name": "wave_peak"}),
                                        (seg.stop - seg.start, "montage_ended", {})):
                f = min(int(a + round(offset * clip.fps)), n - 1)
                events.append({"t": float(t[f]), "frame": f, "type": kind, "montage": "wave", **extra})
    events.sort(key=lambda e: e["t"])
    return arrays, events
