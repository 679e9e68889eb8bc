"""Inertialization keeps the shown pose and its velocity continuous through a jump, then decays."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.runtime import inertialize as inert


def random_pose(rng, joints):
    rot = quat.normalize(rng.normal(size=(joints, 4)))
    return rot, rng.normal(size=(joints, 3)), rng.normal(size=(joints, 3)), rng.normal(size=(joints, 3))


def test_transition_keeps_shown_pose():
    rng = np.random.default_rng(3)
    src_rot, src_av, src_pos, src_vel = random_pose(rng, 5)
    dst_rot, dst_av, dst_pos, dst_vel = random_pose(rng, 5)
    old = inert.Offsets(rng.normal(size=(5, 3)) * 0.3, rng.normal(size=(5, 3)), rng.normal(size=(5, 3)), rng.normal(size=(5, 3)))
    shown_rot, shown_pos = inert.apply(old, src_rot, src_pos)
    new = inert.transition(old, src_rot, src_av, src_pos, src_vel, dst_rot, dst_av, dst_pos, dst_vel)
    after_rot, after_pos = inert.apply(new, dst_rot, dst_pos)
    np.testing.assert_allclose(after_pos, shown_pos, atol=1e-12)
    assert np.all(quat.angle_between(after_rot, shown_rot) < 1e-6)
    np.testing.assert_allclose(new.velocity + dst_vel, old.velocity + src_vel, atol=1e-12)


def test_shown_angular_velocity_is_continuous_through_a_jump():
    """Finite differences of the shown rotation just before and just after a jump agree (a fast joint
    with a large offset, where a plain sum of rates would turn the motion at the jump)."""
    rng = np.random.default_rng(5)
    joints, h = 4, 1e-5
    src_rot = quat.normalize(rng.normal(size=(joints, 4)))
    dst_rot = quat.mul(quat.from_scaled_angle_axis(rng.normal(0.0, 0.4, (joints, 3))), src_rot)  # ~40° apart
    src_av, dst_av = rng.normal(0.0, 8.0, (2, joints, 3))
    zero = np.zeros((joints, 3))
    old = inert.Offsets(rng.normal(0.0, 0.3, (joints, 3)), rng.normal(size=(joints, 3)), zero, zero)

    def shown(offsets, rot, av, t):
        off = inert.decay(offsets, 0.15, t)
        return inert.apply(off, quat.mul(quat.from_scaled_angle_axis(av * t), rot), zero)[0]

    def rate(a, b):
        return quat.to_scaled_angle_axis(quat.abs(quat.mul_inv(b, a))) / h

    new = inert.transition(old, src_rot, src_av, zero, zero, dst_rot, dst_av, zero, zero)
    before = rate(shown(old, src_rot, src_av, -h), shown(old, src_rot, src_av, 0.0))
    after = rate(shown(new, dst_rot, dst_av, 0.0), shown(new, dst_rot, dst_av, h))
    error = np.abs(after - before).max()
    plain = inert.Offsets(new.rotation, old.angular_velocity + src_av - dst_av, zero, zero)
    plain_error = np.abs(rate(shown(plain, dst_rot, dst_av, 0.0), shown(plain, dst_rot, dst_av, h)) - before).max()
    assert error < 1e-3 * np.abs(before).max() and plain_error > 0.1 * np.abs(before).max()


def test_decay_halflife_and_dt_independence():
    off = inert.Offsets(np.full((2, 3), 0.2), np.zeros((2, 3)), np.ones((2, 3)), np.zeros((2, 3)))
    one = inert.decay(off, 0.1, 0.5)
    many = off
    for _ in range(50):
        many = inert.decay(many, 0.1, 0.01)
    np.testing.assert_allclose(one.position, many.position, atol=1e-12)
    np.testing.assert_allclose(one.rotation, many.rotation, atol=1e-12)
    assert np.abs(one.position).max() < 0.01 and np.abs(one.rotation).max() < 0.002
    half = inert.decay(off, 0.1, 0.1)
    assert 0.4 < half.position[0, 0] < 0.65
    assert not off.is_zero()


def test_the_root_keeps_its_velocity_through_a_jump_and_eases_into_the_new_one():
    from engine.runtime.inertialize import RootOffset, root_decay, root_transition

    source, destination = (2.0, 0.5, 1.0), (0.4, 0.0, -0.5)  # (vx, vz, yaw rate) of the old and new clip
    offset = root_transition(RootOffset(), source, destination)
    dt = 1e-4
    _, dx, dz, dyaw = root_decay(offset, 0.15, dt)
    # The shown root moves at the old clip's rate right after the jump ...
    assert (destination[0] + dx / dt, destination[1] + dz / dt, destination[2] + dyaw / dt) == pytest.approx(source, rel=1e-2)
    # ... the offset adds no net displacement once it settles, and the new clip's rate takes over.
    total = np.zeros(3)
    for _ in range(600):
        offset, dx, dz, dyaw = root_decay(offset, 0.15, 1 / 60)
        total += (dx, dz, dyaw)
    np.testing.assert_allclose(total, 0.0, atol=1e-6)
    assert max(abs(offset.vx), abs(offset.vz), abs(offset.yaw_rate)) < 1e-6
    # A second jump while the first still decays adds on top, so the rate stays continuous.
    twice = root_transition(root_transition(RootOffset(), source, destination), destination, (0.0, 0.0, 0.0))
    assert (twice.vx, twice.vz, twice.yaw_rate) == pytest.approx(source)


def test_compiled_transition_equals_the_reference():
    from engine.runtime import pose_kernel

    if not pose_kernel.NUMBA:
        pytest.skip("numba is not installed (the `fast` extra); only the numpy reference exists")
    rng = np.random.default_rng(8)
    for scale in (1e-9, 0.3, 2.5):  # tiny, ordinary and near-half-turn offsets
        src, dst = random_pose(rng, 9), random_pose(rng, 9)
        old = inert.Offsets(rng.normal(size=(9, 3)) * scale, rng.normal(size=(9, 3)), rng.normal(size=(9, 3)),
                            rng.normal(size=(9, 3)))
        args = (src[0], src[1], src[2], src[3], dst[0], dst[1], dst[2], dst[3])
        a, b = inert.transition(old, *args), pose_kernel.transition_numba(old, *args)
        for name in ("rotation", "angular_velocity", "position", "velocity"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-9, err_msg=name)
