"""The simulated character and its predicted trajectory, from critically damped springs in closed form.

The simulation's velocity is sprung toward the desired velocity and its facing yaw toward the desired
yaw (halflives 0.15 s by default). Both springs have exact solutions, so stepping the simulation by any `dt`
and predicting it at the database's trajectory sample times use the same formula: a prediction equals
the simulation stepped finely to that time, at any frame rate. Past samples come from a history ring.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core.spring import critical_spring_exact, halflife_to_damping, velocity_spring_exact
from engine.runtime.intent import wrap_angle

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimulationSettings:
    """Halflives of the simulated character's springs."""

    # s: time for the velocity error to the desired velocity to halve. The reference demo uses 0.27 s (90 %
    # of a speed step after 0.76 s); 0.04 s takes 0.11 s, so the gameplay capsule answers the stick at once
    # and the character follows as fast as its clips allow: time warping and foot locking keep the feet
    # planted while it catches up (90 % of a speed change in ~0.33 s on Bandai, the baseline 0.37 s).
    velocity_halflife: float = 0.04
    # s: time for the facing error to halve. The reference demo uses 0.27 s; a critically damped spring
    # then needs 0.76 s to cover 90 % of a 90° turn, so the default is quicker to keep turns responsive.
    rotation_halflife: float = 0.15
    history_seconds: float = 1.1  # s of past simulation kept for past trajectory samples


@dataclass(frozen=True)
class SimState:
    """The simulated character: position, velocity, acceleration (3,) on the ground; yaw and yaw rate."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    yaw: float
    angular_velocity: float

    @classmethod
    def at(cls, position: npt.ArrayLike = (0.0, 0.0, 0.0), yaw: float = 0.0) -> "SimState":
        p = np.asarray(position, dtype=np.float64).copy()
        p[1] = 0.0
        return cls(p, np.zeros(3), np.zeros(3), float(yaw), 0.0)

    @property
    def direction(self) -> FloatArray:
        """Unit facing on the ground (3,)."""
        return np.array([math.sin(self.yaw), 0.0, math.cos(self.yaw)])


def _yaw_goal(yaw: float, goal_yaw: float) -> float:
    """The goal expressed next to `yaw`, so the spring turns the short way round."""
    return yaw + wrap_angle(goal_yaw - yaw)


def step_simulation(state: SimState, desired_velocity: npt.ArrayLike, desired_yaw: float, dt: float,
                    settings: SimulationSettings) -> SimState:
    """The simulation after `dt` seconds (exact for any dt)."""
    x, v, a = velocity_spring_exact(state.position, state.velocity, state.acceleration,
                                    desired_velocity, settings.velocity_halflife, dt)
    yaw, w = critical_spring_exact(state.yaw, state.angular_velocity, _yaw_goal(state.yaw, desired_yaw),
                                   settings.rotation_halflife, dt)
    return SimState(x, v, a, wrap_angle(float(yaw)), float(w))


def predict(state: SimState, desired_velocity: npt.ArrayLike, desired_yaw: float, times: npt.ArrayLike,
            settings: SimulationSettings) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Predicted positions (S, 3), facing directions (S, 3) and velocities (S, 3) at future `times` (S,).

    Assumes the desired velocity and facing stay as they are now (the usual MM prediction).
    """
    t = np.asarray(times, dtype=np.float64)[:, None]
    x, v, _ = velocity_spring_exact(state.position[None], state.velocity[None], state.acceleration[None],
                                    np.asarray(desired_velocity, dtype=np.float64)[None],
                                    settings.velocity_halflife, t)
    yaw, _ = critical_spring_exact(state.yaw, state.angular_velocity, _yaw_goal(state.yaw, desired_yaw),
                                   settings.rotation_halflife, t[:, 0])
    directions = np.zeros_like(x)
    directions[:, 0] = np.sin(yaw)
    directions[:, 2] = np.cos(yaw)
    return x, directions, v


try:  # compiled when numba is installed (the `fast` extra); the same scalar code runs as Python otherwise
    import numba

    _jit = numba.njit(cache=True)
except ImportError:  # pragma: no cover - exercised only without numba
    def _jit(function):
        return function


@_jit
def _spring_rows(at, x0x, x0z, j0x, j0z, j1x, j1z, gx, gz, a0x, a0z, y, r0, r1, yaw_goal, w0, ry):
    """(N, 8) x, z, vx, vz, ax, az, yaw, yaw rate at times `at` (N,): the closed forms of
    `velocity_spring_exact` (ground plane) and `critical_spring_exact` (yaw) written out per sample."""
    out = np.empty((len(at), 8))
    inv_y, inv_y2 = 1.0 / y, 1.0 / (y * y)
    for i in range(len(at)):
        t = at[i]
        e = math.exp(-y * t)
        out[i, 0] = e * (-j1x * inv_y2 + (-j0x - j1x * t) * inv_y) + j1x * inv_y2 + j0x * inv_y + gx * t + x0x
        out[i, 1] = e * (-j1z * inv_y2 + (-j0z - j1z * t) * inv_y) + j1z * inv_y2 + j0z * inv_y + gz * t + x0z
        out[i, 2] = e * (j0x + j1x * t) + gx
        out[i, 3] = e * (j0z + j1z * t) + gz
        out[i, 4] = e * (a0x - j1x * y * t)
        out[i, 5] = e * (a0z - j1z * y * t)
        er = math.exp(-ry * t)
        out[i, 6] = er * (r0 + r1 * t) + yaw_goal
        out[i, 7] = er * (w0 - r1 * ry * t)
    return out


def step_and_predict(state: SimState, desired_velocity: npt.ArrayLike, desired_yaw: float, dt: float,
                     times: npt.ArrayLike, settings: SimulationSettings
                     ) -> tuple[SimState, FloatArray, FloatArray, FloatArray]:
    """`step_simulation` by dt and `predict` from the new state at future `times` (S,), in one evaluation.

    The springs are exact, so the prediction from the stepped state at t equals the old state's
    solution at dt + t. This is the per-frame hot path, so the same closed forms as
    `engine.core.spring.velocity_spring_exact` / `critical_spring_exact` are written out in scalar
    arithmetic for the ground plane (x, z) (tests hold them equal). Returns the new state and positions,
    directions, velocities (S, 3).
    """
    y = 0.5 * halflife_to_damping(settings.velocity_halflife)
    ry = 0.5 * halflife_to_damping(settings.rotation_halflife)
    goal = np.asarray(desired_velocity, dtype=np.float64)
    x0, v0, a0 = state.position, state.velocity, state.acceleration
    j0x, j0z = v0[0] - goal[0], v0[2] - goal[2]
    j1x, j1z = a0[0] + j0x * y, a0[2] + j0z * y
    yaw0 = state.yaw
    r0 = yaw0 - _yaw_goal(yaw0, desired_yaw)
    r1 = state.angular_velocity + r0 * ry
    yaw_goal = yaw0 - r0
    at = np.empty(len(times) + 1)
    at[0] = dt
    at[1:] = np.asarray(times, dtype=np.float64) + dt
    n = len(at)
    out = _spring_rows(at, float(x0[0]), float(x0[2]), float(j0x), float(j0z), float(j1x), float(j1z),
                       float(goal[0]), float(goal[2]), float(a0[0]), float(a0[2]), float(y),
                       float(r0), float(r1), float(yaw_goal), float(state.angular_velocity), float(ry))
    positions = np.zeros((n, 3))
    positions[:, 0], positions[:, 2] = out[:, 0], out[:, 1]
    velocities = np.zeros((n, 3))
    velocities[:, 0], velocities[:, 2] = out[:, 2], out[:, 3]
    acceleration = np.array([out[0, 4], 0.0, out[0, 5]])
    new = SimState(positions[0], velocities[0], acceleration, wrap_angle(float(out[0, 6])), float(out[0, 7]))
    directions = np.zeros((n - 1, 3))
    directions[:, 0] = np.sin(out[1:, 6])
    directions[:, 2] = np.cos(out[1:, 6])
    return new, positions[1:], directions, velocities[1:]


class TrajectoryHistory:
    """A ring of past simulation samples (time, position, direction, velocity), read by interpolation."""

    def __init__(self, seconds: float) -> None:
        self.seconds = float(seconds)
        self._samples: deque[tuple[float, FloatArray, FloatArray, FloatArray]] = deque()

    def push(self, time: float, state: SimState) -> None:
        self._samples.append((float(time), state.position.copy(), state.direction, state.velocity.copy()))
        # Keep one sample older than the window so the oldest requested time can still be interpolated.
        while len(self._samples) > 2 and self._samples[1][0] < time - self.seconds:
            self._samples.popleft()

    def __len__(self) -> int:
        return len(self._samples)

    def sample(self, time: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, direction and velocity (3,) at a past `time`, clamped to the oldest / newest sample."""
        samples = self._samples
        if not samples:
            raise ValueError("empty trajectory history")
        if time <= samples[0][0]:
            return samples[0][1], samples[0][2], samples[0][3]
        if time >= samples[-1][0]:
            return samples[-1][1], samples[-1][2], samples[-1][3]
        for i in range(len(samples) - 1, 0, -1):
            t0 = samples[i - 1][0]
            if t0 <= time:
                t1 = samples[i][0]
                u = (time - t0) / (t1 - t0) if t1 > t0 else 1.0
                a, b = samples[i - 1], samples[i]
                d = a[2] + (b[2] - a[2]) * u
                n = math.hypot(d[0], d[2])
                d = d / n if n > 1e-9 else b[2]
                return a[1] + (b[1] - a[1]) * u, d, a[3] + (b[3] - a[3]) * u
        return samples[0][1], samples[0][2], samples[0][3]


def trajectory_at(state: SimState, desired_velocity: npt.ArrayLike, desired_yaw: float, times: npt.ArrayLike,
                  now: float, history: TrajectoryHistory, settings: SimulationSettings
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Positions, directions and velocities (S, 3) at offsets `times` (S,) from now, past ones from history."""
    times = np.asarray(times, dtype=np.float64)
    future = times >= 0.0
    if future.all():
        return predict(state, desired_velocity, desired_yaw, times, settings)
    positions = np.empty((len(times), 3))
    directions = np.empty((len(times), 3))
    velocities = np.empty((len(times), 3))
    if future.any():
        p, d, v = predict(state, desired_velocity, desired_yaw, times[future], settings)
        positions[future], directions[future], velocities[future] = p, d, v
    for i in np.flatnonzero(~future):
        if len(history):
            positions[i], directions[i], velocities[i] = history.sample(now + float(times[i]))
        else:
            positions[i], directions[i], velocities[i] = state.position, state.direction, state.velocity
    return positions, directions, velocities
