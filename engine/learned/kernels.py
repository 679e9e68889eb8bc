"""Compiled (numba) kernels of the learned runtime's per-search work: rotation columns to quaternions,
the per-range angular velocities of the buffer it plays, the membership lookup, and the networks'
forward pass at a few rows and the stepper's whole rollout (`pack_layers`, `mlp_rows`, `step_rollout`). They follow the numpy functions they
replace (`inference.rotations_from_columns`, `runtime.player.range_rates` for rotations) to round-off;
a test checks both against them."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def columns_to_quaternions(six: np.ndarray) -> np.ndarray:
    """(N, 6) two rotation-matrix columns (Gram-Schmidt) -> (N, 4) unit quaternions with w >= 0."""
    n = six.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        a0, a1, a2 = six[i, 0], six[i, 1], six[i, 2]
        na = max(math.sqrt(a0 * a0 + a1 * a1 + a2 * a2), 1e-9)
        a0, a1, a2 = a0 / na, a1 / na, a2 / na
        d = a0 * six[i, 3] + a1 * six[i, 4] + a2 * six[i, 5]
        b0, b1, b2 = six[i, 3] - d * a0, six[i, 4] - d * a1, six[i, 5] - d * a2
        nb = max(math.sqrt(b0 * b0 + b1 * b1 + b2 * b2), 1e-9)
        b0, b1, b2 = b0 / nb, b1 / nb, b2 / nb
        c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        # m[r, k]: column k is (a, b, c)
        m00, m01, m02 = a0, b0, c0
        m10, m11, m12 = a1, b1, c1
        m20, m21, m22 = a2, b2, c2
        trace = m00 + m11 + m22
        l0, l1, l2, l3 = 1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22
        if l0 >= l1 and l0 >= l2 and l0 >= l3:
            w, x, y, z = l0, m21 - m12, m02 - m20, m10 - m01
        elif l1 >= l2 and l1 >= l3:
            w, x, y, z = m21 - m12, l1, m01 + m10, m02 + m20
        elif l2 >= l3:
            w, x, y, z = m02 - m20, m01 + m10, l2, m12 + m21
        else:
            w, x, y, z = m10 - m01, m02 + m20, m12 + m21, l3
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if norm > 0.0:
            w, x, y, z = w / norm, x / norm, y / norm, z / norm
        if w < 0.0:
            w, x, y, z = -w, -x, -y, -z
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w, x, y, z
    return out


@njit(cache=True, nogil=True)
def rotation_rates(rot: np.ndarray, ranges: np.ndarray, fps: float) -> np.ndarray:
    """(F, J, 3) angular velocities (rotation vector of b * inv(a), shortest arc, times fps) between
    consecutive frames of each range; a range's last frame repeats the previous rate."""
    f, j = rot.shape[0], rot.shape[1]
    out = np.zeros((f, j, 3))
    for r in range(ranges.shape[0]):
        start, stop = ranges[r, 0], ranges[r, 1]
        if stop - start < 2:
            continue
        for i in range(start, stop - 1):
            for k in range(j):
                aw, ax, ay, az = rot[i, k, 0], -rot[i, k, 1], -rot[i, k, 2], -rot[i, k, 3]  # inv(a) (unit)
                bw, bx, by, bz = rot[i + 1, k, 0], rot[i + 1, k, 1], rot[i + 1, k, 2], rot[i + 1, k, 3]
                w = bw * aw - bx * ax - by * ay - bz * az
                x = bw * ax + bx * aw + by * az - bz * ay
                y = bw * ay - bx * az + by * aw + bz * ax
                z = bw * az + bx * ay - by * ax + bz * aw
                if w < 0.0:
                    w, x, y, z = -w, -x, -y, -z
                s = math.sqrt(x * x + y * y + z * z)
                half = math.atan2(s, w)
                scale = 1.0 if s < 1e-8 else half / s
                g = 2.0 * scale * fps
                out[i, k, 0], out[i, k, 1], out[i, k, 2] = g * x, g * y, g * z
        for k in range(j):
            out[stop - 1, k, 0] = out[stop - 2, k, 0]
            out[stop - 1, k, 1] = out[stop - 2, k, 1]
            out[stop - 1, k, 2] = out[stop - 2, k, 2]
    return out


@njit(cache=True, nogil=True, fastmath=True, inline="always")
def _cell_distances(xs: np.ndarray, q: int, centroids: np.ndarray, dist: np.ndarray) -> None:
    """dist[c] = the squared distance of state q (row of xs) to membership cell c's centre."""
    for c in range(centroids.shape[0]):
        s = 0.0
        for k in range(xs.shape[1]):
            t = xs[q, k] - centroids[c, k]
            s += t * t
        dist[c] = s


@njit(cache=True, nogil=True, fastmath=True, inline="always")
def _member_distance(xs: np.ndarray, q: int, members: np.ndarray, m: int, scale: np.ndarray,
                     offset: np.ndarray) -> float:
    """The squared distance of state q to member m (its features members[m] * scale + offset): the one
    arithmetic `nearest_labels` and `first_outside_run` share, which makes the second exact."""
    s = 0.0
    for k in range(xs.shape[1]):
        t = xs[q, k] - (members[m, k] * scale[k] + offset[k])
        s += t * t
    return s


@njit(cache=True, nogil=True, fastmath=True)
def nearest_labels(xs: np.ndarray, members: np.ndarray, labels: np.ndarray, centroids: np.ndarray,
                   starts: np.ndarray, probe: int, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """(N,) the subset bit mask of each state's nearest membership-set member (engine.learned.membership),
    scanning only the members of the `probe` cells whose centres lie nearest to the state. A member's
    features are members[m] * scale + offset (int8 codes; float32 members with scale 1, offset 0)."""
    n = xs.shape[0]
    cells = centroids.shape[0]
    probe = min(probe, cells)
    out = np.zeros(n, dtype=np.int64)
    dist = np.empty(cells)
    for q in range(n):
        _cell_distances(xs, q, centroids, dist)
        best, label = np.inf, 0
        for _ in range(probe):  # the next nearest cell
            c = int(np.argmin(dist))
            dist[c] = np.inf
            for m in range(int(starts[c]), int(starts[c + 1])):
                s = _member_distance(xs, q, members, m, scale, offset)
                if s < best:
                    best, label = s, int(labels[m])
        out[q] = label
    return out


def cell_radii(members: np.ndarray, starts: np.ndarray, centroids: np.ndarray, scale: np.ndarray,
               offset: np.ndarray) -> np.ndarray:
    """(C,) float64 each membership cell's radius (its farthest member's distance from the centre), a hair up
    so that round-off never makes `first_outside_run` skip a cell holding the nearest member."""
    points = members.astype(np.float64) * scale.astype(np.float64) + offset.astype(np.float64)
    cell = np.repeat(np.arange(len(centroids)), np.diff(np.asarray(starts, dtype=np.int64)))
    dist = np.sqrt(((points - centroids.astype(np.float64)[cell]) ** 2).sum(1))
    radii = np.zeros(len(centroids))
    np.maximum.at(radii, cell, dist)
    return radii * (1.0 + 1e-4) + 1e-4


@njit(cache=True, nogil=True, fastmath=True)
def first_outside_run(xs: np.ndarray, members: np.ndarray, labels: np.ndarray, centroids: np.ndarray,
                      starts: np.ndarray, probe: int, scale: np.ndarray, offset: np.ndarray, radii: np.ndarray,
                      bit: int, run: int) -> int:
    """The first state (row of xs) that begins `run` in a row whose `nearest_labels` mask lacks `bit`, or -1;
    what `nearest_labels` over every state then a scan for the run gives, with two exits that cannot change
    it: the states after the run are not looked up, and a probed cell whose every member lies farther than
    the best found (its centre's distance less its radius, `cell_radii`, with a margin for round-off) is
    not scanned. Scanned members' distances are `nearest_labels`' own arithmetic."""
    n = xs.shape[0]
    cells = centroids.shape[0]
    probe = min(probe, cells)
    dist = np.empty(cells)
    outside = 0
    for q in range(n):
        _cell_distances(xs, q, centroids, dist)
        best, label = np.inf, 0
        for _ in range(probe):  # the next nearest cell
            c = int(np.argmin(dist))
            centre = dist[c]
            dist[c] = np.inf
            gap = math.sqrt(centre) - radii[c]
            if gap > 0.0 and gap * gap > best * (1.0 + 1e-4) + 1e-6:
                continue  # (every member of this cell is farther than the best)
            for m in range(int(starts[c]), int(starts[c + 1])):
                s = _member_distance(xs, q, members, m, scale, offset)
                if s < best:
                    best, label = s, int(labels[m])
        if label & bit:
            outside = 0
        else:
            outside += 1
            if outside == run:
                return q - run + 1
    return -1


@njit(cache=True, nogil=True)
def root_path_and_rates(root_velocity: np.ndarray, yaw_rate: np.ndarray, positions: np.ndarray,
                        ranges: np.ndarray, fps: float):
    """The learned buffer's root path and joint velocities in one pass: per range, the root's yaw and
    x/z position integrated from the decompressed velocities (root_velocity (N, 2) in the root's frame,
    yaw_rate (N,); each range starts at the origin facing +z), the root's (N, 4) yaw quaternions, and
    (N, J, 3) forward differences of the joint positions (a range's last frame repeats the previous)."""
    n, j = positions.shape[0], positions.shape[1]
    root_pos = np.zeros((n, 3))
    root_yaw = np.zeros(n)
    root_rot = np.zeros((n, 4), dtype=np.float32)
    vel = np.zeros((n, j, 3))
    dt = 1.0 / fps
    for r in range(ranges.shape[0]):
        a, b = ranges[r, 0], ranges[r, 1]
        yaw, px, pz = 0.0, 0.0, 0.0
        for i in range(a, b):
            root_yaw[i], root_pos[i, 0], root_pos[i, 2] = yaw, px, pz
            root_rot[i, 0], root_rot[i, 2] = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
            if i < b - 1:
                c, s = math.cos(yaw), math.sin(yaw)
                vx, vz = root_velocity[i, 0], root_velocity[i, 1]
                px += (vx * c + vz * s) * dt
                pz += (-vx * s + vz * c) * dt
                yaw += yaw_rate[i] * dt
        if b - a < 2:
            continue
        for i in range(a, b - 1):
            for k in range(j):
                for c3 in range(3):
                    vel[i, k, c3] = (positions[i + 1, k, c3] - positions[i, k, c3]) * fps
        for k in range(j):
            for c3 in range(3):
                vel[b - 1, k, c3] = vel[b - 2, k, c3]
    return root_pos, root_yaw, root_rot, vel


def pack_layers(layers) -> tuple[np.ndarray, np.ndarray]:
    """An MLP's (weight (in, out), bias (out,)) layers as one flat float32 array and an (L, 4) int64 table
    of (weight offset, in, out, bias offset): two arguments, so a compiled call dispatches cheaply."""
    parts, meta, at = [], [], 0
    for w, b in layers:
        w = np.ascontiguousarray(w, dtype=np.float32)
        b = np.ascontiguousarray(b, dtype=np.float32)
        meta.append((at, w.shape[0], w.shape[1], at + w.size))
        parts += [w.ravel(), b]
        at += w.size + b.size
    flat = np.concatenate(parts) if parts else np.zeros(0, dtype=np.float32)
    return flat, np.asarray(meta, dtype=np.int64).reshape(-1, 4)


@njit(cache=True, nogil=True, fastmath=True)
def _dense(h, size_in, w, b, g):
    """g[:out] = h[:size_in] @ w + b, accumulated row by row of w (contiguous, so it vectorises)."""
    size = w.shape[1]
    for j in range(size):
        g[j] = b[j]
    for i in range(size_in):
        hi = h[i]
        if hi != 0.0:  # ReLU zeros are common: skip their rows
            for j in range(size):
                g[j] += hi * w[i, j]


@njit(cache=True, nogil=True, fastmath=True)
def _forward(flat, meta, h, g):
    """The MLP of h[:in] (ReLU between layers), left in g[:out]; h is overwritten. Returns out."""
    last = meta.shape[0] - 1
    size = 0
    for k in range(meta.shape[0]):
        w0, size_in, size, b0 = meta[k, 0], meta[k, 1], meta[k, 2], meta[k, 3]
        _dense(h, size_in, flat[w0:b0].reshape(size_in, size), flat[b0:b0 + size], g)
        if k < last:
            for j in range(size):
                h[j] = g[j] if g[j] > 0.0 else 0.0
    return size


@njit(cache=True, nogil=True, inline="always")
def _layer_width(inputs, meta):
    """The widest of an MLP's (`pack_layers`) input of `inputs` values and its layers' outputs."""
    width = inputs
    for k in range(meta.shape[0]):
        width = max(width, meta[k, 2])
    return width


@njit(cache=True, nogil=True, inline="always")
def _scratch_row(inputs, meta):
    """Two float32 work rows wide enough for every layer of the MLP (`_forward`'s h and g)."""
    width = _layer_width(inputs, meta)
    return np.empty(width, dtype=np.float32), np.empty(width, dtype=np.float32)


@njit(cache=True, nogil=True, fastmath=True)
def mlp_rows(x, flat, meta, out):
    """out (N, O) = the MLP (`pack_layers`; ReLU between layers, none after the last) of each row of
    x (N, I), float32. At batch 1-4 this beats numpy's BLAS, whose per-call overhead dominates these sizes."""
    h, g = _scratch_row(x.shape[1], meta)
    for r in range(x.shape[0]):
        for i in range(x.shape[1]):
            h[i] = x[r, i]
        size = _forward(flat, meta, h, g)
        for j in range(size):
            out[r, j] = g[j]
    return out


@njit(cache=True, nogil=True)
def project_row(q, row, flat, meta, x_scale, z_scale, z_mean):
    """The projector's answer (features (D,), latent (L,)) for a query q (D,): its input row (1, D + S), the
    subset's one-hot already set, gets q / x_scale; then `mlp_rows` of it, de-normalised (x * x_scale,
    z * z_scale + z_mean): what `LearnedSource._project` computed with four numpy calls, in one."""
    d = q.shape[0]
    for i in range(d):
        row[0, i] = q[i] / x_scale[i]
    h, g = _scratch_row(row.shape[1], meta)
    for i in range(row.shape[1]):
        h[i] = row[0, i]
    size = _forward(flat, meta, h, g)
    xp = np.empty(d, dtype=np.float32)
    zp = np.empty(size - d, dtype=np.float32)
    for i in range(d):
        xp[i] = g[i] * x_scale[i]
    for i in range(size - d):
        v = g[d + i] * z_scale[i]
        zp[i] = v + z_mean[i]
    return xp, zp


@njit(cache=True, nogil=True, fastmath=True)
def step_rollout(states, flat, meta, lo, hi, clip):
    """Fill states (T, B, S) from states[0] on: states[k] = states[k - 1] + stepper(states[k - 1]), kept
    within [lo, hi] when `clip` (the stepper's rollout, every step in one call)."""
    s = states.shape[2]
    h, g = _scratch_row(s, meta)
    for k in range(1, states.shape[0]):
        for r in range(states.shape[1]):
            for i in range(s):
                h[i] = states[k - 1, r, i]
            _forward(flat, meta, h, g)
            for i in range(s):
                v = states[k - 1, r, i] + g[i]
                if clip:
                    v = min(max(v, lo[i]), hi[i])
                states[k, r, i] = v
    return states


@njit(cache=True, nogil=True)
def leg_heights(rotations: np.ndarray, positions: np.ndarray, chains: np.ndarray, lengths: np.ndarray,
                foot_at: np.ndarray) -> np.ndarray:
    """(N, K, 2) each frame's ankle and toe heights of K legs in the root's frame: forward kinematics of
    each leg's chain (chains (K, M): joint indices from the root down to its tip, lengths (K,) of them,
    foot_at (K,): the ankle's place in its chain) over rotations (N, J, 4) and positions (N, J, 3).
    What `runtime.footlift.foot_height_table` computes for a database, for the learned buffer."""
    n, k_legs = rotations.shape[0], chains.shape[0]
    out = np.empty((n, k_legs, 2))
    for i in range(n):
        for k in range(k_legs):
            j = chains[k, 0]
            w, x, y, z = rotations[i, j, 0], rotations[i, j, 1], rotations[i, j, 2], rotations[i, j, 3]
            px, py, pz = positions[i, j, 0], positions[i, j, 1], positions[i, j, 2]
            for m in range(1, lengths[k]):
                j = chains[k, m]
                vx, vy, vz = positions[i, j, 0], positions[i, j, 1], positions[i, j, 2]
                # p += rotate(q, v): v + w t + u x t with t = 2 u x v
                tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
                px += vx + w * tx + (y * tz - z * ty)
                py += vy + w * ty + (z * tx - x * tz)
                pz += vz + w * tz + (x * ty - y * tx)
                bw, bx, by, bz = rotations[i, j, 0], rotations[i, j, 1], rotations[i, j, 2], rotations[i, j, 3]
                w, x, y, z = (w * bw - x * bx - y * by - z * bz, w * bx + x * bw + y * bz - z * by,
                              w * by - x * bz + y * bw + z * bx, w * bz + x * by - y * bx + z * bw)
                if m == foot_at[k]:
                    out[i, k, 0] = py
            out[i, k, 1] = py
            if foot_at[k] == 0:
                out[i, k, 0] = py
    return out


def leg_chains(parents: np.ndarray, legs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`leg_heights`' chains of runtime legs (`engine.runtime.footlock.Leg`): each from the root down to
    its toe (its ankle where it has none), as `footlift.foot_height_table` walks them."""
    parents = np.asarray(parents)
    chains = []
    for leg in legs:
        tip = leg.below[1] if len(leg.below) >= 2 else leg.foot
        chain = [int(tip)]
        while parents[chain[-1]] >= 0:
            chain.append(int(parents[chain[-1]]))
        chains.append(chain[::-1])
    width = max((len(c) for c in chains), default=1)
    table = np.zeros((len(chains), width), dtype=np.int64)
    for k, c in enumerate(chains):
        table[k, :len(c)] = c
    lengths = np.array([len(c) for c in chains], dtype=np.int64)
    foot_at = np.array([c.index(int(leg.foot)) for c, leg in zip(chains, legs)], dtype=np.int64)
    return table, lengths, foot_at


@njit(cache=True, nogil=True)
def buffer_arrays(y: np.ndarray, joints: int, ranges: np.ndarray, fps: float):
    """The learned buffer's playback arrays from its decompressed pose vectors y (N, Y) float64
    (`inference.decode_rows`), in one call: what `poses_from_rows`, `root_path_and_rates`,
    `rotation_rates` and the float32 conversions of `runtime.learned_source` compute one by one (the same
    functions, called here): rotations (N, J, 4) and positions (N, J, 3) float32, their rates (N, J, 3)
    float32, root positions (N, 3), root yaw (N,), root rotations (N, 4) float32 and contacts (N, 2)."""
    n = y.shape[0]
    cols = np.empty((n * joints, 6))
    positions = np.empty((n, joints, 3))
    root_velocity = np.empty((n, 2))
    yaw_rate = np.empty(n)
    contacts = np.empty((n, 2), dtype=np.bool_)
    base = 9 * joints
    for i in range(n):
        for j in range(joints):
            for k in range(6):
                cols[i * joints + j, k] = y[i, 6 * j + k]
            for k in range(3):
                positions[i, j, k] = y[i, 6 * joints + 3 * j + k]
        root_velocity[i, 0], root_velocity[i, 1], yaw_rate[i] = y[i, base], y[i, base + 1], y[i, base + 2]
        contacts[i, 0], contacts[i, 1] = y[i, base + 3] > 0.5, y[i, base + 4] > 0.5
    rotations = columns_to_quaternions(cols).reshape((n, joints, 4))
    root_pos, root_yaw, root_rot, velocities = root_path_and_rates(root_velocity, yaw_rate, positions, ranges, fps)
    rates = rotation_rates(rotations, ranges, fps)
    return (rotations.astype(np.float32), positions.astype(np.float32), rates.astype(np.float32),
            velocities.astype(np.float32), root_pos, root_yaw, root_rot, contacts)


@njit(cache=True, nogil=True, fastmath=True)
def _together(h, n, flat, meta, g):
    """The MLP of the rows h[:n, :in] at once through each layer, left in g[:n, :out] (h is overwritten);
    returns out. `mlp_rows_together`'s and `decode_rows_together`'s shared body."""
    last = meta.shape[0] - 1
    size = 0
    for k in range(meta.shape[0]):
        w0, size_in, size, b0 = meta[k, 0], meta[k, 1], meta[k, 2], meta[k, 3]
        w = flat[w0:b0].reshape(size_in, size)
        b = flat[b0:b0 + size]
        for r in range(n):
            for j in range(size):
                g[r, j] = b[j]
        for i in range(size_in):
            for r in range(n):
                hi = h[r, i]
                if hi != 0.0:  # ReLU zeros are common: skip their rows
                    for j in range(size):
                        g[r, j] += hi * w[i, j]
        if k < last:
            for r in range(n):
                for j in range(size):
                    h[r, j] = g[r, j] if g[r, j] > 0.0 else 0.0
    return size


@njit(cache=True, nogil=True)
def _scratch(n, inputs, meta):
    """`_scratch_row` for n rows at once (h zeroed)."""
    width = _layer_width(inputs, meta)
    return np.zeros((n, width), dtype=np.float32), np.empty((n, width), dtype=np.float32)


@njit(cache=True, nogil=True, fastmath=True)
def mlp_rows_together(x, flat, meta, out):
    """`mlp_rows`, every row at once through each layer (a weight row is read once for all of them, which
    is what a few rows' cost is: reading the weights). Each row's sums run in `mlp_rows`' order, so a row
    gives the same bits whichever rows come with it (a test checks both against each other)."""
    n = x.shape[0]
    h, g = _scratch(n, x.shape[1], meta)
    for r in range(n):
        for i in range(x.shape[1]):
            h[r, i] = x[r, i]
    size = _together(h, n, flat, meta, g)
    for r in range(n):
        for j in range(size):
            out[r, j] = g[r, j]
    return out


@njit(cache=True, nogil=True)
def decode_rows_together(x, z, flat, meta, std, mean):
    """(N, Y) float64: the decompressor (`mlp_rows_together`) of the rows [x | z] (x (N, D), z (N, L)
    float32), times std plus mean (float64), in one call: what `inference.decode_each` computed with a
    concatenation, a conversion and two array operations (the same operations, in the same order)."""
    n, d, lat = x.shape[0], x.shape[1], z.shape[1]
    h, g = _scratch(n, d + lat, meta)
    for r in range(n):
        for i in range(d):
            h[r, i] = x[r, i]
        for i in range(lat):
            h[r, d + i] = z[r, i]
    size = _together(h, n, flat, meta, g)
    y = np.empty((n, size))
    for r in range(n):
        for j in range(size):
            v = np.float64(g[r, j]) * std[j]
            y[r, j] = v + mean[j]
    return y


@njit(cache=True, nogil=True)
def denormalised(states, d, x_scale, z_scale, z_mean):
    """The features (.., D) and latents (.., L) of stepper states (T, B, D + L) float32: x = s[:D] * x_scale,
    z = s[D:] * z_scale + z_mean, as `inference._stepped` computes them with numpy (the same float32 steps)."""
    t, b, width = states.shape
    lat = width - d
    xs = np.empty((t, b, d), dtype=np.float32)
    zs = np.empty((t, b, lat), dtype=np.float32)
    for k in range(t):
        for r in range(b):
            for i in range(d):
                xs[k, r, i] = states[k, r, i] * x_scale[i]
            for i in range(lat):
                v = states[k, r, d + i] * z_scale[i]
                zs[k, r, i] = v + z_mean[i]
    return xs, zs


@njit(cache=True, nogil=True)
def nearest_frame(q, features, frames, centroids, radii, starts, hints):
    """The frame (`frames[i]` of the nearest row of `features`) nearest to q (D,), by squared
    Euclidean distance in float64 (ties: the lowest frame), scanning the cells (`engine.learned.nearest`)
    nearest centre first and skipping those whose lower bound (centre distance less radius) exceeds the best.
    hints: rows of `features` to measure first (e.g. the last answer's and its next frame's): a close
    first best skips more cells, and the answer stays the scan's (any row as near is still compared)."""
    cells, d = centroids.shape
    bound = np.empty(cells)
    centre = np.empty(cells)
    for c in range(cells):
        s = 0.0
        for k in range(d):
            v = q[k] - centroids[c, k]
            s += v * v
        centre[c] = s
        b = math.sqrt(s) - radii[c]
        bound[c] = b * b if b > 0.0 else 0.0
    order = np.argsort(centre)
    best = np.inf
    best_frame = -1
    for h in range(hints.shape[0]):
        i = hints[h]
        if i < 0:
            continue
        s = 0.0
        for k in range(d):
            v = q[k] - features[i, k]
            s += v * v
        if s < best or (s == best and frames[i] < best_frame):
            best, best_frame = s, frames[i]
    q0 = q[0]
    for o in range(cells):
        c = order[o]
        if bound[c] > best:
            continue
        # A cell's rows are sorted by their first (principal) column: from q's place among them, outwards
        # both ways, until that column's difference alone exceeds the best (the sum's first term: the rest
        # only adds to it, so no row past there is nearer or ties).
        lo, hi = starts[c], starts[c + 1]
        a, b = lo, hi
        while a < b:
            m = (a + b) // 2
            if features[m, 0] < q0:
                a = m + 1
            else:
                b = m
        for way in range(2):
            i = a if way == 0 else a - 1
            while lo <= i < hi:
                v = q0 - features[i, 0]
                s = v * v
                if s > best:
                    break
                for k in range(1, d):
                    v = q[k] - features[i, k]
                    s += v * v
                    if s > best:
                        break
                if s < best or (s == best and frames[i] < best_frame):
                    best, best_frame = s, frames[i]
                i = i + 1 if way == 0 else i - 1
    return best_frame
