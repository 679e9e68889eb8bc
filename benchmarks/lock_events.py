"""How large the foot lock's catches and releases are, and whether the blend after a jump is where the
acceleration p99 comes from (docs/quality.md, "Acceleration on one style, tenth pass"). Per store, over the
scenarios (fixed steps, shipped settings): locks per second; the lock's own glide speed the frame a foot is
caught; the release offset (lock to animated foot) and its velocity the frame it is let go, and the share of
releases `release_accel` slowed; then, with the foot lock off (the blend alone), the share of all metric frames
within 0.1 s after a jump and the share of the joint-frames above the raw p99 there (equal shares: the blend
is no more likely to cross than any other frame).

    python benchmarks/lock_events.py --database stores/bandai-normal.npz --scenarios graphs/scenarios
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from acc_causes import _recorded_run, _window  # noqa: E402

from engine.database.store import load_database  # noqa: E402
from engine.eval import output_metrics as om  # noqa: E402
from engine.eval import quality as q  # noqa: E402
from engine.eval.scenario import load_scenario, scenario_paths  # noqa: E402
from engine.runtime.footlock import _GLIDE, _LOCKED, _OFFSET, _RELEASE_RATE, _VELOCITY, FootLockSettings  # noqa: E402
from engine.runtime.intent import IntentSettings  # noqa: E402
from engine.runtime.settings import CharacterSettings  # noqa: E402

AFTER_JUMP_S = 0.1


def _events(locks: np.ndarray) -> dict[str, list[float]]:
    """Per lock row series (T, K, W): the glide speed at each catch, offset and velocity at each release, and
    whether the release runs on a slowed spring of its own."""
    out: dict[str, list[float]] = {"glide": [], "offset": [], "velocity": [], "slowed": []}
    locked = locks[:, :, _LOCKED] != 0.0
    for k in range(locked.shape[1]):
        on = np.flatnonzero(locked[1:, k] & ~locked[:-1, k]) + 1
        off = np.flatnonzero(~locked[1:, k] & locked[:-1, k]) + 1
        out["glide"] += list(np.hypot(locks[on, k, _GLIDE], locks[on, k, _GLIDE + 1]))
        out["offset"] += list(np.linalg.norm(locks[off, k, _OFFSET:_OFFSET + 3], axis=-1))
        out["velocity"] += list(np.linalg.norm(locks[off, k, _VELOCITY:_VELOCITY + 3], axis=-1))
        out["slowed"] += list(locks[off, k, _RELEASE_RATE] > 0.0)
    return out


def _after_jump_shares(db, record) -> tuple[int, int, int, int]:
    """(metric frames, of them within AFTER_JUMP_S after a jump, joint-frames above the raw p99, of them there)."""
    fps = float(db.fps)
    t = np.asarray(record.t, dtype=np.float64)
    positions = q.pose_positions(record.local_rotations, record.local_positions, db.skeleton.parents)
    acc = om.joint_accelerations(om.resample_positions(t, positions, fps), fps)
    threshold = q.played_clip_figures(db, record.range_index, np.diff(np.concatenate([[0.0], t])))["acc_p99_m_s2"]
    jumped = np.asarray(record.jumped, dtype=bool)
    last = np.maximum.accumulate(np.where(jumped, t, -np.inf))
    near = _window((t - last) <= AFTER_JUMP_S, t, fps, acc.shape[0])
    above = acc > threshold
    return acc.shape[0], int(near.sum()), int(above.sum()), int(above[near].sum())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", nargs="+", default=["graphs/scenarios"])
    args = parser.parse_args(argv)
    db = load_database(args.database)
    settings = CharacterSettings(intent=IntentSettings.from_database(db))
    off = replace(settings, foot_lock=FootLockSettings(enabled=False))
    events: dict[str, list[float]] = {"glide": [], "offset": [], "velocity": [], "slowed": []}
    seconds, shares = 0.0, np.zeros(4, dtype=np.int64)
    for path in (p for s in args.scenarios for p in scenario_paths(s)):
        scenario = load_scenario(path)
        record, locks, _, _ = _recorded_run(db, settings, scenario)
        seconds += float(record.t[-1] - record.t[0])
        for key, values in _events(locks).items():
            events[key] += values
        bare, _, _, _ = _recorded_run(db, off, scenario)
        shares += np.asarray(_after_jump_shares(db, bare))
    glide, offset, velocity = (np.asarray(events[k]) for k in ("glide", "offset", "velocity"))
    print(f"locks {len(glide) / max(seconds, 1e-9):.2f} /s; catch glide m/s p50 / p90 "
          f"{np.percentile(glide, 50):.2f} / {np.percentile(glide, 90):.2f}")
    print(f"releases {len(offset)}: offset m p50 / p90 "
          f"{np.percentile(offset, 50):.3f} / {np.percentile(offset, 90):.3f}, "
          f"velocity m/s p50 / p90 {np.percentile(velocity, 50):.2f} / {np.percentile(velocity, 90):.2f}, "
          f"slowed by release_accel {100.0 * np.mean(events['slowed']):.0f} %")
    frames, near, above, above_near = shares
    print(f"lock off: frames within {AFTER_JUMP_S} s after a jump {100.0 * near / max(frames, 1):.0f} % of all, "
          f"{100.0 * above_near / max(above, 1):.0f} % of the joint-frames above the raw p99")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
