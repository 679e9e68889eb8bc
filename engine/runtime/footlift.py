"""Swing-foot clearance through a blend: each foot's height eases into the new clip's on its own clock.

Inertialization decays a jump's offset on every joint's local rotation at the pose's halflife, so the
height of a foot is whatever those rotation offsets happen to make it meanwhile. Between two clips in
different step phases that is often lower than either clip has the foot: a swing foot skims the ground
for a couple of tenths of a second while the blend carries it into the new step. Here each ankle's height
is also inertialized on its own, in the world: its offset from the destination clip's own ankle height
(the database's foot-position feature, the height above the ground) decays with `swing_lift_halflife`;
where the pose's blend shows the ankle lower than that, the leg is raised to it by the foot lock's IK.
It only ever lifts (a planted destination foot is not pushed down) and only while a jump's offset lasts;
the foot keeps its orientation, the leg its bending plane. Off (0) by default: see docs/tuning-search.md.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from engine.core.spring import spring_rate
from engine.runtime.footlock import Leg, _decay, _leg_ik, _leg_rows
from engine.runtime.scalar import jit as _jit

FloatArray = npt.NDArray[np.float64]

_SETTLED = 1e-4  # m (and m/s): below this the height offset has decayed and nothing is lifted


def ankle_height_columns(db, legs: tuple[Leg, ...]) -> tuple[npt.NDArray[np.int64], FloatArray, FloatArray] | None:
    """Per leg, the feature column of its ankle's height above the ground and that column's
    normalisation (mean, scale); None when a leg's foot has no position channel."""
    names = db.skeleton.names
    cols = []
    for leg in legs:
        channel = next((c for c in db.feature_layout.channels
                        if c.kind == "bone_position" and c.bone == names[leg.foot]), None)
        if channel is None:
            return None
        cols.append(channel.start + 1)
    idx = np.array(cols, dtype=np.int64)
    return (idx, np.asarray(db.feature_scale, dtype=np.float64)[idx],
            np.asarray(db.feature_mean, dtype=np.float64)[idx])


def clip_ankle_heights(features: npt.NDArray[np.floating], columns: tuple, i0: int, i1: int, u: float) -> FloatArray:
    """(K,) the played clip's own ankle heights between database frames i0 and i1 (weight u)."""
    idx, scale, mean = columns
    a = features[i0, idx].astype(np.float64)
    b = features[i1, idx].astype(np.float64)
    return (a + (b - a) * u) * scale + mean


class SwingLift:
    """Per leg, the ankle-height offset (m) and its rate since the last jump (rows: legs; columns: offset,
    velocity); `start` arms it at a jump, `apply` lifts the shown pose each frame."""

    def __init__(self, legs: tuple[Leg, ...], columns: tuple) -> None:
        self.legs = legs
        self.columns = columns
        self.rows = _leg_rows(legs)
        self.offset = np.zeros((len(legs), 2))
        self.pending: float | None = None  # the destination's time at the jump, until the next frame measures it
        self.lifted = np.zeros(len(legs))  # m each ankle was lifted last frame
        self.active = False  # lifting (from a jump until its offset and any lift have settled)

    def start(self, destination_time: float) -> None:
        """A jump was made to `destination_time` (s into the new range): the next `apply` takes the offset."""
        self.pending = destination_time

    def apply(self, parents, rotations: FloatArray, positions: FloatArray, clip_heights: FloatArray,
              clip_heights_before: FloatArray | None, previous_shown: FloatArray, ground_y: float,
              dt: float, halflife: float, hinge: tuple[float, float], soft_reach: float) -> None:
        """Lift (in place) each leg whose shown ankle lies below the clip's own height plus its decaying offset.

        clip_heights (K,): the played clip's ankle heights now; clip_heights_before: at the jump's
        destination time (only on the jump's frame, for the offset's rate); previous_shown (K, 3): the
        shown ankles last frame (before foot locking; NaN unknown)."""
        armed = self.pending is not None
        if armed:
            self.pending = None
        elif not self.active:
            return
        previous = -math.inf if clip_heights_before is None else 0.0  # -inf: no rate measured at the jump
        self.active = bool(_lift_legs(parents, rotations, positions, self.rows, self.offset, self.lifted,
                                      clip_heights, previous_shown, clip_heights if clip_heights_before is None
                                      else clip_heights_before, previous, armed, ground_y, dt,
                                      spring_rate(halflife), hinge[0], hinge[1], soft_reach))


@_jit
def _lift_legs(parents, rotations, positions, rows, offset, lifted, clip_heights, previous_shown, clip_before,
               no_rate, armed, ground_y, dt, y, hx, hz, soft_reach):
    """The per-leg loop of `SwingLift.apply` (offset, lifted and the pose updated in place); returns
    whether it stays active. On the jump's frame (`armed`) the offset is measured from the foot as shown
    last frame (its lift included), with the rate from `previous_shown` and `clip_before` unless
    `no_rate` is -inf. Active until the offset has decayed and no foot is held low any more: stopping
    while a leg is still lifted would drop it in one frame."""
    active = False
    for k in range(rows.shape[0]):
        f = rows[k, 2]
        shown = positions[f, 1] - ground_y
        if armed:
            offset[k, 0] = shown + lifted[k] - clip_heights[k]
            offset[k, 1] = 0.0
            if dt > 0.0 and no_rate == 0.0:
                rate = (shown + lifted[k] - (previous_shown[k, 1] - ground_y) - (clip_heights[k] - clip_before[k])) / dt
                if math.isfinite(rate):
                    offset[k, 1] = rate
        else:
            offset[k, 0], offset[k, 1] = _decay(offset[k, 0], offset[k, 1], y, dt)
        lift = clip_heights[k] + offset[k, 0] - shown
        if abs(offset[k, 0]) > _SETTLED or abs(offset[k, 1]) > _SETTLED or lift > _SETTLED:
            active = True
        lifted[k] = max(lift, 0.0)
        if lift > 0.0:
            _leg_ik(parents, rotations, positions, rows[k, 0], rows[k, 1], f, rows[k, 4:4 + rows[k, 3]],
                    positions[f, 0], positions[f, 1] + lift, positions[f, 2], hx, 0.0, hz, 0.0, soft_reach)
    if not active:
        for k in range(rows.shape[0]):
            lifted[k] = 0.0
    return active
