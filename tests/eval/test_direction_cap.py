"""The direction compliance a database allows (engine.eval.direction_cap), on synthetic clips."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.database.model import MotionDatabase
from engine.eval.direction_cap import direction_cap, longest_stretches
from engine.eval.metrics import MetricSettings


def _db(velocities: list[tuple[float, float]], lengths: list[int], fps: float = 30.0) -> MotionDatabase:
    """Clips facing +z, each travelling at one constant (x, z) velocity for its number of frames."""
    frames = int(sum(lengths))
    starts = np.cumsum([0] + lengths[:-1])
    db = MotionDatabase.from_arrays(np.zeros((frames, 1)), [[s, s + n] for s, n in zip(starts, lengths)], fps=fps)
    velocity = np.zeros((frames, 3), dtype=np.float32)
    for s, n, (x, z) in zip(starts, lengths, velocities):
        velocity[s:s + n, 0], velocity[s:s + n, 2] = x, z
    return dataclasses.replace(db, root_velocities=velocity)


def test_a_corpus_without_a_side_step_allows_no_strafe_and_all_of_a_forward_walk():
    db = _db([(0.0, 1.0), (0.0, -1.0)], [90, 60])  # 3 s forward, 2 s back
    stretches = longest_stretches(db)
    assert stretches[180] == pytest.approx(3.0)  # bin 180: straight ahead
    assert stretches[0] == pytest.approx(2.0)  # bin 0: -180 degrees, straight back
    assert stretches[180 + 90] == 0.0 and stretches[180 - 90] == 0.0  # no sideways travel at all
    assert stretches[180 + 29] == pytest.approx(3.0) and stretches[180 + 31] == 0.0  # the 30-degree tolerance
    forward_then_left = np.array([[0.0, 1.0]] * 10 + [[1.0, 0.0]] * 10)
    cap = direction_cap(forward_then_left, stretches, (0.5, 5.0))
    assert cap["any"] == pytest.approx(50.0)
    assert cap["segment_0.5"] == pytest.approx(50.0)
    assert cap["segment_5"] == pytest.approx(30.0)  # 3 s of every 5 s segment at most: 0.6 of the forward half


def test_short_stretches_cap_long_segments_and_standing_commands_are_not_scored():
    db = _db([(0.9, 0.1), (0.0, 1.0)], [12, 90])  # a 0.4 s side-step and a forward walk
    stretches = longest_stretches(db)
    left = 180 + int(round(np.degrees(np.arctan2(0.9, 0.1))))
    assert stretches[left] == pytest.approx(0.4)
    sideways = np.array([[1.0, 0.0]] * 30 + [[0.05, 0.0]] * 30)  # the last 30 frames stand (under 0.3 m/s)
    cap = direction_cap(sideways, stretches, (0.2, 0.8))
    assert cap["any"] == pytest.approx(100.0)
    assert cap["segment_0.2"] == pytest.approx(100.0)
    assert cap["segment_0.8"] == pytest.approx(50.0)
    assert direction_cap(np.zeros((5, 2)), stretches)["any"] is None


def test_the_mask_and_the_clip_moving_speed_remove_frames_from_the_bound():
    db = _db([(1.0, 0.0), (0.05, 0.0), (0.0, 1.0)], [30, 30, 30])
    mask = np.ones(db.num_frames, dtype=bool)
    mask[:30] = False  # the side-step is outside the subset
    assert longest_stretches(db)[270] == pytest.approx(1.0)
    assert longest_stretches(db, mask)[270] == 0.0  # and the slow one is under clip_moving_speed
    assert longest_stretches(db, mask, MetricSettings(clip_moving_speed=0.01))[270] == pytest.approx(1.0)
