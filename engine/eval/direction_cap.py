"""What a database allows of direction compliance: the share of a run's moving frames that *could* comply.

`direction_compliance` (engine.eval.metrics) scores a frame when the played clip travels, in its own root
frame, within `direction_tolerance` of the commanded local direction. Whether any clip can do that is a
property of the data, not of the search: a database with no side-step cannot comply while a strafe asks
for one. This module reads that bound from the database itself, per commanded frame (docs/quality.md,
"Direction, ninth pass"):

- `any`: the share of scored frames for which at least one moving frame of the subset travels within the
  tolerance of the commanded direction (the loosest bound: a matcher free to jump every frame);
- `segment` (seconds S): each scored frame counts min(1, L / S), L the longest run of consecutive such
  frames in one clip. A matcher whose segments last at least S seconds can keep at most L of every S
  seconds compliant while the command holds that direction, so this is the bound at one jump per S seconds
  (S = 0.5 s is the jump goal's 2 per second).

Scored frames are those whose commanded speed reaches `moving_speed`, as the metric's (it also needs the
played clip to move, which a compliant clip does). The travel read is the metric's own
(`quality.travel_velocities`, the `direction_window_s` window inside each clip).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.database.model import MotionDatabase
from engine.eval.metrics import MetricSettings
from engine.eval.quality import travel_velocities

FloatArray = npt.NDArray[np.float64]

BINS = 360  # one-degree bins of the commanded local direction


def frame_travel_angles(db: MotionDatabase, settings: MetricSettings = MetricSettings()
                        ) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """(F,) each database frame's travel angle in its own root frame (rad, 0 forward, +pi/2 toward +x,
    the metric's lateral axis) and (F,) whether it moves at least `clip_moving_speed`."""
    velocity = travel_velocities(db, settings.direction_window_s)
    local = quat.inv_rotate(np.asarray(db.root_rotations, dtype=np.float64), velocity)[:, [0, 2]]
    speed = np.linalg.norm(local, axis=-1)
    return np.arctan2(local[:, 0], local[:, 1]), speed >= settings.clip_moving_speed


def longest_stretches(db: MotionDatabase, mask: npt.NDArray[np.bool_] | None = None,
                      settings: MetricSettings = MetricSettings()) -> FloatArray:
    """(BINS,) for each one-degree commanded direction (bin i: -180 + i degrees), the longest run in
    seconds of consecutive moving frames of one range (among `mask`, default all frames) travelling within
    the tolerance of it (0: no such frame)."""
    angle, moving = frame_travel_angles(db, settings)
    if mask is not None:
        moving = moving & np.asarray(mask, dtype=bool)
    ranges = db.range_of_frame
    cos_tol = math.cos(settings.direction_tolerance)
    out = np.zeros(BINS)
    for i in range(BINS):
        idx = np.flatnonzero(moving & (np.cos(angle - math.radians(i - 180)) >= cos_tol))
        if not len(idx):
            continue
        breaks = np.flatnonzero((np.diff(idx) != 1) | (np.diff(ranges[idx]) != 0))
        starts = np.concatenate([[0], breaks + 1])
        stops = np.concatenate([breaks, [len(idx) - 1]])
        out[i] = float((stops - starts + 1).max()) / float(db.fps)
    return out


def direction_cap(commanded_local: FloatArray, stretches: FloatArray, segments_s: Sequence[float] = (0.5, 1.0),
                  settings: MetricSettings = MetricSettings()) -> dict[str, float | None]:
    """The compliance bounds (%) of one run's commanded local velocities (N, 2) (x lateral, z forward, as
    `quality.commanded_local_velocity`) given a database's `longest_stretches`: "any" and one
    "segment_<S>" per S in `segments_s` (module docstring). None where no frame is scored."""
    commanded = np.asarray(commanded_local, dtype=np.float64)
    scored = np.linalg.norm(commanded, axis=-1) >= settings.moving_speed
    if not scored.any():
        return {"any": None, **{f"segment_{s:g}": None for s in segments_s}}
    degrees = np.degrees(np.arctan2(commanded[scored, 0], commanded[scored, 1]))
    longest = np.asarray(stretches)[(np.round(degrees).astype(np.int64) + 180) % BINS]
    out: dict[str, float | None] = {"any": float(np.mean(longest > 0.0) * 100.0)}
    for s in segments_s:
        out[f"segment_{s:g}"] = float(np.mean(np.minimum(1.0, longest / s)) * 100.0) if s > 0 else out["any"]
    return out
