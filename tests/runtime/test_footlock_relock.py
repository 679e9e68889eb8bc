"""A foot let go for distance while its contact holds returns to the animation before it is locked again
(FootLockSettings.relock_distance): locked again at once where it was shown, it was let go again in the same
frame, every frame, and hovered behind the animated foot with the leg at full reach."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, lock_feet

DT = 1 / 60
PARENTS = np.array([-1, 0, 1, 2, 3])  # hips, upper leg, lower leg, foot (ankle), toe
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
LEG = (Leg(1, 2, 3).with_below(PARENTS),)


def _run(settings: FootLockSettings, move_frames: int = 40, frames: int = 150, speed: float = 2.0):
    """The animated and shown ankle (N, 3) each and whether the foot is locked (N,), for a leg whose body
    moves forward at `speed` m/s for `move_frames` frames and then stands, its contact label on throughout
    (as after a jump to a clip that plants the foot elsewhere): the lock is left `unlock_distance` behind."""
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    state = FootLockState.empty(1)
    animated, shown, locked = [], [], []
    for frame in range(frames):
        offsets = OFFSETS.copy()
        offsets[0] = [0.0, 0.9, speed * min(frame, move_frames) * DT]
        _, g = forward_kinematics(PARENTS, rot, offsets)
        _, pos, state = lock_feet(state, LEG, np.array([True]), PARENTS, rot, g, DT, settings)
        animated.append(g[3].copy())
        shown.append(pos[3].copy())
        locked.append(bool(state.locked[0]))
    return np.array(animated), np.array(shown), np.array(locked)


@pytest.mark.parametrize("release_accel", [0.0, 25.0, 30.0])
def test_a_foot_let_go_for_distance_returns_and_plants_at_the_animated_foot(release_accel):
    settings = replace(FootLockSettings(), release_accel=release_accel)
    animated, shown, locked = _run(settings)
    gap = np.linalg.norm(shown - animated, axis=1)
    assert not locked[:40].all() and gap.max() > 0.5  # it was let go for distance, the label still on
    # let go once, not re-locked and let go again every frame
    assert np.count_nonzero(np.diff(locked.astype(int)) == -1) == 1
    # within 1.2 s of the animated foot standing still, the shown foot is back beside it and planted there
    assert gap[40 + 72:].max() < 0.1 and locked[40 + 72:].all()
    assert np.abs(np.diff(shown[40 + 72:], axis=0)).max() < 1e-9


def test_relock_distance_inf_keeps_the_old_lock_that_hovered():
    # a7db436's behaviour, kept reachable: re-locked where shown each frame, the foot stays far behind
    animated, shown, locked = _run(replace(FootLockSettings(), relock_distance=math.inf))
    assert np.linalg.norm(shown - animated, axis=1)[-30:].min() > 0.5
