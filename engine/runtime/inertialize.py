"""Inertialization: hide a jump between poses by decaying the difference instead of cross-fading.

On a jump the offset between the pose being shown (source) and the new pose (destination) is recorded
per joint — positions as vectors, rotations as scaled angle-axis, plus their velocities — and then
decays to zero with a critically damped spring (halflife ≈ 0.1 s). Output = offset ∘ animation, so the
shown pose and its velocity are continuous through the jump. Arrays are (J, 3) / (J, 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.spring import decay_spring_exact

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Offsets:
    """Per-joint offsets: rotation (J, 3) scaled angle-axis, angular velocity (J, 3), position and
    linear velocity (J, 3)."""

    rotation: FloatArray
    angular_velocity: FloatArray
    position: FloatArray
    velocity: FloatArray

    @classmethod
    def zeros(cls, joints: int) -> "Offsets":
        z = np.zeros((joints, 3))
        return cls(z, z.copy(), z.copy(), z.copy())

    def is_zero(self, tolerance: float = 0.0) -> bool:
        return all(float(np.abs(a).max(initial=0.0)) <= tolerance
                   for a in (self.rotation, self.angular_velocity, self.position, self.velocity))


def transition(offsets: Offsets,
               src_rotations: FloatArray, src_angular_velocities: FloatArray,
               src_positions: FloatArray, src_velocities: FloatArray,
               dst_rotations: FloatArray, dst_angular_velocities: FloatArray,
               dst_positions: FloatArray, dst_velocities: FloatArray) -> Offsets:
    """Offsets after jumping from the source animation pose (under the current offsets) to the destination.

    The shown pose (offsets applied to the source) equals the destination with the new offsets applied,
    for positions, rotations and both velocities.
    """
    shown = quat.mul(quat.from_scaled_angle_axis(offsets.rotation), src_rotations)
    rotation = quat.to_scaled_angle_axis(quat.abs(quat.mul_inv(shown, dst_rotations)))
    return Offsets(
        rotation=rotation,
        angular_velocity=offsets.angular_velocity + src_angular_velocities - dst_angular_velocities,
        position=offsets.position + src_positions - dst_positions,
        velocity=offsets.velocity + src_velocities - dst_velocities,
    )


def decay(offsets: Offsets, halflife: float, dt: float) -> Offsets:
    """Offsets after `dt` seconds of critically damped decay toward zero (exact for any dt)."""
    rotation, angular_velocity = decay_spring_exact(offsets.rotation, offsets.angular_velocity, halflife, dt)
    position, velocity = decay_spring_exact(offsets.position, offsets.velocity, halflife, dt)
    return Offsets(rotation, angular_velocity, position, velocity)


def apply(offsets: Offsets, rotations: FloatArray, positions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The shown pose: rotations (J, 4) and positions (J, 3) with the offsets added."""
    return quat.mul(quat.from_scaled_angle_axis(offsets.rotation), rotations), positions + offsets.position
