"""Springs' halflife behaviour, and predictions equal to a finely stepped simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.runtime.trajectory import (
    SimState, SimulationSettings, TrajectoryHistory, predict, step_simulation, trajectory_at,
)

S = SimulationSettings()


def run(state, v, yaw, dt, steps, settings=S):
    for _ in range(steps):
        state = step_simulation(state, v, yaw, dt, settings)
    return state


def test_velocity_error_halflife_behaviour():
    goal = np.array([0.0, 0.0, 4.0])
    h = S.velocity_halflife
    errors = []
    for t in np.linspace(0.0, 5 * h, 51):
        s = step_simulation(SimState.at(), goal, 0.0, float(t), S)
        errors.append(np.linalg.norm(s.velocity - goal) / 4.0)
    errors = np.array(errors)
    assert np.all(np.diff(errors) <= 1e-12)  # critically damped: no overshoot
    at_h = np.linalg.norm(step_simulation(SimState.at(), goal, 0.0, h, S).velocity - goal) / 4.0
    # From rest the error at one halflife is (1 + 2 ln 2) / 4 ≈ 0.597 of the start: "roughly halves".
    assert at_h == pytest.approx((1 + 2 * math.log(2)) / 4, rel=1e-3)
    assert errors[-1] < 0.02


def test_rotation_spring_turns_the_short_way_and_settles():
    s = SimState.at(yaw=3.0)
    s1 = step_simulation(s, np.zeros(3), -3.0, 0.05, S)
    assert s1.angular_velocity > 0.0  # from 3.0 to -3.0 the short way is through +pi
    s2 = run(s, np.zeros(3), -3.0, 1 / 60, 240)
    assert abs(math.remainder(s2.yaw + 3.0, 2 * math.pi)) < 1e-3


def test_step_is_independent_of_dt():
    goal = np.array([2.0, 0.0, -1.0])
    a = run(SimState.at(), goal, 1.0, 1 / 30, 30)
    b = run(SimState.at(), goal, 1.0, 1 / 300, 300)
    np.testing.assert_allclose(a.position, b.position, atol=1e-9)
    assert a.yaw == pytest.approx(b.yaw, abs=1e-9)


def test_prediction_matches_fine_simulation():
    start = step_simulation(SimState.at((1.0, 0, 2.0), 0.3), np.array([1.0, 0, 3.0]), 0.3, 0.4, S)
    goal_v, goal_yaw = np.array([-3.0, 0.0, 1.0]), -2.0
    times = np.array([1 / 3, 2 / 3, 1.0])
    positions, directions, velocities = predict(start, goal_v, goal_yaw, times, S)
    state, t = start, 0.0
    for k, target in enumerate(times):
        steps = int(round((target - t) * 1000))
        state = run(state, goal_v, goal_yaw, (target - t) / steps, steps)
        t = target
        np.testing.assert_allclose(positions[k], state.position, atol=1e-9)
        np.testing.assert_allclose(velocities[k], state.velocity, atol=1e-9)
        np.testing.assert_allclose(directions[k], state.direction, atol=1e-9)


def test_history_gives_past_samples():
    history = TrajectoryHistory(1.0)
    state, now = SimState.at(), 0.0
    for _ in range(120):
        state = step_simulation(state, np.array([0.0, 0.0, 2.0]), 0.0, 1 / 60, S)
        now += 1 / 60
        history.push(now, state)
    p, d, v = history.sample(now - 0.5)
    ref = run(SimState.at(), np.array([0.0, 0.0, 2.0]), 0.0, 1 / 60, 90)
    np.testing.assert_allclose(p, ref.position, atol=1e-9)
    positions, _, _ = trajectory_at(state, np.array([0.0, 0, 2.0]), 0.0, [-0.5, 0.5], now, history, S)
    np.testing.assert_allclose(positions[0], ref.position, atol=1e-9)
    assert positions[1][2] > state.position[2]
    # The ring forgets samples older than its window (plus one for interpolation).
    assert len(history) <= 62


def test_step_and_predict_equals_step_then_predict():
    from engine.runtime.trajectory import step_and_predict

    state = step_simulation(SimState.at((0.5, 0, -1.0), 2.0), np.array([1.0, 0, 3.0]), 0.3, 0.4, S)
    goal_v, goal_yaw, dt, times = np.array([-3.0, 0.0, 1.0]), -2.5, 1 / 45, np.array([1 / 3, 2 / 3, 1.0])
    new, positions, directions, velocities = step_and_predict(state, goal_v, goal_yaw, dt, times, S)
    ref = step_simulation(state, goal_v, goal_yaw, dt, S)
    np.testing.assert_allclose(new.position, ref.position, atol=1e-12)
    np.testing.assert_allclose(new.velocity, ref.velocity, atol=1e-12)
    np.testing.assert_allclose(new.acceleration, ref.acceleration, atol=1e-12)
    assert new.yaw == pytest.approx(ref.yaw, abs=1e-12)
    assert new.angular_velocity == pytest.approx(ref.angular_velocity, abs=1e-12)
    p, d, v = predict(ref, goal_v, goal_yaw, times, S)
    np.testing.assert_allclose(positions, p, atol=1e-9)
    np.testing.assert_allclose(directions, d, atol=1e-9)
    np.testing.assert_allclose(velocities, v, atol=1e-9)
