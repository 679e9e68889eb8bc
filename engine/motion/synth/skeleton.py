"""The procedural humanoid: 22 joints with standard names, Y up, +Z forward, metres, T-pose at rest.

The character's left is +X (up x forward = left in a right-handed frame).
"""

from __future__ import annotations

import numpy as np

from engine.motion.skeleton import Skeleton

HIPS_HEIGHT = 0.95
"""Rest height of the Hips joint above the ground (m)."""
THIGH_LENGTH = 0.42
SHIN_LENGTH = 0.42
HIP_WIDTH = 0.09
"""Lateral distance of each upper-leg joint from the hips (m)."""
HIP_DROP = 0.04
"""How far the upper-leg joints sit below the Hips joint (m)."""
ANKLE_HEIGHT = HIPS_HEIGHT - HIP_DROP - THIGH_LENGTH - SHIN_LENGTH
"""Height of the ankle (Foot joint) above the ground when standing (m)."""
TOE_OFFSET = (0.0, -0.05, 0.16)
"""Ankle to ball-of-foot (Toe joint) offset in the foot's frame (m)."""
TOE_HEIGHT = ANKLE_HEIGHT + TOE_OFFSET[1]

_JOINTS: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("Hips", None, (0.0, HIPS_HEIGHT, 0.0)),
    ("Spine", "Hips", (0.0, 0.10, 0.0)),
    ("Spine1", "Spine", (0.0, 0.12, 0.0)),
    ("Spine2", "Spine1", (0.0, 0.12, 0.0)),
    ("Neck", "Spine2", (0.0, 0.17, 0.0)),
    ("Head", "Neck", (0.0, 0.10, 0.0)),
    ("LeftShoulder", "Spine2", (0.04, 0.13, 0.0)),
    ("LeftArm", "LeftShoulder", (0.13, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (0.28, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (0.25, 0.0, 0.0)),
    ("RightShoulder", "Spine2", (-0.04, 0.13, 0.0)),
    ("RightArm", "RightShoulder", (-0.13, 0.0, 0.0)),
    ("RightForeArm", "RightArm", (-0.28, 0.0, 0.0)),
    ("RightHand", "RightForeArm", (-0.25, 0.0, 0.0)),
    ("LeftUpLeg", "Hips", (HIP_WIDTH, -HIP_DROP, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -THIGH_LENGTH, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -SHIN_LENGTH, 0.0)),
    ("LeftToe", "LeftFoot", TOE_OFFSET),
    ("RightUpLeg", "Hips", (-HIP_WIDTH, -HIP_DROP, 0.0)),
    ("RightLeg", "RightUpLeg", (0.0, -THIGH_LENGTH, 0.0)),
    ("RightFoot", "RightLeg", (0.0, -SHIN_LENGTH, 0.0)),
    ("RightToe", "RightFoot", TOE_OFFSET),
)

_END_SITES = {
    "Head": (0.0, 0.16, 0.0),
    "LeftHand": (0.08, 0.0, 0.0),
    "RightHand": (-0.08, 0.0, 0.0),
    "LeftToe": (0.0, 0.0, 0.05),
    "RightToe": (0.0, 0.0, 0.05),
}


def humanoid_skeleton() -> Skeleton:
    """The 22-joint procedural humanoid (a new object each call; all calls are equal)."""
    names = tuple(name for name, _, _ in _JOINTS)
    parents = np.array([-1 if p is None else names.index(p) for _, p, _ in _JOINTS], dtype=np.int64)
    offsets = np.array([off for _, _, off in _JOINTS], dtype=np.float64)
    end_sites = {names.index(name): off for name, off in _END_SITES.items()}
    return Skeleton(names, parents, offsets, end_sites)
