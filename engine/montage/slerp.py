"""Row-wise slerp of a montage frame's joints, compiled when numba is installed.

A playing montage slerps every joint of its clip between two frames (`source.sample_clip`) and the
slot's bones toward it (`blend.blend_bones`) each tick: `engine.core.quat.slerp` on (J, 4) arrays is a
dozen numpy calls, about as much as the rest of a character's frame. `slerp_rows(a, b, t)` is the same
shorter-arc slerp, normalised (a zero result becomes the identity), one row at a time in compiled
code; it agrees with `quat.slerp` to rounding (its sin / acos are libm's, not numpy's; tests hold the
two within 1e-12). Without numba it is `quat.slerp` itself.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.slerp_row import slerp_row

FloatArray = npt.NDArray[np.float64]

try:
    import numba

    @numba.njit(cache=True, nogil=True)
    def _rows(a, b, t, out):  # pragma: no cover - compiled
        """out[j] = slerp(a[j], b[j], t[j]) for (J, 4) float64 a, b and (J,) weights t."""
        for j in range(a.shape[0]):
            u = t[j]
            aw, ax, ay, az = a[j, 0], a[j, 1], a[j, 2], a[j, 3]
            bw, bx, by, bz = b[j, 0], b[j, 1], b[j, 2], b[j, 3]
            qw, qx, qy, qz = slerp_row(aw, ax, ay, az, bw, bx, by, bz, u)
            n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if n < 1e-12:
                out[j, 0], out[j, 1], out[j, 2], out[j, 3] = 1.0, 0.0, 0.0, 0.0
            else:
                out[j, 0], out[j, 1], out[j, 2], out[j, 3] = qw / n, qx / n, qy / n, qz / n

    COMPILED = True
except ImportError:  # pragma: no cover - exercised only without numba
    COMPILED = False


def slerp_rows(a: npt.ArrayLike, b: npt.ArrayLike, t: float | npt.ArrayLike) -> FloatArray:
    """Slerp of rows a (J, 4) to b (J, 4) at weight t (one float, or (J,) per row): `quat.slerp`."""
    if not COMPILED:
        return quat.slerp(a, b, t)
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 4 or b.shape != a.shape:
        return quat.slerp(a, b, t)
    if isinstance(t, (float, int)):
        weights = np.empty(a.shape[0])  # (np.full, without its Python-level overhead)
        weights.fill(float(t))
    else:
        weights = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.float64), (a.shape[0],)))
    out = np.empty_like(a)
    _rows(a, b, weights, out)
    return out


__all__ = ["COMPILED", "slerp_rows"]
