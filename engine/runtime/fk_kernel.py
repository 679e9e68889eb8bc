"""Forward kinematics of one pose in one compiled call (numba), for the frames a montage layers a pose.

`engine.runtime.pose.forward_kinematics_levels` runs a few numpy calls per depth level of the hierarchy
(about 20 levels on the Bandai skeleton): a few hundred µs per call, paid on every frame a montage
plays. `forward_kinematics(parents, levels, rotations, positions)` gives the same global positions from
a loop over joints (the same rotation matrices and products; equal to within 1e-12 m, the order of
a 3-term sum may differ from numpy's matmul) when the joints are ordered parents first (as every loaded skeleton is) and numba is present, else the numpy one.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.runtime.pose import Levels, forward_kinematics_levels

try:  # the compiled loop; without numba the numpy one runs
    from numba import njit
except ImportError:  # pragma: no cover - exercised only without numba
    njit = None


def _fk_loop(parents, rotations, positions, out):
    """Global positions `out` (J, 3) of local rotations (J, 4) / positions (J, 3), parents before children.
    As the numpy FK: each rotation's matrix by `quat.to_matrix`'s formula (so a float32-stored rotation,
    unit only to ~1e-7, moves joints as there), composed parent @ child."""
    joints = parents.shape[0]
    g = np.empty((joints, 3, 3))
    m = np.empty((3, 3))
    for j in range(joints):
        w, x, y, z = rotations[j, 0], rotations[j, 1], rotations[j, 2], rotations[j, 3]
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz = x * y, x * z, y * z
        wx, wy, wz = w * x, w * y, w * z
        m[0, 0], m[0, 1], m[0, 2] = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
        m[1, 0], m[1, 1], m[1, 2] = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
        m[2, 0], m[2, 1], m[2, 2] = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)
        p = parents[j]
        if p < 0:
            for r in range(3):
                out[j, r] = positions[j, r]
                for c in range(3):
                    g[j, r, c] = m[r, c]
            continue
        px, py, pz = positions[j, 0], positions[j, 1], positions[j, 2]
        for r in range(3):
            out[j, r] = (g[p, r, 0] * px + g[p, r, 1] * py + g[p, r, 2] * pz) + out[p, r]
            for c in range(3):
                g[j, r, c] = g[p, r, 0] * m[0, c] + g[p, r, 1] * m[1, c] + g[p, r, 2] * m[2, c]


_fk_compiled = njit(cache=True, nogil=True)(_fk_loop) if njit is not None else None


def parents_first(parents: npt.ArrayLike) -> bool:
    """Whether every joint comes after its parent (what the compiled loop needs)."""
    parents = np.asarray(parents, dtype=np.int64)
    return bool(np.all(parents < np.arange(len(parents))))


def forward_kinematics(parents: npt.NDArray[np.int64] | None, levels: Levels, rotations: npt.ArrayLike,
                       positions: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Global joint positions (J, 3) of one pose. parents: (J,) int64 ordered parents first, or None
    (then, or without numba, the numpy per-level FK over `levels` runs)."""
    if parents is None or _fk_compiled is None:
        return forward_kinematics_levels(levels, rotations, positions)
    out = np.empty((len(parents), 3))
    _fk_compiled(parents, np.ascontiguousarray(rotations, dtype=np.float64),
                 np.ascontiguousarray(positions, dtype=np.float64), out)
    return out


__all__ = ["forward_kinematics", "parents_first"]
