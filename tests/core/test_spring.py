"""Halflife semantics and exactness of the closed-form dampers and springs (hypothesis + fine stepping)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.core import spring

fast = settings(max_examples=60, deadline=None)
halflives = st.floats(0.05, 1.0)
values = st.floats(-10.0, 10.0)
durations = st.floats(0.01, 2.0)
steps = st.integers(2, 50)


def rk4(deriv, state, dt, n):
    """Fourth-order Runge-Kutta integration of state' = deriv(t, state) for n steps of dt."""
    t = 0.0
    state = np.asarray(state, dtype=np.float64)
    for _ in range(n):
        k1 = deriv(t, state)
        k2 = deriv(t + dt / 2, state + dt / 2 * k1)
        k3 = deriv(t + dt / 2, state + dt / 2 * k2)
        k4 = deriv(t + dt, state + dt * k3)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    return state


@fast
@given(values, values, halflives)
def test_damper_offset_halves_after_one_halflife(x, goal, halflife):
    out = spring.damper_exact(x, goal, halflife, halflife)
    # The tiny epsilon that keeps halflife 0 finite shifts this by ~1e-5 of the offset at most.
    assert np.isclose(out - goal, 0.5 * (x - goal), atol=1e-4 * max(1.0, abs(x - goal)))
    quarter = spring.damper_exact(x, goal, halflife, 2 * halflife)
    assert np.isclose(quarter - goal, 0.25 * (x - goal), atol=1e-4 * max(1.0, abs(x - goal)))


@fast
@given(values, values, halflives, durations, steps)
def test_damper_one_big_step_equals_many_small_steps(x, goal, halflife, total, n):
    big = spring.damper_exact(x, goal, halflife, total)
    small = x
    for _ in range(n):
        small = spring.damper_exact(small, goal, halflife, total / n)
    assert np.isclose(big, small, rtol=1e-10, atol=1e-10)


def test_zero_halflife_snaps_to_the_goal():
    assert np.isclose(spring.damper_exact(3.0, -1.0, 0.0, 1.0 / 60.0), -1.0)
    x, v = spring.critical_spring_exact(3.0, 5.0, -1.0, 0.0, 1.0 / 60.0)
    assert np.isclose(x, -1.0, atol=1e-6)


def test_halflife_and_damping_convert_both_ways():
    for h in (0.05, 0.27, 1.0):
        # Inverse up to the 1e-5 s epsilon that keeps a zero halflife finite.
        assert np.isclose(spring.damping_to_halflife(spring.halflife_to_damping(h)), h, atol=2e-5)


@fast
@given(values, values, halflives)
def test_decay_spring_goes_to_zero(x, v, halflife):
    xs, vs = spring.decay_spring_exact(x, v, halflife, 8.0 * halflife)
    scale = max(1.0, abs(x), abs(v) * halflife)
    assert abs(xs) < 1e-3 * scale
    assert abs(vs) < 1e-2 * scale / halflife
    # Released at rest, the critically damped offset never overshoots and shrinks monotonically.
    t = np.linspace(0.0, 5.0 * halflife, 50)
    path, _ = spring.decay_spring_exact(x, 0.0, halflife, t)
    assert np.all(np.diff(np.abs(path)) <= 1e-12)
    assert np.all(np.sign(path) * np.sign(x) >= 0)


@fast
@given(values, values, halflives, durations)
def test_decay_spring_is_the_critical_spring_toward_zero(x, v, halflife, dt):
    a = spring.decay_spring_exact(x, v, halflife, dt)
    b = spring.critical_spring_exact(x, v, 0.0, halflife, dt)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


@fast
@given(values, values, values, values, halflives, durations, steps)
def test_critical_spring_one_big_step_equals_many_small_steps(x, v, goal, goal_velocity, halflife, total, n):
    big = spring.critical_spring_exact(x, v, goal, halflife, total, goal_velocity)
    sx, sv, g = x, v, goal
    for _ in range(n):
        sx, sv = spring.critical_spring_exact(sx, sv, g, halflife, total / n, goal_velocity)
        g = g + goal_velocity * total / n  # the goal moves on between steps
    assert np.allclose(big, (sx, sv), rtol=1e-8, atol=1e-8)


@fast
@given(values, values, values, values, halflives, durations)
def test_critical_spring_matches_fine_numerical_integration(x, v, goal, goal_velocity, halflife, total):
    y = 0.5 * spring.halflife_to_damping(halflife)

    def deriv(t, s):
        # x'' = -y^2 (x - g(t)) - 2 y (x' - g'), the critically damped spring toward a moving goal.
        g = goal + goal_velocity * t
        return np.array([s[1], -y * y * (s[0] - g) - 2.0 * y * (s[1] - goal_velocity)])

    n = 400
    numeric = rk4(deriv, [x, v], total / n, n)
    exact = spring.critical_spring_exact(x, v, goal, halflife, total, goal_velocity)
    scale = 1.0 + abs(x) + abs(v) + abs(goal) + abs(goal_velocity)
    assert np.allclose(exact, numeric, atol=1e-6 * scale * max(1.0, y))


@fast
@given(values, values, values, values, halflives, durations)
def test_velocity_spring_position_is_the_integral_of_its_velocity(x, v, a, v_goal, halflife, total):
    n = 2000
    ts = np.linspace(0.0, total, n + 1)
    _, vel, _ = spring.velocity_spring_exact(x, v, a, v_goal, halflife, ts)
    # Trapezoid rule over the exact velocity curve.
    integral = x + np.sum(0.5 * (vel[1:] + vel[:-1]) * np.diff(ts))
    pos, _, _ = spring.velocity_spring_exact(x, v, a, v_goal, halflife, total)
    y = 0.5 * spring.halflife_to_damping(halflife)
    scale = 1.0 + abs(v) + abs(a) / y + abs(v_goal)
    assert np.isclose(pos, integral, atol=1e-5 * scale)


@fast
@given(values, values, values, values, halflives, durations)
def test_velocity_spring_acceleration_is_the_derivative_of_velocity(x, v, a, v_goal, halflife, t):
    h = 1e-6
    _, v0, acc = spring.velocity_spring_exact(x, v, a, v_goal, halflife, t)
    _, v1, _ = spring.velocity_spring_exact(x, v, a, v_goal, halflife, t + h)
    _, vm, _ = spring.velocity_spring_exact(x, v, a, v_goal, halflife, t - h)
    assert np.isclose(acc, (v1 - vm) / (2 * h), rtol=1e-4, atol=1e-4 * (1 + abs(a) + abs(v) + abs(v_goal)) / halflife)
    assert np.isfinite(v0)


@fast
@given(values, values, values, values, halflives, durations, steps)
def test_velocity_spring_one_big_step_equals_many_small_steps(x, v, a, v_goal, halflife, total, n):
    big = spring.velocity_spring_exact(x, v, a, v_goal, halflife, total)
    state = (x, v, a)
    for _ in range(n):
        state = spring.velocity_spring_exact(*state, v_goal, halflife, total / n)
    scale = 1.0 + abs(x) + abs(v) + abs(a) + abs(v_goal)
    assert np.allclose(big, state, rtol=1e-8, atol=1e-8 * scale)


def test_velocity_spring_converges_to_the_goal_velocity():
    x, v, a = spring.velocity_spring_exact(0.0, 0.0, 0.0, 2.0, 0.27, 5.0)
    assert np.isclose(v, 2.0, atol=1e-6) and np.isclose(a, 0.0, atol=1e-5)
    # Started at rest, the position lags a body moving at v_goal from t=0 by a constant: v_goal / y * 2.
    y = 0.5 * spring.halflife_to_damping(0.27)
    assert np.isclose(x, 2.0 * 5.0 - 2.0 * 2.0 / y, atol=1e-5)


def test_springs_broadcast_over_sample_times_and_vectors():
    times = np.array([1 / 3, 2 / 3, 1.0])[:, None]
    pos, vel, acc = spring.velocity_spring_exact(
        np.zeros(3), np.array([1.0, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 1.5]), 0.27, times
    )
    assert pos.shape == vel.shape == acc.shape == (3, 3)
    assert np.all(np.diff(vel[:, 2]) > 0)
