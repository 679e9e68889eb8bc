"""Swing-foot clearance (engine.runtime.footlift): a blend that holds an ankle below the clip's own height
plus its decaying offset is lifted to it by IK; it never pushes a foot down; it settles with its halflife."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlift import SwingLift
from engine.runtime.footlock import Leg

DT = 1 / 60


def _leg_pose(hip_bend=0.5, knee_bend=1.0):
    parents = np.array([-1, 0, 1, 2, 3])  # hips, upper, lower, foot, toe
    offsets = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -hip_bend)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], knee_bend)
    _, g = forward_kinematics(parents, rot, offsets)
    return parents, offsets, rot, g


def _armed(clip_height: float, shown_height: float):
    """A lift armed at a jump whose shown ankle was `shown_height - clip_height` above the clip's."""
    parents, offsets, rot, g = _leg_pose()
    legs = (Leg(1, 2, 3).with_below(parents),)
    lift = SwingLift(legs, columns=())
    lift.start(0.0)
    ground = g[3, 1] - shown_height
    previous = g[[3]].copy()
    lift.apply(parents, rot.copy(), g.copy(), np.array([clip_height]), np.array([clip_height]), previous,
               ground, DT, 0.05, (-1.0, 0.0), 0.93)
    return lift, parents, offsets, rot, g, ground


def test_the_jump_frame_takes_the_offset_and_changes_nothing():
    lift, *_ = _armed(clip_height=0.10, shown_height=0.08)
    assert lift.offset[0, 0] == pytest.approx(-0.02)
    assert lift.offset[0, 1] == pytest.approx(0.0)


def test_a_foot_held_low_by_the_blend_is_lifted_toward_the_clip_and_fk_stays_consistent():
    # Shown 2 cm below the clip at the jump; the blend keeps it there while the clip's foot rises.
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.10, shown_height=0.08)
    heights = []
    for frame in range(1, 31):
        r, p = rot.copy(), g.copy()
        lift.apply(parents, r, p, np.array([0.10 + 0.002 * frame]), None, g[[3]], ground, DT, 0.05, (-1.0, 0.0), 0.93)
        _, fk = forward_kinematics(parents, r, offsets)
        np.testing.assert_allclose(fk, p, atol=1e-6)  # the IK kept local rotations and positions in step
        np.testing.assert_allclose(p[4] - p[3], g[4] - g[3], atol=1e-6)  # the foot keeps its orientation
        heights.append(p[3, 1] - ground)
    expected_end = 0.10 + 0.002 * 30 + lift.offset[0, 0]
    assert heights[-1] == pytest.approx(expected_end, abs=1e-4)  # it follows the clip's own height
    assert all(b >= a - 1e-9 for a, b in zip(heights, heights[1:]))  # rising smoothly, never dropping
    assert abs(lift.offset[0, 0]) < 0.02 * 0.5 ** (0.5 / 0.05) * 40  # the offset has nearly decayed


def test_it_never_pushes_a_foot_down():
    # Shown 3 cm above a clip that has the foot planted: the blend's own (higher) foot is left alone.
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.08, shown_height=0.11)
    for _ in range(10):
        r, p = rot.copy(), g.copy()
        lift.apply(parents, r, p, np.array([0.08]), None, g[[3]], ground, DT, 0.05, (-1.0, 0.0), 0.93)
        np.testing.assert_array_equal(p, g)
        np.testing.assert_array_equal(r, rot)


def test_a_new_jump_while_lifted_keeps_the_shown_foot_where_it_was():
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.10, shown_height=0.08)
    for frame in range(1, 6):
        r, p = rot.copy(), g.copy()
        lift.apply(parents, r, p, np.array([0.10 + 0.004 * frame]), None, g[[3]], ground, DT, 0.05, (-1.0, 0.0), 0.93)
    shown_before = p[3, 1] - ground
    assert shown_before > 0.081  # lifted
    lift.start(0.0)  # another jump, to a clip whose foot is planted lower
    r, p = rot.copy(), g.copy()
    lift.apply(parents, r, p, np.array([0.05]), np.array([0.05]), g[[3]], ground, DT, 0.05, (-1.0, 0.0), 0.93)
    assert p[3, 1] - ground == pytest.approx(shown_before, abs=1e-6)  # no drop at the jump
