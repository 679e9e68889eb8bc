"""Foot contacts: synthetic gaits with known stance phases, hysteresis, run lengths, floors; real walks (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.motion.contacts import foot_contacts, ground_heights


def gait(fps=60.0, seconds=6.0, step_hz=0.9, speed=1.2, stance=0.6, lift=0.12, floor=0.0, slope=0.0):
    """Two feet (F, 2, 3) walking along +Z, in antiphase; returns positions and the true stance flags (F, 2)."""
    t = np.arange(int(seconds * fps)) / fps
    pos = np.zeros((len(t), 2, 3))
    truth = np.zeros((len(t), 2), dtype=bool)
    period = 1.0 / step_hz
    for k, phase_offset in enumerate((0.0, 0.5)):
        phase = (t / period + phase_offset) % 1.0
        cycle = np.floor(t / period + phase_offset)
        on = phase < stance
        swing = np.clip((phase - stance) / (1.0 - stance), 0.0, 1.0)
        # Stance: planted at the cycle's foothold; swing: smooth move to the next one with a lift.
        stride = speed * period
        ease = 0.5 - 0.5 * np.cos(np.pi * swing)
        pos[:, k, 2] = stride * (cycle + np.where(on, 0.0, ease))
        pos[:, k, 0] = 0.1 if k == 0 else -0.1
        pos[:, k, 1] = floor + 0.08 + np.where(on, 0.0, lift * np.sin(np.pi * swing))
        truth[:, k] = on
    pos[..., 1] += slope * pos[..., 2]
    return pos, truth


def onsets(contacts):
    """(frame, foot) of every contact start after the first frame, in time order."""
    out = []
    for k in range(contacts.shape[1]):
        starts = np.flatnonzero(contacts[1:, k] & ~contacts[:-1, k]) + 1
        out += [(int(f), k) for f in starts]
    return sorted(out)


def test_synthetic_gait_contacts_match_the_stance_phases():
    pos, truth = gait()
    contacts = foot_contacts(pos, 60.0)
    assert contacts.shape == truth.shape and contacts.dtype == bool
    # Only the frames right at lift-off / touch-down may differ.
    assert np.mean(contacts == truth) > 0.95
    events = onsets(contacts)
    feet = [k for _, k in events]
    assert all(a != b for a, b in zip(feet, feet[1:]))
    assert len(events) >= 8


def test_a_different_floor_height_gives_the_same_contacts():
    pos, _ = gait()
    high, _ = gait(floor=0.35)
    assert np.array_equal(foot_contacts(pos, 60.0), foot_contacts(high, 60.0))


def test_a_sloping_floor_is_followed_by_the_moving_ground_window():
    pos, truth = gait(slope=0.02)  # 2 cm rise per metre walked, about 14 cm over the clip
    windowed = foot_contacts(pos, 60.0)
    assert np.mean(windowed == truth) > 0.93
    # One ground level for the whole clip misses the stances up the slope.
    global_ground = foot_contacts(pos, 60.0, ground_window=None)
    assert np.mean(global_ground[truth]) < 0.6


def test_hysteresis_stops_flicker_at_the_threshold():
    rng = np.random.default_rng(7)
    frames = 400
    pos = np.zeros((frames, 1, 3))
    # A foot resting on the ground, then hovering right at the height threshold with sensor noise.
    pos[200:, 0, 1] = 0.05 + rng.normal(0.0, 0.004, 200)
    without = foot_contacts(pos, 60.0, hysteresis=0.0, min_frames=1)
    with_h = foot_contacts(pos, 60.0, hysteresis=0.3, min_frames=1)
    changes = lambda c: int(np.sum(c[1:, 0] != c[:-1, 0]))
    assert changes(without) > 20
    assert changes(with_h) <= 2
    assert with_h[:200, 0].all()


def test_min_frames_removes_blips_and_fills_dropouts():
    frames = 120
    pos = np.zeros((frames, 1, 3))
    pos[:, 0, 1] = 0.3  # in the air...
    pos[:40, 0, 1] = 0.0  # ...except a stance,
    pos[20, 0, 1] = 0.3  # with a one-frame dropout inside it,
    pos[80, 0, 1] = 0.0  # and a one-frame touch in the air.
    raw = foot_contacts(pos, 60.0, min_frames=1, ground_window=None)
    assert not raw[20, 0] and raw[80, 0]
    clean = foot_contacts(pos, 60.0, min_frames=3, ground_window=None)
    assert clean[:40, 0].all()
    assert not clean[40:, 0].any()


def test_standing_still_is_all_contact_and_moving_fast_is_none():
    still = np.zeros((90, 2, 3))
    assert foot_contacts(still, 30.0).all()
    sliding = np.zeros((90, 2, 3))
    sliding[:, :, 2] = (np.arange(90) / 30.0 * 3.0)[:, None]  # 3 m/s along the ground
    assert not foot_contacts(sliding, 30.0).any()


def test_ground_heights_is_a_moving_low_percentile():
    rng = np.random.default_rng(1)
    h = rng.normal(size=(300, 2))
    ground = ground_heights(h, 30.0, 5.0, 1.0)
    for f in (0, 10, 150, 299):
        assert np.allclose(ground[f], np.percentile(h[max(0, f - 30):f + 31], 5.0, axis=0))
    assert np.allclose(ground_heights(h, 30.0, 5.0, None), np.percentile(h, 5.0, axis=0))


@pytest.mark.parametrize(
    "kwargs",
    [dict(height_threshold=-1.0), dict(speed_threshold=float("nan")), dict(hysteresis=-0.1), dict(ground_percentile=101)],
)
def test_bad_settings_are_clear_errors(kwargs):
    with pytest.raises(StatematchError, match=next(iter(kwargs))):
        foot_contacts(np.zeros((10, 2, 3)), 30.0, **kwargs)


def test_bad_shapes_are_clear_errors():
    with pytest.raises(StatematchError, match=r"\(F, K, 3\)"):
        foot_contacts(np.zeros((10, 3)), 30.0)
    with pytest.raises(StatematchError, match="fps"):
        foot_contacts(np.zeros((10, 2, 3)), 0.0)


WALKS = [
    "bandai-namco-nc/dataset-2/dataset-2_walk_normal_001.bvh",
    "bandai-namco-nc/dataset-2/dataset-2_walk_normal_002.bvh",
    "bandai-namco-nc/dataset-2/dataset-2_walk_normal_003.bvh",
    "bandai-namco-nc/dataset-1/dataset-1_walk_normal_001.bvh",
    "cmu-iclone/002_01.bvh",
    "cmu-iclone/005_01.bvh",
    "cmu-iclone/007_06.bvh",
    "cmu-iclone/007_09.bvh",
    "lafan1-bvhtools-nc/test.bvh",
]


@pytest.mark.slow
@pytest.mark.parametrize("rel", WALKS)
def test_real_walks_have_alternating_contacts_at_a_walking_cadence(mocap_dir, rel):
    from engine.motion.bvh import load_bvh
    from engine.motion.roles import bone_roles

    clip = load_bvh(mocap_dir / rel)
    skeleton = clip.skeleton
    roles = bone_roles(skeleton)
    feet = [skeleton.index(roles["left_foot"]), skeleton.index(roles["right_foot"])]
    positions = clip.global_positions()[:, feet]
    if rel.startswith("cmu-iclone/007_"):
        positions = positions[1:]  # frame 0 of these takes is a T-pose at the origin
    contacts = foot_contacts(positions, clip.fps)
    events = onsets(contacts)
    feet_in_order = [k for _, k in events]
    # Both feet step, and (nearly) always in turn.
    assert feet_in_order.count(0) >= 2 and feet_in_order.count(1) >= 2
    alternations = np.mean([a != b for a, b in zip(feet_in_order, feet_in_order[1:])])
    assert alternations >= 0.9
    # Steps (either foot) per second: a walking cadence.
    times = np.array([f for f, _ in events]) / clip.fps
    cadence = 1.0 / np.median(np.diff(times))
    assert 1.5 <= cadence <= 2.5
    # Walking has no flight phase: at least one foot is down nearly all the time.
    assert np.mean(contacts.any(axis=1)) > 0.85


@pytest.mark.slow
@pytest.mark.parametrize(
    "rel", ["bandai-namco-nc/dataset-2/dataset-2_run_normal_001.bvh", "bandai-namco-nc/dataset-1/dataset-1_run_normal_001.bvh"]
)
def test_real_runs_alternate_with_flight_phases(mocap_dir, rel):
    from engine.motion.bvh import load_bvh
    from engine.motion.roles import bone_roles

    clip = load_bvh(mocap_dir / rel)
    skeleton = clip.skeleton
    roles = bone_roles(skeleton)
    joints = [skeleton.index(roles[r]) for r in ("left_foot", "left_toe", "right_foot", "right_toe")]
    flags = foot_contacts(clip.global_positions()[:, joints], clip.fps)
    # A foot is down when its ankle or its toe is (runners land on the forefoot).
    down = np.stack([flags[:, 0] | flags[:, 1], flags[:, 2] | flags[:, 3]], axis=1)
    assert 0.1 < down[:, 0].mean() < 0.5 and 0.1 < down[:, 1].mean() < 0.5
    assert np.mean(~down.any(axis=1)) > 0.2  # both feet off the ground: flight
    feet = [k for _, k in onsets(down)]
    assert len(feet) >= 2 and all(a != b for a, b in zip(feet, feet[1:]))
