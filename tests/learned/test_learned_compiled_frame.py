"""A learned character runs on the compiled frame (`engine.runtime.compiled_frame`, its source searching
between the two kernels) and gives the frames of its Python frame (`Character._python_steps`) bit for
bit: full learned MM with and without the database, anchored, with the subset codebook and the
membership set, and the decompressor-only mode, under changing tag queries."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest

from engine.learned import DecompressorOnly
from engine.runtime import crowd_kernels
from engine.runtime.character import Character
from engine.search import MatchPolicy

needs_numba = pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the compiled frame needs numba")
DT = 1.0 / 60.0
_STATE = ("sim_pos", "sim_vel", "sim_acc", "sim_yaw", "sim_w", "clock", "search_timer", "spike_timer",
          "last_jump_clock", "started", "range_index", "time", "root_pos", "root_yaw", "rate", "root_off",
          "off_rot", "off_av", "off_pos", "off_vel", "lock_state", "lift_state")


@pytest.fixture(scope="module")
def booked(random_model, demo_db):
    """The random model with every frame's latent, a subset codebook and a membership set (as
    `statematch learn` adds them), built without torch."""
    from engine.learned.membership import membership_set
    from engine.learned.train import subset_codebook

    m = random_model
    rng = np.random.default_rng(5)
    x = np.asarray(demo_db.features, dtype=np.float32)
    z = rng.normal(0, 1, (demo_db.num_frames, m.latent_size)).astype(np.float32)
    state = np.concatenate([x / m.arrays["x_scale"], (z - m.arrays["z_mean"]) / m.arrays["z_scale"]], axis=1)
    states, members, frames = subset_codebook(demo_db, state.astype(np.float32), m.subsets, 64)
    masks = np.stack([demo_db.frame_mask(q or None) for q in m.subsets], axis=1)
    arrays = {**m.arrays, "latents": z, "codebook_states": states, "codebook_members": members,
              **membership_set(x, masks, frames, 0.01, cells=16)}
    return replace(m, arrays=arrays)


def _pair(kind: str, model, db):
    def make():
        if kind == "decompressor":
            return Character(db, learned=DecompressorOnly(model))
        if kind == "anchored":
            return Character(db, learned=model.anchored())
        return Character(model if kind == "weights only" else db, learned=model)

    mine, theirs = make(), make()
    theirs._covered_for, theirs._compiled = theirs.settings, False  # its frames on the Python path
    return mine, theirs


@needs_numba
@pytest.mark.parametrize("kind", ["weights only", "with the database", "anchored", "decompressor"])
def test_learned_frames_on_the_kernels_equal_the_python_frames(booked, demo_db, kind):
    mine, theirs = _pair(kind, booked, demo_db)
    policies = [MatchPolicy(), MatchPolicy(tags="walk"), MatchPolicy(tags="run")]
    searched = jumped = swaps = 0
    for k in range(720):
        policy = policies[(k // 90) % 3] if k % 90 == 0 else None
        x = {"stick": (np.sin(k / 45.0), 0.3 + 0.7 * abs(np.cos(k / 70.0)))}
        before = mine.data
        a, b = mine.update(DT, x, policy=policy), theirs.update(DT, x, policy=policy)
        for f in dataclasses.fields(a):
            u, v = getattr(a, f.name), getattr(b, f.name)
            if isinstance(u, np.ndarray):
                assert u.dtype == v.dtype and np.array_equal(u, v), (k, f.name)
            elif f.name != "search":
                assert type(u) is type(v) and u == v, (k, f.name)
        for name in _STATE:
            assert np.array_equal(getattr(mine._st, name), getattr(theirs._st, name), equal_nan=True), (k, name)
        assert mine._selected == theirs._selected, k
        searched += a.searched
        jumped += a.jumped
        swaps += mine.data is not before
    assert mine._frame is not None and theirs._frame is None, "both paths ran"
    assert searched > 60 and jumped > 5 and swaps > 10, (searched, jumped, swaps)


@needs_numba
def test_a_frame_on_the_python_path_hands_the_swapped_buffer_to_the_kernels(booked, demo_db):
    """A desired-velocity frame takes the Python path, whose search swaps the buffer; the next stick
    frame's kernels play the new buffer, as a wholly Python character does."""
    mine, theirs = _pair("with the database", booked, demo_db)
    for k in range(300):
        x = {"desired_velocity": (1.0, 0.0, 0.4)} if k % 50 < 12 else {"stick": (0.4, 0.9)}
        a, b = mine.update(DT, x), theirs.update(DT, x)
        assert np.array_equal(a.global_positions, b.global_positions) and a.db_frame == b.db_frame, k
    assert mine._frame is not None and mine._frame.kd.data is mine.data


def test_a_crowd_keeps_learned_characters_off_its_shared_kernels(booked, demo_db):
    from engine.runtime.compiled_frame import covers

    c = Character(demo_db, learned=booked)
    assert covers(c, learned=True) == crowd_kernels.NUMBA and not covers(c)
