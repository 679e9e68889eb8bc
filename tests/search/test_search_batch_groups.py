"""A batch of many plans (subsets × settings, interleaved) answers every request exactly as its single search does
(`fast.search_fast_groups`: one compiled call per plan, the results in request order)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from search_oracle import random_database

from engine.core.errors import SearchError
from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch

pytestmark = pytest.mark.skipif(not numba_available(), reason="the compiled path needs numba")

SETTINGS = (SearchSettings(), SearchSettings(favour_tags={"t0": 0.5}, selection_threshold=0.1),
            SearchSettings(channel_weights={"a": 3.0}, jump_threshold_s=0.0, reselect_history_s=1.0),
            SearchSettings(continuing_pose_bias=-0.125, reselect_history_s=0.3))
TAGS = (None, "t0", "t1 | t2", "!t0")


def _mixed(db, count, seed, *, grid_queries=False):
    """Interleaved requests over every (tags, settings) pair, tags strings rebuilt per request (equal values,
    different objects), queries near a frame, on a frame (exact ties on grid databases) or anywhere."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        cur = int(rng.integers(db.num_frames))
        if grid_queries:
            q = rng.integers(-4, 5, size=db.num_features) * 0.25
        elif i % 3 == 0:
            q = db.features[int(rng.integers(db.num_frames))].copy()  # a frame itself: its duplicates tie
        else:
            q = db.features[cur] + rng.normal(size=db.num_features) * rng.choice([0.01, 0.3])
        tag = TAGS[int(rng.integers(len(TAGS)))]
        tag = None if tag is None else "".join(list(tag))  # a new string object of the same value
        history = tuple((int(rng.integers(db.num_frames)), float(rng.uniform(0, 1.5)))
                        for _ in range(int(rng.integers(0, 5))))
        out.append(SearchRequest(query=q, tags=tag, current_frame=cur if rng.random() < 0.7 else None,
                                 settings=SETTINGS[int(rng.integers(len(SETTINGS)))], history=history))
    return out


def _core(r):
    return (r.frame, r.status, r.kept_current, r.cost, r.continuing_cost, r.candidates, r.discarded)


def _record(r):
    """Every field; `time` only where a frame was found (nan, which equals nothing, where none was)."""
    d = dataclasses.asdict(r)
    if r.frame < 0:
        d["time"] = None
    return d


@pytest.mark.parametrize("grid", [True, False])
def test_interleaved_plans_equal_single_searches_and_brute_force(grid: bool) -> None:
    db = random_database(21, 1500, 6, grid=grid, p_excluded=0.05, p_block=0.05)
    requests = _mixed(db, 400, 3, grid_queries=grid)
    batch = search_batch(db, requests, "bvh", kernel="numba")
    singles = [search(db, r, "bvh", kernel="numba") for r in requests]
    brute = search_batch(db, requests, "brute")
    assert len({(r.tags, id(r.settings)) for r in requests}) == len(TAGS) * len(SETTINGS)
    assert {r.status for r in batch} >= {"jump", "continue"}
    for got, want, ref in zip(batch, singles, brute):
        assert got == want  # every field, `evaluated` included
        assert _core(got) == _core(ref)


def test_a_permuted_batch_permutes_its_answers() -> None:
    db = random_database(8, 1200, 5, grid=False)
    requests = _mixed(db, 200, 9)
    batch = search_batch(db, requests, "bvh", kernel="numba")
    perm = np.random.default_rng(2).permutation(len(requests))
    shuffled = search_batch(db, [requests[i] for i in perm], "bvh", kernel="numba")
    assert all(shuffled[k] == batch[i] for k, i in enumerate(perm))


def test_one_settings_object_per_request_makes_one_plan_each() -> None:
    db = random_database(5, 800, 4, grid=False)
    requests = [SearchRequest(query=db.features[(37 * i) % 800] + 0.05, current_frame=(11 * i) % 800,
                              tags=("t0", None)[i % 2],
                              settings=SearchSettings(continuing_pose_bias=0.01 * (i % 7), jump_threshold_s=0.1))
                for i in range(120)]
    batch = search_batch(db, requests, "bvh", kernel="numba")
    assert batch == [search(db, r, "bvh", kernel="numba") for r in requests]


def test_errors_name_the_request_in_the_whole_batch() -> None:
    db = random_database(4, 300, 3, grid=False)
    good = [SearchRequest(query=db.features[i], tags=("t0", None)[i % 2], current_frame=i) for i in range(6)]
    bad = SearchRequest(query=db.features[0], tags="t0", current_frame=0, history=((500, 0.1),))
    with pytest.raises(SearchError, match="request 6: history frame 500"):
        search_batch(db, good + [bad], "bvh", kernel="numba")
    wrong = SearchRequest(query=np.zeros(5), tags="t0")
    with pytest.raises(SearchError, match="request 3: query has 5 values"):
        search_batch(db, good[:3] + [wrong], "bvh", kernel="numba")


@st.composite
def batches(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    frames = draw(st.integers(1, 300))
    dims = draw(st.integers(1, 8))
    db = random_database(seed, frames, dims, grid=draw(st.booleans()), p_excluded=draw(st.sampled_from([0.0, 0.2])),
                         p_block=draw(st.sampled_from([0.0, 0.2])))
    rng = np.random.default_rng(seed + 7)
    requests = []
    for _ in range(draw(st.integers(1, 40))):
        cur = draw(st.one_of(st.none(), st.integers(0, frames - 1)))
        base = db.features[int(rng.integers(frames))]
        # On a frame (ties with its duplicates), a hair off it (near-ties), or anywhere.
        q = base + draw(st.sampled_from([0.0, 1e-7, 1e-3, 0.5])) * rng.normal(size=dims)
        history = tuple((draw(st.integers(0, frames - 1)), draw(st.sampled_from([0.0, 0.2, 2.0])))
                        for _ in range(draw(st.integers(0, 3))))
        requests.append(SearchRequest(query=q, tags=draw(st.sampled_from(TAGS)), current_frame=cur,
                                      settings=draw(st.sampled_from(SETTINGS)), history=history))
    return db, requests


@given(batches())
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_random_batches_equal_single_searches(case) -> None:
    db, requests = case
    batch = search_batch(db, requests, "bvh", kernel="numba")
    assert [_record(r) for r in batch] == [_record(search(db, r, "bvh", kernel="numba")) for r in requests]
    assert [_core(r) for r in batch] == [_core(r) for r in search_batch(db, requests, "brute")]
