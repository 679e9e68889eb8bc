"""A learned character with a database reports each frame's nearest database frame (`db_frame`, `range_index`,
`time`) when first read (`character.ReportedOnRead`): read late, out of order or never, the values equal those
of a character read every frame, and copies, pickles and `dataclasses.replace` carry them."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from engine.learned import DecompressorOnly
from engine.runtime.character import Character, FrameOutput, ReportedOnRead
from engine.runtime.engine import _replaced
from engine.search import MatchPolicy

DT = 1.0 / 60.0
REPORT = ("db_frame", "range_index", "time")


def _inputs(k: int) -> dict:
    return {"stick": (np.sin(k / 45.0), 0.3 + 0.7 * abs(np.cos(k / 70.0)))}


def _run(character: Character, frames: int, read_each: bool) -> list:
    policies = [MatchPolicy(), MatchPolicy(tags="walk"), MatchPolicy(tags="run")]
    outs = []
    for k in range(frames):
        out = character.update(DT, _inputs(k), policy=policies[(k // 90) % 3] if k % 90 == 0 else None)
        outs.append(tuple(getattr(out, n) for n in REPORT) if read_each else out)
    return outs


@pytest.mark.parametrize("compiled", [True, False])
def test_reports_read_late_and_backwards_equal_reports_read_each_frame(booked, demo_db, compiled):
    eager, lazy = Character(demo_db, learned=booked), Character(demo_db, learned=booked)
    if not compiled:
        for c in (eager, lazy):
            c._covered_for, c._compiled = c.settings, False  # frames on the Python path
    want = _run(eager, 540, read_each=True)
    outs = _run(lazy, 540, read_each=False)
    deferred = sum(type(o) is ReportedOnRead for o in outs)
    assert deferred > 100, deferred  # most frames defer their report
    got = [tuple(getattr(o, n) for n in REPORT) for o in reversed(outs)][::-1]
    assert got == want
    frames = {w[0] for w in want}
    assert len(frames) > 10 and all(0 <= f < demo_db.num_frames for f in frames)


def test_copies_pickles_and_replacements_carry_the_report(booked, demo_db):
    c = Character(demo_db, learned=booked)
    outs = _run(c, 120, read_each=False)
    pending = [o for o in outs if type(o) is ReportedOnRead]
    assert len(pending) >= 3
    a, b, d = pending[-1], pending[-2], pending[-3]
    for made in (pickle.loads(pickle.dumps(a)), copy.copy(a), copy.deepcopy(a)):
        assert type(made) is FrameOutput  # a plain record, its report filled
        assert tuple(getattr(made, n) for n in REPORT) == tuple(getattr(a, n) for n in REPORT)
        assert np.array_equal(made.global_positions, a.global_positions)
    replaced = dataclasses.replace(b, jumped=not b.jumped)
    assert replaced.jumped != b.jumped and tuple(getattr(replaced, n) for n in REPORT) == \
        tuple(getattr(b, n) for n in REPORT)
    graph_copy = _replaced(d, curves={"x": 1.0})  # a graph frame made from the core's, still pending
    assert "_pending_report" in graph_copy.__dict__ and graph_copy.curves == {"x": 1.0}
    assert tuple(getattr(graph_copy, n) for n in REPORT) == tuple(getattr(d, n) for n in REPORT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.db_frame = 0


@pytest.mark.parametrize("kind", ["weights only", "decompressor"])
def test_reports_that_are_look_ups_are_made_at_once(booked, demo_db, kind):
    learned = booked if kind == "weights only" else DecompressorOnly(booked)
    c = Character(booked if kind == "weights only" else demo_db, learned=learned)
    outs = _run(c, 60, read_each=False)
    assert all(type(o) is FrameOutput for o in outs)
