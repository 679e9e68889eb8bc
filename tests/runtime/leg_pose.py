"""A one-leg test skeleton (hips, upper leg, lower leg, foot, toe) posed with a bent hip and knee, for
the foot lock and swing lift tests."""

from __future__ import annotations

import numpy as np

from engine.core import quat
from engine.motion.kinematics import forward_kinematics


def leg_pose(hip_bend: float = 0.3, knee_bend: float = 0.6):
    """parents (5,), local offsets (5, 3), local rotations (5, 4) and global positions (5, 3)."""
    parents = np.array([-1, 0, 1, 2, 3])  # hips, upper, lower, foot, toe
    offsets = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -hip_bend)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], knee_bend)
    _, g = forward_kinematics(parents, rot, offsets)
    return parents, offsets, rot, g
