"""A foot caught while still moving comes to rest at a bounded deceleration (FootLockSettings.engage_decel)."""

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


def _pose(z: float):
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    offsets = OFFSETS.copy()
    offsets[0] = [0.0, 0.9, z]
    _, g = forward_kinematics(PARENTS, rot, offsets)
    return rot, g


def _caught_glide(settings: FootLockSettings, speed: float = 2.0, frames: int = 20) -> np.ndarray:
    """The whole body slides forward at `speed` for two frames and then stands, the foot planted by its
    label from the second frame on (caught while moving): returns the shown ankle's ground speed over each
    frame step."""
    state = FootLockState.empty(1)
    ankles = []
    for frame in range(frames):
        rot, g = _pose(speed * DT * min(frame, 2))
        _, pos, state = lock_feet(state, LEG, np.array([frame >= 1]), PARENTS, rot, g, DT, settings)
        ankles.append(pos[3].copy())
    a = np.array(ankles)
    return np.hypot(np.diff(a[:, 0]), np.diff(a[:, 2])) / DT


@pytest.mark.parametrize("decel", [15.0, 25.0, 40.0])
def test_a_caught_foot_slows_at_the_bounded_deceleration_until_it_rests(decel):
    speeds = _caught_glide(FootLockSettings(engage_decel=decel))
    # Locked on the second frame at 2 m/s, it then slows by decel * dt a frame (a little slack for the IK).
    drops = -np.diff(speeds)
    assert drops.max() <= decel * DT * 1.05 + 1e-3, (drops, decel * DT)
    rest = int(np.ceil(2.0 / (decel * DT))) + 2  # frames to come to rest, plus the lock's first frame
    assert speeds[rest:].max() < 0.02, speeds
    assert speeds[rest - 3] > 0.05  # and it was still gliding shortly before
    assert speeds[1] > 2.0 - 1.5 * decel * DT  # not stopped dead


def test_the_bounded_deceleration_is_gentler_than_the_halflife_at_speed():
    halflife = _caught_glide(FootLockSettings(engage_decel=0.0, engage_halflife=0.02))
    bounded = _caught_glide(FootLockSettings(engage_decel=25.0))
    # 2 m/s halving every 0.02 s loses ~0.9 m/s in one 60 Hz frame (~53 m/s²); the bound, 25 m/s².
    assert (-np.diff(halflife)).max() > 0.8
    assert (-np.diff(bounded)).max() < 0.5
    # A slow catch stops sooner under the bound than under the halflife's long tail.
    slow_halflife = _caught_glide(FootLockSettings(engage_decel=0.0, engage_halflife=0.02), speed=0.5)
    slow_bounded = _caught_glide(FootLockSettings(engage_decel=25.0), speed=0.5)
    assert slow_bounded[4:].sum() < slow_halflife[4:].sum()


def test_zero_keeps_the_halflife_glide():
    assert np.allclose(_caught_glide(FootLockSettings(engage_decel=0.0)),
                       _caught_glide(FootLockSettings(engage_decel=0.0, engage_halflife=0.02)))
    # and engage_halflife 0 with no bound stops the caught foot at once
    stopped = _caught_glide(FootLockSettings(engage_decel=0.0, engage_halflife=0.0))
    assert stopped[2:].max() < 1e-6
