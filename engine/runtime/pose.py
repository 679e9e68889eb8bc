"""Forward kinematics for one pose, vectorised per depth level of the hierarchy (the runtime hot path).

Joints at the same depth have independent parents, so each level is one batched matrix product instead
of a Python loop over joints.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core import quat

Levels = tuple[tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]], ...]


def kinematic_levels(parents: npt.ArrayLike) -> Levels:
    """((joints, their parents), ...) per depth ≥ 1; roots (parent −1) are depth 0."""
    parents = np.asarray(parents, dtype=np.int64)
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        depth[j] = depth[p] + 1 if p >= 0 else 0
    levels = []
    for d in range(1, int(depth.max(initial=0)) + 1):
        joints = np.flatnonzero(depth == d)
        levels.append((joints, parents[joints]))
    return tuple(levels)


def forward_kinematics_levels(levels: Levels, local_rotations: npt.ArrayLike, local_positions: npt.ArrayLike
                              ) -> npt.NDArray[np.float64]:
    """Global joint positions (J, 3) of one pose; local_rotations (J, 4), local_positions (J, 3)."""
    matrices = quat.to_matrix(local_rotations)
    positions = np.array(local_positions, dtype=np.float64)
    for joints, parents in levels:
        parent_matrices = matrices[parents]
        positions[joints] = (parent_matrices @ positions[joints][:, :, None])[:, :, 0] + positions[parents]
        matrices[joints] = parent_matrices @ matrices[joints]
    return positions
