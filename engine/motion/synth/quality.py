"""Foot skate of a clip: how fast the part of each foot that touches the ground slides along it."""

from __future__ import annotations

import numpy as np

from engine.motion.clip import Clip
from engine.motion.roles import bone_roles

CONTACT_HEIGHT = 0.02
"""Metres above a joint's ground height within which the foot counts as touching the ground."""
GROUND_PERCENTILE = 5.0
"""A joint's ground height is this percentile of its heights over the clip (robust to a few dips)."""


def foot_skate(clip: Clip, *, contact_height: float = CONTACT_HEIGHT, roles: dict[str, str] | None = None) -> float:
    """Mean horizontal speed (cm/s) of each foot's contact point over the frames it touches the ground.

    The contact point of a foot is whichever of its ankle and toe joints is nearer its own ground height
    (the GROUND_PERCENTILE of its heights over the clip; the toe once the heel is up); the foot touches
    the ground while that point is less than `contact_height` above it (in this frame and the previous).
    Flat ground is assumed. 0 when no foot ever touches.
    """
    roles = bone_roles(clip.skeleton) if roles is None else roles
    g = clip.global_positions()
    total, count = 0.0, 0
    for side in ("left", "right"):
        joints = [clip.skeleton.index(roles[f"{side}_foot"])]
        if f"{side}_toe" in roles:
            joints.append(clip.skeleton.index(roles[f"{side}_toe"]))
        points = g[:, joints]  # (F, K, 3)
        heights = points[..., 1] - np.percentile(points[..., 1], GROUND_PERCENTILE, axis=0)
        pick = np.argmin(heights, axis=1)  # (F,)
        rows = np.arange(1, g.shape[0])
        here, before = points[rows, pick[1:]], points[rows - 1, pick[1:]]
        speed = np.linalg.norm((here - before)[:, [0, 2]], axis=1) * clip.fps
        height = heights[np.arange(g.shape[0]), pick]
        contact = (height[1:] < contact_height) & (height[:-1] < contact_height)
        total += float(speed[contact].sum())
        count += int(contact.sum())
    return 100.0 * total / count if count else 0.0
