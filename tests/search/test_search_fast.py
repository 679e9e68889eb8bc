"""The compiled single-request path (plans, one kernel call) and the batch kernels agree with the generic path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from search_oracle import random_database

from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase
from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch
from engine.search import api as api_mod
from engine.search import fast

pytestmark = pytest.mark.skipif(not numba_available(), reason="the compiled path needs numba")


def _fields(r):
    return (r.frame, r.status, r.kept_current, r.cost, r.channel_costs, r.bias, r.continuing_cost, r.considered,
            r.candidates, r.discarded, r.range_index, r.time if r.frame >= 0 else None)


def _same(a, b) -> bool:
    """Equal, or both NaN (a no-candidate result's time)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _requests(db, count, seed, tags=(None, "t0", "t1 | t2")):
    rng = np.random.default_rng(seed)
    settings = [SearchSettings(), SearchSettings(favour_tags={"t0": 0.5}, selection_threshold=0.1),
                SearchSettings(channel_weights={"a": 3.0}, jump_threshold_s=0.0, reselect_history_s=1.0)]
    out = []
    for i in range(count):
        cur = int(rng.integers(db.num_frames))
        q = db.features[cur] + rng.normal(size=db.num_features) * rng.choice([0.01, 0.3])
        history = tuple((int(rng.integers(db.num_frames)), float(rng.uniform(0, 1.5))) for _ in range(i % 4))
        out.append(SearchRequest(query=q, tags=tags[i % len(tags)], current_frame=cur if i % 5 else None,
                                 settings=settings[i % len(settings)], history=history))
    return out


def test_fast_single_path_equals_the_numpy_path_field_for_field() -> None:
    db = random_database(11, 3000, 9, grid=False, p_excluded=0.05, p_block=0.05)
    for request in _requests(db, 300, 1):
        got = search(db, request, "bvh", kernel="numba")
        want = search(db, request, "bvh", kernel="numpy")
        brute = search(db, request, "brute")
        assert _fields(got) == _fields(want) == _fields(brute)
    assert len(fast.plans_of(db)) > 0  # the compiled path did answer (and cached its plans)


def test_plans_are_cached_per_settings_object_and_follow_new_settings() -> None:
    db = random_database(3, 500, 4, grid=False)
    q = db.features[100] + 0.1
    a = search(db, SearchRequest(query=q, current_frame=100), "bvh", kernel="numba")
    plans = fast.plans_of(db)
    size = len(plans)
    search(db, SearchRequest(query=q, current_frame=100), "bvh", kernel="numba")
    assert len(plans) == size  # the default settings object: same plan
    # A different settings object with another bias must not reuse the old plan's numbers.
    b = search(db, SearchRequest(query=q, current_frame=100, settings=SearchSettings(continuing_pose_bias=-100.0)),
               "bvh", kernel="numba")
    assert b.status == "continue" and b.cost == pytest.approx(a.continuing_cost + 0.01 - 100.0)


def test_long_channels_are_explained_exactly_like_numpy() -> None:
    # One 12-value channel: numpy sums it pairwise, which the plan detects and reproduces.
    rng = np.random.default_rng(5)
    feats = rng.normal(size=(400, 14))
    layout = FeatureLayout((FeatureChannel("long", "bone_position", 0, 12, 1.0, "g"),
                            FeatureChannel("short", "bone_position", 12, 14, 1.0, "h")))
    db = MotionDatabase.from_arrays(feats, [[0, 200], [200, 400]], feature_layout=layout)
    requests = [SearchRequest(query=feats[i * 9] + rng.normal(size=14) * 0.2, current_frame=i * 9)
                for i in range(40)]
    for request in requests:
        assert _fields(search(db, request, "bvh", kernel="numba")) == _fields(search(db, request, "brute"))
    batch = search_batch(db, requests, "bvh", kernel="numba")
    assert [_fields(r) for r in batch] == [_fields(search(db, r, "brute")) for r in requests]


def test_fast_path_errors_name_the_problem() -> None:
    from engine.core.errors import SearchError

    db = random_database(2, 50, 3, grid=False)
    with pytest.raises(SearchError, match="current_frame"):
        search(db, SearchRequest(query=np.zeros(3), current_frame=50), "bvh", kernel="numba")
    with pytest.raises(SearchError, match="history frame"):
        search(db, SearchRequest(query=np.zeros(3), history=((99, 0.0),)), "bvh", kernel="numba")
    with pytest.raises(SearchError, match="values"):
        search(db, SearchRequest(query=np.zeros(4)), "bvh", kernel="numba")


def test_parallel_batch_kernel_equals_the_serial_one(monkeypatch) -> None:
    db = random_database(8, 4000, 8, grid=False, p_excluded=0.02)
    requests = _requests(db, 400, 2)
    serial = search_batch(db, requests, "bvh", kernel="numba")
    monkeypatch.setattr(api_mod, "_PARALLEL_MIN", 1)
    parallel = search_batch(db, requests, "bvh", kernel="numba")
    brute = search_batch(db, requests, "brute")
    assert [_fields(r) for r in parallel] == [_fields(r) for r in serial] == [_fields(r) for r in brute]


def test_the_remembered_last_plan_follows_the_database_and_is_dropped_with_it() -> None:
    import gc

    one = random_database(5, 800, 6, grid=False)
    two = random_database(6, 800, 6, grid=False)
    for i in range(40):
        db = (one, two)[(i // 3) % 2]  # runs of repeats (the remembered plan) and switches between databases
        request = SearchRequest(query=db.features[(7 * i) % 800] + 0.05, current_frame=(13 * i) % 800)
        assert _fields(search(db, request, "bvh", kernel="numba")) == _fields(search(db, request, "brute"))
    assert api_mod._LAST_PLAN[0] is not None
    del db, one, two
    gc.collect()
    assert api_mod._LAST_PLAN[0] is None  # the plan (and the arrays it holds) went with its database


def test_results_built_by_the_fast_paths_are_ordinary_search_results() -> None:
    import dataclasses

    from engine.search.result import SearchResult, make_result

    values = (3, "jump", False, 1.5, {"a": 1.0}, {"cost_bias": 0.5}, None, 10, 8, 4, {"excluded": 2}, 1, 0.25, "bvh")
    made = make_result(*values)
    assert type(made) is SearchResult and made == SearchResult(*values)
    assert dataclasses.asdict(made) == dataclasses.asdict(SearchResult(*values))
    assert list(vars(made)) == [f.name for f in dataclasses.fields(SearchResult)]
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.frame = 4  # type: ignore[misc]


def test_request_history_sorts_and_dedupes_like_numpy() -> None:
    from engine.search import kernels_numba as kn

    rng = np.random.default_rng(5)
    cmask = rng.random(200) < 0.8
    for n in (0, 1, 2, 3, 7, 40, 300):
        hist_f = rng.integers(0, 200, size=n).astype(np.int64)  # ties included (repeats are common)
        hist_s = rng.uniform(0.0, 2.0, size=n)
        lo, hi = (50, 60) if n % 2 else (1, 0)
        keep = (hist_s < 1.0) & cmask[hist_f] & ~((lo <= hist_f) & (hist_f <= hi))
        got = kn._request_history(hist_f, hist_s, 1.0, cmask, lo, hi)
        assert got.dtype == np.int64 and got.tolist() == np.unique(hist_f[keep]).tolist()
    for values in ([3, 1, 2], [5, 5, 5], [9, 8, 7, 6, 5, 4, 3, 2, 1, 0], [0, 0, 1, 1, 0]):
        a = np.array(values + [99], dtype=np.int64)
        kn._insertion_sort(a, len(values))  # sorts a[:n] only
        assert a.tolist() == sorted(values) + [99]


def test_batch_results_fill_their_dicts_on_first_read_and_equal_single_searches() -> None:
    import copy
    import dataclasses
    import pickle

    from engine.search.result import SearchResult

    db = random_database(12, 2000, 7, grid=False, p_excluded=0.05)
    requests = _requests(db, 60, 4)
    names = [f.name for f in dataclasses.fields(SearchResult)]
    batch = search_batch(db, requests, "bvh", kernel="numba")
    singles = [search(db, r, "bvh", kernel="numba") for r in requests]
    assert {r.status for r in batch} >= {"jump", "continue"}
    for k, (got, want) in enumerate(zip(batch, singles)):
        assert type(got) is SearchResult
        # each way in reads the whole record: one field, equality, repr, asdict, copies, pickles
        way = k % 6
        if way == 0:
            assert got.discarded == want.discarded and got == want
        elif way == 1:
            assert got == want
        elif way == 2:
            assert repr(got) == repr(want)
        elif way == 3:
            assert dataclasses.asdict(got) == dataclasses.asdict(want)
        elif way == 4:
            assert copy.deepcopy(got) == want and copy.copy(got) == want
        else:
            assert pickle.loads(pickle.dumps(got)) == want
        assert list(vars(got)) == names and vars(got) == vars(want)
        assert _fields(got) == _fields(want) and got.describe() == want.describe()
        with pytest.raises(dataclasses.FrozenInstanceError):
            got.bias = {}  # type: ignore[misc]
        with pytest.raises(AttributeError):
            got.no_such_field  # noqa: B018


def test_batch_results_hold_the_decision_fields_and_fill_the_rest_in_two_steps() -> None:
    """A batch result holds frame, status, kept_current, cost and continuing_cost at once; the first read of a
    diagnostic scalar fills those (and not the dicts), the first read of a dict field or the whole record fills all."""
    import dataclasses

    from engine.search.result import DECISION_FIELDS, DEFERRED_SCALARS, PENDING, SearchResult

    names = [f.name for f in dataclasses.fields(SearchResult)]
    assert sorted(DECISION_FIELDS + DEFERRED_SCALARS + ("channel_costs", "bias", "discarded")) == sorted(names)
    db = random_database(9, 1500, 5, grid=False, p_excluded=0.05)
    requests = _requests(db, 48, 8)
    batch = search_batch(db, requests, "bvh", kernel="numba")
    singles = [search(db, r, "bvh", kernel="numba") for r in requests]
    assert {r.status for r in batch} >= {"jump", "continue"} and any(r.continuing_cost is None for r in batch)
    for k, (got, want) in enumerate(zip(batch, singles)):
        assert [getattr(got, f) for f in DECISION_FIELDS] == [getattr(want, f) for f in DECISION_FIELDS]
        assert set(DECISION_FIELDS) <= set(vars(got)) and PENDING in vars(got)
        assert not set(DEFERRED_SCALARS) & set(vars(got))  # nothing else read yet: nothing else made
        first = DEFERRED_SCALARS[k % len(DEFERRED_SCALARS)]
        assert _same(getattr(got, first), getattr(want, first)), (k, first)
        assert set(DEFERRED_SCALARS) <= set(vars(got)) and "channel_costs" not in vars(got)  # the dicts still wait
        assert got.bias == want.bias and got == want and list(vars(got)) == names
        assert _fields(got) == _fields(want)


def test_batch_of_one_plan_and_of_many_answer_like_single_searches_and_name_bad_requests() -> None:
    from engine.core.errors import SearchError

    db = random_database(6, 1500, 6, grid=False, p_excluded=0.02)
    mixed = _requests(db, 60, 4)
    one_plan = _requests(db, 60, 5, tags=("t1 | t2",))
    one_plan = [SearchRequest(query=r.query, tags=r.tags, current_frame=r.current_frame, settings=one_plan[0].settings,
                              history=r.history) for r in one_plan]
    for requests in (mixed, one_plan):
        batch = search_batch(db, requests, "bvh", kernel="numba")
        assert [_fields(r) for r in batch] == [_fields(search(db, r, "bvh", kernel="numba")) for r in requests]
        assert [r.evaluated for r in batch] == [search(db, r, "bvh", kernel="numba").evaluated for r in requests]
    bad_history = list(one_plan[:4]) + [SearchRequest(query=np.zeros(6), tags="t1 | t2", settings=one_plan[0].settings,
                                                      history=((3, 0.1), (1500, 0.2)))]
    with pytest.raises(SearchError, match=r"request 4: history frame 1500"):
        search_batch(db, bad_history, "bvh", kernel="numba")
    bad_query = list(one_plan[:2]) + [SearchRequest(query=np.zeros(5), tags="t1 | t2", settings=one_plan[0].settings)]
    with pytest.raises(SearchError, match=r"request 2: query has 5 values"):
        search_batch(db, bad_query, "bvh", kernel="numba")


def test_no_requests_give_no_results() -> None:
    db = random_database(7, 200, 4, grid=False)
    settings = SearchSettings()
    p = fast.plan(db, "bvh", None, settings, api_mod._features(db), api_mod._ones(db))
    assert fast.search_fast_batch(p, [], "bvh") == []
    assert fast.search_fast_groups([p], None, [], "bvh") == []
    assert search_batch(db, [], "bvh", kernel="numba") == []


def test_a_first_scalar_read_takes_considered_from_the_rows_own_plan() -> None:
    """The scalars-only fill reads `considered` from the row's group's plan, as the full fill (`explain`) does,
    not from the batch's first plan (one `search_batch` shares one database today, so only plans of different
    sizes show it)."""
    from types import SimpleNamespace

    plans = [SimpleNamespace(frames=100), SimpleNamespace(frames=40)]
    ints = np.zeros((3, 8), dtype=np.int64)
    floats = np.zeros((3, 5), dtype=np.float64)
    source = fast._BatchExplain(plans, np.array([0, 1, 1]), ints, floats, None, None, "bvh")
    assert [source.scalars(i)["considered"] for i in range(3)] == [100, 40, 40]
    assert fast._BatchExplain(plans, None, ints, floats, None, None, "bvh").scalars(2)["considered"] == 100


def test_queries_of_another_dtype_or_layout_go_by_value() -> None:
    """A query swapped behind `SearchRequest`'s back (float64, or a strided float32 view) is packed by value, so the
    batch still answers like single searches."""
    db = random_database(5, 800, 6, grid=False)
    requests = _requests(db, 12, 3)
    singles = [_fields(search(db, r, "bvh", kernel="numba")) for r in requests]
    for k, convert in enumerate((lambda q: q.astype(np.float64), lambda q: np.repeat(q, 2)[::2])):
        changed = list(requests)
        odd = changed[k + 1].query
        object.__setattr__(changed[k + 1], "query", convert(odd))
        assert changed[k + 1].query.dtype != np.float32 or not changed[k + 1].query.flags.c_contiguous
        assert [_fields(r) for r in search_batch(db, changed, "bvh", kernel="numba")] == singles
        object.__setattr__(changed[k + 1], "query", odd)


def test_a_pending_source_without_scalars_fills_everything_on_a_scalar_read() -> None:
    """A source whose records hold every scalar needs no `scalars` method; a scalar read it leaves pending after all
    falls back to the full fill from `explain`."""
    from engine.search.result import PENDING, PENDING_INDEX, SearchResult

    db = random_database(5, 400, 6, grid=False)
    want = search(db, _requests(db, 1, 2)[0], "bvh", kernel="numba")

    class Source:
        def explain(self, index):
            assert index == 7
            return {name: getattr(want, name) for name in vars(want)}

    record = object.__new__(SearchResult)
    kept = {"frame": want.frame, "status": want.status, "kept_current": want.kept_current, "cost": want.cost,
            "continuing_cost": want.continuing_cost}
    object.__setattr__(record, "__dict__", {**kept, PENDING: Source(), PENDING_INDEX: 7})
    assert record.considered == want.considered
    assert PENDING not in vars(record) and record == want
