"""A crowd's motion-matching state as arrays: one row per character of every number `Character` keeps.

`CrowdState` holds what `Character.steps` carries from frame to frame (the simulation springs, the
input-spike and search bookkeeping, the player's range and time, the root and its offsets, the
inertialization offsets (N, J, 3), the foot locks (N, K, W), the swing-foot lifts (N, K, 5)) for the characters the crowd's compiled
kernels step (`engine.runtime.crowd_kernels`). Python objects a character keeps (its policy, the last
search and request, the selected-frame history) stay on the `Character`. `load` copies one character's
numbers into its row and `store` back, so a character whose frame takes its own Python path (a montage
playing, an AI path, ...) runs it with exactly the state the kernels left, and the kernels go on from it.
"""

from __future__ import annotations

import numpy as np

from engine.core.spring import spring_rate
from engine.runtime import crowd_kernels as ck
from engine.runtime import inertialize as inert
from engine.runtime.settings import CharacterSettings
from engine.runtime.trajectory import SimState


def settings_row(s: CharacterSettings) -> np.ndarray:
    """One row of the kernels' per-character settings (columns `crowd_kernels.P_*`)."""
    row = np.empty(ck.N_PARAMS)
    row[ck.P_DEAD_ZONE] = s.intent.dead_zone
    row[ck.P_MAG_EXP] = s.intent.magnitude_exponent
    row[ck.P_VEL_RATE] = spring_rate(s.simulation.velocity_halflife)
    row[ck.P_ROT_RATE] = spring_rate(s.simulation.rotation_halflife)
    row[ck.P_VEL_THRESHOLD] = s.velocity_change_threshold
    row[ck.P_ROT_THRESHOLD] = s.rotation_change_threshold
    row[ck.P_SPIKE_COOLDOWN] = s.spike_cooldown
    row[ck.P_SEARCH_INTERVAL] = s.search_interval
    row[ck.P_TIME_WARP] = s.time_warp
    row[ck.P_TIME_WARP_HALFLIFE] = s.time_warp_halflife
    row[ck.P_TIME_WARP_MIN_SPEED] = s.time_warp_min_speed
    row[ck.P_ADJ_POS_HALFLIFE] = s.adjustment_position_halflife
    row[ck.P_ADJ_ROT_HALFLIFE] = s.adjustment_rotation_halflife
    row[ck.P_ADJ_VEL_RATIO] = s.adjustment_velocity_ratio
    row[ck.P_CLAMP_DISTANCE] = s.clamp_distance
    row[ck.P_CLAMP_ANGLE] = s.clamp_angle
    row[ck.P_INERT_HALFLIFE] = s.inertialization_halflife
    row[ck.P_FOOT_LOCK] = 1.0 if s.foot_lock.enabled else 0.0
    row[ck.P_LIFT] = 0.0  # whether the character has a swing lift: the crowd sets it from the character
    row[ck.P_LIFT_HALFLIFE] = s.foot_lock.swing_lift_halflife
    row[ck.P_SOFT_REACH] = s.foot_lock.soft_reach
    row[ck.P_POSE_EVERY] = 1.0  # the pose every frame: a crowd's level of detail sets more
    row[ck.P_POSE_WAIT] = 0.0
    row[ck.P_TURN_FOLLOW] = s.adjustment_turn_follow_rate
    row[ck.P_SIM_W] = 0.0  # the simulation's angular velocity: pre_search writes it every frame
    return row


class CrowdState:
    """The numbers of n characters' motion matching (see the module docstring); J joints, K legs."""

    def __init__(self, n: int, joints: int, legs: int, samples: int) -> None:
        z = np.zeros
        self.sim_pos, self.sim_vel, self.sim_acc = z((n, 3)), z((n, 3)), z((n, 3))
        self.sim_yaw, self.sim_w = z(n), z(n)
        self.has_prev = z(n, dtype=np.bool_)
        self.prev_dv, self.prev_dyaw, self.prev_vc, self.prev_rc = z((n, 3)), z(n), z(n), z(n)
        self.clock, self.search_timer, self.spike_timer, self.last_jump_clock = z(n), z(n), z(n), z(n)
        self.started = z(n, dtype=np.bool_)
        self.range_index, self.time = z(n, dtype=np.int64), z(n)
        self.root_pos, self.root_yaw = z((n, 3)), z(n)
        self.rate, self.frame_start_yaw, self.animation_move = z(n), z(n), z((n, 3))
        self.root_off, self.offset_halflife = z((n, 6)), z(n)
        self.off_rot, self.off_av, self.off_pos, self.off_vel = (z((n, joints, 3)) for _ in range(4))
        self.lock_state = z((n, legs, ck_state_width()))
        self.heights = np.full((n, legs, 2), np.nan)
        # The swing-foot lift (footlift.SwingLift): state rows, the pending destination time (NaN: none),
        # whether it is lifting and the watch left.
        self.lift_state, self.lift_pending = z((n, legs, 5)), np.full(n, np.nan)
        self.lift_active, self.lift_watch = z(n, dtype=np.bool_), z(n)
        self.prm = z((n, ck.N_PARAMS))

    def load(self, c, i: int) -> None:
        """Row i := the numbers of Character c."""
        sim = c.sim
        self.sim_pos[i], self.sim_vel[i], self.sim_acc[i] = sim.position, sim.velocity, sim.acceleration
        self.sim_yaw[i], self.sim_w[i] = sim.yaw, sim.angular_velocity
        self.has_prev[i] = c._prev_desired_velocity is not None
        self.prev_dv[i] = c._prev_desired_velocity if c._prev_desired_velocity is not None else 0.0
        self.prev_dyaw[i], self.prev_vc[i], self.prev_rc[i] = (c._prev_desired_yaw, c._prev_velocity_change,
                                                               c._prev_rotation_change)
        self.clock[i], self.search_timer[i], self.spike_timer[i] = c.clock, c._search_timer, c._spike_timer
        self.last_jump_clock[i], self.started[i] = c._last_jump_clock, c._started
        self.range_index[i], self.time[i] = c.range_index, c.time
        self.root_pos[i], self.root_yaw[i] = c.root_position, c.root_yaw
        self.rate[i], self.frame_start_yaw[i], self.animation_move[i] = c._rate, c._frame_start_yaw, c._animation_move
        o = c._root_offset
        self.root_off[i] = (o.x, o.z, o.vx, o.vz, o.yaw, o.yaw_rate)
        self.offset_halflife[i] = c._offset_halflife
        off = c.offsets
        self.off_rot[i], self.off_av[i], self.off_pos[i], self.off_vel[i] = (off.rotation, off.angular_velocity,
                                                                             off.position, off.velocity)
        if len(c._legs):
            self.lock_state[i] = c._foot_lock.data
        lift = c._lift
        if lift is not None:
            self.lift_state[i] = lift.state
            self.lift_pending[i] = np.nan if lift.pending is None else lift.pending
            self.lift_active[i], self.lift_watch[i] = lift.active, lift.watch

    def store(self, i: int, c) -> None:
        """Character c := the numbers of row i (fresh arrays: the character may keep or replace them)."""
        c.sim = SimState(self.sim_pos[i].copy(), self.sim_vel[i].copy(), self.sim_acc[i].copy(),
                         float(self.sim_yaw[i]), float(self.sim_w[i]))
        c._prev_desired_velocity = self.prev_dv[i].copy() if self.has_prev[i] else None
        c._prev_desired_yaw = float(self.prev_dyaw[i])
        c._prev_velocity_change, c._prev_rotation_change = float(self.prev_vc[i]), float(self.prev_rc[i])
        c.clock, c._search_timer = float(self.clock[i]), float(self.search_timer[i])
        c._spike_timer = float(self.spike_timer[i])
        c._last_jump_clock, c._started = float(self.last_jump_clock[i]), bool(self.started[i])
        c.range_index, c.time = int(self.range_index[i]), float(self.time[i])
        c.root_position, c.root_yaw = self.root_pos[i].copy(), float(self.root_yaw[i])
        c._rate, c._frame_start_yaw = float(self.rate[i]), float(self.frame_start_yaw[i])
        c._animation_move = tuple(float(v) for v in self.animation_move[i])
        x, z, vx, vz, yaw, yaw_rate = (float(v) for v in self.root_off[i])
        c._root_offset = inert.RootOffset(x, z, vx, vz, yaw, yaw_rate)
        c._offset_halflife = float(self.offset_halflife[i])
        c.offsets = inert.Offsets(self.off_rot[i].copy(), self.off_av[i].copy(), self.off_pos[i].copy(),
                                  self.off_vel[i].copy())
        if len(c._legs):
            c._foot_lock.data[...] = self.lock_state[i]
        lift = c._lift
        if lift is not None:
            lift.state[...] = self.lift_state[i]
            pending = float(self.lift_pending[i])
            lift.pending = None if pending != pending else pending
            lift.active, lift.watch = bool(self.lift_active[i]), float(self.lift_watch[i])


def packed_row(joints: int, legs: int, samples: int, matched: int, lock_params: int, dims: int) -> CrowdState:
    """One character's CrowdState whose arrays are views of three buffers (`crowd_kernels.ROW_FIELDS`), with
    the frame's argument rows beside them (stick, speeds, reason, best, ...: the same names as the kernels'
    arguments), so that `crowd_kernels.pre_search_row` / `post_search_row` take the whole row as a few
    arrays (and the kernels' scratch rows, so that a frame allocates nothing). `st.buffers` is (f, i, b), `st.offsets` the table, `st.out_length` the frame outputs' buffer
    length; the fields' initial values are `CrowdState`'s."""
    sizes = {"J": joints, "K": legs, "W": ck_state_width(), "S": samples, "T": samples + 1, "M": matched,
             "P": ck.N_PARAMS, "L": lock_params, "D": dims}
    table, lengths = ck.row_layout(sizes)
    buffers = {"f": np.zeros(lengths["f"]), "i": np.zeros(lengths["i"], dtype=np.int64),
               "b": np.zeros(lengths["b"], dtype=np.bool_)}
    st = object.__new__(CrowdState)
    for k, (name, kind, _) in enumerate(ck.ROW_FIELDS):
        if kind != "o" and not name.startswith("_"):  # (the scratch rows only the kernels carve)
            setattr(st, name, row_view(buffers[kind], table, k))
    st.heights[...] = np.nan
    st.lift_pending[...] = np.nan
    st.continuing[...] = np.nan
    st.blend_halflife[...] = np.nan
    st.best[...] = -1
    st.subset_row[...] = -1
    st.active[...] = True
    st.buffers = (buffers["f"], buffers["i"], buffers["b"])
    st.offsets = table
    st.out_length = lengths["o"]
    return st


def row_view(buffer: np.ndarray, table: np.ndarray, k: int) -> np.ndarray:
    """Field k of `crowd_kernels.ROW_FIELDS` in its buffer: shape (1, ...) as the kernels carve it."""
    start, a, b, _ = table[k].tolist()
    ndim = len(ck.ROW_FIELDS[k][2])
    shape = (1,) if ndim == 0 else (1, a) if ndim == 1 else (1, a, b)
    return buffer[start:start + a * b].reshape(shape)


def ck_state_width() -> int:
    """Columns of one leg's foot-lock state (`footlock.FootLockState.data`)."""
    from engine.runtime.footlock import FootLockState

    return FootLockState.empty(1).data.shape[1]


__all__ = ["CrowdState", "packed_row", "row_view", "settings_row"]
