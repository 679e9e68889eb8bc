"""Metrics on hand-made motion with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.eval import metrics as m


def test_locked_skate_counts_only_contact_frames():
    t = np.arange(11) / 10.0
    pos = np.zeros((11, 2, 3))
    pos[:, 0, 0] = t * 0.5  # left foot slides at 0.5 m/s
    pos[:, 1, 2] = t * 3.0  # right foot swings at 3 m/s (not in contact)
    contacts = np.zeros((11, 2), dtype=bool)
    contacts[:, 0] = True
    assert m.locked_skate(pos, contacts, (0, 1), t) == pytest.approx(50.0)
    contacts[:, 1] = True
    assert m.locked_skate(pos, contacts, (0, 1), t) == pytest.approx((50.0 + 300.0) / 2)


def test_locked_skate_is_measured_at_the_planted_point_of_each_foot():
    # Heel-off: the ankle (joint 0) rises and moves forward while the toe (joint 1) stays planted.
    t = np.arange(11) / 10.0
    pos = np.zeros((11, 4, 3))
    pos[:, 0, 2] = t * 0.4
    pos[:, 2, 0] = t * 0.2  # the right foot's toe (joint 3) and ankle (joint 2) both slide...
    pos[:, 3, 0] = t * 0.3  # ...so its planted point is the slower one, at 0.2 m/s
    contacts = np.ones((11, 2), dtype=bool)
    assert m.locked_skate(pos, contacts, ((0, 1), (2, 3)), t) == pytest.approx((0.0 + 20.0) / 2)
    assert m.locked_skate(pos, contacts, (0, 2), t) == pytest.approx((40.0 + 20.0) / 2)  # ankles alone


def test_foot_joints_group_each_foot_with_its_toe(tmp_path):
    from engine.viz.demo_database import demo_database

    db = demo_database(cache=False).db
    left, right = m.foot_joints(db)
    names = [db.skeleton.names[j] for j in (*left, *right)]
    assert names == ["LeftFoot", "LeftToe", "RightFoot", "RightToe"]


def test_tracking_error_is_horizontal_distance():
    a = np.zeros((3, 3))
    b = np.array([[3.0, 5.0, 4.0]] * 3)
    assert m.tracking_error(a, b) == pytest.approx(5.0)


def test_response_time_of_a_step():
    t = np.arange(0, 5, 0.01)
    desired = np.where(t >= 1.0, math.pi / 2, 0.0)
    realised = np.where(t >= 1.0, (math.pi / 2) * (1 - np.exp(-(t - 1.0) / 0.2)), 0.0)
    # 90 % of an exponential with time constant 0.2 s: 0.2 * ln 10 = 0.46 s (sampled at 10 ms).
    assert m.heading_response(t, desired, realised) == pytest.approx(0.2 * math.log(10), abs=0.015)
    # A slow continuous change (circling) is not a step command.
    assert m.heading_response(t, t * 1.0, t * 1.0) is None
    # Never reached: the whole window counts.
    assert m.heading_response(t, desired, np.zeros_like(t)) == pytest.approx(t[-1] - t[100], abs=0.011)


def test_speed_response_uses_the_realised_path():
    t = np.arange(0, 4, 0.01)
    desired = np.where(t >= 1.0, 2.0, 0.0)
    speed = np.clip((t - 1.0) / 0.5, 0.0, 1.0) * 2.0  # reaches 2 m/s linearly in 0.5 s
    x = np.concatenate([[0.0], np.cumsum(speed[1:] * 0.01)])
    path = np.stack([np.zeros_like(t), np.zeros_like(t), x], -1)
    r = m.speed_response(t, desired, path)
    assert 0.4 < r < 0.6


def test_jitter_and_tag_compliance():
    t = np.arange(5) / 10.0
    jumps = np.array([False, True, False, True, False])
    per_s, segment = m.jitter(t, jumps)
    assert per_s == pytest.approx(2 / 0.4) and segment == pytest.approx(0.4 / 3)
    assert m.tag_compliance(np.array([True, True, False, True])) == pytest.approx(75.0)


def test_direction_compliance_compares_local_directions():
    commanded = np.array([[0.0, 1.0]] * 4 + [[1.0, 0.0]] * 4 + [[0.0, 0.1]] * 2)  # forward, then strafing right
    played = np.array([[0.0, 1.2], [0.3, 1.0], [1.0, 0.0], [0.0, 1.0],  # ok, 17° ok, 90° no, ok
                       [1.0, 0.1], [0.0, 1.0], [0.9, -0.4], [0.0, 0.01],  # ok, no, 24° ok, standing: not scored
                       [1.0, 0.0], [1.0, 0.0]])  # commanded too slow: not scored
    assert m.direction_compliance(commanded, played) == pytest.approx(100.0 * 5 / 7)
    assert m.direction_compliance(commanded[8:], played[8:]) is None


def _swaying_db(fps=30.0):
    """A stand-in database of two ranges: a forward walk at 0.6 m/s whose root sways ±0.6 m/s sideways
    with each step (period 0.5 s, so every 0.5 s window averages it out), then a sideways walk."""
    from types import SimpleNamespace

    n = 60
    t = np.arange(n) / fps
    forward = np.zeros((n, 3))
    forward[:, 2] = 0.6
    forward[:, 0] = 0.6 * np.sin(2 * math.pi * t / 0.5 + 0.3)
    sideways = np.zeros((n, 3))
    sideways[:, 0] = 0.6
    velocities = np.concatenate([forward, sideways])
    ranges = np.array([[0, n], [n, 2 * n]])
    return SimpleNamespace(root_velocities=velocities.astype(np.float32), ranges=ranges,
                           range_of_frame=np.repeat([0, 1], n), fps=fps, _cache={},
                           root_rotations=np.tile([1.0, 0.0, 0.0, 0.0], (2 * n, 1)).astype(np.float32))


def test_direction_compliance_reads_a_clips_travel_over_a_window_not_its_hip_sway():
    from engine.eval.quality import played_local_velocity, travel_velocities

    db = _swaying_db()
    frames = np.arange(60)
    commanded = np.tile([0.0, 1.0], (60, 1))  # forward, as the forward walk travels
    instant = m.direction_compliance(commanded, played_local_velocity(db, frames, window_s=0.0))
    windowed = m.direction_compliance(commanded, played_local_velocity(db, frames, window_s=0.5))
    assert instant < 80.0  # the sway alone takes the frame's own velocity 45° off forward at its peaks
    assert windowed == pytest.approx(100.0)
    # The window never reaches into the next range: the walk's last frame still travels forward, and the
    # sideways walk's first frame sideways.
    travel = travel_velocities(db, 0.5)
    assert abs(travel[59, 0]) < 0.5 * travel[59, 2]
    assert travel[60, 0] == pytest.approx(0.6) and travel[60, 2] == pytest.approx(0.0)
