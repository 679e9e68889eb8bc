"""The packaged demo plays the right clips: a straight walk is no strafe, a standing wave does not step.

Regression tests for two demo faults with one cause: trajectory features of a clip's last second were
clamped to its last frame, so every walking clip's end claimed to stop. A straight walk starting from
standing (near-zero trajectory at the forced search) matched the end of `walk_strafe_left` and stayed
on it; the standing wave matched the end of `walk_forward_slow` and marched in place. The demo
manifest now extrapolates past a clip's end (`trajectory_past_end: extrapolate`).
"""

from __future__ import annotations

import numpy as np
import pytest
from engine.motion.synth import CLIP_SPECS


@pytest.fixture(scope="module")
def demo_db():
    from engine.viz.demo_database import demo_database

    return demo_database(cache=False).db


@pytest.fixture(scope="module")
def demo_record(demo_db):
    from engine.eval.runner import run_graph
    from engine.eval.scenario import load_scenario
    from engine.runtime.engine import Engine
    from engine.runtime.intent import IntentSettings
    from engine.runtime.settings import CharacterSettings
    from engine.viz.demo import DEMO_GRAPH, DEMO_SCENARIO

    engine = Engine.load(DEMO_GRAPH, database=demo_db)
    engine = Engine(engine.graph, demo_db, CharacterSettings(intent=IntentSettings.from_database(demo_db)))
    return run_graph(engine, load_scenario(DEMO_SCENARIO))


def _played(record, db, t0: float, t1: float) -> list[str]:
    t = np.asarray(record.t)
    inside = (t >= t0) & (t <= t1)
    return [db.range_names[i] for i in np.asarray(record.range_index)[inside]]


def test_a_clips_last_second_keeps_its_own_speed(demo_db):
    """Every straight constant-speed walk or run: the 1-s trajectory sample of each frame, its last
    second included, lies at the clip's speed (clamping made it shrink to 0 at the end)."""
    channel = next(c for c in demo_db.feature_layout.channels if c.kind == "trajectory_position")
    at_1s = channel.start + 2 * list(channel.times).index(1.0)
    for r, name in enumerate(demo_db.range_names):
        spec = CLIP_SPECS[name]
        if spec.speed <= 0 or spec.profile != "constant" or np.isfinite(spec.turn_radius):
            continue
        a, b = demo_db.ranges[r]
        raw = demo_db.denormalize(demo_db.features[a:b])
        reach = np.hypot(raw[:, at_1s], raw[:, at_1s + 1])
        assert np.all(np.abs(reach - spec.speed) < 0.15 * spec.speed), (name, reach.min(), reach.max())


def test_walking_straight_from_standing_plays_no_strafe(demo_record, demo_db):
    """t 1.7-4.2 s: the stick pushes straight ahead; the played clips walk forward."""
    played = _played(demo_record, demo_db, 1.7, 4.2)
    assert played and not any("strafe" in name or "backward" in name for name in played), sorted(set(played))
    assert all(CLIP_SPECS[name].travel == 0.0 for name in played)


def test_the_standing_wave_does_not_step(demo_record, demo_db):
    """t 23.5-27.2 s: the stick is released and the wave plays; nothing walks and the feet stay put."""
    played = _played(demo_record, demo_db, 23.6, 27.2)
    assert played and all(CLIP_SPECS[name].speed == 0.0 or "idle" in name for name in played), sorted(set(played))
    t = np.asarray(demo_record.t)
    inside = (t >= 23.6) & (t <= 27.2)
    joints = list(demo_db.skeleton.names)
    feet = [joints.index("LeftFoot"), joints.index("RightFoot")]
    pos = np.asarray(demo_record.global_positions)[inside][:, feet]
    travel = np.abs(np.diff(pos[:, :, [0, 2]], axis=0)).sum(axis=(0, 2))
    assert np.all(travel < 0.05), travel  # metres each foot moved over the ground in 3.6 s


def test_a_turning_clips_end_keeps_turning(demo_db):
    """Past a turning clip's end the extrapolated facing keeps turning at about the clip's own rate (the
    root's smoothing flattens its last frames, hence 25 %; clamping gave 0)."""
    channel = next(c for c in demo_db.feature_layout.channels if c.kind == "trajectory_direction")
    at_1s = channel.start + 2 * list(channel.times).index(1.0)
    for r, name in enumerate(demo_db.range_names):
        spec = CLIP_SPECS[name]
        if not np.isfinite(spec.turn_radius):
            continue
        a, b = demo_db.ranges[r]
        raw = demo_db.denormalize(demo_db.features[[a + (b - a) // 2, b - 1]])
        turned = np.arctan2(raw[:, at_1s], raw[:, at_1s + 1])  # yaw of the 1-s facing, in the frame's own
        expected = spec.speed / spec.turn_radius
        assert np.allclose(turned, expected, atol=0.25 * abs(expected)), (name, turned, expected)
