"""One search plan record (issue 14): every backend answers the same `SearchPlan`, and a `SearchPlans`
batch is its plans one by one."""

from __future__ import annotations

import numpy as np
from search_oracle import random_database

from engine.search import aabb as aabb_mod
from engine.search import bvh as bvh_mod
from engine.search import cluster as cluster_mod
from engine.search import numba_available
from engine.search.api import _features, _ones
from engine.search.brute import brute
from engine.search.candidates import candidates, channel_weight_vector, cost_bias_vector, favour_multipliers
from engine.search.plan import SearchPlan, SearchPlans, plan_at
from engine.search.settings import SearchSettings


def _setup(seed: int = 4):
    db = random_database(seed, 1500, 7, grid=False, p_excluded=0.03)
    settings = SearchSettings(favour_tags={"t0": 0.7})
    cand = candidates(db, "t0 | t1", settings)
    w = channel_weight_vector(db, settings)
    mult = favour_multipliers(db, settings)
    bias = cost_bias_vector(db)
    return db, cand, w, mult, bias


def _plans(db, cand, w, mult, bias, n: int, seed: int) -> SearchPlans:
    rng = np.random.default_rng(seed)
    rows = rng.integers(db.num_frames, size=n)
    queries = db.features[rows].astype(np.float64) + rng.normal(size=(n, db.num_features)) * 0.2
    bounds = np.where(rng.random(n) < 0.5, np.inf, rng.uniform(0.5, 5.0, n))
    lo = np.where(rng.random(n) < 0.7, rows - 5, 1).astype(np.int64)
    hi = np.where(lo <= rows, rows + 5, 0).astype(np.int64)
    # Histories as the rules make them: sorted unique candidates outside the jump window.
    hist = [np.unique(rng.choice(cand.frames, size=i % 3)) for i in range(n)]
    hist = [h[(h < lo[i]) | (h > hi[i])] for i, h in enumerate(hist)]
    offsets = np.concatenate([[0], np.cumsum([len(h) for h in hist])]).astype(np.int64)
    return SearchPlans(queries, w, mult, bias, bounds, lo, hi,
                       np.concatenate(hist).astype(np.int64) if n else np.zeros(0, np.int64), offsets)


def test_every_numpy_backend_answers_the_same_plan():
    db, cand, w, mult, bias = _setup()
    features = _features(db)
    plans = _plans(db, cand, w, mult, bias, 60, 1)
    bx = aabb_mod.boxes(features, cand)
    bx_terms = aabb_mod.box_terms(cand, _ones(db) if mult is None else mult, bias, id(mult))
    h = bvh_mod.hierarchy(features, cand)
    h_terms = bvh_mod.hierarchy_terms(cand, h, _ones(db) if mult is None else mult, bias, id(mult))
    bl = cluster_mod.balls(db, cand)
    b_terms = cluster_mod.ball_terms(features, cand, bl, w, _ones(db) if mult is None else mult, bias, (id(w), id(mult)))
    found = 0
    for i in range(len(plans.queries)):
        p = plan_at(plans, i)
        assert isinstance(p, SearchPlan) and p.bound == plans.bounds[i]
        want = brute(features, cand, p)
        found += want[0] >= 0
        for got in (aabb_mod.aabb_numpy(features, cand, bx, bx_terms, p), bvh_mod.bvh_numpy(features, h, h_terms, p),
                    cluster_mod.cluster_numpy(features, bl, b_terms, p)):
            assert got[:2] == want[:2]
    assert found >= 10, "some plans find a frame below their bound"


def test_the_compiled_batch_answers_its_plans_as_the_numpy_backend_does():
    if not numba_available():
        return
    from engine.search import kernels_numba as kn

    db, cand, w, mult, bias = _setup(5)
    features = _features(db)
    mult_all = _ones(db) if mult is None else mult
    # The plain hierarchy and the one whose boxes live in the weighted candidates' principal axes (unit and
    # uneven channel weights).
    for w in (w, w * np.linspace(0.25, 3.0, len(w))):
        plans = _plans(db, cand, w, mult_all, bias, 80, 2)
        rotated = bvh_mod.rotated_hierarchy(features, cand, w)
        assert rotated[1] is not None
        for h, rot in ((bvh_mod.hierarchy(features, cand), None), rotated):
            terms = bvh_mod.hierarchy_terms(cand, h, mult_all, bias, bvh_mod.terms_key(id(mult), rot, w))
            c_lo, c_hi, starts, counts = h.packed()
            c_m, c_b = terms.packed()
            t_lo, t_hi = h.top_transposed()
            best, cost, _ = kn.bvh_batch(h.blocks, h.block_frames, features, h.dim_order, t_lo, t_hi, terms.m[-1],
                                         terms.b[-1], c_lo, c_hi, c_m, c_b, starts, counts, plans,
                                         *bvh_mod.rotation_arrays(rot, len(w)))
            for i in range(len(plans.queries)):
                f, c, _ = brute(features, cand, plan_at(plans, i))
                assert int(best[i]) == f and (f < 0 or float(cost[i]) == c)


def test_the_compiled_search_rotates_only_evenly_weighted_boxes():
    db, cand, w, _, _ = _setup(5)
    features = _features(db)
    assert bvh_mod.hierarchy_rotated(features, cand, w)[1] is not None
    assert bvh_mod.hierarchy_rotated(features, cand, w * np.linspace(0.25, 3.0, len(w)))[1] is None


def test_rotated_boxes_contain_their_frames_and_preserve_distances():
    db, cand, w, _, _ = _setup(5)
    features = _features(db)
    w = w * np.linspace(0.25, 3.0, len(w))
    h, rot = bvh_mod.rotated_hierarchy(features, cand, w)
    assert rot is not None and np.allclose(rot.basis.T @ rot.basis, np.eye(len(w)), atol=1e-12)
    y = ((features[h.order].astype(np.float64) - rot.mean) * rot.scale) @ rot.basis
    leaf = np.arange(len(h.order)) // bvh_mod.LEAF
    assert np.all(h.lo[0][leaf] < y) and np.all(y < h.hi[0][leaf])  # strictly: widened, rounded outward
    q = features[int(cand.frames[0])].astype(np.float64) + 0.3
    yq = ((q - rot.mean) * rot.scale) @ rot.basis
    exact = np.sum(w * (features[h.order].astype(np.float64) - q) ** 2, axis=1)
    assert np.allclose(np.sum((y - yq) ** 2, axis=1), exact, rtol=1e-9)


def test_rotated_hierarchies_kept_per_candidate_record_are_bounded():
    """A tuner trying many weight vectors keeps at most `_ROTATED_KEPT` rotated hierarchies, newest kept."""
    db, cand, w, _, _ = _setup(5)
    features = _features(db)
    tried = [w * (1.0 + 0.1 * k) for k in range(bvh_mod._ROTATED_KEPT + 4)]
    for wk in tried:
        bvh_mod.rotated_hierarchy(features, cand, wk)
    kept = [k for k in cand.structures if isinstance(k, tuple) and k[:1] == ("bvh_rotated",)]
    assert len(kept) == bvh_mod._ROTATED_KEPT
    assert ("bvh_rotated", tried[-1].tobytes()) in kept and ("bvh_rotated", tried[0].tobytes()) not in kept
