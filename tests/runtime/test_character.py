"""The motion-matching character loop on a small procedural database."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.eval.runner import jittered_steps, run_scenario, steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.runtime.intent import Inputs
from engine.search import MatchPolicy

TURNS = """
duration: 8.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.8, stick: [0, 1]}
  - {t: 2.5, stick: [0, 1]}
  - {t: 2.8, stick: [1, 0]}
  - {t: 4.5, stick: [1, 0]}
  - {t: 4.8, stick: [0, -1]}
  - {t: 6.0, stick: [0, -1], gait: walk}
  - {t: 6.3, stick: [0, 0]}
"""


def script(text=TURNS):
    return ScriptedInput(parse_scenario(text))


def test_update_outputs_and_events(small_db):
    c = Character(small_db)
    out = c.update(1 / 60, Inputs(stick=(0, 1)))
    j = small_db.skeleton.num_joints
    assert out.local_rotations.shape == (j, 4) and out.global_positions.shape == (j, 3)
    assert out.searched and out.jumped and out.search is not None
    assert [e["type"] for e in out.events] == ["search", "jump"]
    assert out.trajectory.shape == (3, 3) and out.matched_trajectory.shape == (3, 3)
    # Hips sit above the root, in world space.
    assert out.global_positions[0, 1] > 0.8
    second = c.update(1 / 60, Inputs(stick=(0, 1)))
    assert not second.searched  # the next regular search is 0.1 s later
    assert second.time > out.time


def test_bad_dt_is_a_clear_error(small_db):
    c = Character(small_db)
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(StatematchError, match="dt"):
            c.update(bad)
    c.update(0.0)  # a zero step is allowed (pauses)


def test_searches_on_interval_and_input_spike(small_db):
    c = Character(small_db)
    reasons = []
    for i in range(120):
        stick = (0, 1) if i < 60 else (-1, 0)  # a sudden 90° change at frame 60
        out = c.update(1 / 60, Inputs(stick=stick))
        reasons += [(i, e["reason"]) for e in out.events if e["type"] == "search"]
    assert reasons[0] == (0, "start")
    intervals = [i for i, r in reasons if r == "interval"]
    assert all(5 <= b - a <= 7 for a, b in zip(intervals, intervals[1:]) if b < 60)
    # The spike is seen on its falling edge: the frame after the change.
    assert (61, "input") in reasons


def _jump_ratios(rec):
    """Per jump, each joint's move into the jump frame over the larger of its neighbouring moves (+5 mm),
    maximised over joints; ~1 or less for continuous motion. Root-relative: root motion is continuous."""
    rel = rec.global_positions - rec.root_positions[:, None, :]
    step = np.linalg.norm(np.diff(rel, axis=0), axis=-1)  # (N-1, J): step[i] = frame i -> i + 1
    ratios = []
    for k in np.flatnonzero(rec.jumped):
        i = k - 1
        if 1 <= i < len(step) - 1:
            ratios.append(float((step[i] / (np.maximum(step[i - 1], step[i + 1]) + 0.005)).max()))
    return np.asarray(ratios)


def test_inertialization_leaves_no_discontinuity(small_db):
    rec = run_scenario(Character(small_db), script(), steps(8.0, 60.0), small_db)
    ratios = _jump_ratios(rec)
    assert len(ratios) >= 5
    assert ratios.max() <= 1.25


def _forced_pop(small_db, halflife):
    """Run, then force a jump to standing frames: the biggest pose change the database offers."""
    from engine.eval.runner import PolicyStep
    from engine.runtime.settings import CharacterSettings

    def policy(t, dt, sample):
        return PolicyStep(MatchPolicy(tags="moving") if t < 1.5 else MatchPolicy(tags="idle", interrupt="force"))

    rec = run_scenario(Character(small_db, settings=CharacterSettings(inertialization_halflife=halflife)),
                       script("duration: 2.0\nkeys: [{t: 0, stick: [0, 1], gait: run}]\n"), steps(2.0, 60.0),
                       small_db, policy)
    k = int(np.flatnonzero(rec.jumped & (rec.t > 1.5))[0])
    return _jump_ratios(rec), rec, k


def _acceleration_residual(rec, k):
    """Largest joint second difference (deviation from constant velocity) into frame k, and the largest
    over the 8 frames before it (the normal motion there)."""
    rel = rec.global_positions - rec.root_positions[:, None, :]
    second = np.linalg.norm(rel[2:] - 2 * rel[1:-1] + rel[:-2], axis=-1).max(axis=-1)  # [i] is at frame i + 2
    return second[k - 2], second[k - 10:k - 2].max()


def test_forced_jump_is_inertialized(small_db):
    _, rec, k = _forced_pop(small_db, 0.1)
    _, rec_raw, k_raw = _forced_pop(small_db, 0.0)
    assert k == k_raw and rec.db_frame[k] == rec_raw.db_frame[k]
    # Without inertialization the switch from a run to a stand is a velocity pop; with it, it is not.
    raw_jump, raw_normal = _acceleration_residual(rec_raw, k)
    jump, normal = _acceleration_residual(rec, k)
    assert raw_jump > 1.5 * raw_normal
    assert jump <= normal


def _at(t_src, values, t):
    flat = values.reshape(len(t_src), -1)
    return np.stack([np.interp(t, t_src, flat[:, i]) for i in range(flat.shape[1])], -1)


def test_frame_rate_independence(small_db):
    s = script()
    runs = {name: run_scenario(Character(small_db), s, dts, small_db) for name, dts in {
        "30": steps(8.0, 30.0), "60": steps(8.0, 60.0), "144": steps(8.0, 144.0),
        "jitter": jittered_steps(8.0, 60.0, jitter=0.5, seed=4)}.items()}
    t = np.linspace(0.1, 7.9, 300)
    ref_sim = _at(runs["144"].t, runs["144"].sim_positions, t)
    ref_root = _at(runs["144"].t, runs["144"].root_positions, t)
    for name, rec in runs.items():
        sim = _at(rec.t, rec.sim_positions, t)
        root = _at(rec.t, rec.root_positions, t)
        assert np.linalg.norm(sim - ref_sim, axis=-1).max() < 0.01, name
        assert np.linalg.norm(root - ref_root, axis=-1).max() < 0.25, name


def test_determinism(small_db):
    a = run_scenario(Character(small_db), script(), steps(8.0, 60.0), small_db)
    b = run_scenario(Character(small_db), script(), steps(8.0, 60.0), small_db)
    for name in ("global_positions", "root_positions", "sim_positions", "db_frame", "jumped"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_no_nan_in_a_ten_minute_random_run(small_db):
    s = script("duration: 600.0\nrandom: {seed: 11, hold: [0.3, 2.5], gaits: [walk, run, sprint], strafe_probability: 0.2}\n")
    c = Character(small_db)
    worst = 0.0
    for i, dt in enumerate(steps(600.0, 20.0)):
        out = c.update(dt, s.at((i + 0.5) * dt).inputs)
        assert np.isfinite(out.global_positions).all()
        worst = max(worst, float(np.hypot(*(out.root_position - out.sim_position)[[0, 2]])))
    assert worst <= c.settings.clamp_distance + 1e-9


def test_character_stays_near_the_simulation(small_db):
    rec = run_scenario(Character(small_db), script(), steps(8.0, 60.0), small_db)
    d = np.hypot(*(rec.root_positions - rec.sim_positions)[:, [0, 2]].T)
    assert d.max() <= 0.15 + 1e-9
    yaw = np.abs((rec.root_yaw - rec.sim_yaw + math.pi) % (2 * math.pi) - math.pi)
    assert yaw.max() <= math.pi / 2 + 1e-9


def test_policy_restricts_frames_and_forces_search(small_db):
    c = Character(small_db, policy=MatchPolicy(tags="moving"))
    mask = small_db.frame_mask("moving")
    for _ in range(30):
        out = c.update(1 / 60, Inputs(stick=(0, 1)))
        assert mask[out.db_frame]
    out = c.update(1 / 60, Inputs(), policy=MatchPolicy(tags="idle"))
    assert out.events[0]["reason"] == "policy"
    assert small_db.frame_mask("idle")[out.db_frame]
    # do_not_interrupt waits for the regular interval.
    c2 = Character(small_db)
    c2.update(1 / 60, Inputs())
    out = c2.update(1 / 60, Inputs(), policy=MatchPolicy(tags="idle", interrupt="do_not_interrupt"))
    assert not out.searched


def test_end_of_range_forces_a_search(small_db):
    c = Character(small_db, policy=MatchPolicy(tags="idle"))
    reasons = []
    for _ in range(int(10 * 30)):
        out = c.update(1 / 30, Inputs())
        reasons += [e["reason"] for e in out.events if e["type"] == "search"]
    assert "range_end" in reasons or c.time < 6.0


def test_compiled_and_numpy_pose_kernels_agree(small_db):
    from engine.runtime.pose_kernel import NUMBA
    from engine.runtime.settings import CharacterSettings

    if not NUMBA:
        pytest.skip("numba is not installed (the `fast` extra); only the numpy kernel exists")
    from engine.runtime.footlock import FootLockSettings

    s = script()
    # Foot locking is off: its lock/unlock decisions would turn rounding differences into different poses.
    off = FootLockSettings(enabled=False)
    a = run_scenario(Character(small_db, settings=CharacterSettings(pose_kernel="numpy", foot_lock=off)), s,
                     steps(8.0, 30.0), small_db)
    b = run_scenario(Character(small_db, settings=CharacterSettings(pose_kernel="numba", foot_lock=off)), s,
                     steps(8.0, 30.0), small_db)
    assert np.array_equal(a.db_frame, b.db_frame)
    np.testing.assert_allclose(a.global_positions, b.global_positions, atol=1e-9)
    np.testing.assert_allclose(a.local_rotations, b.local_rotations, atol=1e-9)


def test_unknown_pose_kernel_is_a_clear_error(small_db):
    from engine.runtime.settings import CharacterSettings

    with pytest.raises(StatematchError, match="pose kernel"):
        Character(small_db, settings=CharacterSettings(pose_kernel="gpu"))


def test_time_warp_plays_the_clip_faster_to_catch_up_and_slower_to_wait(small_db):
    from dataclasses import replace

    from engine.runtime.settings import CharacterSettings

    c = Character(small_db)
    for _ in range(90):  # get running
        c.update(1 / 60, {"stick": (0.0, 1.0), "gait": "run"})
    velocity = c.sim.velocity.copy()
    assert np.hypot(velocity[0], velocity[2]) > 1.0
    ahead = velocity / np.linalg.norm(velocity)
    rates = {}
    for name, gap in {"ahead": 0.3, "level": 0.0, "behind": -0.3}.items():
        c.sim = replace(c.sim, position=c.root_position + ahead * gap)
        rates[name] = c._playback_rate(1 / 60)
    warp = c.settings.time_warp
    assert 1.0 < rates["ahead"] <= 1.0 + warp + 1e-12
    assert rates["level"] == pytest.approx(1.0, abs=0.02)
    assert 1.0 - warp - 1e-12 <= rates["behind"] < 1.0
    still = Character(small_db, settings=CharacterSettings(time_warp=0.0))
    still.update(1 / 60, {"stick": (0.0, 1.0)})
    assert still._playback_rate(1 / 60) == 1.0



def test_compiled_pose_sampling_equals_the_reference(small_db):
    from engine.runtime.player import playback_data, sample_pose
    from engine.runtime.pose_kernel import NUMBA, slerp_numba

    if not NUMBA:
        pytest.skip("numba is not installed (the `fast` extra); only the numpy sampler exists")
    data = playback_data(small_db)
    for range_index in range(min(4, small_db.num_ranges)):
        for time in (0.0, 0.01, 0.5 / data.fps, 0.37, data.duration(range_index), data.duration(range_index) + 1.0):
            for a, b in zip(sample_pose(data, range_index, time), sample_pose(data, range_index, time, slerp_numba)):
                np.testing.assert_allclose(b, a, atol=1e-6)
