"""Every exact backend and kernel returns exactly what the rules say (oracle) and what brute force says."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from search_oracle import TAGS, oracle, random_database

from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch

KERNELS = ["numpy"] + (["numba"] if numba_available() else [])
EXACT = [("brute", "numpy")] + [(b, k) for b in ("aabb", "bvh", "cluster") for k in KERNELS]

SUBSETS = ("all", "t0", "t1 | t2", "!t0 & !t1", "mask", "empty", "excluded_only", "indices")


def _tags(db, kind: str, rng: np.random.Generator):
    """(tags argument, its (F,) mask) for a subset kind."""
    if kind == "all":
        return None, np.ones(db.num_frames, bool)
    if kind in ("t0", "t1 | t2", "!t0 & !t1"):
        return kind, np.asarray(db.frame_mask(kind))
    if kind == "mask":
        mask = rng.random(db.num_frames) < 0.5
        return mask, mask
    if kind == "empty":
        return np.zeros(0, dtype=np.int64), np.zeros(db.num_frames, bool)
    if kind == "excluded_only":
        mask = np.asarray(db.excluded, bool).copy()
        return mask, mask
    idx = np.unique(rng.integers(0, db.num_frames, size=max(1, db.num_frames // 3)))
    mask = np.zeros(db.num_frames, bool)
    mask[idx] = True
    return idx, mask


@st.composite
def cases(draw, grid: bool):
    seed = draw(st.integers(0, 2**31 - 1))
    frames = draw(st.integers(1, 160))
    dims = draw(st.integers(1, 6))
    fps = draw(st.sampled_from([10.0, 30.0]))
    p_excl = draw(st.sampled_from([0.0, 0.1, 0.5, 1.0]))
    p_block = draw(st.sampled_from([0.0, 0.1, 0.5]))
    db = random_database(seed, frames, dims, grid=grid, fps=fps, p_excluded=p_excl, p_block=p_block)
    rng = np.random.default_rng(seed + 1)
    kind = draw(st.sampled_from(SUBSETS))
    tags, mask = _tags(db, kind, rng)
    s = SearchSettings(
        continuing_pose_bias=draw(st.sampled_from([-0.25, -0.125, 0.0, 0.125])),
        selection_threshold=draw(st.sampled_from([0.0, 0.25])),
        jump_threshold_s=draw(st.sampled_from([0.0, 0.1, 0.33, 1.0])),
        reselect_history_s=draw(st.sampled_from([0.0, 0.3])),
        range_end_margin_s=draw(st.sampled_from([0.0, 0.1, 0.33, 1.0])),
        favour_tags=draw(st.sampled_from([{}, {"t0": 0.5}, {"t1": 2.0, "t2": 0.25}, {"t2": 0.0}])),
        channel_weights=draw(st.sampled_from([{}, {"a": 2.0}, {"a": 0.0}, {"a": 0.5, "b": 4.0} if dims > 1 else {"a": 4.0}])),
    )
    current = draw(st.one_of(st.none(), st.integers(0, frames - 1)))
    history = tuple(
        (draw(st.integers(0, frames - 1)), draw(st.sampled_from([0.0, 0.1, 0.5]))) for _ in range(draw(st.integers(0, 4)))
    )
    if grid:
        query = rng.integers(-5, 6, size=dims) * 0.25
    elif current is not None and draw(st.booleans()):
        query = db.features[current] + rng.normal(size=dims) * 0.05
    else:
        query = rng.normal(size=dims)
    request = SearchRequest(query=query, tags=tags, current_frame=current, settings=s, history=history)
    return db, request, mask


def _check_against(expected, result, exact_cost: bool) -> None:
    assert result.frame == expected.frame
    assert result.status == expected.status
    assert result.discarded == expected.discarded
    assert result.candidates == expected.candidates
    if math.isinf(expected.cost):
        assert math.isinf(result.cost)
    elif exact_cost:
        assert result.cost == expected.cost
    else:
        assert abs(result.cost - expected.cost) <= 1e-5


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(grid=True))
def test_every_backend_follows_the_rules_exactly(case) -> None:
    db, request, mask = case
    expected = oracle(db, request, mask)
    for backend, kernel in EXACT:
        result = search(db, request, backend, kernel=kernel)
        _check_against(expected, result, exact_cost=True)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(grid=False))
def test_every_backend_equals_brute_force_on_float_data(case) -> None:
    db, request, mask = case
    reference = search(db, request, "brute")
    expected = oracle(db, request, mask)
    _check_against(expected, reference, exact_cost=False)
    for backend, kernel in EXACT[1:]:
        result = search(db, request, backend, kernel=kernel)
        assert (result.frame, result.status, result.discarded) == (reference.frame, reference.status, reference.discarded)
        assert result.cost == reference.cost  # same arithmetic in every backend: bit-identical
        assert result.channel_costs == reference.channel_costs
        assert result.bias == reference.bias


@pytest.mark.parametrize("backend,kernel", EXACT[1:])
def test_pruning_backends_match_brute_on_a_larger_smooth_database(backend, kernel) -> None:
    # Thousands of frames so boxes and clusters actually prune; mixed continuing and random queries.
    db = random_database(7, 6000, 12, grid=False, p_excluded=0.02, p_block=0.02)
    rng = np.random.default_rng(3)
    requests = []
    for i in range(300):
        cur = int(rng.integers(0, db.num_frames))
        if i % 2:
            q = db.features[cur] + rng.normal(size=12) * 0.1
        else:
            q = rng.normal(size=12) * 2.0
        tags = [None, "t0", "t1 | t2"][i % 3]
        requests.append(SearchRequest(query=q, tags=tags, current_frame=cur if i % 4 else None,
                                      history=((cur + 40, 0.1),) if cur + 40 < db.num_frames else ()))
    ref = search_batch(db, requests, "brute")
    got = search_batch(db, requests, backend, kernel=kernel)
    for r, g in zip(ref, got):
        assert (g.frame, g.status, g.cost) == (r.frame, r.status, r.cost)
    pruned = [g.evaluated < g.candidates for g in got if g.candidates > 100]
    assert sum(pruned) > 0.9 * len(pruned)  # the acceleration structure did skip most frames
    assert any(g.status == "jump" for g in got) and any(g.status == "continue" for g in got)


def test_ties_go_to_the_lowest_frame() -> None:
    feats = np.zeros((200, 3))
    feats[[17, 60, 150]] = 1.0  # three identical rows, equally close to the query
    from engine.database.model import MotionDatabase

    db = MotionDatabase.from_arrays(feats, [[0, 100], [100, 200]])
    q = np.ones(3)
    for backend, kernel in EXACT:
        r = search(db, SearchRequest(query=q), backend, kernel=kernel)
        assert r.frame == 17 and r.cost == 0.0
        r = search(db, SearchRequest(query=q, tags=np.array([60, 150, 3])), backend, kernel=kernel)
        assert r.frame == 60


def test_tag_names_in_the_oracle_module_match_the_database() -> None:
    db = random_database(0, 10, 2, grid=True)
    assert db.tag_names == TAGS
