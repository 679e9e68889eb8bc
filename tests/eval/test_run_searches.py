"""Recorded runs keep each search's debugger fields: channel costs, clip name and time, biases, discards,
the request (to answer it again) and the ranked candidates, whose best is the runtime search's choice."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.eval.runner import run_graph, write_run
from engine.eval.scenario import parse_scenario
from engine.runtime.engine import Engine
from engine.search.explain import explain
from engine.search.settings import SearchSettings
from engine.viz.demo import DEMO_GRAPH
from engine.viz.demo_database import demo_database
from engine.viz.search_info import request_from_fields
from engine.viz.viewer import load_run, viewer_payload

SCENARIO = """\
name: walk_and_stop
duration: 4.0
keys:
  - {t: 0.0, stick: [0, 0]}
  - {t: 0.5, stick: [0, 1], gait: walk}
  - {t: 2.0, stick: [1, 0]}
  - {t: 3.0, stick: [0, 0]}
"""


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    db = demo_database().db
    engine = Engine.load(DEMO_GRAPH, database=db)
    record = run_graph(engine, parse_scenario(SCENARIO), fps=30.0)
    out = write_run(record, tmp_path_factory.mktemp("run") / "run")
    return db, record, out


def test_search_events_carry_channel_costs_clip_and_candidates(recorded):
    db, record, out = recorded
    searches = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()
                if json.loads(line)["type"] == "search"]
    assert len(searches) >= 10 and len(record.search_requests) == len(searches)
    names = set(db.feature_layout.names())
    for e in searches:
        assert e["clip"] in db.range_names and set(e["channel_costs"]) == names
        assert e["status"] in ("jump", "continue") and set(e["discarded"]) >= {"outside_subset", "range_end"}
        assert 1 <= len(e["best"]) <= 5 and all(b["clip"] in db.range_names for b in e["best"])
        # The chosen pose (the ghost), placed at the character: its hips near the character's root.
        ghost = np.asarray(e["ghost"]).reshape(db.skeleton.num_joints, 3)
        root = record.root_positions[e["frame"]]
        assert np.hypot(*(ghost[0, [0, 2]] - root[[0, 2]])) < 0.5
        assert [b["cost"] for b in e["best"]] == sorted(b["cost"] for b in e["best"])
        if e["status"] == "jump":  # the runtime's choice is the ranking's first
            assert e["best"][0]["frame"] == e["best_frame"]
            assert e["best"][0]["cost"] == pytest.approx(e["cost"], rel=1e-12)
            assert e["best"][0]["channel_costs"] == pytest.approx(e["channel_costs"], rel=1e-9, abs=1e-12)
        else:
            assert e["continuing_cost"] is not None
            # (kept: no candidate beat continuing by the request's selection threshold)
            margin = (e["request"]["settings"] or {}).get("selection_threshold", SearchSettings().selection_threshold)
            assert not e["best"] or e["best"][0]["cost"] >= e["continuing_cost"] - margin - 1e-12


def test_the_recorded_request_answers_again_the_same(recorded):
    db, _, out = recorded
    run = load_run(out)
    for e in [e for e in run["events"] if e["type"] == "search"][:8]:
        again = explain(db, request_from_fields(e["request"]), top=5)
        assert [c.frame for c in again.best] == [b["frame"] for b in e["best"]]
        assert again.frame == e["best_frame"]
    # The page carries the candidates but not the query vectors.
    page = [e for e in viewer_payload(run)["events"] if e["type"] == "search"]
    assert page and all("best" in e and "request" not in e for e in page)


def test_no_candidates_asked_keeps_the_request_only(recorded, tmp_path):
    _, record, _ = recorded
    out = write_run(record, tmp_path / "lean", candidates=0)
    first = next(json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()
                 if json.loads(line)["type"] == "search")
    assert "best" not in first and len(first["request"]["query"]) > 0 and "channel_costs" in first


def test_view_with_the_database_ranks_searches_recorded_without_candidates(recorded, tmp_path):
    from engine.cli.main import main
    from engine.viz.viewer import rank_searches

    db, record, _ = recorded
    out = write_run(record, tmp_path / "lean", candidates=0)
    run = load_run(out)
    assert rank_searches(run, db) == len(record.search_requests)
    first = next(e for e in run["events"] if e["type"] == "search")
    assert first["best"] and first["best"][0]["clip"] in db.range_names
    db.save(tmp_path / "db.npz")
    assert main(["view", str(out), "--database", str(tmp_path / "db.npz")]) == 0
    assert '"best":[{' in (out / "index.html").read_text()
