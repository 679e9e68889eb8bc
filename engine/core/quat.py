"""Vectorised unit quaternions in (w, x, y, z) order on arrays shaped (..., 4).

Every function broadcasts over leading axes. Rotations compose as in matrices: `mul(a, b)` applies
`b` first, then `a`, so a child's global rotation is `mul(parent_global, child_local)`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.floating]

_AXES = {"x": 0, "y": 1, "z": 2}
EULER_ORDERS = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


def identity(shape: tuple[int, ...] = (), dtype: npt.DTypeLike = np.float64) -> Array:
    """Identity quaternions of the given leading shape, (*shape, 4)."""
    q = np.zeros(shape + (4,), dtype=dtype)
    q[..., 0] = 1.0
    return q


def normalize(q: Array, eps: float = 1e-12) -> Array:
    """Unit-length copy of q; a zero quaternion becomes the identity rather than NaN."""
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    out = q / np.maximum(norm, eps)
    degenerate = norm[..., 0] < eps
    if np.any(degenerate):
        out[degenerate] = identity()
    return out


def abs(q: Array) -> Array:  # noqa: A001 - the field's name for this operation
    """The same rotation with w >= 0 (the shortest-arc representative)."""
    q = np.asarray(q)
    return np.where(q[..., :1] < 0.0, -q, q)


def conjugate(q: Array) -> Array:
    q = np.asarray(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype if q.dtype.kind == "f" else np.float64)


def inv(q: Array) -> Array:
    """Inverse of a unit quaternion (its conjugate)."""
    return conjugate(q)


def mul(a: Array, b: Array) -> Array:
    """Hamilton product a * b (apply b, then a)."""
    a = np.asarray(a)
    b = np.asarray(b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def inv_mul(a: Array, b: Array) -> Array:
    """inv(a) * b: b expressed relative to a."""
    return mul(inv(a), b)


def mul_inv(a: Array, b: Array) -> Array:
    """a * inv(b)."""
    return mul(a, inv(b))


def rotate(q: Array, v: Array) -> Array:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    q = np.asarray(q)
    v = np.asarray(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def inv_rotate(q: Array, v: Array) -> Array:
    """Rotate vectors v by the inverse of q (into q's frame)."""
    return rotate(inv(q), v)


def from_axis_angle(axis: Array, angle: Array) -> Array:
    """Quaternion rotating by `angle` radians about `axis` (normalised here)."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = axis / np.maximum(norm, 1e-12)
    # Broadcast axes (..., 3) against angles (...) both ways, e.g. many axes with one angle.
    shape = np.broadcast_shapes(unit.shape[:-1], angle.shape)
    unit = np.broadcast_to(unit, shape + (3,))
    half = np.broadcast_to(0.5 * angle, shape)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * unit], axis=-1)


def to_axis_angle(q: Array) -> tuple[Array, Array]:
    """(axis (..., 3), angle (...,)) with angle in [0, pi]; the axis is +X for the identity."""
    q = abs(normalize(q))
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    safe = s > 1e-12
    axis = np.where(safe[..., None], q[..., 1:] / np.where(safe, s, 1.0)[..., None], [1.0, 0.0, 0.0])
    return axis, angle


def exp(v: Array, eps: float = 1e-8) -> Array:
    """Quaternion exponential of a pure vector v (..., 3): rotation by 2|v| about v."""
    v = np.asarray(v, dtype=np.float64)
    half = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(x)/x loses precision near zero; its Taylor series does not.
    sinc = np.where(half < eps, 1.0 - half * half / 6.0, np.sin(half) / np.where(half < eps, 1.0, half))
    return np.concatenate([np.cos(half), sinc * v], axis=-1)


def log(q: Array, eps: float = 1e-8) -> Array:
    """Quaternion logarithm of unit q: the vector v with exp(v) == q (half the rotation vector)."""
    q = np.asarray(q, dtype=np.float64)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    half = np.arctan2(s, q[..., :1])
    scale = np.where(s < eps, 1.0, half / np.where(s < eps, 1.0, s))
    out = scale * q[..., 1:]
    # q near -1: the half angle is pi about an all but undefined axis; keep it (or +X) so exp(log(q)) == q.
    flip = (s[..., 0] < eps) & (q[..., 0] < 0.0)
    if np.any(flip):
        v = q[..., 1:][flip]
        big = np.max(np.abs(v), axis=-1, keepdims=True)
        v = v / np.where(big > 0.0, big, 1.0)  # rescaled first: the norm of a subnormal vector loses digits
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        axis = np.where(n > 0.0, v / np.where(n > 0.0, n, 1.0), [1.0, 0.0, 0.0])
        out[flip] = half[flip] * axis
    return out


def from_scaled_angle_axis(v: Array) -> Array:
    """Rotation from a rotation vector (axis * angle in radians)."""
    return exp(0.5 * np.asarray(v, dtype=np.float64))


def to_scaled_angle_axis(q: Array) -> Array:
    """Rotation vector (axis * angle, angle in [0, pi]) of q, via the shortest arc."""
    return 2.0 * log(abs(q))


def between(u: Array, v: Array) -> Array:
    """Shortest rotation taking direction u to direction v (any lengths, not zero)."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    d = np.sum(u * v, axis=-1, keepdims=True)
    c = np.cross(u, v)
    q = np.concatenate([1.0 + d, c], axis=-1)
    # Opposite vectors: any axis perpendicular to u works; pick the one least aligned with u.
    opposite = (1.0 + d[..., 0]) < 1e-10
    if np.any(opposite):
        uo = u[opposite]
        helper = np.where(np.abs(uo[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        axis = np.cross(uo, helper)
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        q[opposite] = np.concatenate([np.zeros((len(uo), 1)), axis], axis=-1)
    return normalize(q)


def dot(a: Array, b: Array) -> Array:
    return np.sum(np.asarray(a) * np.asarray(b), axis=-1)


def slerp(a: Array, b: Array, t: Array) -> Array:
    """Spherical interpolation from a (t=0) to b (t=1) along the shorter arc."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim < a.ndim:
        t = t[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0.0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin_theta = np.sin(theta)
    # Nearly parallel quaternions: slerp's weights become 0/0, and lerp is exact to first order.
    near = sin_theta < 1e-6
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def nlerp(a: Array, b: Array, t: Array) -> Array:
    """Normalised linear interpolation along the shorter arc (cheaper than slerp)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim < a.ndim:
        t = t[..., None]
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    return normalize((1.0 - t) * a + t * b)


def _check_order(order: str) -> str:
    order = order.lower()
    if order not in EULER_ORDERS:
        raise ValueError(f"unknown Euler order {order!r}; expected one of {', '.join(EULER_ORDERS)}")
    return order


def from_euler(angles: Array, order: str = "zyx") -> Array:
    """Rotation from Euler angles in radians (..., 3), `angles[..., i]` about axis `order[i]`.

    Composition follows BVH channel order: the result is R(order[0]) * R(order[1]) * R(order[2]),
    so the last-listed axis is applied to vectors first.
    """
    order = _check_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    eye = np.eye(3)
    q = from_axis_angle(eye[_AXES[order[0]]], angles[..., 0])
    for i in (1, 2):
        q = mul(q, from_axis_angle(eye[_AXES[order[i]]], angles[..., i]))
    return q


def to_matrix(q: Array) -> Array:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = [
        [1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)],
        [2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)],
        [2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def from_matrix(m: Array) -> Array:
    """Unit quaternions (w >= 0) of rotation matrices (..., 3, 3)."""
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # Four candidate formulas; each is well conditioned when its leading component is largest.
    cand = np.stack(
        [
            np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22, m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], -1),
        ],
        axis=-2,
    )
    lead = np.stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    best = np.argmax(lead, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    return abs(normalize(q))


def to_euler(q: Array, order: str = "zyx") -> Array:
    """Euler angles (..., 3) in radians with `from_euler(to_euler(q, o), o) == ±q`.

    The middle angle lies in [-pi/2, pi/2]. At gimbal lock the last angle is set to zero.
    """
    order = _check_order(order)
    i, j, k = (_AXES[c] for c in order)
    sign = 1.0 if order in ("xyz", "yzx", "zxy") else -1.0
    m = to_matrix(q)
    sin_b = np.clip(sign * m[..., i, k], -1.0, 1.0)
    b = np.arcsin(sin_b)
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    # Gimbal lock: first and last axes coincide, only their sum is defined.
    locked = np.sqrt(np.maximum(1.0 - sin_b * sin_b, 0.0)) < 1e-7
    if np.any(locked):
        a_locked = np.arctan2(sign * m[..., k, j], m[..., j, j])
        a = np.where(locked, a_locked, a)
        c = np.where(locked, 0.0, c)
    return np.stack([a, b, c], axis=-1)


def angle_between(a: Array, b: Array) -> Array:
    """Rotation angle in [0, pi] separating a and b."""
    d = np.clip(np.abs(dot(a, b)), 0.0, 1.0)
    return 2.0 * np.arccos(d)


def yaw(q: Array) -> Array:
    """Heading angle about +Y of the rotated +Z axis (radians, 0 = facing +Z, +pi/2 = facing +X)."""
    fwd = rotate(q, np.array([0.0, 0.0, 1.0]))
    return np.arctan2(fwd[..., 0], fwd[..., 2])


def from_yaw(angle: Array) -> Array:
    """Rotation about +Y by `angle` radians."""
    return from_axis_angle(np.array([0.0, 1.0, 0.0]), np.asarray(angle, dtype=np.float64))
