"""A released foot's return to the animation starts at a bounded acceleration (FootLockSettings.release_accel)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, lock_feet

DT = 1 / 60
PARENTS = np.array([-1, 0, 1, 2, 3])  # hips, upper leg, lower leg, foot (ankle), toe
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
LEG = (Leg(1, 2, 3).with_below(PARENTS),)


def _shown_ankle(settings: FootLockSettings, speed: float, contact_frames: int = 15, frames: int = 60) -> np.ndarray:
    """(N, 3) the shown ankle of a leg whose whole body moves forward at `speed` m/s throughout, the foot
    planted by its label for the first `contact_frames` frames (the lock left behind, as after a jump that
    moved the animated foot during the contact), free after."""
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    state = FootLockState.empty(1)
    shown = []
    for frame in range(frames):
        offsets = OFFSETS.copy()
        offsets[0] = [0.0, 0.9, speed * frame * DT]
        _, g = forward_kinematics(PARENTS, rot, offsets)
        _, pos, state = lock_feet(state, LEG, np.array([frame < contact_frames]), PARENTS, rot, g, DT, settings)
        shown.append(pos[3].copy())
    return np.array(shown)


def _accelerations(shown: np.ndarray) -> np.ndarray:
    return np.linalg.norm(shown[2:] - 2.0 * shown[1:-1] + shown[:-2], axis=1) / DT ** 2


@pytest.mark.parametrize("bound", [15.0, 25.0])
def test_a_far_release_returns_at_the_bounded_acceleration(bound):
    # Held 0.5 m behind the animated foot, which moves at 2 m/s (the soft reach lets the shown foot trail
    # the lock a little): the release spring at 0.2 s would start the return at over 30 m/s².
    free = _accelerations(_shown_ankle(FootLockSettings(release_accel=0.0), 2.0))
    bounded = _accelerations(_shown_ankle(FootLockSettings(release_accel=bound), 2.0))
    assert free[13:].max() > 30.0, free
    assert bounded[13:].max() <= bound, bounded
    # and it still returns to the animated foot, only more slowly: the gap keeps closing
    ankle = _shown_ankle(FootLockSettings(release_accel=bound), 2.0, frames=90)
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    gaps = []
    for frame in range(90):
        offsets = OFFSETS.copy()
        offsets[0] = [0.0, 0.9, 2.0 * frame * DT]
        gaps.append(np.linalg.norm(ankle[frame] - forward_kinematics(PARENTS, rot, offsets)[1][3]))
    gaps = np.array(gaps)
    assert gaps[20:].max() > 0.2 and np.all(np.diff(gaps[40:]) < 0.0) and gaps[-1] < 0.5 * gaps[20:].max()

def test_a_small_release_keeps_the_release_halflife():
    # 0.1 m behind at 0.4 m/s: the spring starts at ~6.9 (0.8 + 0.69) ~ 10 m/s², under the bound: unchanged.
    assert np.allclose(_shown_ankle(FootLockSettings(release_accel=25.0), 0.4),
                       _shown_ankle(FootLockSettings(release_accel=0.0), 0.4), atol=1e-12)


