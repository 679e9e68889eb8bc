"""Foot locking: two-bone IK reaches its target; planted feet hold still; the pose stays consistent."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, legs_of, lock_feet, two_bone_ik
from leg_pose import leg_pose as _leg_pose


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
    parents, offsets, rot, g = _leg_pose(0.5, 1.0)  # bent well inside the soft-reach band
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
            tuple(quat.mul(rot[0], rot[1])), tuple(quat.mul(quat.mul(rot[0], rot[1]), rot[2])), (-1.0, 0.0, 0.0), 0.93)
    compiled = footlock._two_bone(*args)
    python = footlock._two_bone.py_func(*args)
    np.testing.assert_allclose(np.array(compiled), np.array(python), atol=1e-12)


def _heading(positions):
    d = positions[4] - positions[3]
    return float(np.arctan2(d[0], d[2]))


@pytest.mark.parametrize("hold", [True, False])
def test_a_locked_foot_keeps_its_heading_while_the_body_turns(hold):
    parents, offsets, rot, g = _leg_pose(0.5, 1.0)
    legs = (Leg(1, 2, 3).with_below(parents),)
    settings = FootLockSettings(hold_heading=hold)
    state = FootLockState.empty(1)
    _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g, 1 / 60, settings)
    start = _heading(pos_out)
    turned = rot.copy()
    turned[0] = quat.from_axis_angle([0.0, 1.0, 0.0], 0.3)  # the body (and the animated foot) turns 0.3 rad
    _, g_turned = forward_kinematics(parents, turned, offsets)
    rot_out, pos_out, state = lock_feet(state, legs, np.array([True]), parents, turned, g_turned, 1 / 60, settings)
    np.testing.assert_allclose(pos_out[3], g[3], atol=1e-6)  # the ankle stays
    _, fk = forward_kinematics(parents, rot_out, offsets)
    np.testing.assert_allclose(fk, pos_out, atol=1e-6)
    assert np.linalg.norm(pos_out[4] - pos_out[3]) == pytest.approx(np.linalg.norm(g[4] - g[3]))
    if hold:
        assert _heading(pos_out) == pytest.approx(start, abs=1e-6)
        # Past max_twist the foot stays planted and pivots: its heading turns along, max_twist short of
        # the animation's, and the ankle does not move.
        far = rot.copy()
        far[0] = quat.from_axis_angle([0.0, 1.0, 0.0], 0.3 + settings.max_twist)
        _, g_far = forward_kinematics(parents, far, offsets)
        _, pos_far, state = lock_feet(state, legs, np.array([True]), parents, far, g_far, 1 / 60, settings)
        assert state.locked[0]
        np.testing.assert_allclose(pos_far[3], g[3], atol=1e-4)  # within the two-pass IK's accuracy
        twist = (_heading(pos_far) - _heading(g_far) + np.pi) % (2 * np.pi) - np.pi
        assert abs(twist) == pytest.approx(settings.max_twist, abs=1e-6)
        for _ in range(120):  # lifted: the heading returns to the animation (2 s: 10 release halflives)
            _, pos_far, state = lock_feet(state, legs, np.array([False]), parents, far, g_far, 1 / 60, settings)
        assert _heading(pos_far) == pytest.approx(_heading(g_far), abs=1e-3)
    else:
        assert _heading(pos_out) == pytest.approx(_heading(g_turned), abs=1e-6)


def test_a_foot_landing_fast_is_locked_only_once_it_slows_down():
    parents, offsets, rot, g = _leg_pose()
    legs = (Leg(1, 2, 3).with_below(parents),)
    settings = FootLockSettings(engage_speed=0.5)
    state = FootLockState.empty(1)
    _, _, state = lock_feet(state, legs, np.array([False]), parents, rot, g, 1 / 60, settings)
    moved_pos = offsets.copy()
    moved_pos[0] = offsets[0] + np.array([0.0, 0.0, 0.05])  # 3 m/s: the contact starts mid-blend
    _, g_moved = forward_kinematics(parents, rot, moved_pos)
    _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g_moved, 1 / 60, settings)
    assert not state.locked[0]
    np.testing.assert_allclose(pos_out, g_moved, atol=1e-9)  # the animation shows through
    _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g_moved, 1 / 60, settings)
    assert state.locked[0]  # still now: planted where it stands
    np.testing.assert_allclose(state.position[0], g_moved[3], atol=1e-9)


def _knee_angle(g):
    u, v = g[1] - g[2], g[3] - g[2]
    return float(np.arccos(np.clip(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)), -1.0, 1.0)))


def test_soft_reach_eases_the_knee_toward_full_extension_without_a_snap():
    parents, offsets, rot, g = _leg_pose(0.2, 0.5)
    a_global = quat.mul(rot[0], rot[1])
    b_global = quat.mul(a_global, rot[2])
    length = 0.84
    direction = (g[3] - g[1]) / np.linalg.norm(g[3] - g[1])
    angles, reached = [], []
    for distance in np.linspace(0.70, 1.10, 401):  # from bent to far past full extension
        target = g[1] + direction * distance
        ra, rb = two_bone_ik(g[1], g[2], g[3], target, a_global, b_global, soft_reach=0.93)
        new = rot.copy()
        new[1] = quat.mul(rot[1], ra)
        new[2] = quat.mul(rot[2], rb)
        _, g2 = forward_kinematics(parents, new, offsets)
        angles.append(_knee_angle(g2))
        reached.append(np.linalg.norm(g2[3] - g2[1]))
    reached = np.array(reached)
    assert reached.max() < length  # never quite straight
    assert np.all(np.diff(reached) > -1e-9)  # further targets never pull the foot back in
    steps_ = np.abs(np.diff(angles))
    # The knee straightens gradually: no step is much larger than the ones before the soft band.
    assert steps_.max() < 3.0 * np.median(steps_[:50])


def test_a_lock_holds_for_the_whole_contact_even_far_from_the_animation():
    parents, offsets, rot, g = _leg_pose(0.5, 1.0)
    legs = (Leg(1, 2, 3).with_below(parents),)
    settings = FootLockSettings()
    state = FootLockState.empty(1)
    _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g, 1 / 60, settings)
    planted = pos_out[3].copy()
    for shift in np.linspace(0.0, 0.3, 19):  # the body drifts 30 cm during the contact
        moved = offsets.copy()
        moved[0] = offsets[0] + np.array([0.0, 0.0, shift])
        _, g_moved = forward_kinematics(parents, rot, moved)
        _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g_moved, 1 / 60, settings)
        assert state.locked[0]
    # Out of reach now: the foot trails toward the lock as far as the leg allows, never ahead of it.
    assert pos_out[3][2] < g_moved[3][2]
    assert abs(pos_out[3][0] - planted[0]) < 0.02


def test_a_planted_ankle_follows_the_animations_height():
    parents, offsets, rot, g = _leg_pose(0.5, 1.0)
    legs = (Leg(1, 2, 3).with_below(parents),)
    for follow in (True, False):
        state = FootLockState.empty(1)
        settings = FootLockSettings(follow_height=follow)
        _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, rot, g, 1 / 60, settings)
        planted = pos_out[3].copy()
        heel_off = rot.copy()
        heel_off[2] = quat.mul(rot[2], quat.from_axis_angle([1.0, 0, 0], 0.15))  # the knee bends: the ankle lifts
        _, g_up = forward_kinematics(parents, heel_off, offsets)
        assert g_up[3][1] > planted[1] + 0.01
        _, pos_out, state = lock_feet(state, legs, np.array([True]), parents, heel_off, g_up, 1 / 60, settings)
        np.testing.assert_allclose(pos_out[3][[0, 2]], planted[[0, 2]], atol=1e-4)  # held on the ground
        expected = g_up[3][1] if follow else planted[1]
        assert pos_out[3][1] == pytest.approx(expected, abs=1e-4)
