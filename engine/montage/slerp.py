"""Row-wise slerp of a montage frame's joints, compiled when numba is installed.

A playing montage slerps every joint of its clip between two frames (`source.sample_clip`) and the
slot's bones toward it (`blend.blend_bones`) each tick: `engine.core.quat.slerp` on (J, 4) arrays is a
dozen numpy calls, about as much as the rest of a character's frame. `slerp_rows(a, b, t)` is the same
shorter-arc slerp, normalised (a zero result becomes the identity), one row at a time in compiled
code; it agrees with `quat.slerp` to rounding (its sin / acos are libm's, not numpy's; tests hold the
two within 1e-12). Without numba it is `quat.slerp` itself. `blend_rows` is `blend_bones`' layering of a
montage pose over the slot's bones in one compiled call (the same slerp, lerp and copies, bone by bone).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.slerp_row import slerp_row

FloatArray = npt.NDArray[np.float64]

try:
    import numba

    @numba.njit(cache=True, nogil=True)
    def _slerp_into(a, ja, b, jb, u, out, jo):  # pragma: no cover - compiled
        """out[jo] = slerp(a[ja], b[jb], u), normalised (a zero result becomes the identity)."""
        qw, qx, qy, qz = slerp_row(a[ja, 0], a[ja, 1], a[ja, 2], a[ja, 3], b[jb, 0], b[jb, 1], b[jb, 2],
                                   b[jb, 3], u)
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if n < 1e-12:
            out[jo, 0], out[jo, 1], out[jo, 2], out[jo, 3] = 1.0, 0.0, 0.0, 0.0
        else:
            out[jo, 0], out[jo, 1], out[jo, 2], out[jo, 3] = qw / n, qx / n, qy / n, qz / n

    @numba.njit(cache=True, nogil=True)
    def _rows(a, b, t, out):  # pragma: no cover - compiled
        """out[j] = slerp(a[j], b[j], t[j]) for (J, 4) float64 a, b and (J,) weights t."""
        for j in range(a.shape[0]):
            _slerp_into(a, j, b, j, t[j], out, j)

    @numba.njit(cache=True, nogil=True)
    def _blend(rot, pos, bones, target_rot, target_pos, weights):  # pragma: no cover - compiled
        """In place, bone by bone: rot / pos[bones[k]] toward the target's by weights[k] (>= 1: the
        target's copied; in (0, 1): slerp as `_rows` and lerp; else left alone), as `blend.blend_bones`.
        Returns False, having changed nothing, when a bone is not an index 0..J-1 (numpy's rules then apply)."""
        for k in range(bones.shape[0]):
            if bones[k] < 0 or bones[k] >= rot.shape[0]:
                return False
        for k in range(bones.shape[0]):
            j, u = bones[k], weights[k]
            if u >= 1.0:
                for c in range(4):
                    rot[j, c] = target_rot[j, c]
                for c in range(3):
                    pos[j, c] = target_pos[j, c]
            elif u > 0.0:
                _slerp_into(rot, j, target_rot, j, u, rot, j)
                for c in range(3):
                    pos[j, c] = pos[j, c] + (target_pos[j, c] - pos[j, c]) * u
        return True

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


def _plain(a: Any, width: int) -> bool:
    """A float64 C-contiguous (N, width) ndarray, as the compiled kernels take them."""
    return type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == width \
        and a.flags.c_contiguous


def blend_rows(rot: FloatArray, pos: FloatArray, bones: npt.NDArray[np.int64], target_rot: FloatArray,
               target_pos: FloatArray, weights: FloatArray) -> bool:
    """`blend.blend_bones`' work in one compiled call when numba is installed and the arrays are the ones
    it takes (float64 C-contiguous poses of one shape, int64 bones, float64 weights per bone): returns
    whether it did it (False: the caller blends as before). The same operations bone by bone (the bones
    are distinct), so the same result bit for bit."""
    if not (COMPILED and _plain(rot, 4) and _plain(pos, 3) and _plain(target_rot, 4) and _plain(target_pos, 3)
            and type(bones) is np.ndarray and bones.dtype == np.int64 and type(weights) is np.ndarray
            and weights.dtype == np.float64 and weights.shape == bones.shape and bones.ndim == 1
            and rot.shape == target_rot.shape and pos.shape == target_pos.shape):
        return False
    return bool(_blend(rot, pos, bones, target_rot, target_pos, weights))


__all__ = ["COMPILED", "blend_rows", "slerp_rows"]
