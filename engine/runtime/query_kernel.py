"""The search query of one frame in one compiled call (`Character._query` with the numba kernel), and
the matched frame's trajectory placed in the world (`Character._matched`).

The query is the current frame's raw features with its trajectory columns replaced by the prediction,
turned into the character root's frame, normalised and cast to float32. `Character._query` writes that
as a few numpy expressions; `query_numba` is the same float64 operations in the same order, one value at
a time (no fused multiply-adds: numba leaves them unfused without fastmath), so the two agree bit for
bit (tests/runtime/test_query_kernel.py). Without numba `NUMBA` is False and the numpy form is used.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

try:
    import numba

    @numba.njit(cache=True, nogil=True)
    def _query_kernel(features, frame, mean, scale, rx, rz, c, s, positions, directions, velocities,
                      kinds, times, x_cols, z_cols, raw, out):  # pragma: no cover - compiled
        dims = mean.shape[0]
        for d in range(dims):
            raw[d] = np.float64(features[frame, d]) * scale[d] + mean[d]
        for k in range(kinds.shape[0]):
            t = times[k]
            kind = kinds[k]
            if kind == 0:
                sx, sz = positions[t, 0] - rx, positions[t, 2] - rz
            elif kind == 1:
                sx, sz = directions[t, 0], directions[t, 2]
            else:
                sx, sz = velocities[t, 0], velocities[t, 2]
            raw[x_cols[k]] = sx * c - sz * s
            raw[z_cols[k]] = sx * s + sz * c
        for d in range(dims):
            out[d] = np.float32((raw[d] - mean[d]) / scale[d])

    @numba.njit(cache=True, nogil=True)
    def _matched_kernel(local, frame, rx, rz, c, s, out):  # pragma: no cover - compiled
        for k in range(local.shape[1]):
            x, z = local[frame, k, 0], local[frame, k, 1]
            out[k, 0] = rx + x * c + z * s
            out[k, 1] = 0.0
            out[k, 2] = rz - x * s + z * c

    NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    NUMBA = False


def query_numba(features: npt.NDArray[np.float32], frame: int, mean: npt.NDArray[np.float64],
                scale: npt.NDArray[np.float64], root_position: npt.NDArray[np.float64], c: float, s: float,
                positions: npt.NDArray[np.float64], directions: npt.NDArray[np.float64],
                velocities: npt.NDArray[np.float64], layout: tuple[npt.NDArray[np.int64], ...]
                ) -> npt.NDArray[np.float32]:
    """The normalised float32 query (D,) of `frame` with the predicted samples (S, 3) in the root's frame
    (cos / sin of its yaw given); layout: (kinds, times, x columns, z columns) per trajectory pair."""
    kinds, times, x_cols, z_cols = layout
    dims = mean.shape[0]
    raw = np.empty(dims)
    out = np.empty(dims, dtype=np.float32)
    _query_kernel(features, int(frame), mean, scale, float(root_position[0]), float(root_position[2]), c, s,
                  positions, directions, velocities, kinds, times, x_cols, z_cols, raw, out)
    return out


def matched_numba(local: npt.NDArray[np.float64], frame: int, rx: float, rz: float, c: float, s: float
                  ) -> npt.NDArray[np.float64]:
    """World positions (S, 3) of `frame`'s trajectory samples local (F, S, 2) under a root at (rx, rz)
    turned by the yaw whose cos / sin are c, s (`Character._matched`'s arithmetic, in its order)."""
    out = np.empty((local.shape[1], 3))
    _matched_kernel(local, int(frame), rx, rz, c, s, out)
    return out


__all__ = ["NUMBA", "matched_numba", "query_numba"]
