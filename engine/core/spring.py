"""Dampers and critically damped springs parametrised by halflife, in exact closed form.

A halflife is the time in seconds for the distance to the goal to halve, which is what designers tune.
All functions are exact for any `dt` (no integration error), so results do not depend on frame rate.
They broadcast over numpy arrays; a halflife of 0 snaps to the goal.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.floating] | float

LN2 = float(np.log(2.0))
_EPS = 1e-5  # keeps a zero halflife finite: it then behaves as an immediate snap


def halflife_to_damping(halflife: Array) -> Array:
    """Damping of a critically damped spring whose offset halves roughly every `halflife` seconds."""
    return (4.0 * LN2) / (np.asarray(halflife, dtype=np.float64) + _EPS)


def damping_to_halflife(damping: Array) -> Array:
    return (4.0 * LN2) / (np.asarray(damping, dtype=np.float64) + _EPS)


def damper_exact(x: Array, goal: Array, halflife: Array, dt: Array) -> Array:
    """Exponential smoothing of x toward goal: the offset halves exactly every `halflife` seconds."""
    alpha = 1.0 - np.exp(-LN2 * np.asarray(dt) / (np.asarray(halflife) + _EPS))
    return np.asarray(x) + (np.asarray(goal) - np.asarray(x)) * alpha


def critical_spring_exact(
    x: Array, v: Array, goal: Array, halflife: Array, dt: Array, goal_velocity: Array = 0.0
) -> tuple[Array, Array]:
    """Critically damped spring of position x and velocity v toward a (possibly moving) goal.

    Returns the new (x, v) after `dt` seconds. With `goal_velocity` the goal moves linearly.
    """
    y = 0.5 * halflife_to_damping(halflife)
    dt = np.asarray(dt, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    goal_velocity = np.asarray(goal_velocity, dtype=np.float64)
    # The offset from the moving goal obeys a static-goal spring: e'' = -y^2 e - 2y e'.
    j0 = x - goal
    j1 = (v - goal_velocity) + j0 * y
    eydt = np.exp(-y * dt)
    x_new = eydt * (j0 + j1 * dt) + goal + goal_velocity * dt
    v_new = eydt * ((v - goal_velocity) - j1 * y * dt) + goal_velocity
    return x_new, v_new


def decay_spring_exact(x: Array, v: Array, halflife: Array, dt: Array) -> tuple[Array, Array]:
    """Critically damped decay of an offset (x, v) toward zero; the inertialization kernel."""
    y = 0.5 * halflife_to_damping(halflife)
    dt = np.asarray(dt, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    j1 = v + x * y
    eydt = np.exp(-y * dt)
    return eydt * (x + j1 * dt), eydt * (v - j1 * y * dt)


def velocity_spring_exact(
    x: Array, v: Array, a: Array, v_goal: Array, halflife: Array, dt: Array
) -> tuple[Array, Array, Array]:
    """Position, velocity and acceleration when velocity follows a critically damped spring to v_goal.

    This is the closed form used for trajectory prediction: the character's velocity is sprung toward
    the desired velocity and its position is the exact integral of that velocity. Works on any shape
    (e.g. (N, 3) positions and velocities, with `dt` broadcasting over sample times).
    """
    y = 0.5 * halflife_to_damping(halflife)
    dt = np.asarray(dt, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    v_goal = np.asarray(v_goal, dtype=np.float64)
    j0 = v - v_goal
    j1 = a + j0 * y
    eydt = np.exp(-y * dt)
    x_new = (
        eydt * ((-j1) / (y * y) + (-j0 - j1 * dt) / y)
        + j1 / (y * y)
        + j0 / y
        + v_goal * dt
        + x
    )
    v_new = eydt * (j0 + j1 * dt) + v_goal
    a_new = eydt * (a - j1 * y * dt)
    return x_new, v_new, a_new


# Plain-float forms for per-frame scalar code, where numpy's per-call overhead costs more than the arithmetic.
def spring_rate(halflife: float) -> float:
    """The rate y of the critically damped closed forms (half of `halflife_to_damping`), as a float."""
    return 2.0 * LN2 / (halflife + _EPS)


def damper_alpha(halflife: float, dt: float) -> float:
    """The share of its gap that `damper_exact` closes in `dt` seconds, as a float."""
    return 1.0 - math.exp(-LN2 * dt / (halflife + _EPS))


def decay_spring_step(x: float, v: float, y: float, dt: float) -> tuple[float, float]:
    """`decay_spring_exact` for one float offset and its rate, y = `spring_rate(halflife)` (numba-compilable)."""
    j1 = v + x * y
    e = math.exp(-y * dt)
    return e * (x + j1 * dt), e * (v - j1 * y * dt)
