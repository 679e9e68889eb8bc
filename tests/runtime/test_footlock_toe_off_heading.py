"""A foot pitched up at toe-off keeps its last heading: the short ankle-to-toe vector on the ground swings by
radians a frame there, and a release on such a frame handed that swing to the heading spring, which spun the
toes round the ankle (the held-out style's toes above the raw acceleration p99 on `straight_run`)."""

from __future__ import annotations

import math

import numpy as np

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, lock_feet

DT = 1 / 60
PARENTS = np.array([-1, 0, 1, 2, 3])  # hips, upper leg, lower leg, foot (ankle), toe
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
LEG = (Leg(1, 2, 3).with_below(PARENTS),)


def _shown_toe_headings(frames: int = 50, release: int = 20) -> np.ndarray:
    """(N,) the shown ankle-to-toe direction on the ground, for a planted foot that pitches its toes straight
    down over its last frames of contact with a small yaw wobble (as at toe-off), is let go at `release` and
    is then flat again, facing +Z."""
    state = FootLockState.empty(1)
    headings = []
    for frame in range(frames):
        rot = quat.identity((5,))
        rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
        rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
        if release - 6 <= frame < release:  # toes pointing down, the tiny ground vector swinging
            pitch = quat.from_axis_angle([1.0, 0, 0], 1.4)
            wobble = quat.from_axis_angle([0, 1.0, 0], 0.6 if frame % 2 else -0.6)
            rot[3] = quat.mul(quat.mul(quat.inv(quat.mul(rot[1], rot[2])), wobble), pitch)
        else:  # flat, facing +Z in the world
            rot[3] = quat.inv(quat.mul(rot[1], rot[2]))
        _, g = forward_kinematics(PARENTS, rot, OFFSETS)
        _, pos, state = lock_feet(state, LEG, np.array([frame < release]), PARENTS, rot, g, DT, FootLockSettings())
        d = pos[4] - pos[3]
        headings.append(math.atan2(d[0], d[2]))
    return np.array(headings)


def test_a_release_at_toe_off_does_not_spin_the_toes():
    headings = _shown_toe_headings()
    turn = np.abs((np.diff(headings[20:]) + math.pi) % (2 * math.pi) - math.pi)
    # flat again after the release, the toes ease back to +Z without spinning round the ankle
    assert turn.max() < 0.1, turn
    assert abs(headings[-1]) < 0.05


def test_the_toe_off_pitch_constant_and_its_cosine_agree():
    """The heading rule's ground-share factor is the cosine of its named pitch (written exact: 0.5)."""
    from engine.runtime.footlock import TOE_HEADING_MAX_PITCH_DEG, TOE_HEADING_MIN_GROUND_SHARE

    assert TOE_HEADING_MIN_GROUND_SHARE == 0.5
    assert math.isclose(TOE_HEADING_MIN_GROUND_SHARE, math.cos(math.radians(TOE_HEADING_MAX_PITCH_DEG)))
