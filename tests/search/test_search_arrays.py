"""`search_arrays` (queries and plan indices as arrays in, answers as columns out) answers exactly what
`search_batch` answers for the same requests, compiled or not."""

from __future__ import annotations

import numpy as np
import pytest
from search_oracle import random_database

from engine.core.errors import SearchError
from engine.search import SearchRequest, SearchSettings, numba_available, search_batch
from engine.search.arrays import STATUS_NAMES, search_arrays

PLANS = [(None, SearchSettings()), ("t0", SearchSettings(favour_tags={"t1": 0.5}, selection_threshold=0.1)),
         ("t1 | t2", SearchSettings(channel_weights={"a": 3.0}, reselect_history_s=1.0))]
KERNELS = ["numpy"] + (["numba"] if numba_available() else [])


def _case(db, n, seed):
    rng = np.random.default_rng(seed)
    cur = np.where(rng.random(n) < 0.7, rng.integers(0, db.num_frames, n), -1).astype(np.int64)
    src = np.where(cur >= 0, cur, rng.integers(0, db.num_frames, n))
    queries = db.features[src] + rng.normal(size=(n, db.num_features)).astype(np.float32) * 0.1
    group = rng.integers(0, len(PLANS), n)
    lengths = rng.integers(0, 4, n)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    hist_f = rng.integers(0, db.num_frames, int(offsets[-1]))
    hist_s = rng.uniform(0.0, 1.5, int(offsets[-1]))
    requests = [SearchRequest(query=queries[i], tags=PLANS[group[i]][0], settings=PLANS[group[i]][1],
                              current_frame=None if cur[i] < 0 else int(cur[i]),
                              history=tuple(zip(hist_f[offsets[i]:offsets[i + 1]].tolist(),
                                                hist_s[offsets[i]:offsets[i + 1]].tolist())))
                for i in range(n)]
    return queries, cur, group, (hist_f, hist_s, offsets), requests


@pytest.mark.parametrize("kernel", KERNELS)
def test_arrays_answer_what_search_batch_answers(kernel: str) -> None:
    db = random_database(31, 1500, 6, grid=False, p_excluded=0.05, p_block=0.05)
    queries, cur, group, history, requests = _case(db, 300, 4)
    got = search_arrays(db, queries, cur, PLANS, group, history=history, kernel=kernel)
    want = search_batch(db, requests, "bvh", kernel=kernel)
    assert [STATUS_NAMES[s] for s in got.status.tolist()] == [r.status for r in want]
    assert {r.status for r in want} >= {"jump", "continue"}
    assert got.frame.tolist() == [r.frame for r in want]
    assert got.kept_current.tolist() == [r.kept_current for r in want]
    assert got.cost.tolist() == [r.cost for r in want]
    assert got.continuing_cost.tolist() == pytest.approx(
        [np.nan if r.continuing_cost is None else r.continuing_cost for r in want], nan_ok=True, rel=0, abs=0)
    assert got.candidates.tolist() == [r.candidates for r in want]
    assert got.evaluated.tolist() == [r.evaluated for r in want]
    assert got.range_index.tolist() == [r.range_index for r in want]
    found = got.frame >= 0
    assert got.time[found].tolist() == [r.time for r in want if r.frame >= 0]


def test_one_plan_without_group_or_history() -> None:
    db = random_database(2, 600, 4, grid=False)
    queries = db.features[::7] + 0.05
    cur = np.arange(0, 600, 7, dtype=np.int64)
    got = search_arrays(db, queries, cur, PLANS[:1])
    want = search_batch(db, [SearchRequest(query=q, current_frame=int(c)) for q, c in zip(queries, cur)], "bvh")
    assert got.frame.tolist() == [r.frame for r in want] and got.cost.tolist() == [r.cost for r in want]
    empty = search_arrays(db, np.zeros((0, 4), np.float32), np.zeros(0, np.int64), PLANS[:1])
    assert empty.frame.shape == (0,)


def test_bad_arrays_are_clear_errors() -> None:
    db = random_database(2, 100, 4, grid=False)
    q = np.zeros((3, 4), np.float32)
    cur = np.array([0, -1, 5])
    with pytest.raises(SearchError, match="3 columns"):
        search_arrays(db, np.zeros((3, 3)), cur, PLANS)
    with pytest.raises(SearchError, match=r"current\[2\] = 100"):
        search_arrays(db, q, np.array([0, 1, 100]), PLANS)
    with pytest.raises(SearchError, match=r"group\[1\] = 3 names no plan"):
        search_arrays(db, q, cur, PLANS, np.array([0, 3, 1]))
    with pytest.raises(SearchError, match="query row 1"):
        search_arrays(db, np.array([[0, 0, 0, 0], [0, np.nan, 0, 0], [0, 0, 0, 0]]), cur, PLANS)
    with pytest.raises(SearchError, match="history frame 100"):
        search_arrays(db, q, cur, PLANS, history=(np.array([100]), np.array([0.1]), np.array([0, 1, 1, 1])))
    with pytest.raises(SearchError, match="offsets"):
        search_arrays(db, q, cur, PLANS, history=(np.array([1]), np.array([0.1]), np.array([0, 1])))
    with pytest.raises(SearchError, match="plan 0 must be a"):
        search_arrays(db, q, cur, [None])
