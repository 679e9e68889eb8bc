"""One shorter-arc slerp of two quaternions given as scalars, for compiled per-joint loops.

`engine.core.quat.slerp` is the array form; `slerp_row` is one of its rows, shared by the kernels that
slerp joint by joint (engine.runtime.pose_kernel, engine.montage.slerp). It returns the weighted sum
before normalising: each caller normalises, and treats a zero result, as its own contract says. numba
inlines it into its callers (the same float operations in the same order as the code it replaced, so
their results are unchanged bit for bit); without numba it is plain Python.
"""

from __future__ import annotations

import math

try:
    import numba

    _inline = numba.njit(cache=True, inline="always")
except ImportError:  # pragma: no cover - exercised only without numba
    def _inline(function):
        return function


@_inline
def slerp_row(aw, ax, ay, az, bw, bx, by, bz, u):
    """Unnormalised slerp (w, x, y, z) from a (u = 0) to b (u = 1) along the shorter arc; lerp weights
    where the two are nearly parallel (slerp's are 0/0 there)."""
    d = aw * bw + ax * bx + ay * by + az * bz
    if d < 0.0:
        bw, bx, by, bz, d = -bw, -bx, -by, -bz, -d
    theta = math.acos(min(max(d, -1.0), 1.0))
    st = math.sin(theta)
    if st < 1e-6:
        wa, wb = 1.0 - u, u
    else:
        wa, wb = math.sin((1.0 - u) * theta) / st, math.sin(u * theta) / st
    return wa * aw + wb * bw, wa * ax + wb * bx, wa * ay + wb * by, wa * az + wb * bz
