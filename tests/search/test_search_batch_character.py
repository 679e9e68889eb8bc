"""The batched search on character-like request streams equals single searches and brute force.

A character's requests are not random points: it plays on from its current frame, so its queries lie next to
the data and drift slowly, with a reselect history and an occasional jump. Leaf scans then run long before
they prune (partial sums near the bound), which is where the compiled scan's reordered, pairwise sums and its
minimum over a leaf could go wrong; odd dimension counts exercise the scan's unpaired last dimension.
"""

from __future__ import annotations

import numpy as np
import pytest
from search_oracle import random_database

from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch

pytestmark = pytest.mark.skipif(not numba_available(), reason="the compiled path needs numba")


def _answer(r):
    return (r.frame, r.status, r.kept_current, r.cost, r.channel_costs, r.bias, r.continuing_cost, r.candidates,
            r.discarded, r.range_index, r.time if r.frame >= 0 else None)


def _character_stream(db, count: int, seed: int) -> list[SearchRequest]:
    """Requests of a few characters walking through the database: each plays on, drifts, and jumps sometimes."""
    rng = np.random.default_rng(seed)
    settings = (SearchSettings(), SearchSettings(channel_weights={"a": 2.0}, reselect_history_s=0.5))
    tags = (None, "t0 | t1")
    out = []
    for who in range(3):
        cur = int(rng.integers(db.num_frames - 1))
        history: list[tuple[int, float]] = []
        for step in range(count // 3):
            cur = min(cur + 1, db.num_frames - 1)
            if rng.random() < 0.1:  # a jump: the next query starts elsewhere
                cur = int(rng.integers(db.num_frames - 1))
                history = [(cur, 0.0)] + [(f, s + 0.1) for f, s in history[:3]]
            drift = rng.normal(size=db.num_features) * (0.02 if step % 7 else 0.4)
            out.append(SearchRequest(query=db.features[cur] + drift, tags=tags[(who + step // 40) % 2],
                                     current_frame=cur if step % 11 else None, settings=settings[who % 2],
                                     history=tuple(history)))
    return out


@pytest.mark.parametrize("dims, grid", [(13, False), (33, False), (7, True)])
def test_batch_of_character_requests_equals_single_searches_and_brute_force(dims: int, grid: bool) -> None:
    db = random_database(dims, 5000, dims, grid=grid, p_excluded=0.02, p_block=0.02)
    requests = _character_stream(db, 300, dims)
    batch = search_batch(db, requests, "bvh", kernel="numba")
    singles = [search(db, r, "bvh", kernel="numba") for r in requests]
    assert {r.status for r in batch} >= {"jump", "continue"}
    assert [r.evaluated for r in batch] == [r.evaluated for r in singles]
    assert batch == singles
    assert [_answer(r) for r in batch] == [_answer(search(db, r, "brute")) for r in requests]
    # The descent pruned: it evaluated fewer frames than a scan of every candidate.
    assert sum(r.evaluated for r in batch) < 0.5 * sum(r.candidates for r in batch)
