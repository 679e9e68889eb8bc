"""Scalar vector and quaternion helpers on tuples (w, x, y, z), compiled with numba when it is installed.

The per-frame kernels (leg IK, inertialization transitions) work on a few joints at a time, where
numpy's per-call overhead would cost far more than the arithmetic. Without numba the same code runs as
plain Python (`COMPILED` says which).
"""

from __future__ import annotations

import math

try:  # compiled when numba is installed (the `fast` extra); the same scalar code runs as Python otherwise
    import numba

    jit = numba.njit(cache=True)
    COMPILED = True
except ImportError:  # pragma: no cover - exercised only without numba
    def jit(function):
        return function

    COMPILED = False


@jit
def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@jit
def qinv(q):
    return (q[0], -q[1], -q[2], -q[3])


@jit
def cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


@jit
def dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@jit
def sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


@jit
def norm(u):
    return math.sqrt(dot(u, u))


@jit
def unit(u):
    n = norm(u)
    return (u[0] / n, u[1] / n, u[2] / n) if n > 1e-12 else u


@jit
def qrot(q, v):
    """v rotated by the unit quaternion q: v + w t + u x t with t = 2 u x v."""
    w, u = q[0], q[1:]
    t = cross(u, v)
    t = (2.0 * t[0], 2.0 * t[1], 2.0 * t[2])
    c = cross(u, t)
    return (v[0] + w * t[0] + c[0], v[1] + w * t[1] + c[1], v[2] + w * t[2] + c[2])


@jit
def axis_angle(axis, angle):
    axis = unit(axis)
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


@jit
def acos_clamped(x: float) -> float:
    return math.acos(min(max(x, -1.0), 1.0))
