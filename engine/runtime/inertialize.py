"""Inertialization: hide a jump between poses by decaying the difference instead of cross-fading.

On a jump the offset between the pose being shown (source) and the new pose (destination) is recorded
per joint — positions as vectors, rotations as scaled angle-axis, plus their velocities — and then
decays to zero with a critically damped spring (halflife ≈ 0.1 s). Output = offset ∘ animation, so the
shown pose and its velocity are continuous through the jump. Arrays are (J, 3) / (J, 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.spring import decay_spring_exact, spring_rate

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
    old = quat.from_scaled_angle_axis(offsets.rotation)
    shown = quat.mul(old, src_rotations)
    new = quat.abs(quat.mul_inv(shown, dst_rotations))
    rotation = quat.to_scaled_angle_axis(new)
    # The shown rate is the offset's own rate plus the animation's, turned by the offset (rates are
    # left-multiplied, in the parent's frame): keep it across the jump. The offset's rate as a rotation
    # is its scaled-angle-axis derivative through the exponential's Jacobian. A plain sum of rates
    # instead turns a fast joint with a large offset (a swinging foot) at the jump: a pop.
    shown_rate = _jacobian(offsets.rotation, offsets.angular_velocity) + quat.rotate(old, src_angular_velocities)
    return Offsets(
        rotation=rotation,
        angular_velocity=_jacobian(rotation, shown_rate - quat.rotate(new, dst_angular_velocities), inverse=True),
        position=offsets.position + src_positions - dst_positions,
        velocity=offsets.velocity + src_velocities - dst_velocities,
    )


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross products (J, 3) (np.cross costs more than the arithmetic at these sizes)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _jacobian(phi: FloatArray, w: FloatArray, inverse: bool = False) -> FloatArray:
    """The left Jacobian of the rotation exponential at scaled angle-axis phi (J, 3) applied to w (J, 3):
    the angular velocity of exp(phi(t)) for d(phi)/dt = w; with `inverse`, d(phi)/dt for angular velocity w."""
    theta = np.linalg.norm(phi, axis=-1, keepdims=True)
    small = theta < 1e-6
    t = np.where(small, 1.0, theta)
    c1 = _cross(phi, w)
    c2 = _cross(phi, c1)
    if inverse:
        b = np.where(small, 1.0 / 12.0, 1.0 / t**2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(np.minimum(t, np.pi - 1e-6))))
        return w - 0.5 * c1 + b * c2
    a = np.where(small, 0.5, (1.0 - np.cos(t)) / t**2)
    b = np.where(small, 1.0 / 6.0, (t - np.sin(t)) / t**3)
    return w + a * c1 + b * c2


def decay(offsets: Offsets, halflife: float, dt: float) -> Offsets:
    """Offsets after `dt` seconds of critically damped decay toward zero (exact for any dt)."""
    rotation, angular_velocity = decay_spring_exact(offsets.rotation, offsets.angular_velocity, halflife, dt)
    position, velocity = decay_spring_exact(offsets.position, offsets.velocity, halflife, dt)
    return Offsets(rotation, angular_velocity, position, velocity)


def apply(offsets: Offsets, rotations: FloatArray, positions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The shown pose: rotations (J, 4) and positions (J, 3) with the offsets added."""
    return quat.mul(quat.from_scaled_angle_axis(offsets.rotation), rotations), positions + offsets.position


@dataclass(frozen=True)
class RootOffset:
    """The character root's own inertialization on the ground: an offset (x, z metres, yaw radians) and
    its rates, decaying like the joints' offsets. At a jump the new clip's root usually moves at another
    speed (or turns at another rate) than the old one: the difference goes into the rates, so the whole
    body keeps its velocity through the jump and eases into the new clip's, with no net displacement."""

    x: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vz: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0


def root_transition(offset: RootOffset, source: tuple[float, float, float],
                    destination: tuple[float, float, float]) -> RootOffset:
    """The root offset after a jump: source / destination root velocities (x, z in the world, yaw rate)."""
    return RootOffset(offset.x, offset.z, offset.vx + source[0] - destination[0],
                      offset.vz + source[1] - destination[1], offset.yaw,
                      offset.yaw_rate + source[2] - destination[2])


def root_decay(offset: RootOffset, halflife: float, dt: float) -> tuple[RootOffset, float, float, float]:
    """The root offset `dt` seconds on, and how far it moved the root meanwhile (dx, dz, dyaw)."""
    if max(abs(offset.vx), abs(offset.vz), abs(offset.yaw_rate)) < 1e-7 and \
            max(abs(offset.x), abs(offset.z), abs(offset.yaw)) < 1e-9:
        return _ROOT_AT_REST, 0.0, 0.0, 0.0  # settled (the usual case between jumps)
    y = spring_rate(halflife)
    # `decay_spring_step` three times, written out with its one exponential shared (the same operations).
    e = math.exp(-y * dt)
    j1 = offset.vx + offset.x * y
    x, vx = e * (offset.x + j1 * dt), e * (offset.vx - j1 * y * dt)
    j1 = offset.vz + offset.z * y
    z, vz = e * (offset.z + j1 * dt), e * (offset.vz - j1 * y * dt)
    j1 = offset.yaw_rate + offset.yaw * y
    yaw, w = e * (offset.yaw + j1 * dt), e * (offset.yaw_rate - j1 * y * dt)
    return RootOffset(x, z, vx, vz, yaw, w), x - offset.x, z - offset.z, yaw - offset.yaw


_ROOT_AT_REST = RootOffset()
