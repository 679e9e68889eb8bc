"""A crowd's search records and events made when read (issue 14): a searching crowd character's `last_request`
and `last_search` and its frame's events are built from the crowd's arrays on first read
(`character.Deferred`, `crowd._Searches`, `crowd._FrameEvents`) and equal a separate character's — read at
once or frames later, through a frame's search column, a copy or a pickle, with the batched path
(`search_arrays`) and the few-rows path (`search_batch`) alike."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from engine.data import DATA_DIR
from engine.runtime import crowd as crowd_mod
from engine.runtime import crowd_kernels
from engine.runtime.character import Deferred
from engine.runtime.engine import Engine

DT = 1.0 / 60.0
STICKS = [(0.0, 0.8), (0.7, 0.2), (-0.5, 0.5), (0.0, 0.0), (0.3, -0.6), (1.0, 0.0)]


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))


def _inputs(k: int, n: int) -> list[dict]:
    """Character i turns its stick every 40 + 7 i frames (so searches and jumps fall on different frames)."""
    return [{"stick": STICKS[(k // (40 + 7 * i) + i) % len(STICKS)]} for i in range(n)]


def _same_request(mine, theirs) -> None:
    assert type(mine) is type(theirs)
    assert mine.query.dtype == theirs.query.dtype and abs(mine.query - theirs.query).max() <= 1e-5
    assert (mine.tags, mine.current_frame, mine.settings) == (theirs.tags, theirs.current_frame, theirs.settings)
    assert len(mine.history) == len(theirs.history)
    assert all(f == g and type(f) is int and abs(a - b) <= 1e-9 for (f, a), (g, b) in zip(mine.history, theirs.history))


def _same_result(mine, theirs) -> None:
    assert type(mine) is type(theirs)
    for name in ("frame", "status", "kept_current", "considered", "candidates", "evaluated", "range_index",
                 "backend", "discarded"):
        assert getattr(mine, name) == getattr(theirs, name), name
    for name in ("cost", "time"):
        assert abs(getattr(mine, name) - getattr(theirs, name)) <= 1e-6, name
    assert (mine.continuing_cost is None) == (theirs.continuing_cost is None)
    assert mine.channel_costs.keys() == theirs.channel_costs.keys()
    assert all(abs(mine.channel_costs[k] - theirs.channel_costs[k]) <= 1e-6 for k in mine.channel_costs)


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
@pytest.mark.parametrize("few", [0, 10 ** 6], ids=["search_arrays", "search_batch"])
def test_records_read_late_equal_separate_characters(demo_engine, monkeypatch, few):
    monkeypatch.setattr(crowd_mod, "FEW_SEARCHES", few)
    n, frames = 6, 240
    crowd = demo_engine.spawn_crowd(n)
    alone = [demo_engine.spawn() for _ in range(n)]
    deferred = 0
    for k in range(frames):
        inputs = _inputs(k, n)
        together = crowd.update(DT, inputs)
        for i in range(n):
            single = alone[i].update(DT, inputs[i])
            raw = crowd._chars[i].__dict__["_last_search"]
            deferred += type(raw) is Deferred
            if i % 2 and k % 5:  # some characters' records read only now and then (still pending frames later)
                continue
            mine, theirs = crowd.characters[i].character, alone[i].character
            if theirs.last_request is None:
                continue
            _same_request(mine.last_request, theirs.last_request)
            _same_result(mine.last_search, theirs.last_search)
            assert mine.last_search is mine.last_search and mine.last_request is mine.last_request
            out = together[i]
            assert out.search is mine.last_search is together.frame.search[i]
            assert [e["type"] for e in out.events] == [e["type"] for e in single.events]
            for a, b in zip(out.events, single.events):
                assert a.keys() == b.keys()
                assert all(a[key] == b[key] for key in a if not isinstance(a[key], float))
    assert (deferred > 0) == (few == 0), "the batched path leaves the records to be made when read"


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_pending_records_copy_and_pickle(demo_engine, monkeypatch):
    monkeypatch.setattr(crowd_mod, "FEW_SEARCHES", 0)
    crowd = demo_engine.spawn_crowd(3)
    crowd.update(DT, _inputs(0, 3))  # (every character searches on its first frame)
    c = crowd._chars[1]
    assert type(c.__dict__["_last_request"]) is Deferred
    copied = copy.deepcopy(crowd.characters[1]).character
    unpickled = pickle.loads(pickle.dumps(crowd.characters[1])).character
    for other in (copied, unpickled):
        _same_request(other.last_request, c.last_request)
        _same_result(other.last_search, c.last_search)


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_frame_events_column(demo_engine):
    """The events column reads like a list: indexes from either end, slices, iteration, out-of-range errors."""
    crowd = demo_engine.spawn_crowd(4)
    frame = crowd.update(DT, _inputs(0, 4)).frame
    events = frame.events
    assert len(events) == 4 and all(any(x["type"] == "search" for x in e) for e in events)  # (the first frame searches)
    assert events[-1] is events[3] and events[1:3] == [events[1], events[2]]
    assert list(frame.search) == [frame.search[i] for i in range(4)] and frame.search[0].frame >= 0
    with pytest.raises(IndexError):
        events[4]


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_frame_search_column_never_shows_pending_records(demo_engine, monkeypatch):
    """Every read path of `frame.search` (a frame with more than FEW_SEARCHES searching rows, so its records are
    pending) gives the made SearchResults, never a `Deferred`; the column is read-only."""
    monkeypatch.setattr(crowd_mod, "FEW_SEARCHES", 2)
    n = 6

    def fresh():
        crowd = demo_engine.spawn_crowd(n)
        frame = crowd.update(DT, _inputs(0, n)).frame  # (every character searches on its first frame)
        assert all(type(v) is Deferred for v in frame.search.values)
        return frame

    def made(values, k=n):
        values = list(values)
        assert len(values) == k and all(type(v) is not Deferred and v is not None for v in values)
        return values

    want = made([fresh().search[i] for i in range(n)])  # (SearchResult compares by value)
    assert made(reversed(fresh().search))[::-1] == want
    assert made(fresh().search.copy()) == want
    assert made(fresh().search[1:4], 3) == want[1:4]
    assert made(fresh().search[::-1]) == want[::-1]
    assert fresh().search == want and want == fresh().search and fresh().search != want[:-1]
    assert made(fresh().search + []) == want and made([] + fresh().search) == want
    frame = fresh()
    assert want[2] in frame.search and frame.search.index(want[2]) <= 2 and frame.search.count(want[2]) >= 1
    assert made(frame.search.values) == want  # (`in` made the records it passed, index/count the rest)
    frame = fresh()
    assert "Deferred" not in repr(frame.search) and made(frame.search.values) == want
    assert frame.search[-1] == want[-1] and frame.search[np.int64(2)] == want[2]
    with pytest.raises(IndexError):
        frame.search[n]
    with pytest.raises(TypeError):
        frame.search[0] = None


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_frame_events_is_a_list(demo_engine):
    """`frame.events` is a plain list (== a list, json.dumps) and the events stay as made when a caller edits the
    frame's `jumped` / `range_index` arrays before reading them."""
    import json

    n = 4
    plain = demo_engine.spawn_crowd(n).update(DT, _inputs(0, n))
    want = [plain[i].events for i in range(n)]  # (read per character, before the column)
    assert any(x["type"] == "jump" for e in want for x in e) and not all(x["type"] == "jump" for e in want for x in e)
    frame = demo_engine.spawn_crowd(n).update(DT, _inputs(0, n)).frame
    edited = frame.jumped.copy()
    frame.jumped[:] = ~edited
    frame.range_index[:] = 0
    events = frame.events
    assert type(events) is list and events == want and plain.frame.events == want
    assert json.loads(json.dumps(events)) == json.loads(json.dumps(want))
    assert frame.events is events  # (the same list: a caller's edit of it is what the frame's outputs read)


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_holds_lifted_on_arrays_equal_the_check_per_request(demo_engine, monkeypatch):
    """`Crowd._lifted` (the calm holds' give-way check on a frame's arrays) answers as `calm.holds_lifted` asked
    per request, over sharp stick turns that lift some holds and keep others."""
    from engine.search.calm import holds_lifted

    monkeypatch.setattr(crowd_mod, "FEW_SEARCHES", 0)
    inner = crowd_mod.Crowd._lifted
    seen = {"asked": 0, "lifted": 0}

    def checked(self, searches, asked, r, reason, min_segment, jump_margin, b):
        got = set(inner(self, searches, asked, r, reason, min_segment, jump_margin, b).tolist())
        want = {int(r[k]) for k in asked.tolist()
                if holds_lifted(self.engine.db, searches.request(k), bool(reason[r[k]] == crowd_kernels.INTERVAL),
                                float(min_segment[r[k]]), float(jump_margin[r[k]]), int(b[k]))}
        assert got == want
        seen["asked"] += len(asked)
        seen["lifted"] += len(got)
        return np.array(sorted(got), dtype=np.int64)

    monkeypatch.setattr(crowd_mod.Crowd, "_lifted", checked)
    n = 12
    crowd = demo_engine.spawn_crowd(n)
    for k in range(360):
        crowd.update(DT, [{"stick": STICKS[(k // (9 + i) + i) % len(STICKS)]} for i in range(n)])
    assert seen["asked"] > seen["lifted"] > 0, seen


def test_lifted_borderline_rows_ask_holds_lifted(monkeypatch):
    """Rows of `Crowd._lifted` exactly on its comparisons' edges (the current clip's travel at half the asked
    distance, its angle at the hold's, the winner's gain at the needed one) are answered by `calm.holds_lifted`
    itself, and the crowd reads `calm.WINNER_GAIN` when it runs (here 0.125, exact in binary)."""
    import math
    from types import SimpleNamespace

    from engine.search import calm
    from engine.search.settings import SearchSettings

    monkeypatch.setattr(calm, "WINNER_GAIN", 0.125)
    layout = object()
    travel = [(1.5, 2.0), (-1.0, 0.75), (0.375, 0.5), (0.336, 0.448), (2.0, 4.0)]  # (x, z) per frame, metres
    db = SimpleNamespace(features=np.array(travel, dtype=np.float32), feature_mean=np.zeros(2),
                         feature_scale=np.ones(2), num_frames=len(travel), feature_layout=layout,
                         _cache={calm.FIRST_SAMPLE_CACHE_KEY: (layout, (0, 1.0))})
    edge = math.degrees(math.acos((3 * 2.0 + 4 * 4.0) / (5.0 * math.hypot(2.0, 4.0))))  # frame 4's angle off (3, 4)
    plans = [(None, SearchSettings(hold_direction_deg=30.0)), (None, SearchSettings(hold_direction_deg=edge)),
             (None, SearchSettings(hold_direction_deg=30.0, hold_winner_deg=30.0))]
    # rows: (current, winner, plan): half the distance; the angle's edge; the gain's edge; a gain short of it
    rows = [(0, 3, 0), (4, -1, 1), (1, 2, 2), (1, 3, 2)]
    m = len(rows)
    searches = crowd_mod._Searches(db, "bvh", np.tile(np.array([3.0, 4.0], dtype=np.float32), (m, 1)),
                                   np.array([c for c, _, _ in rows]), plans, np.array([p for _, _, p in rows]),
                                   np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(m + 1, dtype=np.int64), {})
    best = np.array([w for _, w, _ in rows])
    reason = np.full(m, crowd_kernels.INTERVAL)
    min_segment, jump_margin = np.full(m, 0.2), np.zeros(m)
    asked_check = []
    inner = calm.holds_lifted

    def counted(db_, request, *args):
        asked_check.append(request.current_frame)
        return inner(db_, request, *args)

    monkeypatch.setattr(calm, "holds_lifted", counted)
    me = SimpleNamespace(engine=SimpleNamespace(db=db))
    got = crowd_mod.Crowd._lifted(me, searches, np.arange(m), np.arange(m), reason, min_segment, jump_margin, best)
    want = [k for k in range(m) if inner(db, searches.request(k), True, 0.2, 0.0, int(best[k]))]
    assert got.tolist() == want
    assert sorted(asked_check) == [0, 1, 4]  # (the three edge rows went to the check; the short gain did not)
    assert 2 in want and 0 not in want and 3 not in want  # (at the gain's edge it buys; short of it, it does not)
