"""Swing-foot clearance through a blend: each foot's height eases into the new clip's on its own clock.

Inertialization decays a jump's offset on every joint's local rotation at the pose's halflife, so the
height of a foot is whatever those rotation offsets happen to make it meanwhile. Between two clips in
different step phases that is often lower than either clip has the foot: a swing foot skims the ground
for a couple of tenths of a second while the blend carries it into the new step. Here the heights of each
foot's ankle and toe are also inertialized on their own, in the world: their offsets from the destination
clip's own heights (forward kinematics of the database frame, the height above the ground) decay with
`swing_lift_halflife`; where the pose's blend shows a joint lower than that, the leg is raised (the
larger of the two) by the foot lock's IK. It only ever lifts (a planted destination foot is not pushed
down) and only while a jump's offset lasts; the foot keeps its orientation, the leg its bending plane.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.spring import spring_rate
from engine.runtime.footlock import _PREVIOUS, _PREVIOUS_TOE, Leg, _decay, _leg_ik, _leg_rows
from engine.runtime.scalar import jit as _jit

FloatArray = npt.NDArray[np.float64]

_SETTLED = 1e-4  # m (and m/s): below this the height offset has decayed and nothing is lifted
# s after a jump the lift keeps watching even with its own offsets settled: the pose's blend (0.15 s
# halflife by default) may still carry a foot below the clip's own height meanwhile.
WATCH_S = 0.5
# m: a deficit d is lifted by d² / (d + EASE_M): a small lift would bend a near-straight knee by ~sqrt(2 ×
# leg length × lift) (infinitely fast as the lift starts or stops); eased, the knee moves in proportion.
EASE_M = 0.01


def foot_height_table(db, legs: tuple[Leg, ...]) -> FloatArray:
    """(F, K, 2) every database frame's ankle and toe heights of each leg above the clip's ground
    (forward kinematics of the leg chain; a leg without a toe repeats its ankle), once per database."""
    key = ("runtime.foot_height_table", legs)
    cached = db._cache.get(key)
    if cached is not None:
        return cached
    parents = np.asarray(db.skeleton.parents)
    out = np.empty((db.num_frames, len(legs), 2))
    for k, leg in enumerate(legs):
        tip = leg.below[1] if len(leg.below) >= 2 else leg.foot
        chain = [tip]
        while parents[chain[-1]] >= 0:
            chain.append(int(parents[chain[-1]]))
        chain.reverse()
        rot = np.asarray(db.local_rotations[:, chain[0]], dtype=np.float64)
        pos = np.asarray(db.local_positions[:, chain[0]], dtype=np.float64)
        for j in chain[1:]:
            pos = pos + quat.rotate(rot, np.asarray(db.local_positions[:, j], dtype=np.float64))
            rot = quat.mul(rot, np.asarray(db.local_rotations[:, j], dtype=np.float64))
            if j == leg.foot:
                out[:, k, 0] = pos[:, 1]
        out[:, k, 1] = pos[:, 1]
    db._cache[key] = out
    return out


class SwingLift:
    """Per leg, the height offsets (m) of its ankle and toe and their rates since the last jump, and how far
    the leg was lifted last frame (`state` rows: legs; columns: ankle offset, its rate, toe offset, its
    rate, lift); `start` arms it at a jump, `apply` lifts the shown pose each frame."""

    def __init__(self, legs: tuple[Leg, ...], table: FloatArray) -> None:
        self.legs = legs
        self.table = table  # (F, K, 2) `foot_height_table`
        self.rows = _leg_rows(legs)
        self.state = np.zeros((len(legs), 5))
        self.params = np.zeros(13)  # the frame's scalars for `_lift_legs`
        self.pending: float | None = None  # the destination's time at the jump, until the next frame measures it
        self.active = False  # lifting (from a jump until its offsets and any lift have settled)
        self.watch = 0.0  # s left of the watch after the last jump (`WATCH_S`)

    offset = property(lambda self: self.state[:, :4])  # (K, 4) the height offsets and their rates

    def start(self, destination_time: float) -> None:
        """A jump was made to `destination_time` (s into the new range): the next `apply` takes the offsets."""
        self.pending = destination_time

    def apply(self, parents, rotations: FloatArray, positions: FloatArray, lock_data: FloatArray,
              now: tuple[int, int, float], before: tuple[int, int, float] | None, ground_y: float, dt: float,
              halflife: float, hinge: tuple[float, float], soft_reach: float) -> None:
        """Lift (in place) each leg whose shown ankle or toe lies below the clip's own height plus its
        decaying offset.

        now: the played database frames and weight (i0, i1, u); before: those of the jump's destination
        time (only on the jump's frame, for the offsets' rates; None otherwise); lock_data: the foot
        lock's `FootLockState.data` (its last shown ankle and toe, before locking; NaN unknown)."""
        armed = self.pending is not None
        if armed:
            self.pending = None
            self.watch = WATCH_S
        elif not self.active:
            return
        self.watch -= dt
        j0, j1, w = (-1, -1, 0.0) if before is None else before
        # One array of scalars: a compiled call unboxes each argument, and this runs every frame of a blend.
        self.params[:] = (now[0], now[1], now[2], j0, j1, w, armed, ground_y, dt, spring_rate(halflife),
                          hinge[0], hinge[1], soft_reach)
        self.active = bool(_lift_legs(parents, rotations, positions, self.rows, self.state, lock_data, self.table,
                                      self.params)) or self.watch > 0.0


@_jit
def _lift_legs(parents, rotations, positions, rows, state, lock_data, table, params):
    """The per-leg loop of `SwingLift.apply` (state and the pose updated in place); returns whether it
    stays active. On the jump's frame (`armed`) the offsets are measured from the foot as shown last frame
    (its lift included), with rates from the lock's last shown joints and the clip at frames j0 / j1
    (weight w; j0 < 0: no rate). Active until the offsets have decayed and no foot is held low any more:
    stopping while a leg is still lifted would drop it in one frame. params: i0, i1, u (the played
    frames), j0, j1, w, armed, ground_y, dt, y (the decay rate), the hinge's x and z, soft_reach."""
    i0, i1, u, j0, j1, w = int(params[0]), int(params[1]), params[2], int(params[3]), int(params[4]), params[5]
    armed, ground_y, dt, y, hx, hz, soft_reach = params[6] != 0.0, params[7], params[8], params[9], params[10], \
        params[11], params[12]
    active = False
    for k in range(rows.shape[0]):
        # The deficit that last frame's applied lift eased from (the inverse of the ease below).
        lifted = state[k, 4]
        held = 0.5 * (lifted + math.sqrt(lifted * lifted + 4.0 * lifted * EASE_M))
        lift = -math.inf
        for side in range(2):
            j = rows[k, 5] if side == 1 and rows[k, 3] >= 2 else rows[k, 2]
            c = 2 * side
            shown = positions[j, 1] - ground_y
            clip = table[i0, k, side] + (table[i1, k, side] - table[i0, k, side]) * u
            if armed:
                state[k, c] = shown + held - clip
                state[k, c + 1] = 0.0
                prev = lock_data[k, _PREVIOUS_TOE + 1] if side == 1 else lock_data[k, _PREVIOUS + 1]
                if dt > 0.0 and j0 >= 0:
                    clip_before = table[j0, k, side] + (table[j1, k, side] - table[j0, k, side]) * w
                    rate = (shown + held - (prev - ground_y) - (clip - clip_before)) / dt
                    if math.isfinite(rate):
                        state[k, c + 1] = rate
            else:
                state[k, c], state[k, c + 1] = _decay(state[k, c], state[k, c + 1], y, dt)
            if abs(state[k, c]) > _SETTLED or abs(state[k, c + 1]) > _SETTLED:
                active = True
            lift = max(lift, clip + state[k, c] - shown)
        if lift > _SETTLED:
            active = True
        lift = lift * lift / (lift + EASE_M) if lift > 0.0 else 0.0
        state[k, 4] = lift
        if lift > 0.0:
            f = rows[k, 2]
            _leg_ik(parents, rotations, positions, rows[k, 0], rows[k, 1], f, rows[k, 4:4 + rows[k, 3]],
                    positions[f, 0], positions[f, 1] + lift, positions[f, 2], hx, 0.0, hz, 0.0, soft_reach)
    if not active:
        for k in range(rows.shape[0]):
            state[k, 4] = 0.0
    return active
