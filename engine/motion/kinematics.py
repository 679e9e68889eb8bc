"""Forward kinematics over all frames at once, and finite-difference velocities."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core import quat

Array = npt.NDArray[np.floating]


def forward_kinematics(
    parents: npt.NDArray[np.int64], local_rotations: Array, local_positions: Array
) -> tuple[Array, Array]:
    """Global rotations (..., J, 4) and positions (..., J, 3) from local ones.

    Requires `parents[j] < j` (as Skeleton guarantees); loops over joints, vectorised over frames.
    """
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    local_positions = np.asarray(local_positions, dtype=np.float64)
    global_rotations = np.empty_like(local_rotations)
    global_positions = np.empty_like(local_positions)
    for j, p in enumerate(parents):
        if p < 0:
            global_rotations[..., j, :] = local_rotations[..., j, :]
            global_positions[..., j, :] = local_positions[..., j, :]
        else:
            global_rotations[..., j, :] = quat.mul(global_rotations[..., p, :], local_rotations[..., j, :])
            global_positions[..., j, :] = (
                quat.rotate(global_rotations[..., p, :], local_positions[..., j, :]) + global_positions[..., p, :]
            )
    return global_rotations, global_positions


def linear_velocities(positions: Array, fps: float) -> Array:
    """Per-frame linear velocities (F, ..., 3) in units/s of positions (F, ..., 3) sampled at `fps`.

    Central differences inside, one-sided differences at the first and last frame, so the output has
    the input's length; a single frame has zero velocity.
    """
    positions = np.asarray(positions, dtype=np.float64)
    out = np.zeros_like(positions)
    if positions.shape[0] < 2:
        return out
    out[1:-1] = (positions[2:] - positions[:-2]) * (0.5 * fps)
    out[0] = (positions[1] - positions[0]) * fps
    out[-1] = (positions[-1] - positions[-2]) * fps
    return out


def angular_velocities(rotations: Array, fps: float) -> Array:
    """Per-frame angular velocities (F, ..., 3) in rad/s, world frame, of rotations (F, ..., 4).

    The velocity is the rotation vector of the relative rotation `q[i+1] * inv(q[i-1])` (shortest arc,
    via the quaternion log) over the time between the samples; one-sided at the ends like
    `linear_velocities`. Sign flips of the quaternions (q vs -q) do not matter.
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    out = np.zeros(rotations.shape[:-1] + (3,), dtype=np.float64)
    if rotations.shape[0] < 2:
        return out
    out[1:-1] = quat.to_scaled_angle_axis(quat.mul_inv(rotations[2:], rotations[:-2])) * (0.5 * fps)
    out[0] = quat.to_scaled_angle_axis(quat.mul_inv(rotations[1], rotations[0])) * fps
    out[-1] = quat.to_scaled_angle_axis(quat.mul_inv(rotations[-1], rotations[-2])) * fps
    return out
