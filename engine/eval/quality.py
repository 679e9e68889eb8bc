"""A run's output-only quality next to the raw clips it played, like for like (docs/quality.md).

The output side is the pose the run writes to `motion.bvh` (forward kinematics of its local rotations
and positions), resampled at the database's frame rate; the raw side is every database range the run
played, whole, at that same rate, each weighted by the time the run spent in it. Both go through the
same `output_metrics` functions, with the same feet (ankle and toe of each) and thresholds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.database.model import MotionDatabase
from engine.eval import metrics as m
from engine.eval import output_metrics as om
from engine.motion.kinematics import forward_kinematics

FloatArray = npt.NDArray[np.float64]


def feet_of(db: MotionDatabase) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Joints of each foot the output-only metrics watch: the foot (ankle/heel) and, where the rig has
    one, the toe (`metrics.foot_joints`)."""
    return m.foot_joints(db)


def pose_positions(local_rotations: FloatArray, local_positions: FloatArray, parents: Any) -> FloatArray:
    """World joint positions (N, J, 3) of a local pose sequence: exactly what a BVH of it holds."""
    _, world = forward_kinematics(parents, np.asarray(local_rotations, dtype=np.float64),
                                  np.asarray(local_positions, dtype=np.float64))
    return world


def output_figures(t: FloatArray, positions: FloatArray, fps: float, feet: om.Feet,
                   settings: om.OutputMetricSettings = om.OutputMetricSettings()) -> dict[str, float | None]:
    """Output-only foot skate, touchdown skid p95 and acceleration p99 / max of positions (N, J, 3) at
    times t (N,), resampled at `fps` first."""
    return om.output_quality(om.resample_positions(np.asarray(t, dtype=np.float64), positions, fps), fps, feet,
                             settings)


def _range_samples(db: MotionDatabase, settings: om.OutputMetricSettings) -> dict[int, om.OutputSamples]:
    key = ("eval.raw_range_samples", settings)
    if key not in db._cache:
        db._cache[key] = {}
    return db._cache[key]


def _world_positions(db: MotionDatabase) -> FloatArray:
    key = "eval.world_positions"
    if key not in db._cache:
        db._cache[key] = pose_positions(db.local_rotations, db.local_positions, db.skeleton.parents)
    return db._cache[key]


def played_clip_figures(db: MotionDatabase, range_index: npt.NDArray[np.int64], dt: FloatArray,
                        settings: om.OutputMetricSettings = om.OutputMetricSettings()) -> dict[str, float | None]:
    """The same figures on the raw clips a run played: each played range whole, at the database's rate,
    weighted by the seconds the run played it (range_index (N,) and dt (N,) per output frame)."""
    feet = feet_of(db)
    cache = _range_samples(db, settings)
    ranges = np.asarray(range_index, dtype=np.int64)
    seconds = np.bincount(ranges, weights=np.asarray(dt, dtype=np.float64), minlength=db.num_ranges)
    samples, weights = [], []
    for r in np.flatnonzero(seconds > 0):
        if int(r) not in cache:
            start, stop = (int(x) for x in db.ranges[r])
            cache[int(r)] = om.output_samples(_world_positions(db)[start:stop], float(db.fps), feet, settings)
        samples.append(cache[int(r)])
        weights.append(float(seconds[r]))
    return om.summarise(samples, weights)


def travel_velocities(db: MotionDatabase, window_s: float) -> FloatArray:
    """(F, 3) each database frame's travel velocity: its root velocity averaged over a centred window of
    `window_s` seconds that never leaves its range (as the database's `moving_*` tags measure it; 0: the
    frame's own velocity). Cached on the database per window."""
    key = f"eval.travel_velocities.{float(window_s)!r}"
    if key not in db._cache:
        from engine.database.autotag import smooth

        velocity = np.asarray(db.root_velocities, dtype=np.float64)
        if window_s > 0.0:
            ranges = db.ranges[db.range_of_frame]
            velocity = smooth(velocity, window_s, float(db.fps), (ranges[:, 0], ranges[:, 1] - 1))
        db._cache[key] = velocity
    return db._cache[key]


def played_local_velocity(db: MotionDatabase, db_frame: npt.NDArray[np.int64],
                          warp_angle: FloatArray | None = None, window_s: float = 0.0) -> FloatArray:
    """(N, 2) the played frames' root velocity (x lateral, z forward) in their clip's own root frame,
    averaged over a centred `window_s` inside the clip (`travel_velocities`; 0: the frame's own), turned by
    the orientation warp's angle per frame where given: the direction the output's lower body travels (the
    warp turns the hips and legs by it about +Y, the upper body keeps the root's facing)."""
    frames = np.asarray(db_frame, dtype=np.int64)
    velocity = travel_velocities(db, window_s)[frames]
    if warp_angle is not None and np.any(np.asarray(warp_angle) != 0.0):
        velocity = quat.rotate(quat.from_yaw(np.asarray(warp_angle, dtype=np.float64)), velocity)
    local = quat.inv_rotate(np.asarray(db.root_rotations[frames], dtype=np.float64), velocity)
    return local[:, [0, 2]]


def commanded_local_velocity(desired_velocity: FloatArray, desired_yaw: FloatArray) -> FloatArray:
    """(N, 2) the commanded world velocity (N, 3) in the commanded facing's frame (N,) yaw: forward when
    the character faces where it goes, sideways or back when it strafes."""
    local = quat.inv_rotate(quat.from_yaw(np.asarray(desired_yaw, dtype=np.float64)),
                            np.asarray(desired_velocity, dtype=np.float64))
    return local[:, [0, 2]]


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b is not None and b > 0 else None


def run_quality(record: Any, db: MotionDatabase, settings: m.MetricSettings = m.MetricSettings(),
                output_settings: om.OutputMetricSettings = om.OutputMetricSettings()) -> dict[str, float | None]:
    """Output-only figures of a RunRecord, the raw played clips' figures beside them, their ratios and
    the direction compliance (see the module docstring for the like-for-like rule)."""
    t = np.concatenate([[0.0], np.asarray(record.t, dtype=np.float64)])
    dt = np.diff(t)
    fps = float(db.fps)
    out = output_figures(record.t, pose_positions(record.local_rotations, record.local_positions,
                                                  db.skeleton.parents), fps, feet_of(db), output_settings)
    raw = played_clip_figures(db, record.range_index, dt, output_settings)
    commanded = commanded_local_velocity(record.desired_velocity, record.desired_yaw)
    return {
        "foot_skate_cm_s": out["foot_skate_cm_s"],
        "touchdown_skid_m_s": out["touchdown_skid_m_s"],
        "acc_p99_ratio": _ratio(out["acc_p99_m_s2"], raw["acc_p99_m_s2"]),
        "direction_compliance": m.direction_compliance(commanded, played_local_velocity(
            db, record.db_frame, getattr(record, "warp_angle", None), settings.direction_window_s), settings),
        "raw_foot_skate_cm_s": raw["foot_skate_cm_s"],
        "raw_touchdown_skid_m_s": raw["touchdown_skid_m_s"],
        "acc_p99_m_s2": out["acc_p99_m_s2"],
        "raw_acc_p99_m_s2": raw["acc_p99_m_s2"],
        "acc_max_m_s2": out["acc_max_m_s2"],
        "raw_acc_max_m_s2": raw["acc_max_m_s2"],
        "acc_peak_ratio": _ratio(out["acc_max_m_s2"], raw["acc_max_m_s2"]),
        "metric_fps": fps,
    }
