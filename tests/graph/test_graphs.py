"""The authored graphs in graphs/: schema line, clean validation, behaviour on scripted inputs, real data."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.graph.compile import compile_report, load_graph
from engine.graph.machine import StateMachine
from engine.graph.validate import validate_graph

GRAPHS = sorted((Path(__file__).resolve().parents[2] / "graphs").glob("*.yaml"))
SCHEMA_LINE = "# yaml-language-server: $schema=../schemas/graph.schema.json\n"


def test_there_are_graphs():
    assert any(p.name == "locomotion.yaml" for p in GRAPHS)


@pytest.mark.parametrize("path", GRAPHS, ids=lambda p: p.name)
def test_graph_validates_clean_with_schema_line(path):
    assert path.read_text(encoding="utf-8").startswith(SCHEMA_LINE)
    report = validate_graph(path)
    assert report.diagnostics == []
    compile_report(report)


def _run(machine: StateMachine, seconds: float, inputs: dict, dt: float = 1 / 30) -> list:
    out = []
    for _ in range(int(round(seconds / dt))):
        out.append(machine.tick(dt, inputs))
    return out


def test_locomotion_gaits_and_strafe():
    m = StateMachine(load_graph(GRAPHS[[p.name for p in GRAPHS].index("locomotion.yaml")]))
    r = _run(m, 0.5, {"stick": (0.0, 0.0)})[-1]
    assert r.active == ("idle",) and r.policy.tags == "idle & !airborne"
    r = _run(m, 0.5, {"stick": (0.0, 1.0), "gait": "walk"})[-1]
    assert r.active == ("moving", "walk") and "walk" in r.policy.tags and "run" not in r.policy.tags
    results = _run(m, 0.5, {"stick": (0.0, 1.0), "gait": "run"})
    assert results[0].active == ("moving", "run")  # the gait change lands on the very next tick
    assert results[-1].policy.tags == "run"
    assert results[-1].policy.settings.channel_weights == {"trajectory_position": 1.2}
    r = _run(m, 0.2, {"stick": (0.0, 1.0), "gait": "sprint"})[-1]
    assert r.policy.tags == "dash"
    r = _run(m, 0.2, {"stick": (1.0, 0.0), "strafe": True})[-1]
    assert r.active == ("moving", "strafe") and r.policy.settings.channel_weights == {"trajectory_direction": 2.0}
    r = _run(m, 0.2, {"stick": (0.0, 1.0), "strafe": False, "gait": "walk"})[-1]
    assert r.active == ("moving", "walk")
    # Released after a long move: stop fires at once, with its blend override.
    stop = _run(m, 1 / 30, {"stick": (0.0, 0.0)})[-1]
    assert stop.active == ("idle",) and stop.fired == ("stop",) and stop.blend.halflife == 0.15
    # A tap: `after` keeps the character moving for 0.15 s of `moving` before it may stop.
    _run(m, 1 / 30, {"stick": (0.0, 1.0)})
    results = _run(m, 0.3, {"stick": (0.0, 0.0)})
    first_idle = next(i for i, r in enumerate(results) if r.active == ("idle",))
    assert first_idle == 4  # the 5th release tick: 5/30 s in `moving` is the first time >= 0.15 s


@pytest.mark.slow
def test_locomotion_against_the_real_bandai_database(bandai_db):
    path = next(p for p in GRAPHS if p.name == "locomotion.yaml")
    db = bandai_db
    report = validate_graph(path, database=db)
    assert report.diagnostics == []
    graph = compile_report(report)
    # Every leaf state's subset holds frames, and walking/running policies select only their tags.
    for state in graph.states:
        if state.match is not None:
            assert db.frame_mask(state.match).any(), state.name
    walk = db.frame_mask(graph.state("walk").match)
    run = db.frame_mask("run")
    assert not (walk & run).any()
