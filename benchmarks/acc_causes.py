"""Why the output's joint accelerations pass the raw clips' p99: each joint-frame above it, by cause.

For every scenario (fixed steps, shipped settings unless --set) the motion-matching run is repeated
three ways that play the same clips (the foot lock and swing lift only turn legs, so every choice is
the same; checked on `db_frame`): as shipped and with the foot lock off (the blend alone); the played
clip's own acceleration at the database frame played (times the playback rate squared) stands for content. Each joint-frame of the
shipped output above the raw played clips' acceleration p99 (the threshold of `acc_p99_ratio`) gets one
cause, the first that holds, in this order:

- "catch": a leg joint (knee, ankle, toe) while its foot lock engaged in the last 0.07 s;
- "release": a leg joint while its foot's release offset is over 1 cm;
- "lift": a leg joint while the swing lift raises its leg (over 1 mm);
- "lock (held)": a leg joint over the threshold only with the lock (the blend alone is under it);
- "clip": the played clip frame itself is over the threshold there (content, time warp);
- "jump": within 0.5 s after a jump (the inertialization's offsets decaying);
- "other".

It prints, per corpus, the share of the joint-frames above per cause and per joint group, the top
joints, the joint-frames above by the playback rate (time warping) of the frame, and the p99 ratios of the
three poses (so "lock off" tells what the leg IK adds):

    python benchmarks/acc_causes.py --database stores/bandai.npz --scenarios graphs/scenarios \
        [--set release_accel=25] [--character '{"time_warp": 0}'] [--gaits '{"run": 2.65}']
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from engine.database.store import load_database  # noqa: E402
from engine.eval import output_metrics as om  # noqa: E402
from engine.eval import quality as q  # noqa: E402
from engine.eval.acc_sources import joint_groups  # noqa: E402
from engine.eval.runner import run_scenario, steps  # noqa: E402
from engine.eval.scenario import ScriptedInput, load_scenario, scenario_paths  # noqa: E402
from engine.runtime.character import Character  # noqa: E402
from engine.runtime.footlock import _LOCKED, _OFFSET, FootLockSettings  # noqa: E402
from engine.runtime.intent import IntentSettings  # noqa: E402
from engine.runtime.settings import CharacterSettings  # noqa: E402
from lock_sweep import with_gait_speeds  # noqa: E402

CAUSES = ("catch", "release", "lift", "lock (held)", "clip", "jump", "other")
CATCH_S = 0.07
RELEASE_M = 0.01
LIFT_M = 0.001
JUMP_S = 0.5
RATE_EDGES = (0.95, 1.05, 1.15)  # playback-rate bins of the breakdown: slowed, about its own rate, faster, much faster
RATE_BINS = ("< 0.95", "0.95-1.05", "1.05-1.15", "> 1.15")


def _recorded_run(db, settings: CharacterSettings, scenario) -> tuple[Any, np.ndarray, np.ndarray, Character]:
    """One run, with each frame's foot-lock rows (K, W) and swing lifts (K,) after the update."""
    character = Character(db, settings=settings)
    locks, lifts = [], []
    update = character.update

    def recording_update(dt, inputs, policy=None):
        out = update(dt, inputs, policy=policy)
        locks.append(character._foot_lock.data.copy())
        lift = character._lift
        lifts.append(lift.state[:, 4].copy() if lift is not None else np.zeros(len(character._legs)))
        return out

    character.update = recording_update  # type: ignore[method-assign]
    record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, scenario.fps), db)
    return record, np.asarray(locks), np.asarray(lifts), character


def _metric_rates(record, fps: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(M,) per metric frame: the playback rate of the output frame at its centre (1 across a jump) and that
    frame's index."""
    t = np.asarray(record.t, dtype=np.float64)
    dt = np.diff(np.concatenate([[0.0], t]))
    rate = np.ones(len(t))
    rate[1:] = np.abs(np.diff(record.time)) / np.maximum(dt[1:], 1e-9)
    rate[1:][np.diff(record.range_index) != 0] = 1.0
    centre = t[0] + (np.arange(count) + 1.0) / fps
    n = np.clip(np.searchsorted(t, centre), 0, len(t) - 1)
    return rate[n], n


def _clip_accelerations(db, record, fps: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, J) per metric frame: the played clip's own joint accelerations at the database frame played
    there (within its range, at the database's rate), times the playback rate squared (time warping), and
    without it."""
    key = "bench.acc_causes.clip_acc"
    if key not in db._cache:
        world = q._world_positions(db)
        acc = np.zeros(world.shape[:2])
        for start, stop in np.asarray(db.ranges):
            if stop - start >= 3:
                acc[start + 1:stop - 1] = om.joint_accelerations(world[start:stop], fps)
                acc[start], acc[stop - 1] = acc[start + 1], acc[stop - 2]
        db._cache[key] = acc
    acc = db._cache[key]
    rate, n = _metric_rates(record, fps, count)
    own = acc[np.asarray(record.db_frame)[n]]
    return own * np.minimum(rate, 2.0)[:, None] ** 2, own


def _window(flags: np.ndarray, t: np.ndarray, fps: float, count: int) -> np.ndarray:
    """(M, ...) per metric frame: the flag held at any output frame inside its second difference's span."""
    start = t[0] + np.arange(count) / fps
    lo = np.searchsorted(t, start - 1e-9)
    hi = np.searchsorted(t, start + 2.0 / fps + 1e-9)
    csum = np.concatenate([np.zeros((1,) + flags.shape[1:]), np.cumsum(flags, axis=0)])
    return (csum[np.minimum(hi, len(t))] - csum[np.minimum(lo, len(t))]) > 0


def causes(db, settings: CharacterSettings, scenario) -> dict[str, Any]:
    """Counts of the shipped output's joint-frames above the raw p99 by cause, group and joint."""
    record, locks, lifts, character = _recorded_run(db, settings, scenario)
    off = CharacterSettings(**{**settings.__dict__, "foot_lock": FootLockSettings(enabled=False)})
    bare, _, _, _ = _recorded_run(db, off, scenario)
    if not np.array_equal(bare.db_frame, record.db_frame):
        raise SystemExit(f"{scenario.name}: the lock-off run played other frames; the comparison needs the same clips")
    fps = float(db.fps)
    t = np.asarray(record.t, dtype=np.float64)
    shipped = q.pose_positions(record.local_rotations, record.local_positions, db.skeleton.parents)
    blend = q.pose_positions(bare.local_rotations, bare.local_positions, db.skeleton.parents)
    acc = {name: om.joint_accelerations(om.resample_positions(t, p, fps), fps)
           for name, p in (("shipped", shipped), ("lock off", blend))}
    acc["clip"], acc["clip, own rate"] = _clip_accelerations(db, record, fps, acc["shipped"].shape[0])
    threshold = q.played_clip_figures(db, record.range_index, np.diff(np.concatenate([[0.0], t])))["acc_p99_m_s2"]
    m, joints = acc["shipped"].shape
    legs = character._legs
    locked = locks[:, :, _LOCKED] != 0.0
    engaged = np.zeros_like(locked)
    for k in range(locked.shape[1]):
        since = np.inf
        for n in range(len(t)):
            since = 0.0 if locked[n, k] and (n == 0 or not locked[n - 1, k]) else since + (t[n] - t[n - 1] if n else 0)
            engaged[n, k] = locked[n, k] and since <= CATCH_S
    released = np.linalg.norm(locks[:, :, _OFFSET:_OFFSET + 3], axis=-1) > RELEASE_M
    lifted = lifts > LIFT_M
    jumped = np.asarray(record.jumped, dtype=bool)
    last_jump = np.full(len(t), -np.inf)
    for n in range(len(t)):
        last_jump[n] = t[n] if jumped[n] else (last_jump[n - 1] if n else -np.inf)
    after_jump = (t - last_jump) <= JUMP_S
    w = {name: _window(f, t, fps, m) for name, f in (("catch", engaged), ("release", released), ("lift", lifted))}
    w_jump = _window(after_jump, t, fps, m)
    leg_of = np.full(joints, -1)
    for k, leg in enumerate(legs):
        for j in (leg.lower, *leg.below):
            leg_of[j] = k
    above = acc["shipped"] > threshold
    label = np.full((m, joints), "", dtype=object)
    for name in ("catch", "release", "lift"):
        for j in np.flatnonzero(leg_of >= 0):
            hit = above[:, j] & (label[:, j] == "") & w[name][:, leg_of[j]]
            label[hit, j] = name
    for j in np.flatnonzero(leg_of >= 0):
        hit = above[:, j] & (label[:, j] == "") & (acc["lock off"][:, j] <= threshold)
        label[hit, j] = "lock (held)"
    rest = above & (label == "")
    label[rest & (acc["clip"] > threshold)] = "clip"
    rest = above & (label == "")
    label[rest & w_jump[:, None]] = "jump"
    label[above & (label == "")] = "other"
    groups = np.asarray(joint_groups(db))
    names = db.skeleton.names
    rate_bin = np.digitize(_metric_rates(record, fps, m)[0], RATE_EDGES)
    return {
        "threshold": float(threshold), "joint_frames": int(above.size), "above": int(above.sum()),
        "p99": {name: float(np.quantile(a, 0.99)) for name, a in acc.items()},
        "cause": dict(Counter(label[above])),
        "group": dict(Counter(groups[np.nonzero(above)[1]])),
        "cause_group": dict(Counter(f"{c} / {g}" for c, g in zip(label[above], groups[np.nonzero(above)[1]]))),
        "joint": dict(Counter(names[j] for j in np.nonzero(above)[1])),
        # per cause, the joint-frames that are above with the foot lock off too (the lock did not add them)
        "above_lock_off": dict(Counter(label[above & (acc["lock off"] > threshold)])),
        "clip_above": int((acc["clip"] > threshold).sum()), "lock_off_above": int((acc["lock off"] > threshold).sum()),
        # per playback-rate bin: joint-frames, and those above (time warping scales a clip's accelerations by rate²)
        "rate_frames": {b: int((rate_bin == i).sum()) * joints for i, b in enumerate(RATE_BINS)},
        "rate_above": {b: int(above[rate_bin == i].sum()) for i, b in enumerate(RATE_BINS)},
    }


def _table(rows: dict[str, dict[str, Any]]) -> str:
    total = sum(r["above"] for r in rows.values())
    lines = [f"joint-frames above the raw p99: {total} of {sum(r['joint_frames'] for r in rows.values())}"]
    for key in ("cause", "group", "cause_group", "joint", "above_lock_off"):
        counts: Counter = Counter()
        for r in rows.values():
            counts.update(r[key])
        top = counts.most_common(12 if key != "cause" else None)
        lines.append(f"{key}: " + ", ".join(f"{k} {100.0 * v / max(total, 1):.0f} %" for k, v in top))
    frames = {b: sum(r["rate_frames"][b] for r in rows.values()) for b in RATE_BINS}
    above = {b: sum(r["rate_above"][b] for r in rows.values()) for b in RATE_BINS}
    share = {b: 100.0 * frames[b] / max(sum(frames.values()), 1) for b in RATE_BINS}
    lines.append("playback rate: " + ", ".join(
        f"{b} {share[b]:.0f} % of frames, {100.0 * above[b] / max(total, 1):.0f} % of above "
        f"({100.0 * above[b] / max(frames[b], 1):.1f} % of its own)" for b in RATE_BINS))
    ratio = {name: np.mean([r["p99"][name] / r["threshold"] for r in rows.values()]) for name in ("shipped", "lock off", "clip", "clip, own rate")}
    lines.append("mean p99 / raw p99: " + ", ".join(f"{k} {v:.3f}" for k, v in ratio.items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", nargs="+", default=["graphs/scenarios"])
    parser.add_argument("--set", action="append", default=[], help="foot_lock field=value (repeatable)")
    parser.add_argument("--character", default="{}",
                        help="JSON object of other CharacterSettings fields (e.g. time_warp)")
    parser.add_argument("--gaits", default="{}",
                        help='JSON object of gait forward speeds in m/s (e.g. {"run": 2.65}; benchmarks/lock_sweep.py)')
    parser.add_argument("--json", help="write the per-scenario counts here")
    args = parser.parse_args(argv)
    db = load_database(args.database)
    lock = {}
    for item in args.set:
        key, value = item.split("=", 1)
        lock[key] = type(getattr(FootLockSettings(), key))(json.loads(value))
    intent = with_gait_speeds(IntentSettings.from_database(db), json.loads(args.gaits))
    settings = CharacterSettings(intent=intent, foot_lock=FootLockSettings(**lock), **json.loads(args.character))
    paths = [path for s in args.scenarios for path in scenario_paths(s)]
    rows = {}
    for path in paths:
        scenario = load_scenario(path)
        rows[scenario.name] = causes(db, settings, scenario)
        r = rows[scenario.name]
        print(f"{scenario.name}: p99 ratio {r['p99']['shipped'] / r['threshold']:.3f} (lock off "
              f"{r['p99']['lock off'] / r['threshold']:.3f}, clip {r['p99']['clip'] / r['threshold']:.3f}); "
              + ", ".join(f"{k} {v}" for k, v in sorted(r["cause"].items(), key=lambda x: -x[1])), flush=True)
    print(_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
