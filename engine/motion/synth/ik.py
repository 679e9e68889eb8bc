"""Analytic two-bone IK (hip-knee-ankle) over all frames at once.

Bones point along their local -Y at rest and bend about their local +X (the knee hinge), as in the
procedural humanoid's legs.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core import quat

Array = npt.NDArray[np.float64]


def _unit(v: Array) -> Array:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _frame(x: Array, y: Array, z: Array) -> Array:
    """Quaternion of the rotation whose columns are the axes x, y, z (each (F, 3), orthonormal)."""
    return quat.from_matrix(np.stack([x, y, z], axis=-1))


def two_bone_ik(
    root: Array, target: Array, pole: Array, upper: float, lower: float
) -> tuple[Array, Array]:
    """Global rotations (F, 4) of the upper and lower bone reaching from `root` (F, 3) to `target` (F, 3).

    The middle joint bends toward `pole` (F, 3), a direction (e.g. the knee's forward). Targets out
    of reach are clamped to just short of full extension (the chain then points at them).
    """
    to_target = target - root
    dist = np.linalg.norm(to_target, axis=-1)
    reach = np.clip(dist, abs(upper - lower) + 1e-6, (upper + lower) * (1.0 - 1e-9))
    direction = _unit(to_target)
    # Bend direction: the pole made perpendicular to the chain.
    bend = pole - np.sum(pole * direction, axis=-1, keepdims=True) * direction
    bend = _unit(bend)
    cos_a = np.clip((upper**2 + reach**2 - lower**2) / (2.0 * upper * reach), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    mid = root + upper * (cos_a[:, None] * direction + sin_a[:, None] * bend)
    end = root + reach[:, None] * direction

    upper_y = _unit(root - mid)  # local +Y points back up the bone
    upper_z = _unit(bend - np.sum(bend * upper_y, axis=-1, keepdims=True) * upper_y)
    hinge = np.cross(upper_y, upper_z)
    lower_y = _unit(mid - end)
    lower_z = np.cross(hinge, lower_y)
    return _frame(hinge, upper_y, upper_z), _frame(hinge, lower_y, lower_z)
