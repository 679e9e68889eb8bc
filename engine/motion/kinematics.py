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
