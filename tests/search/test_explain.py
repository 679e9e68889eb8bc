"""The debugger's ranking (engine.search.explain): its choice is the runtime search's, its ranks are exact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from test_search_equivalence import cases

from engine.core.errors import SearchError
from engine.search import SearchRequest, search
from engine.search.candidates import REASONS
from engine.search.explain import discard_reasons, explain


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(grid=False))
def test_choice_cost_and_discards_equal_the_search(case):
    db, request, _ = case
    result = search(db, request, "brute")
    ex = explain(db, request, top=4)
    assert (ex.status, ex.frame) == (result.status, result.frame)
    assert ex.discarded == result.discarded
    per_frame = discard_reasons(db, request)
    assert {name: int((per_frame == i).sum()) for i, name in enumerate(REASONS)} == result.discarded
    if result.status == "jump":
        best = ex.best[0]
        assert best.frame == result.frame and best.cost == result.cost
        assert best.channel_costs == pytest.approx(result.channel_costs, rel=1e-12, abs=1e-12)
        assert best.time == pytest.approx(result.time)
    if result.continuing_cost is not None:
        assert ex.continuing is not None and ex.continuing.cost == pytest.approx(result.continuing_cost, rel=1e-12)
    else:
        assert ex.continuing is None


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(grid=False))
def test_ranks_are_the_cheapest_live_frames_in_order(case):
    db, request, _ = case
    every = explain(db, request, top=db.num_frames)
    top = explain(db, request, top=3)
    assert top.best == every.best[:3]
    keys = [(c.cost, c.frame) for c in every.best]
    assert keys == sorted(keys) and all(c.discarded is None for c in every.best)
    assert len(every.best) == db.num_frames - sum(every.discarded.values())
    assert all(c.discarded not in (None, "outside_subset") for c in every.near_misses)
    # Each ranked cost is the one the search itself gives that frame (a one-frame subset, no current frame).
    for c in every.best[:5]:
        alone = search(db, SearchRequest(query=request.query, tags=np.array([c.frame]), settings=request.settings),
                       "brute")
        assert alone.frame == c.frame and alone.cost == c.cost


def test_clip_names_and_json_form():
    from engine.viz.demo_database import demo_database

    db = demo_database().db
    q = db.features[10].copy()
    ex = explain(db, SearchRequest(query=q, current_frame=10), top=5)
    d = ex.to_dict()
    assert len(d["best"]) == 5 and all(b["clip"] in db.range_names for b in d["best"])
    assert d["continuing"]["discarded"] == "continuing" and d["continuing"]["frame"] == 10
    assert {"trajectory_position", "cost_bias"} & (set(d["best"][0]["channel_costs"]) | set(d["best"][0]["bias"]))
    assert math.isfinite(d["best"][0]["cost"])
    with pytest.raises(SearchError):
        explain(db, SearchRequest(query=q), top=-1)
