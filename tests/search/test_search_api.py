"""The public surface: batch equals single, bad input raises SearchError with a hint, describe() explains."""

from __future__ import annotations

import numpy as np
import pytest
from search_oracle import random_database

from engine.core.errors import SearchError, TagQueryError
from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch
from engine.search.api import resolve_kernel

KERNELS = ["numpy"] + (["numba"] if numba_available() else [])


@pytest.fixture(scope="module")
def db():
    return random_database(11, 3000, 8, grid=False)


def _requests(db, count=200, seed=0):
    rng = np.random.default_rng(seed)
    subsets = [None, "t0", "t1 | t2", np.flatnonzero(rng.random(db.num_frames) < 0.3)]
    out = []
    for i in range(count):
        cur = int(rng.integers(db.num_frames))
        settings = SearchSettings() if i % 5 else SearchSettings(favour_tags={"t1": 0.5}, channel_weights={"b": 2.0})
        out.append(SearchRequest(query=db.features[cur] + rng.normal(size=8) * 0.1, tags=subsets[i % 4],
                                 current_frame=cur if i % 3 else None, settings=settings,
                                 history=((int(rng.integers(db.num_frames)), 0.1),)))
    return out


@pytest.mark.parametrize("backend", ["brute", "aabb", "bvh", "cluster", "cluster_probe"])
@pytest.mark.parametrize("kernel", KERNELS)
def test_batch_equals_single_requests_in_order(db, backend, kernel) -> None:
    requests = _requests(db)
    batch = search_batch(db, requests, backend, kernel=kernel)
    assert len(batch) == len(requests)
    for request, got in zip(requests, batch):
        assert got == search(db, request, backend, kernel=kernel)


def test_kernels_give_identical_results(db) -> None:
    if not numba_available():
        pytest.skip("numba not installed: only the numpy kernel exists")
    requests = _requests(db, seed=1)
    for backend in ("aabb", "bvh", "cluster", "cluster_probe"):
        a = search_batch(db, requests, backend, kernel="numpy")
        b = search_batch(db, requests, backend, kernel="numba")
        for x, y in zip(a, b):
            assert (x.frame, x.status, x.cost, x.channel_costs, x.bias, x.discarded) == (
                y.frame, y.status, y.cost, y.channel_costs, y.bias, y.discarded)


def test_approximate_probe_never_beats_exact_and_reports_its_misses(db) -> None:
    requests = _requests(db, seed=2)
    exact = search_batch(db, requests, "brute")
    probe = search_batch(db, requests, "cluster_probe", probe_clusters=2)
    assert all(p.cost >= e.cost - 1e-12 for p, e in zip(probe, exact))
    everything = search_batch(db, requests, "cluster_probe", probe_clusters=10_000)
    assert [e.frame for e in everything] == [e.frame for e in exact]


def test_result_explains_itself(db) -> None:
    r = search(db, SearchRequest(query=db.features[100], current_frame=100, tags="t0"), "aabb")
    assert set(r.discarded) == {"outside_subset", "excluded", "block_transition_in", "range_end", "jump_threshold",
                                "reselect_history"}
    assert r.considered == db.num_frames
    assert r.candidates == db.num_frames - sum(r.discarded.values())
    assert 1 <= r.evaluated <= r.candidates + 1
    assert set(r.channel_costs) == {"a", "b"}
    assert sum(r.channel_costs.values()) + sum(r.bias.values()) == pytest.approx(r.cost, abs=1e-9)
    text = r.describe()
    for word in ("aabb", "discarded: outside_subset", "evaluated", "bias: continuing_pose_bias", "total"):
        assert word in text
    widths = {line.index(line.split()[-1]) + len(line.split()[-1]) for line in text.splitlines()[1:]
              if not line.rstrip().endswith("%")}
    assert len(widths) == 1  # numbers are right-aligned in one column


def test_bad_requests_raise_search_errors_with_hints(db) -> None:
    q = db.features[0]
    with pytest.raises(SearchError, match="1-D"):
        SearchRequest(query=np.zeros((2, 8)))
    with pytest.raises(SearchError, match="NaN"):
        SearchRequest(query=np.full(8, np.nan))
    with pytest.raises(SearchError, match="current_frame"):
        SearchRequest(query=q, current_frame=1.5)  # type: ignore[arg-type]
    with pytest.raises(SearchError, match="history"):
        SearchRequest(query=q, history=((1,),))  # type: ignore[arg-type]
    with pytest.raises(SearchError, match="8"):
        search(db, SearchRequest(query=np.zeros(3)))
    with pytest.raises(SearchError, match="outside"):
        search(db, SearchRequest(query=q, current_frame=db.num_frames))
    with pytest.raises(SearchError, match="backend") as info:
        search(db, SearchRequest(query=q), "kdtree")
    assert "brute" in info.value.hint
    with pytest.raises(SearchError, match="kernel"):
        search(db, SearchRequest(query=q), "aabb", kernel="cuda")
    with pytest.raises(SearchError, match="unknown tag") as info:
        search(db, SearchRequest(query=q, settings=SearchSettings(favour_tags={"nope": 0.5})))
    assert "t0" in info.value.hint
    with pytest.raises(SearchError, match="unknown channel"):
        search(db, SearchRequest(query=q, settings=SearchSettings(channel_weights={"c": 2.0})))
    with pytest.raises(TagQueryError):
        search(db, SearchRequest(query=q, tags="t0 &"))
    with pytest.raises(SearchError, match="mask"):
        search(db, SearchRequest(query=q, tags=np.ones(5, bool)))
    with pytest.raises(SearchError, match="history frame"):
        search(db, SearchRequest(query=q, history=((db.num_frames + 3, 0.0),)))


def test_kernel_selection_honours_the_environment(monkeypatch) -> None:
    monkeypatch.setenv("STATEMATCH_SEARCH_KERNEL", "numpy")
    assert resolve_kernel("auto") == "numpy"
    monkeypatch.setenv("STATEMATCH_SEARCH_KERNEL", "fortran")
    with pytest.raises(SearchError):
        resolve_kernel("auto")
    monkeypatch.delenv("STATEMATCH_SEARCH_KERNEL")
    assert resolve_kernel("auto") == ("numba" if numba_available() else "numpy")


def test_searching_is_deterministic(db) -> None:
    requests = _requests(db, seed=4)
    assert search_batch(db, requests, "aabb") == search_batch(db, requests, "aabb")
