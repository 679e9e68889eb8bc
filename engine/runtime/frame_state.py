"""A character's motion-matching numbers kept in one row of a `CrowdState`, read and written as attributes.

`Character` keeps everything its frame carries from one update to the next (the simulation springs, the
input-spike and search bookkeeping, the player's range and time, the root and its offsets, the
inertialization offsets, the foot locks and swing lifts) in a one-row `CrowdState` (`self._st`), so that
its frame can run as the crowd's compiled kernels with N = 1 (`engine.runtime.compiled_frame`) with no
copying in or out. The Python frame (`Character.steps`' own path) and every other reader use the same
names as before through the properties below: each getter returns a fresh object or a Python number
(never a view the next frame would change), each setter copies the value into the row.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.runtime import inertialize as inert
from engine.runtime.trajectory import SimState


def _scalar(name: str, kind: Any = float) -> property:
    """A property over element 0 of the CrowdState array `name`, as a Python `kind` (float, int, bool)."""
    def get(self: Any) -> Any:
        return kind(getattr(self._st, name)[0])

    def put(self: Any, value: Any) -> None:
        getattr(self._st, name)[0] = value
    return property(get, put)


class ArrayState:
    """The state attributes of `Character` over its one-row `CrowdState` `self._st` (module docstring)."""

    _st: Any

    clock = _scalar("clock")
    _search_timer = _scalar("search_timer")
    _spike_timer = _scalar("spike_timer")
    _last_jump_clock = _scalar("last_jump_clock")
    _started = _scalar("started", bool)
    range_index = _scalar("range_index", int)
    time = _scalar("time")
    root_yaw = _scalar("root_yaw")
    _rate = _scalar("rate")
    _frame_start_yaw = _scalar("frame_start_yaw")
    _offset_halflife = _scalar("offset_halflife")
    _prev_desired_yaw = _scalar("prev_dyaw")
    _prev_velocity_change = _scalar("prev_vc")
    _prev_rotation_change = _scalar("prev_rc")

    @property
    def sim(self) -> SimState:
        st = self._st
        return SimState(st.sim_pos[0].copy(), st.sim_vel[0].copy(), st.sim_acc[0].copy(), float(st.sim_yaw[0]),
                        float(st.sim_w[0]))

    @sim.setter
    def sim(self, value: SimState) -> None:
        st = self._st
        st.sim_pos[0], st.sim_vel[0], st.sim_acc[0] = value.position, value.velocity, value.acceleration
        st.sim_yaw[0], st.sim_w[0] = value.yaw, value.angular_velocity

    @property
    def root_position(self) -> np.ndarray:
        return self._st.root_pos[0].copy()

    @root_position.setter
    def root_position(self, value: Any) -> None:
        self._st.root_pos[0] = value

    @property
    def _prev_desired_velocity(self) -> np.ndarray | None:
        st = self._st
        return st.prev_dv[0].copy() if st.has_prev[0] else None

    @_prev_desired_velocity.setter
    def _prev_desired_velocity(self, value: Any) -> None:
        st = self._st
        st.has_prev[0] = value is not None
        st.prev_dv[0] = 0.0 if value is None else value

    @property
    def _animation_move(self) -> tuple[float, float, float]:
        x, z, yaw = self._st.animation_move[0].tolist()
        return x, z, yaw

    @_animation_move.setter
    def _animation_move(self, value: Any) -> None:
        self._st.animation_move[0] = value

    @property
    def _root_offset(self) -> inert.RootOffset:
        return inert.RootOffset(*self._st.root_off[0].tolist())

    @_root_offset.setter
    def _root_offset(self, o: inert.RootOffset) -> None:
        self._st.root_off[0] = (o.x, o.z, o.vx, o.vz, o.yaw, o.yaw_rate)

    @property
    def offsets(self) -> inert.Offsets:
        st = self._st
        return inert.Offsets(st.off_rot[0].copy(), st.off_av[0].copy(), st.off_pos[0].copy(), st.off_vel[0].copy())

    @offsets.setter
    def offsets(self, value: inert.Offsets) -> None:
        st = self._st
        st.off_rot[0], st.off_av[0] = value.rotation, value.angular_velocity
        st.off_pos[0], st.off_vel[0] = value.position, value.velocity


__all__ = ["ArrayState"]
