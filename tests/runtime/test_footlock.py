"""Foot locking: two-bone IK reaches its target; planted feet hold still; the pose stays consistent."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, legs_of, lock_feet, two_bone_ik


def _leg_pose(hip_bend=0.3, knee_bend=0.6):
    parents = np.array([-1, 0, 1, 2, 3])  # hips, upper, lower, foot, toe
    offsets = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -hip_bend)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], knee_bend)
    _, g = forward_kinematics(parents, rot, offsets)
    return parents, offsets, rot, g


def test_two_bone_ik_reaches_the_target():
    parents, offsets, rot, g = _leg_pose()
    target = g[3] + np.array([0.04, 0.08, 0.03])  # within reach (the IK keeps 2 % of bend)
    a_global = quat.mul(rot[0], rot[1])
    b_global = quat.mul(a_global, rot[2])
    ra, rb = two_bone_ik(g[1], g[2], g[3], target, a_global, b_global)
    new = rot.copy()
    new[1] = quat.mul(rot[1], ra)
    new[2] = quat.mul(rot[2], rb)
    _, g2 = forward_kinematics(parents, new, offsets)
    np.testing.assert_allclose(g2[3], target, atol=1e-6)
    # Bone lengths are untouched.
    assert np.linalg.norm(g2[2] - g2[1]) == pytest.approx(np.linalg.norm(g[2] - g[1]))


def test_lock_holds_the_foot_and_keeps_fk_consistent():
    parents, offsets, rot, g = _leg_pose()
    legs = (Leg(1, 2, 3).with_below(parents),)
    state = FootLockState.empty(1)
    settings = FootLockSettings()
    rot_out, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g, 1 / 60, settings)
    planted = pos_out[3].copy()
    # The body moves 5 cm forward (as a blend or the sync would move it): the planted foot stays.
    moved_pos = offsets.copy()
    moved_pos[0] = offsets[0] + np.array([0.0, 0.0, 0.05])
    _, g_moved = forward_kinematics(parents, rot, moved_pos)
    rot_out, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g_moved, 1 / 60, settings)
    np.testing.assert_allclose(pos_out[3], planted, atol=1e-6)
    _, fk = forward_kinematics(parents, rot_out, moved_pos)
    np.testing.assert_allclose(fk, pos_out, atol=1e-6)  # local rotations and positions agree
    # The foot keeps its animated world orientation, so the toe moves rigidly with it.
    np.testing.assert_allclose(pos_out[4] - pos_out[3], g_moved[4] - g_moved[3], atol=1e-6)
    # Lifting the foot releases it smoothly back to the animation.
    for _ in range(60):
        rot_out, pos_out, state = lock_feet(state, legs, np.array([False]), parents, rot, g_moved, 1 / 60, settings)
    np.testing.assert_allclose(pos_out[3], g_moved[3], atol=1e-3)


def test_legs_come_from_bone_roles(small_db):
    legs = legs_of(small_db)
    assert [small_db.skeleton.names[leg.foot] for leg in legs] == ["left_foot", "right_foot"]


def test_compiled_ik_equals_the_python_code():
    from engine.runtime import footlock

    if not footlock.COMPILED:
        pytest.skip("numba is not installed: only the Python code exists")
    parents, offsets, rot, g = _leg_pose(0.2, 0.9)
    args = (tuple(g[1]), tuple(g[2]), tuple(g[3]), tuple(g[3] + np.array([0.02, 0.05, 0.01])),
            tuple(quat.mul(rot[0], rot[1])), tuple(quat.mul(quat.mul(rot[0], rot[1]), rot[2])), (-1.0, 0.0, 0.0))
    compiled = footlock._two_bone(*args)
    python = footlock._two_bone.py_func(*args)
    np.testing.assert_allclose(np.array(compiled), np.array(python), atol=1e-12)
