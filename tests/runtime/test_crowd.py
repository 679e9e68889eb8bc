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



def test_level_of_detail_evaluates_the_pose_at_a_lower_rate(demo_engine):
    """Importance 0.25: the pose is evaluated every 4th frame (staggered over the crowd), and between
    evaluations the last pose moves rigidly with the root; the character at importance 1 beside them moves
    exactly as a character of its own."""
    from engine.runtime.crowd import POSE_LOD_MAX, pose_interval

    assert [pose_interval(v) for v in (1.0, 0.9, 0.5, 0.3, 0.25, 0.0)] == [1, 1, 2, 3, 4, POSE_LOD_MAX]
    crowd = demo_engine.spawn_crowd(3, importance=[1.0, 0.25, 0.25])
    alone = demo_engine.spawn()
    roots = np.asarray(demo_engine.db.skeleton.parents) < 0
    rows = [{"stick": (0.0, 1.0)} if k < 150 else {"stick": (0.7, 0.0)} for k in range(240)]
    previous, evaluated = None, {1: [], 2: []}
    for k, row in enumerate(rows):
        outs = crowd.update(1 / 60, [row] * 3)
        single = alone.update(1 / 60, row)
        assert np.max(np.abs(outs[0].global_positions - single.global_positions)) <= 1e-6, k
        assert crowd.stepped_in_arrays == 3
        for i in (1, 2):
            out = outs[i]
            g = out.global_positions
            assert np.all(np.isfinite(g)) and np.max(np.abs(g[:, [0, 2]] - out.root_position[[0, 2]])) < 2.0, (k, i)
            if previous is None:
                continue
            before = previous[i]
            if not np.array_equal(out.local_rotations[~roots], before.local_rotations[~roots]):
                evaluated[i].append(k)
                continue
            # A carried frame: the pose moved rigidly (every joint's distance to every other kept) with the root.
            now = np.linalg.norm(g[:, None] - g[None], axis=-1)
            then = np.linalg.norm(before.global_positions[:, None] - before.global_positions[None], axis=-1)
            assert np.max(np.abs(now - then)) < 1e-9, (k, i)
            assert not np.array_equal(g, before.global_positions) or np.array_equal(out.root_position,
                                                                                    before.root_position), (k, i)
        previous = list(outs)
    for i in (1, 2):  # every 4th frame evaluated
        assert set(np.diff(evaluated[i]).tolist()) == {4}, evaluated[i]
    assert evaluated[1][0] % 4 != evaluated[2][0] % 4  # staggered


@pytest.mark.parametrize("columns", [False, True], ids=["mappings", "columns"])
def test_held_sticks_compared_at_once_move_as_separate_characters(demo_engine, columns):
    """Held sticks of plain floats (rows or an (n, 2) column): the crowd compares every character's inputs
    with last frame's at once and ticks the steady ones without looking at their mappings; machines written,
    triggered or told of montage events between frames, and settings replaced, still move as separate
    characters do."""
    engine = demo_engine
    n, frames, dt = 5, 240, 1.0 / 60.0
    rng = np.random.default_rng(11)
    sticks = np.zeros((n, 2))
    crowd = engine.spawn_crowd(n)
    alone = [engine.spawn() for _ in range(n)]
    quiet_before = None
    for k in range(frames):
        change = rng.random(n) < 0.04  # a new held stick now and then (zero included, of either sign)
        if change.any():
            sticks[change] = rng.choice([0.0, -0.0, 0.4, -0.7, 1.0], size=(int(change.sum()), 2))
        if k == 20:
            quiet_before = crowd._quiet.quiet
        if k in (60, 61, 130):  # touched between frames: a write, a trigger, a montage event
            for g in (crowd.characters[1], alone[1]):
                g.machine.set_variable("crouch", k == 60)
            for g in (crowd.characters[3], alone[3]):
                g.machine.fire("wave") if k != 130 else g.machine.montage_event("ended")
        if k == 150:
            for g in (crowd.characters[2], alone[2]):
                g.character.settings = dataclasses.replace(g.character.settings, search_interval=0.05)
        rows = [{"stick": (float(x), float(y))} for x, y in sticks]
        together = crowd.update(dt, {"stick": sticks.copy()} if columns else rows)
        for i in range(n):
            single = alone[i].update(dt, rows[i])
            assert crowd.characters[i].state == alone[i].state, (k, i)
            assert crowd.characters[i].machine.time == alone[i].machine.time, (k, i)
            assert crowd.characters[i].machine.values == alone[i].machine.values, (k, i)
            assert np.max(np.abs(together[i].global_positions - single.global_positions)) <= 1e-6, (k, i)
            assert [e["type"] for e in together[i].events] == [e["type"] for e in single.events], (k, i)
    assert crowd._compared.all(), "every character's inputs were compared at once"
    assert crowd._quiet.quiet - quiet_before > n * frames // 2, "most held frames tick steadily"
