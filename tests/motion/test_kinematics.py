"""Forward kinematics on a hand-checked chain; linear and angular velocities against analytic motion."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import angular_velocities, forward_kinematics, linear_velocities


def test_forward_kinematics_of_a_bent_chain():
    parents = np.array([-1, 0, 1])
    rot = quat.identity((2, 3))
    pos = np.zeros((2, 3, 3))
    pos[:, 0] = [1.0, 0.0, 0.0]
    pos[:, 1] = [0.0, 1.0, 0.0]
    pos[:, 2] = [0.0, 1.0, 0.0]
    # Frame 1: the root turns +90 deg about Z, the middle joint another +90 deg.
    rot[1, 0] = quat.from_axis_angle([0.0, 0.0, 1.0], np.pi / 2)
    rot[1, 1] = quat.from_axis_angle([0.0, 0.0, 1.0], np.pi / 2)
    grot, gpos = forward_kinematics(parents, rot, pos)
    assert np.allclose(gpos[0], [[1, 0, 0], [1, 1, 0], [1, 2, 0]])
    assert np.allclose(gpos[1], [[1, 0, 0], [0, 0, 0], [0, -1, 0]], atol=1e-12)
    assert np.allclose(np.abs(quat.dot(grot[1, 2], quat.from_axis_angle([0, 0, 1.0], np.pi))), 1.0)


def test_linear_velocity_central_inside_one_sided_at_ends():
    fps = 30.0
    t = np.arange(40) / fps
    p = np.stack([np.sin(t), t * t, 3.0 * t], axis=-1)[:, None, :]  # (F, 1, 3)
    v = linear_velocities(p, fps)
    assert v.shape == p.shape
    # Central differences are exact for quadratics and second order for the sine.
    assert np.allclose(v[1:-1, 0, 1], 2.0 * t[1:-1], atol=1e-12)
    assert np.allclose(v[1:-1, 0, 0], np.cos(t[1:-1]), atol=(1 / fps) ** 2)
    assert np.allclose(v[:, 0, 2], 3.0)
    assert v[0, 0, 1] == pytest.approx((p[1, 0, 1] - p[0, 0, 1]) * fps)
    assert v[-1, 0, 1] == pytest.approx((p[-1, 0, 1] - p[-2, 0, 1]) * fps)


def test_velocities_of_a_single_frame_are_zero():
    assert np.all(linear_velocities(np.ones((1, 5, 3)), 60.0) == 0.0)
    assert np.all(angular_velocities(quat.identity((1, 5)), 60.0) == 0.0)


def test_angular_velocity_of_a_constant_spin_in_world_frame():
    fps = 60.0
    omega = np.array([0.3, -2.0, 1.1])  # rad/s, world frame
    q0 = quat.from_euler([0.4, -0.7, 1.2], "zyx")
    t = np.arange(50) / fps
    # World-frame spin: the increment multiplies on the left.
    q = quat.mul(quat.from_scaled_angle_axis(omega * t[:, None]), q0)
    # Random sign flips must not matter (q and -q are the same rotation).
    q = q * np.where(np.random.default_rng(3).random(50) < 0.5, -1.0, 1.0)[:, None]
    w = angular_velocities(q, fps)
    assert w.shape == (50, 3)
    assert np.allclose(w, omega, atol=1e-9)


def test_angular_velocity_broadcasts_over_joints():
    fps = 30.0
    t = np.arange(10) / fps
    q = np.stack([quat.from_axis_angle([0, 1.0, 0], 2.0 * t), quat.from_axis_angle([1.0, 0, 0], -t)], axis=1)
    w = angular_velocities(q, fps)
    assert w.shape == (10, 2, 3)
    assert np.allclose(w[:, 0], [0, 2.0, 0])
    assert np.allclose(w[:, 1], [-1.0, 0, 0])
