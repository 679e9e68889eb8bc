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

from engine.core.settings_check import check_fields as _check_fields
from engine.core.spring import critical_spring_exact, spring_rate, velocity_spring_exact
from engine.runtime import settings_rules as _rules
from engine.runtime.intent import wrap_angle

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimulationSettings:
    """Halflives of the simulated character's springs."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.runtime.settings_rules)
        _check_fields(self, _rules.SIMULATION)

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
def _spring_rows(at, x0, v0, a0, goal, y, r0, r1, yaw_goal, w0, ry, positions, velocities, directions, out):
    """The closed forms of `velocity_spring_exact` (ground plane) and `critical_spring_exact` (yaw)
    written out per sample time `at` (N,): positions / velocities (N, 3), directions (N - 1, 3) of the
    samples after the first, and out (4,) = the first sample's acceleration x, z, yaw and yaw rate."""
    inv_y, inv_y2 = 1.0 / y, 1.0 / (y * y)
    gx, gz = goal[0], goal[2]
    j0x, j0z = v0[0] - gx, v0[2] - gz
    j1x, j1z = a0[0] + j0x * y, a0[2] + j0z * y
    for i in range(len(at)):
        t = at[i]
        e = math.exp(-y * t)
        positions[i, 0] = e * (-j1x * inv_y2 + (-j0x - j1x * t) * inv_y) + j1x * inv_y2 + j0x * inv_y + gx * t + x0[0]
        positions[i, 1] = 0.0
        positions[i, 2] = e * (-j1z * inv_y2 + (-j0z - j1z * t) * inv_y) + j1z * inv_y2 + j0z * inv_y + gz * t + x0[2]
        velocities[i, 0] = e * (j0x + j1x * t) + gx
        velocities[i, 1] = 0.0
        velocities[i, 2] = e * (j0z + j1z * t) + gz
        er = math.exp(-ry * t)
        yaw = er * (r0 + r1 * t) + yaw_goal
        if i == 0:
            out[0] = e * (a0[0] - j1x * y * t)
            out[1] = e * (a0[2] - j1z * y * t)
            out[2] = yaw
            out[3] = er * (w0 - r1 * ry * t)
        else:
            directions[i - 1, 0] = math.sin(yaw)
            directions[i - 1, 1] = 0.0
            directions[i - 1, 2] = math.cos(yaw)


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
    y = spring_rate(settings.velocity_halflife)
    ry = spring_rate(settings.rotation_halflife)
    yaw0 = state.yaw
    r0 = -wrap_angle(desired_yaw - yaw0)  # yaw0 minus the goal taken the short way round
    r1 = state.angular_velocity + r0 * ry
    n = len(times) + 1
    at = np.empty(n)
    at[0] = dt
    at[1:] = times
    at[1:] += dt
    positions, velocities, directions, out = np.empty((n, 3)), np.empty((n, 3)), np.empty((n - 1, 3)), np.empty(4)
    _spring_rows(at, state.position, state.velocity, state.acceleration, np.asarray(desired_velocity, dtype=np.float64),
                 y, r0, r1, yaw0 - r0, state.angular_velocity, ry, positions, velocities, directions, out)
    new = SimState(positions[0], velocities[0], np.array([out[0], 0.0, out[1]]), wrap_angle(float(out[2])),
                   float(out[3]))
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
