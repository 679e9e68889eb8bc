"""Foot contacts from the output's own kinematics (low and slow), next to the database's labels."""

from __future__ import annotations

import numpy as np

from engine.runtime.footlock import FootLockSettings, Leg, kinematic_contacts, legs_of, planted_heights


def _pose(left, right):
    positions = np.zeros((4, 3))
    positions[1], positions[3] = left, right
    return positions


LEGS = (Leg(0, 0, 1), Leg(2, 2, 3))
HEIGHTS = np.array([0.08, 0.08])


def test_low_and_slow_is_planted_fast_or_high_is_not():
    settings = FootLockSettings(kinematic_height=0.03, kinematic_speed=0.8)
    previous = np.array([[0.0, 0.09, 0.0], [0.5, 0.09, 0.0]])
    dt = 1 / 60
    # Left: 0.09 m high (within 0.08 + 0.03), moving 0.3 m/s -> planted. Right: moving 3 m/s -> not.
    pose = _pose([0.3 * dt, 0.09, 0.0], [0.5 + 3.0 * dt, 0.09, 0.0])
    assert kinematic_contacts(HEIGHTS, LEGS, pose, previous, 0.0, dt, settings).tolist() == [True, False]
    # Lifted 0.2 m: not planted however slow; the ground level moves the threshold with it.
    high = _pose([0.0, 0.2, 0.0], [0.5, 0.09, 0.0])
    assert kinematic_contacts(HEIGHTS, LEGS, high, previous, 0.0, dt, settings).tolist() == [False, True]
    assert kinematic_contacts(HEIGHTS, LEGS, high, previous, 0.15, dt, settings).tolist() == [True, True]


def test_unknown_speed_and_zero_dt_are_not_planted():
    settings = FootLockSettings()
    pose = _pose([0.0, 0.08, 0.0], [0.5, 0.08, 0.0])
    unknown = np.full((2, 3), np.nan)
    assert not kinematic_contacts(HEIGHTS, LEGS, pose, unknown, 0.0, 1 / 60, settings).any()
    assert not kinematic_contacts(HEIGHTS, LEGS, pose, pose[[1, 3]], 0.0, 0.0, settings).any()


def test_planted_heights_from_the_demo_database():
    from engine.viz.demo_database import demo_database

    db = demo_database(cache=False).db
    heights = planted_heights(db, legs_of(db))
    assert heights is not None and heights.shape == (2,)
    assert np.all((heights > 0.02) & (heights < 0.15)), heights  # an ankle a few cm above the ground


def test_the_character_locks_feet_the_pose_plants_before_their_labels():
    """With kinematic contacts a walking character also holds feet the database does not label as planted
    (labels alone never do). Not "never fewer" frames in all: a lock caught early can be left
    `unlock_distance` behind sooner than one engaged on the label (the demo's first step does)."""
    from dataclasses import replace

    from engine.runtime.character import Character
    from engine.runtime.settings import CharacterSettings
    from engine.viz.demo_database import demo_database

    db = demo_database(cache=False).db
    base = CharacterSettings()
    on = replace(base, foot_lock=replace(base.foot_lock, kinematic_contact=True))
    off = replace(base, foot_lock=replace(base.foot_lock, kinematic_contact=False))
    counts, unlabelled = [], []
    for settings in (off, on):
        c = Character(db, settings=settings)
        locked = beyond = 0
        for i in range(240):
            out = c.update(1 / 60, {"stick": (0, 1) if i > 30 else (0, 0)})
            locked += int(c._foot_lock.locked.sum())
            beyond += int((c._foot_lock.locked & ~db.contacts[out.db_frame]).sum())
        counts.append(locked)
        unlabelled.append(beyond)
    assert unlabelled[0] == 0 and unlabelled[1] > 0, unlabelled
    assert counts[1] > 0.95 * counts[0], counts


def test_planted_toe_heights_need_contact_frames():
    """Data without a contact frame (a learned model's short buffer can be one) gives no toe heights, not NaN."""
    from types import SimpleNamespace

    from engine.runtime.footlock import planted_toe_heights
    from engine.viz.demo_database import demo_database

    db = demo_database(cache=False).db
    legs = legs_of(db)
    ankles = planted_heights(db, legs)
    toes = planted_toe_heights(db, legs, ankles)
    assert toes is not None and np.all(np.isfinite(toes))
    none_planted = SimpleNamespace(skeleton=db.skeleton, contacts=np.zeros_like(db.contacts), _cache={},
                                   local_rotations=db.local_rotations, local_positions=db.local_positions)
    assert planted_toe_heights(none_planted, legs, ankles) is None
