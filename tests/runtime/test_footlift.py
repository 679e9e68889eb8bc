"""Swing-foot clearance (engine.runtime.footlift): a blend that holds an ankle or toe below the clip's own
height plus its decaying offset is lifted to it by IK; it never pushes a foot down; a new jump while
lifted does not drop the foot; the clip heights come from forward kinematics of the database frames."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlift import EASE_M, SwingLift, foot_height_table
from engine.runtime.footlock import FootLockState, Leg
from leg_pose import leg_pose as _leg_pose

DT = 1 / 60
HINGE = (-1.0, 0.0)


def _clip(g, ground, ankle):
    """(1, 2) clip heights with the ankle at `ankle` and the toe where the pose has it relative to it."""
    return np.array([[ankle, ankle + g[4, 1] - g[3, 1]]])


def _step(lift, parents, rot, g, ground, clip, before=None):
    """One frame: the clip's heights now (and at the jump's destination), the shown pose g unchanged."""
    lift.table = np.stack([clip, clip if before is None else before])  # frame 0: now, frame 1: before
    lock = FootLockState.empty(1)
    lock.previous[:] = g[3]
    lock.previous_toe[:] = g[4]
    r, p = rot.copy(), g.copy()
    lift.apply(parents, r, p, lock.data, (0, 0, 0.0), None if before is None else (1, 1, 0.0), ground, DT, 0.05,
               HINGE, 0.93)
    return r, p


def _armed(clip_height: float, shown_height: float):
    """A lift armed at a jump whose shown ankle was `shown_height - clip_height` above the clip's."""
    parents, offsets, rot, g = _leg_pose(0.5, 1.0)
    lift = SwingLift((Leg(1, 2, 3).with_below(parents),), table=np.zeros((1, 1, 2)))
    lift.start(0.0)
    ground = g[3, 1] - shown_height
    clip = _clip(g, ground, clip_height)
    r, p = _step(lift, parents, rot, g, ground, clip, clip)
    np.testing.assert_array_equal(p, g)  # the jump's frame only measures
    return lift, parents, offsets, rot, g, ground


def test_the_jump_frame_takes_the_offsets():
    lift, *_ = _armed(clip_height=0.10, shown_height=0.08)
    np.testing.assert_allclose(lift.offset[0], [-0.02, 0.0, -0.02, 0.0], atol=1e-12)


def test_a_foot_held_low_by_the_blend_is_lifted_toward_the_clip_and_fk_stays_consistent():
    # Shown 2 cm below the clip at the jump; the blend keeps it there while the clip's foot rises.
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.10, shown_height=0.08)
    heights = []
    for frame in range(1, 31):
        r, p = _step(lift, parents, rot, g, ground, _clip(g, ground, 0.10 + 0.002 * frame))
        _, fk = forward_kinematics(parents, r, offsets)
        np.testing.assert_allclose(fk, p, atol=1e-6)  # the IK kept local rotations and positions in step
        np.testing.assert_allclose(p[4] - p[3], g[4] - g[3], atol=1e-6)  # the foot keeps its orientation
        heights.append(p[3, 1] - ground)
    deficit = 0.10 + 0.002 * 30 + lift.offset[0, 0] - 0.08
    # Toward the clip's own height: a deficit d is lifted by d² / (d + EASE_M) (a straight knee bends smoothly).
    assert heights[-1] == pytest.approx(0.08 + deficit**2 / (deficit + EASE_M), abs=1e-4)
    assert all(b >= a - 1e-9 for a, b in zip(heights, heights[1:]))  # rising smoothly, never dropping
    assert abs(lift.offset[0, 0]) < 1e-3  # the offset has (nearly) decayed after 0.5 s at a 0.05 s halflife


def test_a_toe_held_low_lifts_the_leg_even_when_the_ankle_is_high_enough():
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.08, shown_height=0.08)
    clip = _clip(g, ground, 0.08)
    clip[0, 1] += 0.03  # the clip has its toes 3 cm higher (a foot pitched up) than the blend shows
    r, p = _step(lift, parents, rot, g, ground, clip)
    assert p[4, 1] - g[4, 1] == pytest.approx(0.03**2 / (0.03 + EASE_M), abs=1e-3)  # by the toe's (eased) deficit


def test_it_never_pushes_a_foot_down():
    # Shown 3 cm above a clip that has the foot planted: the blend's own (higher) foot is left alone.
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.08, shown_height=0.11)
    for _ in range(10):
        r, p = _step(lift, parents, rot, g, ground, _clip(g, ground, 0.08))
        np.testing.assert_array_equal(p, g)
        np.testing.assert_array_equal(r, rot)


def test_a_new_jump_while_lifted_keeps_the_shown_foot_where_it_was():
    lift, parents, offsets, rot, g, ground = _armed(clip_height=0.10, shown_height=0.08)
    for frame in range(1, 6):
        r, p = _step(lift, parents, rot, g, ground, _clip(g, ground, 0.10 + 0.004 * frame))
    shown_before = p[3, 1] - ground
    assert shown_before > 0.081  # lifted
    lift.start(0.0)  # another jump, to a clip whose foot is planted lower
    low = _clip(g, ground, 0.05)
    r, p = _step(lift, parents, rot, g, ground, low, low)
    assert p[3, 1] - ground == pytest.approx(shown_before, abs=1e-6)  # no drop at the jump


def test_the_clip_heights_are_the_database_frames_forward_kinematics():
    # hips, upper, lower, foot, toe (leg 0) and a second leg without a toe: upper, lower, foot.
    parents = np.array([-1, 0, 1, 2, 3, 0, 5, 6])
    rng = np.random.default_rng(3)
    frames = 6
    rot = quat.normalize(rng.normal(size=(frames, 8, 4)))
    pos = rng.normal(size=(frames, 8, 3)) * 0.3
    db = SimpleNamespace(_cache={}, skeleton=SimpleNamespace(parents=parents), local_rotations=rot,
                         local_positions=pos, num_frames=frames)
    legs = (Leg(1, 2, 3).with_below(parents), Leg(5, 6, 7).with_below(parents))
    table = foot_height_table(db, legs)
    _, g = forward_kinematics(parents, rot, pos)
    assert table.shape == (frames, 2, 2)
    np.testing.assert_allclose(table[:, 0], g[:, [3, 4], 1], atol=1e-12)  # ankle and toe heights
    np.testing.assert_allclose(table[:, 1], g[:, [7, 7], 1], atol=1e-12)  # no toe: the ankle twice
    assert foot_height_table(db, legs) is table  # once per database
