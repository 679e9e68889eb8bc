"""The re-weighted states' hierarchy (`bvh.weighted_hierarchy`): split by the weighted rows, still exact.

A state that re-weights channels gets its own hierarchy per weight vector; its per-box terms must be cached
apart from the plain hierarchy's (each orders the frames its own way), and every answer must stay the
brute-force one, for singles and batches mixing states over the same subset.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine.search import SearchRequest, SearchSettings, search, search_batch
from engine.search import bvh as bvh_mod
from engine.search.api import _features, numba_available
from engine.search.candidates import candidates, channel_weight_vector, cost_bias_vector, favour_multipliers

from search_oracle import random_database

pytestmark = pytest.mark.skipif(not numba_available(), reason="the bvh backend's compiled path needs numba")


def _settings() -> list[SearchSettings]:
    favour = {"favour_tags": {"t1": 0.5}}
    return [SearchSettings(**favour), SearchSettings(channel_weights={"a": 4.0}, **favour),
            SearchSettings(channel_weights={"a": 0.25, "b": 3.0}, **favour), SearchSettings(channel_weights={"b": 9.0})]


def test_uneven_weights_get_their_own_hierarchy_and_terms() -> None:
    db = random_database(11, 5000, 10, grid=False)
    features = _features(db)
    plain, weighted = _settings()[0], _settings()[2]
    cand = candidates(db, "t0 | t1", weighted)
    w = channel_weight_vector(db, weighted)
    assert not np.all(w == w[0])
    h, rot = bvh_mod.hierarchy_rotated(features, cand, w)
    assert rot is None and h is bvh_mod.weighted_hierarchy(features, cand, w)
    assert not np.array_equal(h.order, bvh_mod.hierarchy(features, cand).order)  # a split of its own
    assert sorted(h.order.tolist()) == sorted(cand.frames.tolist())  # the same frames, every one once
    spread = features[cand.frames].std(axis=0, dtype=np.float64) * np.sqrt(w)
    assert spread[h.dim_order[0]] == spread.max()  # the leaves meet the heaviest spread first
    # Terms of one favour setting over the plain and the weighted hierarchy are different records.
    mult = favour_multipliers(db, weighted)
    bias = cost_bias_vector(db)
    key = id(mult)
    t_w = bvh_mod.hierarchy_terms(cand, h, mult, bias, bvh_mod.terms_key(key, None, w))
    plain_h = bvh_mod.hierarchy(features, cand)
    t_p = bvh_mod.hierarchy_terms(cand, plain_h, mult, bias, bvh_mod.terms_key(key, None, channel_weight_vector(db, plain)))
    assert t_w is not t_p
    for hier, terms in ((h, t_w), (plain_h, t_p)):
        leaf_min = [float(mult[hier.order[s:s + bvh_mod.LEAF]].min()) for s in range(0, len(hier.order), bvh_mod.LEAF)]
        assert np.array_equal(terms.m[0], np.array(leaf_min))


def test_weighted_states_answer_like_brute_force_alone_and_batched() -> None:
    db = random_database(5, 6000, 12, grid=False, p_excluded=0.02, p_block=0.02)
    rng = np.random.default_rng(8)
    settings = _settings()
    requests = []
    for i in range(240):
        cur = int(rng.integers(0, db.num_frames))
        q = db.features[cur] + rng.normal(size=12) * 0.1 if i % 2 else rng.normal(size=12) * 2.0
        requests.append(SearchRequest(query=q, tags=["t0 | t1", None][i % 2], settings=settings[i % len(settings)],
                                      current_frame=cur if i % 3 else None))
    ref = search_batch(db, requests, "brute")
    batched = search_batch(db, requests, "bvh", kernel="numba")
    for r, b, request in zip(ref, batched, requests):
        single = search(db, request, "bvh", kernel="numba")
        assert (b.frame, b.status, b.cost) == (r.frame, r.status, r.cost)
        assert single == b
    pruned = [b.evaluated < b.candidates for b in batched if b.candidates > 100]
    assert sum(pruned) > 0.9 * len(pruned)
