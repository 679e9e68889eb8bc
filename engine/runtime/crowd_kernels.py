"""The compiled frame of a crowd: `Character.steps` for N characters at once, in two kernels around the search.

`pre_search` runs stages 1-6 of `Character.steps` (intent from the stick, input spikes, the simulation and
its predicted trajectory, whether to search, the query) and `post_search` stages 6-11 (jump + inertialize,
advance time with time warping, root motion and sync, pose + forward kinematics, the swing-foot lift, foot
locking, matched trajectory) for every character the crowd steps in arrays, one loop over the characters
per call. The stage comments carry `Character.steps`' numbers and each helper names the method it mirrors,
with the same floating-point operations in the same order, so the motion equals a separate character's (to
rounding). The pose, inertialization, spring, foot-lock and swing-lift inner loops are the existing
compiled kernels, called per character (`pose_kernel._kernel`, `pose_kernel._transition_kernel`,
`trajectory._spring_rows`, the leg loops `foot_lock_legs` and `swing_lift_legs`). Needs numba (`NUMBA`);
without it a crowd steps every character on its own Python path.
"""

from __future__ import annotations

import math

import numpy as np

from engine.core.spring import _EPS, LN2
from engine.runtime import footlift, footlock
from engine.runtime.player import frames_at as _frames
from engine.runtime.player import root_displacement_at as _root_displacement_xz
from engine.runtime.player import root_velocity_at as _root_velocity_xz

try:
    import numba

    from engine.runtime.pose_kernel import _kernel as _pose_kernel
    from engine.runtime.pose_kernel import _transition_kernel
    from engine.runtime.pose_kernel import decay_offset_row as _decay_offset_row
    from engine.runtime.pose_kernel import unit_slerp_row as _unit_slerp_row
    from engine.runtime.trajectory import _spring_rows

    NUMBA = True
    _njit = numba.njit(cache=True)
except ImportError:  # pragma: no cover - exercised only without numba
    NUMBA = False

    def _njit(function):
        return function

# Search reasons (codes in `reason`; 0: no search), in `Character.steps`' order of precedence.
REASONS = (None, "start", "policy", "range_end", "subset_end", "input", "interval")
START, POLICY, RANGE_END, SUBSET_END, INPUT, INTERVAL = 1, 2, 3, 4, 5, 6
# Calm-hold codes (`Character._calm_hold`; 0: the search may jump).
HOLDS = (None, "min_segment", "jump_margin")

# Columns of the per-character settings array `prm` (`crowd_state.settings_row` fills them).
(P_DEAD_ZONE, P_MAG_EXP, P_VEL_RATE, P_ROT_RATE, P_VEL_THRESHOLD, P_ROT_THRESHOLD, P_SPIKE_COOLDOWN,
 P_SEARCH_INTERVAL, P_TIME_WARP, P_TIME_WARP_HALFLIFE, P_TIME_WARP_MIN_SPEED, P_ADJ_POS_HALFLIFE,
 P_ADJ_ROT_HALFLIFE, P_ADJ_VEL_RATIO, P_CLAMP_DISTANCE, P_CLAMP_ANGLE, P_INERT_HALFLIFE, P_FOOT_LOCK,
 P_LIFT, P_LIFT_HALFLIFE, P_SOFT_REACH, P_POSE_EVERY, P_POSE_WAIT, P_TURN_FOLLOW, P_SIM_W) = range(25)
N_PARAMS = 25
# (P_POSE_EVERY / P_POSE_WAIT: a crowd's pose level of detail — the pose, swing lift and foot locks evaluated
# every P_POSE_EVERY frames (1: every frame, as a single character), P_POSE_WAIT frames left until the next
# evaluation — the only columns `post_search` writes; `crowd_state.settings_row` sets 1 and 0.)
# (P_SIM_W: the simulation's angular velocity after this frame's step, which `pre_search` leaves there for
# `post_search`'s sync (the turn follow, P_TURN_FOLLOW) — a per-frame column like P_POSE_WAIT, not a setting.)

# Columns of the per-character root offset `root_off` (`inertialize.RootOffset`).
R_X, R_Z, R_VX, R_VZ, R_YAW, R_YAW_RATE = range(6)


def foot_lock_rows(legs: tuple) -> np.ndarray:
    """The legs' joint rows as the compiled foot-lock loop reads them (thin wrapper over footlock)."""
    return footlock._leg_rows(legs)


def foot_lock_params(settings: footlock.FootLockSettings, dt: float) -> np.ndarray:
    """A FootLockSettings and dt as the compiled foot-lock loop reads them (thin wrapper over footlock)."""
    return footlock._params(settings, dt)


def foot_lock_heights(feet: int, planted, toe_planted) -> np.ndarray:
    """(K, 2) planted ankle / toe heights as the compiled foot-lock loop reads them (wrapper over footlock)."""
    return footlock._heights(feet, planted, toe_planted)


foot_lock_legs = footlock._lock_legs  # the compiled per-leg loop of `lock_feet_in_place`
swing_lift_legs = footlift._lift_legs  # the compiled per-leg loop of `SwingLift.apply`
LIFT_WATCH_S = footlift.WATCH_S


# --- scalar helpers, each the method of the same name in character.py / player.py / intent.py ----------

@_njit
def _wrap(a):
    """intent.wrap_angle."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@_njit
def _exact_square(x):
    """x * x and its rounding error, exactly (what fma(x, x, -x * x) gives; Veltkamp's split, no fma in numba)."""
    p = x * x
    c = 134217729.0 * x
    hi = c - (c - x)
    lo = x - hi
    return p, ((hi * hi - p) + 2.0 * hi * lo) + lo * lo


@_njit
def _hypot(x, y):
    """math.hypot as CPython computes it (its `vector_norm`: scaled to [0.5, 1), squared and summed without
    loss, one differential correction), to the last bit: C's hypot, which numba calls, differs in the last
    place about once in 300 calls, and the frame must equal the Python one's."""
    x, y = abs(x), abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    top = max(x, y)
    if top == 0.0:
        return top
    tiny = 1.0
    if top < 2.2250738585072014e-308:  # subnormal: scaled into the normal range first, as CPython does
        tiny = 2.2250738585072014e-308
        x, y, top = x / tiny, y / tiny, top / tiny
    scale = math.ldexp(1.0, -math.frexp(top)[1])
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        hi, lo = _exact_square(v * scale)
        total = csum + hi
        frac2 += (csum - total) + hi
        csum = total
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _exact_square(h)
    hi, lo = -hi, -lo
    total = csum + hi
    frac2 += (csum - total) + hi
    csum = total
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return tiny * (h / scale)


@_njit
def _damper_alpha(halflife, dt):
    """spring.damper_alpha."""
    return 1.0 - math.exp(-LN2 * dt / (halflife + _EPS))


@_njit
def _spring_rate(halflife):
    """spring.spring_rate."""
    return 2.0 * LN2 / (halflife + _EPS)


@_njit
def _frame(starts, stops, fps, r, t):
    """PlaybackData.frame."""
    return min(starts[r] + int(math.floor(t * fps + 0.5)), stops[r] - 1)


@_njit
def _turn(x, z, yaw):
    """character._turn."""
    c, s = math.cos(yaw), math.sin(yaw)
    return x * c + z * s, -x * s + z * c


@_njit
def _subset_limit(starts, stops, fps, run_ends, row, r, t):
    """Character._subset_limit (row: the character's policy subset in `run_ends`, -1 without tags)."""
    if row < 0:
        return math.inf
    last = run_ends[row, _frame(starts, stops, fps, r, t)]
    return math.inf if last < 0 else (last - starts[r]) / fps


@_njit
def _sample_pose(rotations, positions, angular_velocities, velocities, starts, stops, durations, fps, r, t,
                 rot, pos, av, vel):
    """player.sample_pose into (J, 4) / (J, 3) float64 rows (the lerp in float32, as there)."""
    i0, i1, u = _frames(starts, stops, durations, fps, r, t)
    joints = rotations.shape[1]
    for j in range(joints):
        for k in range(3):
            av[j, k] = angular_velocities[i0, j, k]
            vel[j, k] = velocities[i0, j, k]
    if i1 == i0 or u <= 0.0:
        for j in range(joints):
            for k in range(4):
                rot[j, k] = rotations[i0, j, k]
            for k in range(3):
                pos[j, k] = positions[i0, j, k]
        return
    for j in range(joints):  # (`_slerp_rows` of the two rows in float64, read one value at a time: no copies)
        a, b = rotations[i0, j], rotations[i1, j]
        rot[j, 0], rot[j, 1], rot[j, 2], rot[j, 3] = _unit_slerp_row(
            np.float64(a[0]), np.float64(a[1]), np.float64(a[2]), np.float64(a[3]),
            np.float64(b[0]), np.float64(b[1]), np.float64(b[2]), np.float64(b[3]), u)
    u32 = np.float32(u)
    for j in range(joints):
        for k in range(3):
            p0 = positions[i0, j, k]
            pos[j, k] = p0 + (positions[i1, j, k] - p0) * u32



@_njit
def _carry_pose(roots, off_rot, off_av, off_pos, off_vel, y, dt, yaw0, x0, z0, yaw1, x1, z1, out_rot, out_pos,
                out_global):
    """A frame between pose evaluations (a crowd's level of detail): the offsets decay as in
    `pose_kernel._kernel` and the pose in out_* (the last one shown, under the root at x0, z0, yaw0) moves
    rigidly with the root to x1, z1, yaw1: the global positions and the root joints' local rows."""
    e = math.exp(-y * dt)
    for j in range(off_rot.shape[0]):
        _decay_offset_row(off_rot, off_av, off_pos, off_vel, j, y, e, dt)
    turn = yaw1 - yaw0
    c, s = math.cos(turn), math.sin(turn)
    cy, sy = math.cos(0.5 * turn), math.sin(0.5 * turn)
    for j in range(out_global.shape[0]):
        dx, dz = out_global[j, 0] - x0, out_global[j, 2] - z0
        out_global[j, 0], out_global[j, 2] = x1 + dx * c + dz * s, z1 - dx * s + dz * c
        if roots[j]:
            dx, dz = out_pos[j, 0] - x0, out_pos[j, 2] - z0
            out_pos[j, 0], out_pos[j, 2] = x1 + dx * c + dz * s, z1 - dx * s + dz * c
            rw, rx, ry, rz = out_rot[j, 0], out_rot[j, 1], out_rot[j, 2], out_rot[j, 3]
            out_rot[j, 0], out_rot[j, 1] = cy * rw - sy * ry, cy * rx + sy * rz
            out_rot[j, 2], out_rot[j, 3] = cy * ry + sy * rw, cy * rz - sy * rx


@_njit
def slerp_angles(rotations, starts, stops, theta, sin_theta):
    """Per database frame f and joint j, the angle `slerp_row` finds between rotations[f] and rotations[f + 1]
    along the shorter arc and its sine, for every frame with a next one in its range (the last frame of a
    range: NaN; `frames_at` never slerps from it): the same operations as there, so a pose evaluated with
    them (`_pose_rows`) equals `pose_kernel._kernel`'s bit for bit. The pair of frames a character's pose
    blends depends only on its database frame, so these two of the slerp's four transcendentals per joint
    are worked out once per database, not per character and frame."""
    theta[:, :] = math.nan
    sin_theta[:, :] = math.nan
    for r in range(starts.shape[0]):
        for f in range(starts[r], stops[r] - 1):
            for j in range(rotations.shape[1]):
                a, b = rotations[f, j], rotations[f + 1, j]  # (in the rotations' own dtype, as there)
                d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
                if d < 0.0:
                    d = -d
                t = math.acos(min(max(d, -1.0), 1.0))
                theta[f, j] = t
                sin_theta[f, j] = math.sin(t)


@_njit
def _pose_rows(parents, roots, rot0, rot1, pos0, pos1, theta, sin_theta, u, off_rot, off_av, off_pos, off_vel, y,
               dt, root_yaw, root_position, out_rot, out_pos, out_global, g_rot):
    """`pose_kernel._kernel` with the slerp's angle and its sine per joint given (theta, sin_theta: the rows of
    `slerp_angles` of the pose's first frame) and its global-rotation rows in the scratch g_rot (J, 4): the
    same floating-point operations in the same order otherwise, so the same pose to the last bit."""
    joints = parents.shape[0]
    e = math.exp(-y * dt)
    cy, sy = math.cos(0.5 * root_yaw), math.sin(0.5 * root_yaw)
    for j in range(joints):
        aw, ax, ay, az = rot0[j, 0], rot0[j, 1], rot0[j, 2], rot0[j, 3]
        if u > 0.0:  # slerp_row, its angle from the table
            bw, bx, by, bz = rot1[j, 0], rot1[j, 1], rot1[j, 2], rot1[j, 3]
            d = aw * bw + ax * bx + ay * by + az * bz
            if d < 0.0:
                bw, bx, by, bz = -bw, -bx, -by, -bz
            st = sin_theta[j]
            if st < 1e-6:
                wa, wb = 1.0 - u, u
            else:
                wa, wb = math.sin((1.0 - u) * theta[j]) / st, math.sin(u * theta[j]) / st
            qw, qx, qy, qz = wa * aw + wb * bw, wa * ax + wb * bx, wa * ay + wb * by, wa * az + wb * bz
            n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            n = max(n, 1e-12)
            qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
            px = pos0[j, 0] + (pos1[j, 0] - pos0[j, 0]) * u
            py = pos0[j, 1] + (pos1[j, 1] - pos0[j, 1]) * u
            pz = pos0[j, 2] + (pos1[j, 2] - pos0[j, 2]) * u
        else:
            qw, qx, qy, qz = aw, ax, ay, az
            px, py, pz = pos0[j, 0], pos0[j, 1], pos0[j, 2]
        _decay_offset_row(off_rot, off_av, off_pos, off_vel, j, y, e, dt)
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


# --- the two kernels ----------------------------------------------------------------------------------

def pre_search_scratch(samples: int, dims: int) -> tuple:
    """`pre_search`'s scratch rows for S future samples and D features: at, positions, velocities,
    directions, out, goal (zeros), raw."""
    return (np.empty(samples + 1), np.empty((samples + 1, 3)), np.empty((samples + 1, 3)), np.empty((samples, 3)),
            np.empty(4), np.zeros(3), np.empty(dims))


def post_search_scratch(joints: int, feet: int) -> tuple:
    """`post_search`'s scratch rows for J joints and K feet: (J, 4) x 2, (J, 3) x 10, foot contacts, lift
    parameters."""
    return ((np.empty((joints, 4)), np.empty((joints, 4))) + tuple(np.empty((joints, 3)) for _ in range(10))
            + (np.empty(feet, dtype=np.bool_), np.empty(13)))


@_njit
def pre_search(dt, active, prm, stick, camera_yaw, strafe, facing_in, speeds, policy_interrupt, subset_row,
               run_ends, future_times, starts, stops, durations, fps, layout, features, norm,
               sim_pos, sim_vel, sim_acc, sim_yaw, sim_w, has_prev, prev_dv, prev_dyaw, prev_vc, prev_rc,
               clock, search_timer, spike_timer, started, range_index, time, root_pos, root_yaw,
               desired_v, desired_yaw, traj_pos, traj_dir, traj_vel, reason, current, query,
               at, positions, velocities, directions, out, goal, raw):
    """Stages 1-6 of `Character.steps` (up to the search request) for every `active` character.

    Inputs per character: stick (N, 2), camera_yaw, strafe, facing_in (NaN: none), speeds (N, 3) the
    gait's forward / side / back; policy_interrupt: the policy changed and interrupts (`_policy_interrupts`);
    subset_row: the row of `run_ends` of the policy's subset (-1: no tags). Writes the state in place and
    desired_v / desired_yaw, traj_* (N, S, 3), reason (0: no search), current (the current frame) and,
    for the searching characters, query (N, D) float32. layout (L, 4): per trajectory column pair its
    kind (0 position, 1 direction, 2 velocity), sample and x / z columns; norm (D, 2): feature mean, scale.
    The scratch rows come last (`pre_search_scratch`; a single character's row carries its own, so its
    frame allocates nothing)."""
    n_times = future_times.shape[0]
    goal[1] = 0.0
    for i in range(active.shape[0]):
        if not active[i]:
            continue
        p = prm[i]
        # 1. Intent (intent.compute_intent, the stick path).
        x, y = stick[i, 0], stick[i, 1]
        length = _hypot(x, y)
        if length <= p[P_DEAD_ZONE] or length == 0.0:
            ux = uy = m = 0.0
        else:
            m = min((length - p[P_DEAD_ZONE]) / (1.0 - p[P_DEAD_ZONE]), 1.0)
            ux, uy, m = x / length, y / length, m ** p[P_MAG_EXP]
        facing = math.nan
        if strafe[i]:
            facing = facing_in[i] if not math.isnan(facing_in[i]) else camera_yaw[i]
        if m == 0.0:
            vx = vz = 0.0
        else:
            c, s = math.cos(camera_yaw[i]), math.sin(camera_yaw[i])
            dx, dz = uy * s - ux * c, uy * c + ux * s
            fy = facing if strafe[i] else math.atan2(dx, dz)
            c, s = math.cos(fy), math.sin(fy)
            fwd = dx * s + dz * c
            lat = dx * c - dz * s
            fwd *= speeds[i, 0] if fwd >= 0.0 else speeds[i, 2]
            lat *= speeds[i, 1]
            vx = (fwd * s + lat * c) * m
            vz = (fwd * c - lat * s) * m
        if not strafe[i]:
            facing = math.atan2(vx, vz) if _hypot(vx, vz) > 1e-6 else sim_yaw[i]
        facing = _wrap(facing)
        desired_v[i, 0], desired_v[i, 1], desired_v[i, 2] = vx, 0.0, vz
        desired_yaw[i] = facing

        # 2. Input spikes.
        if not has_prev[i] or dt <= 0.0:
            vchange = rchange = 0.0
        else:
            cx, cy, cz = vx - prev_dv[i, 0], 0.0 - prev_dv[i, 1], vz - prev_dv[i, 2]
            vchange = math.sqrt(cx * cx + cy * cy + cz * cz) / dt
            rchange = abs(_wrap(facing - prev_dyaw[i])) / dt
        spike = ((prev_vc[i] >= p[P_VEL_THRESHOLD] and p[P_VEL_THRESHOLD] > vchange)
                 or (prev_rc[i] >= p[P_ROT_THRESHOLD] and p[P_ROT_THRESHOLD] > rchange))
        if dt > 0.0:
            prev_vc[i], prev_rc[i] = vchange, rchange
        has_prev[i] = True
        prev_dv[i, 0], prev_dv[i, 1], prev_dv[i, 2] = vx, 0.0, vz
        prev_dyaw[i] = facing

        # 3-4. Simulation and prediction (trajectory.step_and_predict).
        vel_rate, rot_rate = p[P_VEL_RATE], p[P_ROT_RATE]
        yaw0, w0 = sim_yaw[i], sim_w[i]
        r0 = -_wrap(facing - yaw0)
        r1 = w0 + r0 * rot_rate
        at[0] = dt
        for k in range(n_times):
            at[k + 1] = future_times[k] + dt
        goal[0], goal[2] = vx, vz
        _spring_rows(at, sim_pos[i], sim_vel[i], sim_acc[i], goal, vel_rate, r0, r1, yaw0 - r0, w0, rot_rate,
                     positions, velocities, directions, out)
        for k in range(3):
            sim_pos[i, k] = positions[0, k]
            sim_vel[i, k] = velocities[0, k]
        sim_acc[i, 0], sim_acc[i, 1], sim_acc[i, 2] = out[0], 0.0, out[1]
        sim_yaw[i] = _wrap(out[2])
        sim_w[i] = out[3]
        p[P_SIM_W] = out[3]  # (for post_search's turn follow)
        for t in range(n_times):
            for k in range(3):
                traj_pos[i, t, k] = positions[t + 1, k]
                traj_dir[i, t, k] = directions[t, k]
                traj_vel[i, t, k] = velocities[t + 1, k]
        clock[i] += dt

        # 5. Should we search this frame?
        search_timer[i] -= dt
        spike_timer[i] -= dt
        r = range_index[i]
        why = 0
        if not started[i]:
            why = START
        elif policy_interrupt[i]:
            why = POLICY
        elif time[i] + dt >= durations[r]:
            why = RANGE_END
        elif _subset_limit(starts, stops, fps, run_ends, subset_row[i], r, time[i]) < time[i] + dt - 1e-9:
            why = SUBSET_END
        elif spike and spike_timer[i] <= 0.0:
            why = INPUT
            spike_timer[i] = p[P_SPIKE_COOLDOWN]
        elif search_timer[i] <= 0.0:
            why = INTERVAL
        reason[i] = why
        frame = _frame(starts, stops, fps, r, time[i])
        current[i] = frame
        if why == 0:
            continue
        # 6. The query (Character._query), on the regular search grid.
        while search_timer[i] <= 0.0:
            search_timer[i] += p[P_SEARCH_INTERVAL]
        for d in range(raw.shape[0]):
            raw[d] = np.float64(features[frame, d]) * norm[d, 1] + norm[d, 0]
        c, s = math.cos(root_yaw[i]), math.sin(root_yaw[i])
        for row in range(layout.shape[0]):
            kind, t, xc, zc = layout[row, 0], layout[row, 1], layout[row, 2], layout[row, 3]
            if kind == 0:
                sx, sz = traj_pos[i, t, 0] - root_pos[i, 0], traj_pos[i, t, 2] - root_pos[i, 2]
            elif kind == 1:
                sx, sz = traj_dir[i, t, 0], traj_dir[i, t, 2]
            else:
                sx, sz = traj_vel[i, t, 0], traj_vel[i, t, 2]
            raw[xc] = sx * c - sz * s
            raw[zc] = sx * s + sz * c
        for d in range(raw.shape[0]):
            query[i, d] = np.float32((raw[d] - norm[d, 0]) / norm[d, 1])


@_njit
def post_search(dt, active, prm, reason, current, best, kept, cost, continuing, min_segment, jump_margin,
                cut, blend_halflife, subset_row, run_ends, starts, stops, durations, fps, range_of_frame,
                rotations, positions, angular_velocities, velocities, root_xz, root_yaw_db, parents, roots,
                contacts, leg_rows, heights, lock_params, matched_local, lift_table, theta, sin_theta,
                sim_pos, sim_yaw, clock, started, last_jump_clock, range_index, time, root_pos, root_yaw,
                rate, frame_start_yaw, animation_move, root_off, offset_halflife,
                off_rot, off_av, off_pos, off_vel, lock_state, lift_state, lift_pending, lift_active, lift_watch,
                hold, jumped, jump_from_range, jump_to_time, range_ended, out_rot, out_pos, out_global,
                root_rotation, db_frame, matched,
                src_rot, dst_rot, src_pos, src_av, src_vel, dst_pos, dst_av, dst_vel, new_rot, new_av, new_pos,
                new_vel, foot_contacts, lift_params):
    """Stages 6-11 of `Character.steps` (after the search) for every `active` character: the search
    result per character is best (-1: none), kept, cost, continuing (NaN: none); min_segment /
    jump_margin its policy's rules; cut / blend_halflife (NaN: the settings') the tick's blend. Writes the
    state in place and hold (calm-hold code), jumped, jump_from_range, jump_to_time, range_ended, the
    pose (N, J, ...), root_rotation (N, 4), db_frame and matched (N, S, 3). theta / sin_theta: the
    database's `slerp_angles` (F, J), for the pose (`_pose_rows`); with no rows, `pose_kernel._kernel`
    finds them itself (the same pose).
    The scratch rows come last (`post_search_scratch`; a single character's row carries its own)."""
    feet = leg_rows.shape[0]
    for i in range(active.shape[0]):
        if not active[i]:
            continue
        p = prm[i]
        hold[i] = 0
        jumped[i] = False
        why = reason[i]
        cur = current[i]
        b = best[i]
        # 6. After the search: the calm-hold rule (Character._calm_hold), then the jump.
        if why != 0:
            if why == INTERVAL and b >= 0 and not kept[i] and b != cur:
                if clock[i] - last_jump_clock[i] < min_segment[i]:
                    hold[i] = 1
                elif jump_margin[i] > 0.0 and not math.isnan(continuing[i]) \
                        and cost[i] > (1.0 - jump_margin[i]) * continuing[i]:
                    hold[i] = 2
            if b >= 0 and hold[i] == 0 and (not started[i] or (not kept[i] and b != cur)):
                jumped[i] = True
                to_range = range_of_frame[b]
                to_time = (b - starts[to_range]) / fps
                _sample_pose(rotations, positions, angular_velocities, velocities, starts, stops, durations, fps,
                             to_range, to_time, dst_rot, dst_pos, dst_av, dst_vel)
                if started[i] and cut[i]:
                    off_rot[i, :, :] = 0.0
                    off_av[i, :, :] = 0.0
                    off_pos[i, :, :] = 0.0
                    off_vel[i, :, :] = 0.0
                    for k in range(6):
                        root_off[i, k] = 0.0
                elif started[i]:
                    # 7. Inertialize (inertialize.transition, root_transition).
                    r = range_index[i]
                    _sample_pose(rotations, positions, angular_velocities, velocities, starts, stops, durations,
                                 fps, r, time[i], src_rot, src_pos, src_av, src_vel)
                    _transition_kernel(off_rot[i], off_av[i], off_pos[i], off_vel[i], src_rot, src_av, src_pos,
                                       src_vel, dst_rot, dst_av, dst_pos, dst_vel, new_rot, new_av, new_pos, new_vel)
                    off_rot[i, :, :] = new_rot
                    off_av[i, :, :] = new_av
                    off_pos[i, :, :] = new_pos
                    off_vel[i, :, :] = new_vel
                    # Character._world_root_velocity at the source and destination.
                    vx, vz, w = _root_velocity_xz(starts, stops, durations, fps, root_xz, root_yaw_db, r, time[i])
                    wx, wz = _turn(vx, vz, root_yaw[i])
                    sx, sz, sw = wx * rate[i], wz * rate[i], w * rate[i]
                    vx, vz, w = _root_velocity_xz(starts, stops, durations, fps, root_xz, root_yaw_db, to_range,
                                                  to_time)
                    wx, wz = _turn(vx, vz, root_yaw[i])
                    root_off[i, R_VX] = root_off[i, R_VX] + sx - wx * rate[i]
                    root_off[i, R_VZ] = root_off[i, R_VZ] + sz - wz * rate[i]
                    root_off[i, R_YAW_RATE] = root_off[i, R_YAW_RATE] + sw - w * rate[i]
                    if p[P_LIFT] != 0.0:  # SwingLift.start
                        lift_pending[i] = to_time
                offset_halflife[i] = blend_halflife[i] if not math.isnan(blend_halflife[i]) else p[P_INERT_HALFLIFE]
                jump_from_range[i] = range_index[i]
                jump_to_time[i] = to_time
                last_jump_clock[i] = clock[i]
                range_index[i], time[i] = to_range, to_time
        started[i] = True

        # 8. Advance time, time-warped (Character._playback_rate), holding a range's / subset's end.
        r = range_index[i]
        t0 = time[i]
        new_rate = 1.0
        if p[P_TIME_WARP] > 0.0 and dt > 0.0:
            vx, vz, _ = _root_velocity_xz(starts, stops, durations, fps, root_xz, root_yaw_db, r, t0)
            speed = _hypot(vx, vz)
            if speed >= p[P_TIME_WARP_MIN_SPEED]:
                wx, wz = _turn(vx, vz, root_yaw[i])
                lag = ((sim_pos[i, 0] - root_pos[i, 0]) * wx + (sim_pos[i, 2] - root_pos[i, 2]) * wz) / speed
                catch_up = lag * _damper_alpha(p[P_TIME_WARP_HALFLIFE], dt)
                new_rate = min(max(1.0 + catch_up / (speed * dt), 1.0 - p[P_TIME_WARP]), 1.0 + p[P_TIME_WARP])
        rate[i] = new_rate
        step = dt * new_rate
        end = durations[r]
        limit = _subset_limit(starts, stops, fps, run_ends, subset_row[i], r, t0)
        held = limit < min(t0 + step, end) - 1e-9
        time[i] = max(t0, limit) if held else min(t0 + step, end)
        range_ended[i] = t0 < end and end <= t0 + step and not held

        # 9. Root motion, the root offset's decay (inertialize.root_decay), then sync (Character._sync).
        start_x, start_z = root_pos[i, 0], root_pos[i, 2]
        lx, lz, dyaw = _root_displacement_xz(starts, stops, durations, fps, root_xz, root_yaw_db, r, t0,
                                             time[i] if held else t0 + step)
        frame_start_yaw[i] = root_yaw[i]
        ro = root_off[i]
        if max(abs(ro[R_VX]), abs(ro[R_VZ]), abs(ro[R_YAW_RATE])) < 1e-7 and \
                max(abs(ro[R_X]), abs(ro[R_Z]), abs(ro[R_YAW])) < 1e-9:
            for k in range(6):
                ro[k] = 0.0
            ox = oz = oyaw = 0.0
        else:
            y = _spring_rate(offset_halflife[i])
            e = math.exp(-y * dt)
            old_x, old_z, old_yaw = ro[R_X], ro[R_Z], ro[R_YAW]
            for a, v in ((R_X, R_VX), (R_Z, R_VZ), (R_YAW, R_YAW_RATE)):
                j1 = ro[v] + ro[a] * y
                ro[a], ro[v] = e * (ro[a] + j1 * dt), e * (ro[v] - j1 * y * dt)
            ox, oz, oyaw = ro[R_X] - old_x, ro[R_Z] - old_z, ro[R_YAW] - old_yaw
        move_x, move_z = _turn(lx, lz, root_yaw[i])
        move_x, move_z = move_x + ox, move_z + oz
        root_pos[i, 0] = root_pos[i, 0] + move_x
        root_pos[i, 2] = root_pos[i, 2] + move_z
        root_yaw[i] = root_yaw[i] + dyaw + oyaw
        animation_move[i, 0], animation_move[i, 1], animation_move[i, 2] = move_x, move_z, dyaw + oyaw
        moved = _hypot(move_x, move_z)
        sim_x, sim_z = sim_pos[i, 0], sim_pos[i, 2]
        x, z = root_pos[i, 0], root_pos[i, 2]
        alpha = _damper_alpha(p[P_ADJ_POS_HALFLIFE], dt)
        pull_x, pull_z = (sim_x - x) * alpha, (sim_z - z) * alpha
        if p[P_ADJ_VEL_RATIO] > 0.0:
            limit = p[P_ADJ_VEL_RATIO] * moved
            nrm = _hypot(pull_x, pull_z)
            if nrm > limit:
                pull_x, pull_z = pull_x * (limit / nrm), pull_z * (limit / nrm)
        x, z = x + pull_x, z + pull_z
        w = p[P_SIM_W]
        if p[P_TURN_FOLLOW] > 0.0 and abs(w) >= p[P_TURN_FOLLOW]:  # the turn follow (Character._sync)
            gap = _wrap(sim_yaw[i] - root_yaw[i])
            if gap * w > 0.0:
                sign = math.copysign(1.0, w)
                lacking = min(max(abs(w) * dt - sign * animation_move[i, 2], 0.0), abs(w) * dt, abs(gap))
                root_yaw[i] += sign * lacking
        root_yaw[i] += _wrap(sim_yaw[i] - root_yaw[i]) * _damper_alpha(p[P_ADJ_ROT_HALFLIFE], dt)
        dx, dz = x - sim_x, z - sim_z
        dist = _hypot(dx, dz)
        if dist > p[P_CLAMP_DISTANCE]:
            x, z = sim_x + dx * (p[P_CLAMP_DISTANCE] / dist), sim_z + dz * (p[P_CLAMP_DISTANCE] / dist)
        root_pos[i, 0], root_pos[i, 2] = x, z
        dyaw = _wrap(root_yaw[i] - sim_yaw[i])
        if abs(dyaw) > p[P_CLAMP_ANGLE]:
            root_yaw[i] = sim_yaw[i] + math.copysign(p[P_CLAMP_ANGLE], dyaw)
        root_yaw[i] = _wrap(root_yaw[i])

        # Level of detail (a crowd's P_POSE_EVERY > 1): between evaluations the offsets still decay and the
        # pose given (the last one, in out_*) moves with the root; no swing lift or foot lock.
        every = p[P_POSE_EVERY]
        evaluate = True
        if every > 1.0:
            p[P_POSE_WAIT] -= 1.0
            if p[P_POSE_WAIT] > 0.0:
                _carry_pose(roots, off_rot[i], off_av[i], off_pos[i], off_vel[i], _spring_rate(offset_halflife[i]),
                            dt, frame_start_yaw[i], start_x, start_z, root_yaw[i], root_pos[i, 0], root_pos[i, 2],
                            out_rot[i], out_pos[i], out_global[i])
                evaluate = False
            else:
                p[P_POSE_WAIT] += every
        if evaluate:
            # 10. Pose at the new time, offsets decayed and applied, under the root, FK (pose_kernel._kernel).
            i0, i1, u = _frames(starts, stops, durations, fps, r, time[i])
            if theta.shape[0] == 0:
                _pose_kernel(parents, roots, rotations[i0], rotations[i1], positions[i0], positions[i1],
                             u if i1 != i0 else 0.0, off_rot[i], off_av[i], off_pos[i], off_vel[i],
                             _spring_rate(offset_halflife[i]), dt, root_yaw[i], root_pos[i], out_rot[i],
                             out_pos[i], out_global[i])
            else:  # (dst_rot, the jump's scratch, is free by now: the global rotations' rows)
                _pose_rows(parents, roots, rotations[i0], rotations[i1], positions[i0], positions[i1], theta[i0],
                           sin_theta[i0], u if i1 != i0 else 0.0, off_rot[i], off_av[i], off_pos[i], off_vel[i],
                           _spring_rate(offset_halflife[i]), dt, root_yaw[i], root_pos[i], out_rot[i], out_pos[i],
                           out_global[i], dst_rot)
            # 10c. Swing-foot clearance (Character._lift_swing_feet, footlift.SwingLift.apply).
            if p[P_LIFT] != 0.0:
                armed = not math.isnan(lift_pending[i])
                if armed or lift_active[i]:
                    j0, j1, w = -1, -1, 0.0
                    if armed:
                        j0, j1, w = _frames(starts, stops, durations, fps, r, lift_pending[i])
                        lift_pending[i] = math.nan
                        lift_watch[i] = LIFT_WATCH_S
                    lift_watch[i] -= dt
                    lift_params[0], lift_params[1], lift_params[2] = i0, i1, u if i1 != i0 else 0.0
                    lift_params[3], lift_params[4], lift_params[5] = j0, j1, w
                    lift_params[6], lift_params[7], lift_params[8] = 1.0 if armed else 0.0, root_pos[i, 1], dt
                    lift_params[9] = _spring_rate(p[P_LIFT_HALFLIFE])
                    lift_params[10], lift_params[11] = -math.cos(root_yaw[i]), math.sin(root_yaw[i])
                    lift_params[12] = p[P_SOFT_REACH]
                    lift_active[i] = swing_lift_legs(parents, out_rot[i], out_global[i], leg_rows, lift_state[i],
                                                     lock_state[i], lift_table, lift_params) or lift_watch[i] > 0.0
            # 11. Foot locking (footlock.lock_feet_in_place).
            if feet > 0 and p[P_FOOT_LOCK] != 0.0:
                for k in range(feet):
                    foot_contacts[k] = contacts[i0, k] and contacts[i1, k]
                foot_lock_legs(parents, out_rot[i], out_global[i], leg_rows, foot_contacts, lock_state[i], heights[i],
                               lock_params[i], -math.cos(root_yaw[i]), math.sin(root_yaw[i]), root_pos[i, 1])
        half = 0.5 * root_yaw[i]
        root_rotation[i, 0], root_rotation[i, 1], root_rotation[i, 2], root_rotation[i, 3] = \
            math.cos(half), 0.0, math.sin(half), 0.0
        # The output: the frame shown and its matched trajectory (Character._matched).
        f = _frame(starts, stops, fps, r, time[i])
        db_frame[i] = f
        c, s = math.cos(root_yaw[i]), math.sin(root_yaw[i])
        rx, rz = root_pos[i, 0], root_pos[i, 2]
        for k in range(matched_local.shape[1]):
            lx, lz = matched_local[f, k, 0], matched_local[f, k, 1]
            matched[i, k, 0], matched[i, k, 1], matched[i, k, 2] = rx + lx * c + lz * s, 0.0, rz - lx * s + lz * c


# --- one character's row in four buffers (the crowd's kernels with N = 1, `engine.runtime.compiled_frame`) ---
# A compiled call unboxes each array argument (~0.2-0.3 µs each): one character's frame passes its state,
# per-frame arguments and outputs as views of four buffers (float64 state and arguments, int64, bool, and a
# fresh float64 buffer of the frame's outputs) and the entries below carve the same views back out, in the
# order of ROW_FIELDS: (name, buffer, shape) with shape in the sizes J joints, K legs, W foot-lock state
# width, S trajectory samples (T = S + 1), M matched samples, P settings columns, L foot-lock parameters, D
# feature dimensions; the fields named with a leading underscore are the kernels' scratch.
ROW_FIELDS = (
    ("sim_pos", "f", (3,)), ("sim_vel", "f", (3,)), ("sim_acc", "f", (3,)), ("sim_yaw", "f", ()),
    ("sim_w", "f", ()), ("prev_dv", "f", (3,)), ("prev_dyaw", "f", ()), ("prev_vc", "f", ()), ("prev_rc", "f", ()),
    ("clock", "f", ()), ("search_timer", "f", ()), ("spike_timer", "f", ()), ("last_jump_clock", "f", ()),
    ("time", "f", ()), ("root_pos", "f", (3,)), ("root_yaw", "f", ()), ("rate", "f", ()),
    ("frame_start_yaw", "f", ()), ("animation_move", "f", (3,)), ("root_off", "f", (6,)),
    ("offset_halflife", "f", ()), ("off_rot", "f", ("J", 3)), ("off_av", "f", ("J", 3)),
    ("off_pos", "f", ("J", 3)), ("off_vel", "f", ("J", 3)), ("lock_state", "f", ("K", "W")),
    ("heights", "f", ("K", 2)), ("lift_state", "f", ("K", 5)), ("lift_pending", "f", ()), ("lift_watch", "f", ()),
    ("prm", "f", ("P",)), ("stick", "f", (2,)), ("camera", "f", ()), ("facing", "f", ()), ("speeds", "f", (3,)),
    ("traj_vel", "f", ("S", 3)), ("cost", "f", ()), ("continuing", "f", ()), ("min_segment", "f", ()),
    ("jump_margin", "f", ()), ("blend_halflife", "f", ()), ("jump_to_time", "f", ()), ("lock_params", "f", ("L",)),
    ("range_index", "i", ()), ("subset_row", "i", ()), ("reason", "i", ()), ("current", "i", ()),
    ("best", "i", ()), ("hold", "i", ()), ("jump_from_range", "i", ()), ("db_frame", "i", ()),
    ("has_prev", "b", ()), ("started", "b", ()), ("lift_active", "b", ()), ("active", "b", ()),
    ("strafe", "b", ()), ("interrupt", "b", ()), ("kept", "b", ()), ("cut", "b", ()), ("jumped", "b", ()),
    ("range_ended", "b", ()),
    ("desired_v", "o", (3,)), ("desired_yaw", "o", ()), ("traj_pos", "o", ("S", 3)), ("traj_dir", "o", ("S", 3)),
    ("out_rot", "o", ("J", 4)), ("out_pos", "o", ("J", 3)), ("out_global", "o", ("J", 3)),
    ("root_rotation", "o", (4,)), ("matched", "o", ("M", 3)),
    # The kernels' scratch rows (`pre_search`, `post_search`), carved without the leading 1.
    ("_at", "f", ("T",)), ("_positions", "f", ("T", 3)), ("_velocities", "f", ("T", 3)), ("_directions", "f", ("S", 3)),
    ("_out", "f", (4,)), ("_goal", "f", (3,)), ("_raw", "f", ("D",)),
    ("_src_rot", "f", ("J", 4)), ("_dst_rot", "f", ("J", 4)), ("_src_pos", "f", ("J", 3)), ("_src_av", "f", ("J", 3)),
    ("_src_vel", "f", ("J", 3)), ("_dst_pos", "f", ("J", 3)), ("_dst_av", "f", ("J", 3)), ("_dst_vel", "f", ("J", 3)),
    ("_new_rot", "f", ("J", 3)), ("_new_av", "f", ("J", 3)), ("_new_pos", "f", ("J", 3)), ("_new_vel", "f", ("J", 3)),
    ("_lift_params", "f", (13,)), ("_foot_contacts", "b", ("K",)),
)
(F_SIM_POS, F_SIM_VEL, F_SIM_ACC, F_SIM_YAW, F_SIM_W, F_PREV_DV, F_PREV_DYAW, F_PREV_VC, F_PREV_RC, F_CLOCK,
 F_SEARCH_TIMER, F_SPIKE_TIMER, F_LAST_JUMP_CLOCK, F_TIME, F_ROOT_POS, F_ROOT_YAW, F_RATE, F_FRAME_START_YAW,
 F_ANIMATION_MOVE, F_ROOT_OFF, F_OFFSET_HALFLIFE, F_OFF_ROT, F_OFF_AV, F_OFF_POS, F_OFF_VEL, F_LOCK_STATE,
 F_HEIGHTS, F_LIFT_STATE, F_LIFT_PENDING, F_LIFT_WATCH, F_PRM, F_STICK, F_CAMERA, F_FACING, F_SPEEDS,
 F_TRAJ_VEL, F_COST, F_CONTINUING, F_MIN_SEGMENT, F_JUMP_MARGIN, F_BLEND_HALFLIFE, F_JUMP_TO_TIME,
 F_LOCK_PARAMS, F_RANGE_INDEX, F_SUBSET_ROW, F_REASON, F_CURRENT, F_BEST, F_HOLD, F_JUMP_FROM_RANGE,
 F_DB_FRAME, F_HAS_PREV, F_STARTED, F_LIFT_ACTIVE, F_ACTIVE, F_STRAFE, F_INTERRUPT, F_KEPT, F_CUT, F_JUMPED,
 F_RANGE_ENDED, F_DESIRED_V, F_DESIRED_YAW, F_TRAJ_POS, F_TRAJ_DIR, F_OUT_ROT, F_OUT_POS, F_OUT_GLOBAL,
 F_ROOT_ROTATION, F_MATCHED, F_AT, F_POSITIONS, F_VELOCITIES, F_DIRECTIONS, F_OUT, F_GOAL, F_RAW, F_SRC_ROT,
 F_DST_ROT, F_SRC_POS, F_SRC_AV, F_SRC_VEL, F_DST_POS, F_DST_AV, F_DST_VEL, F_NEW_ROT, F_NEW_AV, F_NEW_POS,
 F_NEW_VEL, F_LIFT_PARAMS, F_FOOT_CONTACTS) = range(len(ROW_FIELDS))


def row_layout(sizes: dict) -> tuple[np.ndarray, dict]:
    """The offsets table (len(ROW_FIELDS), 4) — start, then the shape after the leading 1 (padded with 1) —
    and each buffer's length, for the given sizes (J, K, W, S, T, M, P, L, D)."""
    table = np.ones((len(ROW_FIELDS), 4), dtype=np.int64)
    lengths = {"f": 0, "i": 0, "b": 0, "o": 0}
    for k, (_, buffer, shape) in enumerate(ROW_FIELDS):
        dims = [sizes[d] if isinstance(d, str) else d for d in shape]
        size = 1
        for j, d in enumerate(dims):
            table[k, 1 + j] = d
            size *= d
        table[k, 0] = lengths[buffer]
        lengths[buffer] += size
    return table, lengths


@_njit
def _v1(buf, offs, k):
    s = offs[k, 0]
    return buf[s:s + 1]


@_njit
def _v2(buf, offs, k):
    s, a = offs[k, 0], offs[k, 1]
    return buf[s:s + a].reshape((1, a))


@_njit
def _v3(buf, offs, k):
    s, a, b = offs[k, 0], offs[k, 1], offs[k, 2]
    return buf[s:s + a * b].reshape((1, a, b))


@_njit
def _w1(buf, offs, k):
    s = offs[k, 0]
    return buf[s:s + offs[k, 1]]


@_njit
def _w2(buf, offs, k):
    s, a, b = offs[k, 0], offs[k, 1], offs[k, 2]
    return buf[s:s + a * b].reshape((a, b))


@_njit
def pre_search_row(dt, f, i, b, o, query, offs, run_ends, future_times, starts, stops, durations, fps, layout,
                   features, norm):
    """`pre_search` of one character whose row lives in the buffers f / i / b / o (ROW_FIELDS, offs)."""
    pre_search(dt, _v1(b, offs, F_ACTIVE), _v2(f, offs, F_PRM), _v2(f, offs, F_STICK), _v1(f, offs, F_CAMERA),
              _v1(b, offs, F_STRAFE), _v1(f, offs, F_FACING), _v2(f, offs, F_SPEEDS), _v1(b, offs, F_INTERRUPT),
              _v1(i, offs, F_SUBSET_ROW), run_ends, future_times, starts, stops, durations, fps, layout, features,
              norm, _v2(f, offs, F_SIM_POS), _v2(f, offs, F_SIM_VEL), _v2(f, offs, F_SIM_ACC),
              _v1(f, offs, F_SIM_YAW), _v1(f, offs, F_SIM_W), _v1(b, offs, F_HAS_PREV), _v2(f, offs, F_PREV_DV),
              _v1(f, offs, F_PREV_DYAW), _v1(f, offs, F_PREV_VC), _v1(f, offs, F_PREV_RC), _v1(f, offs, F_CLOCK),
              _v1(f, offs, F_SEARCH_TIMER), _v1(f, offs, F_SPIKE_TIMER), _v1(b, offs, F_STARTED),
              _v1(i, offs, F_RANGE_INDEX), _v1(f, offs, F_TIME), _v2(f, offs, F_ROOT_POS), _v1(f, offs, F_ROOT_YAW),
              _v2(o, offs, F_DESIRED_V), _v1(o, offs, F_DESIRED_YAW), _v3(o, offs, F_TRAJ_POS),
              _v3(o, offs, F_TRAJ_DIR), _v3(f, offs, F_TRAJ_VEL), _v1(i, offs, F_REASON), _v1(i, offs, F_CURRENT),
              query, _w1(f, offs, F_AT), _w2(f, offs, F_POSITIONS), _w2(f, offs, F_VELOCITIES),
              _w2(f, offs, F_DIRECTIONS), _w1(f, offs, F_OUT), _w1(f, offs, F_GOAL), _w1(f, offs, F_RAW))


@_njit
def post_search_row(dt, f, i, b, o, offs, run_ends, starts, stops, durations, fps, range_of_frame, rotations,
                    positions, angular_velocities, velocities, root_xz, root_yaw_db, parents, roots, contacts,
                    leg_rows, matched_local, lift_table):
    """`post_search` of one character whose row lives in the buffers f / i / b / o (ROW_FIELDS, offs) (no
    slerp-angle table: the pose kernel finds them)."""
    post_search(dt, _v1(b, offs, F_ACTIVE), _v2(f, offs, F_PRM), _v1(i, offs, F_REASON), _v1(i, offs, F_CURRENT),
               _v1(i, offs, F_BEST), _v1(b, offs, F_KEPT), _v1(f, offs, F_COST), _v1(f, offs, F_CONTINUING),
               _v1(f, offs, F_MIN_SEGMENT), _v1(f, offs, F_JUMP_MARGIN), _v1(b, offs, F_CUT),
               _v1(f, offs, F_BLEND_HALFLIFE), _v1(i, offs, F_SUBSET_ROW), run_ends, starts, stops, durations, fps,
               range_of_frame, rotations, positions, angular_velocities, velocities, root_xz, root_yaw_db, parents,
               roots, contacts, leg_rows, _v3(f, offs, F_HEIGHTS), _v2(f, offs, F_LOCK_PARAMS), matched_local,
               lift_table, _w2(f, offs, F_SRC_ROT)[:0], _w2(f, offs, F_SRC_ROT)[:0], _v2(f, offs, F_SIM_POS), _v1(f, offs, F_SIM_YAW), _v1(f, offs, F_CLOCK),
               _v1(b, offs, F_STARTED), _v1(f, offs, F_LAST_JUMP_CLOCK), _v1(i, offs, F_RANGE_INDEX),
               _v1(f, offs, F_TIME), _v2(f, offs, F_ROOT_POS), _v1(f, offs, F_ROOT_YAW), _v1(f, offs, F_RATE),
               _v1(f, offs, F_FRAME_START_YAW), _v2(f, offs, F_ANIMATION_MOVE), _v2(f, offs, F_ROOT_OFF),
               _v1(f, offs, F_OFFSET_HALFLIFE), _v3(f, offs, F_OFF_ROT), _v3(f, offs, F_OFF_AV),
               _v3(f, offs, F_OFF_POS), _v3(f, offs, F_OFF_VEL), _v3(f, offs, F_LOCK_STATE),
               _v3(f, offs, F_LIFT_STATE), _v1(f, offs, F_LIFT_PENDING), _v1(b, offs, F_LIFT_ACTIVE),
               _v1(f, offs, F_LIFT_WATCH), _v1(i, offs, F_HOLD), _v1(b, offs, F_JUMPED),
               _v1(i, offs, F_JUMP_FROM_RANGE), _v1(f, offs, F_JUMP_TO_TIME), _v1(b, offs, F_RANGE_ENDED),
               _v3(o, offs, F_OUT_ROT), _v3(o, offs, F_OUT_POS), _v3(o, offs, F_OUT_GLOBAL),
               _v2(o, offs, F_ROOT_ROTATION), _v1(i, offs, F_DB_FRAME), _v3(o, offs, F_MATCHED),
               _w2(f, offs, F_SRC_ROT), _w2(f, offs, F_DST_ROT), _w2(f, offs, F_SRC_POS), _w2(f, offs, F_SRC_AV),
               _w2(f, offs, F_SRC_VEL), _w2(f, offs, F_DST_POS), _w2(f, offs, F_DST_AV), _w2(f, offs, F_DST_VEL),
               _w2(f, offs, F_NEW_ROT), _w2(f, offs, F_NEW_AV), _w2(f, offs, F_NEW_POS), _w2(f, offs, F_NEW_VEL),
               _w1(b, offs, F_FOOT_CONTACTS), _w1(f, offs, F_LIFT_PARAMS))
