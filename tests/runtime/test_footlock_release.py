"""A foot lets go of its lock at the lock's own velocity, not from rest (FootLockSettings.release_moving)."""

from __future__ import annotations

import numpy as np

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, lock_feet

DT = 1 / 60
PARENTS = np.array([-1, 0, 1, 2, 3])  # hips, upper leg, lower leg, foot (ankle), toe
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
LEG = (Leg(1, 2, 3).with_below(PARENTS),)


def _shown_ankle(settings: FootLockSettings) -> np.ndarray:
    """(N, 3) the shown ankle of a leg whose whole body moves forward at 0.6 m/s and rises at 0.3 m/s (the
    planted foot's height follows the animation, its place on the ground is held) for 12 frames of
    contact, then 18 frames without."""
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    state = FootLockState.empty(1)
    shown = []
    for frame in range(30):
        offsets = OFFSETS.copy()
        offsets[0] = [0.0, 0.9 + 0.3 * frame * DT, 0.6 * frame * DT]
        _, g = forward_kinematics(PARENTS, rot, offsets)
        _, pos, state = lock_feet(state, LEG, np.array([frame < 12]), PARENTS, rot, g, DT, settings)
        shown.append(pos[3].copy())
    return np.array(shown)


def test_a_released_foot_keeps_the_locks_velocity():
    moving = np.diff(_shown_ankle(FootLockSettings(release_moving=True)), axis=0) / DT
    rest = np.diff(_shown_ankle(FootLockSettings(release_moving=False)), axis=0) / DT
    # Locked (steps 1-10): held on the ground, rising with the animation.
    assert np.allclose(moving[1:11, [0, 2]], 0.0, atol=1e-3) and np.allclose(moving[1:11, 1], 0.3, atol=1e-3)
    # The frame it lets go (step 11 -> 12): it keeps rising at the lock's 0.3 m/s.
    assert np.allclose(moving[11:, 1], 0.3, atol=1e-3)
    # From rest instead, the rise stops for the frame (the jolt this setting removes) and springs back.
    assert rest[12, 1] < 0.1 and rest[15, 1] < 0.29
    # Either way the foot eases forward after the animation from the lock, the same way along the ground.
    assert np.allclose(moving[:, 2], rest[:, 2], atol=1e-6) and moving[12, 2] < 0.35 and moving[-1, 2] > 0.6
