"""Warp-aware matching (WarpSettings.match) and the warp's angle in the output and metrics."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from engine.eval.quality import played_local_velocity
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.runtime.settings import CharacterSettings
from engine.runtime.warp import WarpSettings, warp_targets
from engine.search import MatchPolicy
from engine.search.settings import SearchSettings

DIAGONAL = """
duration: 2.0
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.3, stick: [0.35, 0.6]}
  - {t: 2.0, stick: [0.35, 0.6]}
"""


def _walking(db, warp: WarpSettings) -> Character:
    c = Character(db, settings=replace(CharacterSettings(), warp=warp))
    for _ in range(40):
        c.update(1 / 60, {"stick": (0.0, 1.0)})
    return c


def test_the_prediction_is_turned_back_by_the_warp_the_clip_would_take(small_db):
    warp = WarpSettings(orientation=True, match=True, max_angle=math.radians(25.0))
    c = _walking(small_db, warp)
    wx, wz, _ = c._world_root_velocity(c.range_index, c.time)
    clip_heading = math.atan2(wx, wz)
    sim_heading = clip_heading + math.radians(40.0)  # the simulation turned 40 degrees off the clip
    speed = 1.2
    c.sim = replace(c.sim, velocity=np.array([speed * math.sin(sim_heading), 0.0, speed * math.cos(sim_heading)]))
    angle = warp_targets((wx, wz), (c.sim.velocity[0], c.sim.velocity[2]), warp)[0]
    assert math.isclose(angle, math.radians(25.0))  # bounded by max_angle
    root = c.root_position
    reach = np.array([0.4, 0.8, 1.2])
    positions = np.stack([root[0] + reach * math.sin(sim_heading), np.zeros(3), root[2] + reach * math.cos(sim_heading)], 1)
    velocities = np.repeat(np.array([[speed * math.sin(sim_heading), 0.0, speed * math.cos(sim_heading)]]), 3, 0)
    pos, vel = c._warp_turned(positions, velocities)
    headings = np.arctan2(pos[:, 0] - root[0], pos[:, 2] - root[2])
    np.testing.assert_allclose(headings, sim_heading - angle, atol=1e-9)  # 15 degrees off the clip's travel
    np.testing.assert_allclose(np.hypot(pos[:, 0] - root[0], pos[:, 2] - root[2]), reach, atol=1e-9)
    np.testing.assert_allclose(np.arctan2(vel[:, 0], vel[:, 2]), sim_heading - angle, atol=1e-9)
    assert np.array_equal(positions[:, 1], pos[:, 1])  # inputs untouched, heights kept
    # Below the warp's min_speed there is no warp to absorb anything: the prediction is left as it is.
    c.sim = replace(c.sim, velocity=np.array([0.1, 0.0, 0.1]))
    same_pos, same_vel = c._warp_turned(positions, velocities)
    assert same_pos is positions and same_vel is velocities


def test_match_needs_orientation_and_changes_the_run_when_on(small_db):
    scenario = parse_scenario(DIAGONAL)
    dts = steps(scenario.duration, 60.0)

    def run(warp: WarpSettings):
        # (every gain jumps, as before calmer jumps and their holds: the plain run plays a clip off the diagonal to warp)
        policy = MatchPolicy(settings=SearchSettings(selection_threshold=0.0, jump_margin=0.0, min_segment_s=0.0))
        return run_scenario(Character(small_db, policy=policy, settings=replace(CharacterSettings(), warp=warp)),
                            ScriptedInput(scenario), dts, small_db)

    plain = run(WarpSettings())
    idle = run(WarpSettings(match=True))  # without orientation it does nothing
    np.testing.assert_array_equal(plain.global_positions, idle.global_positions)
    assert np.all(plain.warp_angle == 0.0)
    turned = run(WarpSettings(orientation=True))
    matched = run(WarpSettings(orientation=True, match=True))
    assert np.max(np.abs(turned.warp_angle)) > 0.05  # the output reports the hips' turn
    assert np.all(np.abs(matched.warp_angle) <= WarpSettings().max_angle + 1e-12)
    # The searches saw the predicted travel turned, the predicted facings as they were.
    layout = small_db.feature_layout
    position, direction = layout.channel("trajectory_position"), layout.channel("trajectory_direction")
    pairs = [(a.query, b.query) for a, b in zip(turned.search_requests, matched.search_requests)]
    assert any(not np.allclose(a[position.start:position.stop], b[position.start:position.stop]) for a, b in pairs)
    assert all(np.array_equal(a[direction.start:direction.stop], b[direction.start:direction.stop]) for a, b in pairs)
    assert np.all(np.isfinite(matched.global_positions))
    track = np.hypot(*(matched.sim_positions - matched.root_positions)[:, [0, 2]].T)
    assert np.max(track) <= CharacterSettings().clamp_distance + 1e-9


def test_direction_compliance_reads_the_warped_lower_body(small_db):
    frames = np.arange(small_db.num_frames)
    speed = np.hypot(small_db.root_velocities[:, 0], small_db.root_velocities[:, 2])
    frame = frames[np.argmax(speed)]
    plain = played_local_velocity(small_db, np.array([frame]))
    quarter = played_local_velocity(small_db, np.array([frame]), np.array([math.pi / 2]))
    assert np.allclose(played_local_velocity(small_db, np.array([frame]), np.zeros(1)), plain)
    # A quarter turn of the legs about +Y: forward travel (x lateral, z forward) becomes sideways.
    np.testing.assert_allclose(quarter[0], [plain[0, 1], -plain[0, 0]], atol=1e-9)
