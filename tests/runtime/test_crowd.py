"""Crowds (issue 14): N graph characters stepped together with one batched search per frame move exactly
as N separate characters given the same inputs — states, events and poses (within 1e-6 m)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.data import DATA_DIR
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.engine import Engine


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))


def _crowd_inputs(n: int, frames: int, dt: float, variables) -> list[list[dict]]:
    """Per frame, n input mappings: the demo scenario, each character offset in time, some with their
    own stick, so the characters are in different states and search on different frames."""
    script = ScriptedInput(load_scenario(DATA_DIR / "demo" / "scenario.yaml"))
    rng = np.random.default_rng(3)
    shift = rng.uniform(0.0, script.duration, n)
    out = []
    for k in range(frames):
        row = []
        for i in range(n):
            now = (k * dt + shift[i]) % script.duration
            sample = script.at(now + 0.5 * dt)
            inputs = {f.name: getattr(sample.inputs, f.name) for f in dataclasses.fields(sample.inputs)
                      if not (f.name in variables and getattr(sample.inputs, f.name) is None)}
            inputs.update(sample.variables)
            inputs.update({name: True for name in script.triggers_between(now, now + dt)})
            if i % 3 == 2:
                angle = 0.7 * k * dt + i
                inputs["stick"] = (float(np.cos(angle)), float(np.sin(angle)))
            row.append(inputs)
        out.append(row)
    return out


def test_crowd_moves_as_separate_characters(demo_engine):
    engine = demo_engine
    n, frames, dt = 6, 300, 1.0 / 60.0
    inputs = _crowd_inputs(n, frames, dt, engine.graph.variables)
    crowd = engine.spawn_crowd(n)
    alone = [engine.spawn() for _ in range(n)]
    states, searched_together, montage_events = set(), 0, 0
    for k in range(frames):
        together = crowd.update(dt, inputs[k])
        searched_together = max(searched_together, sum(o.searched for o in together))
        for i in range(n):
            single = alone[i].update(dt, inputs[k][i])
            mine = together[i]
            assert crowd.characters[i].state == alone[i].state
            assert np.max(np.abs(mine.global_positions - single.global_positions)) <= 1e-6
            assert np.max(np.abs(mine.root_position - single.root_position)) <= 1e-6
            assert mine.db_frame == single.db_frame and mine.searched == single.searched
            assert [e["type"] for e in mine.events] == [e["type"] for e in single.events]
            assert mine.curves == single.curves
            states.add(alone[i].state)
            montage_events += sum(e["type"].startswith(("montage_", "notify")) for e in mine.events)
    assert len(states) >= 3, f"the characters visit several states, got {sorted(states)}"
    assert "waving" in states and montage_events >= 1, "the montage scenario plays: some character waves"
    assert searched_together >= 2, "several characters searched in one crowd frame (one batched search)"


def test_crowd_takes_input_columns(demo_engine):
    engine = demo_engine
    n = 4
    crowd_rows, crowd_cols = engine.spawn_crowd(n), engine.spawn_crowd(n)
    sticks = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0], [-0.5, 0.5]])
    for _ in range(30):
        a = crowd_rows.update(1 / 60, [{"stick": tuple(s), "crouch": i == 1} for i, s in enumerate(sticks)])
        b = crowd_cols.update(1 / 60, {"stick": sticks, "crouch": [i == 1 for i in range(n)]})
        for x, y in zip(a, b):
            assert np.array_equal(x.global_positions, y.global_positions)
    assert crowd_rows.states == crowd_cols.states
    assert len(crowd_rows.update(1 / 60)) == n


def test_crowd_input_errors_name_the_problem(demo_engine):
    crowd = demo_engine.spawn_crowd(3)
    with pytest.raises(StatematchError, match="2 input mappings for a crowd of 3"):
        crowd.update(1 / 60, [{}, {}])
    with pytest.raises(StatematchError, match="'stick' has 2 values"):
        crowd.update(1 / 60, {"stick": np.zeros((2, 2))})
    with pytest.raises(StatematchError, match="importance needs 3 values"):
        crowd.set_importance([1.0, 2.0, 0.5])
    with pytest.raises(StatematchError):
        demo_engine.spawn_crowd(-1)


def test_level_of_detail_searches_less_often(demo_engine):
    crowd = demo_engine.spawn_crowd(2, importance=[1.0, 0.25])
    searches = np.zeros(2, dtype=int)
    for k in range(240):
        for i, out in enumerate(crowd.update(1 / 60, {"stick": np.array([[0.0, 1.0], [0.0, 1.0]])})):
            searches[i] += sum(e["type"] == "search" and e["reason"] == "interval" for e in out.events)
    assert searches[1] < searches[0]
