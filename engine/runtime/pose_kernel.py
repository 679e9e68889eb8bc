"""The per-frame pose pipeline in one pass: sample (slerp/lerp) → decay offsets → apply them → place
under the character root → forward kinematics.

`pose_frame_numpy` is the reference, built from engine.core.quat / engine.core.spring and the
level-vectorised FK. `pose_frame_numba` computes the same with a compiled loop over joints (numba,
optional: the `fast` extra); it agrees with the reference to rounding (~1e-12) and is what keeps one
character's update far below a millisecond. Both return local rotations (J, 4), local positions (J, 3)
and global positions (J, 3), and the decayed offsets.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.slerp_row import slerp_row
from engine.core.spring import spring_rate
from engine.runtime import inertialize as inert
from engine.runtime.pose import Levels, forward_kinematics_levels
from engine.runtime.scalar import qinv, qmul, qrot

FloatArray = npt.NDArray[np.float64]


def pose_frame_numpy(levels: Levels, parents: npt.NDArray[np.int64], roots: npt.NDArray[np.bool_],
                     rot0: FloatArray, rot1: FloatArray, pos0: FloatArray, pos1: FloatArray, u: float,
                     offsets: inert.Offsets, halflife: float, dt: float, root_yaw: float, root_position: FloatArray
                     ) -> tuple[FloatArray, FloatArray, FloatArray, inert.Offsets]:
    """Reference implementation (see the module docstring)."""
    r0 = np.asarray(rot0, dtype=np.float64)
    p0 = np.asarray(pos0, dtype=np.float64)
    if u > 0.0:
        rot = quat.slerp(r0, np.asarray(rot1, dtype=np.float64), u)
        pos = p0 + (np.asarray(pos1, dtype=np.float64) - p0) * u
    else:
        rot, pos = r0, p0
    offsets = inert.decay(offsets, halflife, dt)
    rel_rot, rel_pos = inert.apply(offsets, rot, pos)
    root_rotation = quat.from_yaw(root_yaw)
    local_rot = rel_rot.copy()
    local_pos = np.array(rel_pos, dtype=np.float64)
    local_rot[roots] = quat.mul(root_rotation, rel_rot[roots])
    local_pos[roots] = quat.rotate(root_rotation, rel_pos[roots]) + root_position
    return local_rot, local_pos, forward_kinematics_levels(levels, local_rot, local_pos), offsets


try:  # the compiled kernel is optional; the numpy reference above always works
    import numba

    @numba.njit(cache=True, fastmath=False)
    def unit_slerp_row(aw, ax, ay, az, bw, bx, by, bz, u):  # pragma: no cover - compiled
        """`slerp_row` of two float64 quaternions at weight u, normalised (norm floored at 1e-12): the
        shown rotation of one joint between two frames (`_kernel`, `_slerp_rows`, crowd_kernels._sample_pose)."""
        qw, qx, qy, qz = slerp_row(aw, ax, ay, az, bw, bx, by, bz, u)
        n = max(math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz), 1e-12)
        return qw / n, qx / n, qy / n, qz / n

    @numba.njit(cache=True, fastmath=False)
    def decay_offset_row(off_rot, off_av, off_pos, off_vel, j, y, e, dt):  # pragma: no cover - compiled
        """Joint j's rotation and position offsets one step on (critically damped, as
        engine.core.spring.decay_spring_exact; e = exp(-y dt)): shared by the pose kernel and the crowd's
        frames between pose evaluations."""
        for k in range(3):
            j1 = off_av[j, k] + off_rot[j, k] * y
            off_rot[j, k] = e * (off_rot[j, k] + j1 * dt)
            off_av[j, k] = e * (off_av[j, k] - j1 * y * dt)
            j1 = off_vel[j, k] + off_pos[j, k] * y
            off_pos[j, k] = e * (off_pos[j, k] + j1 * dt)
            off_vel[j, k] = e * (off_vel[j, k] - j1 * y * dt)

    @numba.njit(cache=True, fastmath=False)
    def _kernel(parents, roots, rot0, rot1, pos0, pos1, u, off_rot, off_av, off_pos, off_vel, y, dt,
                root_yaw, root_position, out_rot, out_pos, out_global):  # pragma: no cover - compiled
        joints = parents.shape[0]
        e = math.exp(-y * dt)
        cy, sy = math.cos(0.5 * root_yaw), math.sin(0.5 * root_yaw)
        g_rot = np.empty((joints, 4))
        for j in range(joints):
            # slerp along the shorter arc (as engine.core.quat.slerp)
            aw, ax, ay, az = rot0[j, 0], rot0[j, 1], rot0[j, 2], rot0[j, 3]
            bw, bx, by, bz = rot1[j, 0], rot1[j, 1], rot1[j, 2], rot1[j, 3]
            if u > 0.0:
                qw, qx, qy, qz = unit_slerp_row(aw, ax, ay, az, bw, bx, by, bz, u)
                px = pos0[j, 0] + (pos1[j, 0] - pos0[j, 0]) * u
                py = pos0[j, 1] + (pos1[j, 1] - pos0[j, 1]) * u
                pz = pos0[j, 2] + (pos1[j, 2] - pos0[j, 2]) * u
            else:
                qw, qx, qy, qz = aw, ax, ay, az
                px, py, pz = pos0[j, 0], pos0[j, 1], pos0[j, 2]
            decay_offset_row(off_rot, off_av, off_pos, off_vel, j, y, e, dt)
            # apply: exp(offset / 2) * animation
            hx, hy, hz = 0.5 * off_rot[j, 0], 0.5 * off_rot[j, 1], 0.5 * off_rot[j, 2]
            half = math.sqrt(hx * hx + hy * hy + hz * hz)
            sinc = 1.0 - half * half / 6.0 if half < 1e-8 else math.sin(half) / half
            ow, ox, oy, oz = math.cos(half), sinc * hx, sinc * hy, sinc * hz
            rw = ow * qw - ox * qx - oy * qy - oz * qz
            rx = ow * qx + ox * qw + oy * qz - oz * qy
            ry = ow * qy - ox * qz + oy * qw + oz * qx
            rz = ow * qz + ox * qy - oy * qx + oz * qw
            px += off_pos[j, 0]
            py += off_pos[j, 1]
            pz += off_pos[j, 2]
            if roots[j]:
                # under the character root: yaw quaternion (cy, 0, sy, 0)
                rw, rx, ry, rz = cy * rw - sy * ry, cy * rx + sy * rz, cy * ry + sy * rw, cy * rz - sy * rx
                c2, s2 = math.cos(root_yaw), math.sin(root_yaw)
                px, pz = px * c2 + pz * s2, -px * s2 + pz * c2
                px += root_position[0]
                py += root_position[1]
                pz += root_position[2]
            out_rot[j, 0], out_rot[j, 1], out_rot[j, 2], out_rot[j, 3] = rw, rx, ry, rz
            out_pos[j, 0], out_pos[j, 1], out_pos[j, 2] = px, py, pz
            p = parents[j]
            if p < 0:
                g_rot[j, 0], g_rot[j, 1], g_rot[j, 2], g_rot[j, 3] = rw, rx, ry, rz
                out_global[j, 0], out_global[j, 1], out_global[j, 2] = px, py, pz
            else:
                gw, gx, gy, gz = g_rot[p, 0], g_rot[p, 1], g_rot[p, 2], g_rot[p, 3]
                # rotate (px, py, pz) by the parent's global rotation: v + w t + u x t, t = 2 u x v
                tx = 2.0 * (gy * pz - gz * py)
                ty = 2.0 * (gz * px - gx * pz)
                tz = 2.0 * (gx * py - gy * px)
                out_global[j, 0] = out_global[p, 0] + px + gw * tx + (gy * tz - gz * ty)
                out_global[j, 1] = out_global[p, 1] + py + gw * ty + (gz * tx - gx * tz)
                out_global[j, 2] = out_global[p, 2] + pz + gw * tz + (gx * ty - gy * tx)
                g_rot[j, 0] = gw * rw - gx * rx - gy * ry - gz * rz
                g_rot[j, 1] = gw * rx + gx * rw + gy * rz - gz * ry
                g_rot[j, 2] = gw * ry - gx * rz + gy * rw + gz * rx
                g_rot[j, 3] = gw * rz + gx * ry - gy * rx + gz * rw

    @numba.njit(cache=True)
    def _jacobian_row(px, py, pz, wx, wy, wz, inverse):  # pragma: no cover - compiled
        """`inertialize._jacobian` for one joint (w + a phi x w + b phi x (phi x w))."""
        t = math.sqrt(px * px + py * py + pz * pz)
        c1x, c1y, c1z = py * wz - pz * wy, pz * wx - px * wz, px * wy - py * wx
        c2x, c2y, c2z = py * c1z - pz * c1y, pz * c1x - px * c1z, px * c1y - py * c1x
        if inverse:
            b = 1.0 / 12.0 if t < 1e-6 else 1.0 / (t * t) - (1.0 + math.cos(t)) / (2.0 * t * math.sin(min(t, math.pi - 1e-6)))
            return wx - 0.5 * c1x + b * c2x, wy - 0.5 * c1y + b * c2y, wz - 0.5 * c1z + b * c2z
        a = 0.5 if t < 1e-6 else (1.0 - math.cos(t)) / (t * t)
        b = 1.0 / 6.0 if t < 1e-6 else (t - math.sin(t)) / (t * t * t)
        return wx + a * c1x + b * c2x, wy + a * c1y + b * c2y, wz + a * c1z + b * c2z

    @numba.njit(cache=True)
    def _transition_kernel(off_rot, off_av, off_pos, off_vel, src_rot, src_av, src_pos, src_vel,
                           dst_rot, dst_av, dst_pos, dst_vel, out_rot, out_av, out_pos, out_vel):  # pragma: no cover
        """`inertialize.transition`, one joint at a time (same formulas, see there)."""
        for j in range(off_rot.shape[0]):
            # old = exp(offset / 2)
            hx, hy, hz = 0.5 * off_rot[j, 0], 0.5 * off_rot[j, 1], 0.5 * off_rot[j, 2]
            half = math.sqrt(hx * hx + hy * hy + hz * hz)
            sinc = 1.0 - half * half / 6.0 if half < 1e-8 else math.sin(half) / half
            ow, ox, oy, oz = math.cos(half), sinc * hx, sinc * hy, sinc * hz
            old = (ow, ox, oy, oz)
            shown = qmul(old, (src_rot[j, 0], src_rot[j, 1], src_rot[j, 2], src_rot[j, 3]))
            # new = abs(shown * inv(dst))
            nw, nx, ny, nz = qmul(shown, qinv((dst_rot[j, 0], dst_rot[j, 1], dst_rot[j, 2], dst_rot[j, 3])))
            if nw < 0.0:
                nw, nx, ny, nz = -nw, -nx, -ny, -nz
            # rotation = 2 log(new)
            sv = math.sqrt(nx * nx + ny * ny + nz * nz)
            scale = 2.0 if sv < 1e-8 else 2.0 * math.atan2(sv, nw) / sv
            rx, ry, rz = scale * nx, scale * ny, scale * nz
            jx, jy, jz = _jacobian_row(off_rot[j, 0], off_rot[j, 1], off_rot[j, 2],
                                       off_av[j, 0], off_av[j, 1], off_av[j, 2], False)
            tx, ty, tz = qrot(old, (src_av[j, 0], src_av[j, 1], src_av[j, 2]))
            dx, dy, dz = qrot((nw, nx, ny, nz), (dst_av[j, 0], dst_av[j, 1], dst_av[j, 2]))
            vx, vy, vz = _jacobian_row(rx, ry, rz, jx + tx - dx, jy + ty - dy, jz + tz - dz, True)
            out_rot[j, 0], out_rot[j, 1], out_rot[j, 2] = rx, ry, rz
            out_av[j, 0], out_av[j, 1], out_av[j, 2] = vx, vy, vz
            for k in range(3):
                out_pos[j, k] = off_pos[j, k] + src_pos[j, k] - dst_pos[j, k]
                out_vel[j, k] = off_vel[j, k] + src_vel[j, k] - dst_vel[j, k]

    @numba.njit(cache=True)
    def _slerp_rows(rot0, rot1, u, out):  # pragma: no cover - compiled
        """Row-wise shorter-arc slerp of (J, 4) quaternions (as engine.core.quat.slerp), normalised."""
        for j in range(rot0.shape[0]):
            aw, ax, ay, az = rot0[j, 0], rot0[j, 1], rot0[j, 2], rot0[j, 3]
            bw, bx, by, bz = rot1[j, 0], rot1[j, 1], rot1[j, 2], rot1[j, 3]
            out[j, 0], out[j, 1], out[j, 2], out[j, 3] = unit_slerp_row(aw, ax, ay, az, bw, bx, by, bz, u)

    NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    NUMBA = False


def transition_numba(offsets: inert.Offsets,
                     src_rotations: FloatArray, src_angular_velocities: FloatArray,
                     src_positions: FloatArray, src_velocities: FloatArray,
                     dst_rotations: FloatArray, dst_angular_velocities: FloatArray,
                     dst_positions: FloatArray, dst_velocities: FloatArray) -> inert.Offsets:
    """Compiled `engine.runtime.inertialize.transition` (same contract; agrees to rounding)."""
    joints = len(offsets.rotation)
    out = inert.Offsets(np.empty((joints, 3)), np.empty((joints, 3)), np.empty((joints, 3)), np.empty((joints, 3)))
    f = np.float64
    _transition_kernel(offsets.rotation, offsets.angular_velocity, offsets.position, offsets.velocity,
                       np.asarray(src_rotations, f), np.asarray(src_angular_velocities, f),
                       np.asarray(src_positions, f), np.asarray(src_velocities, f),
                       np.asarray(dst_rotations, f), np.asarray(dst_angular_velocities, f),
                       np.asarray(dst_positions, f), np.asarray(dst_velocities, f),
                       out.rotation, out.angular_velocity, out.position, out.velocity)
    return out


def pose_frame_numba(levels: Levels, parents: npt.NDArray[np.int64], roots: npt.NDArray[np.bool_],
                     rot0: FloatArray, rot1: FloatArray, pos0: FloatArray, pos1: FloatArray, u: float,
                     offsets: inert.Offsets, halflife: float, dt: float, root_yaw: float, root_position: FloatArray
                     ) -> tuple[FloatArray, FloatArray, FloatArray, inert.Offsets]:
    """Compiled implementation (same contract as `pose_frame_numpy`)."""
    joints = len(parents)
    out_rot = np.empty((joints, 4))
    out_pos = np.empty((joints, 3))
    out_global = np.empty((joints, 3))
    decayed = inert.Offsets(offsets.rotation.copy(), offsets.angular_velocity.copy(),
                            offsets.position.copy(), offsets.velocity.copy())
    y = spring_rate(halflife)
    _kernel(parents, roots, rot0, rot1, pos0, pos1, float(u), decayed.rotation, decayed.angular_velocity,
            decayed.position, decayed.velocity, y, float(dt), float(root_yaw),
            np.asarray(root_position, dtype=np.float64), out_rot, out_pos, out_global)
    return out_rot, out_pos, out_global, decayed


def slerp_numba(a: FloatArray, b: FloatArray, u: float) -> FloatArray:
    """Compiled row-wise `engine.core.quat.slerp` of (J, 4) float64 quaternions at one weight u."""
    out = np.empty_like(a)
    _slerp_rows(a, b, float(u), out)
    return out
