"""A learned character runs on the compiled frame (`engine.runtime.compiled_frame`, its source searching
between the two kernels) and gives the frames of its Python frame (`Character._python_steps`) bit for
bit: full learned MM with and without the database, anchored, with the subset codebook and the
membership set, and the decompressor-only mode, under changing tag queries."""

from __future__ import annotations

import dataclasses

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
