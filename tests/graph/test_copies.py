"""Pickled and deep-copied graph characters (and state machines) run on their own, as a fresh spawn would.

A copy steps the same inputs to the same poses, states and events as a fresh character given the same
history; stepping a copy leaves its original alone; the database, the compiled graph, the policies (with
their search plans) and the engine stay shared, by identity.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest


@pytest.fixture(scope="module")
def engine():
    from engine.runtime.engine import Engine
    from engine.viz.demo import DEMO_GRAPH
    from engine.viz.demo_database import demo_database

    return Engine.load(DEMO_GRAPH, database=demo_database(cache=False).db)


def _inputs(i: int, shift: float = 0.0) -> dict:
    """A stick that sweeps round, a crouch held for a while and a wave (a montage) pressed once."""
    angle = 0.04 * i + shift
    return {"stick": (float(np.sin(angle)), float(np.cos(angle))), "crouch": 70 <= i < 95, "wave": i == 20}


def _run(character, frames: range, shift: float = 0.0) -> list:
    return [(character.update(1 / 30, _inputs(i, shift)), character.state) for i in frames]


def _same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for (x, state_x), (y, state_y) in zip(a, b):
        assert state_x == state_y
        for name in ("global_positions", "local_rotations", "root_position", "root_rotation", "sim_position"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)
        assert (x.range_index, x.time, x.events, x.curves) == (y.range_index, y.time, y.events, y.curves)


def _pickled(character):
    return pickle.loads(pickle.dumps(character))


@pytest.mark.parametrize("make", [copy.deepcopy, _pickled], ids=["deepcopy", "pickle"])
def test_a_copy_steps_as_a_fresh_spawn_with_the_same_history(engine, make):
    original, reference = engine.spawn(), engine.spawn()
    _same(_run(original, range(40)), _run(reference, range(40)))  # mid-wave: a montage is playing
    made = make(original)
    ahead = _run(reference, range(40, 130))
    _same(_run(made, range(40, 130)), ahead)
    _same(_run(original, range(40, 130)), ahead)


@pytest.mark.parametrize("make", [copy.deepcopy, _pickled], ids=["deepcopy", "pickle"])
def test_stepping_a_copy_leaves_the_original_alone(engine, make):
    original, reference = engine.spawn(), engine.spawn()
    _run(original, range(40))
    _run(reference, range(40))
    made = make(original)
    _run(made, range(40, 100), shift=1.5)  # other inputs: another state, other clips
    _same(_run(original, range(40, 100)), _run(reference, range(40, 100)))


def test_a_deep_copy_shares_the_read_only_data_and_owns_its_state(engine):
    original = engine.spawn()
    _run(original, range(10))
    made = copy.deepcopy(original)
    c, m = original.character, made.character
    assert made.engine is original.engine and m.db is c.db is engine.db  # the database is not copied
    assert made.machine.graph is original.machine.graph is engine.graph
    assert made.machine._policies is engine.graph.policy_cache and m.policy is c.policy  # one search plan
    assert m.data is c.data and m.settings is c.settings
    if c._frame is not None:
        assert m._frame.kd is c._frame.kd and m._frame.c is m
    # its own numbers: its buffers, and its views are views of its own buffers (not copies, not the original's)
    for mine, theirs in zip(m._st.buffers, c._st.buffers):
        assert mine is not theirs and np.array_equal(mine, theirs, equal_nan=True)
    assert np.shares_memory(m._st.root_pos, m._st.buffers[0])
    assert np.shares_memory(m._foot_lock.data, m._st.buffers[0])
    assert not np.shares_memory(m._st.root_pos, c._st.buffers[0])
    assert made.machine.values is not original.machine.values
    if original.montages is not None:
        assert made.montages is not original.montages


def test_a_pickle_carries_the_database_once(engine):
    hero, friend = engine.spawn(), engine.spawn()
    both = pickle.loads(pickle.dumps([hero, friend]))
    assert both[0].engine is both[1].engine and both[0].character.db is both[1].character.db
    assert both[0].character is not both[1].character


def test_a_state_machine_pickles_and_copies(engine):
    from engine.graph.machine import StateMachine

    machine = StateMachine(engine.graph)
    inputs = [{"stick": (0.0, 0.9 if i < 30 else 0.0), "crouch": 10 <= i < 20} for i in range(45)]
    for x in inputs[:15]:
        machine.tick(1 / 30, x)
    copies = [copy.deepcopy(machine), pickle.loads(pickle.dumps(machine))]
    assert copies[0].graph is machine.graph and copies[0]._policies is machine.graph.policy_cache
    assert copies[1]._policies is copies[1].graph.policy_cache
    for x in inputs[15:]:
        results = [m.tick(1 / 30, x) for m in [machine] + copies]
        assert len({(m.state, repr(m.values)) for m in [machine] + copies}) == 1
        assert all(r.policy == results[0].policy for r in results)


def test_a_guard_survives_the_pickle(engine):
    from engine.graph.compile import CompiledTransition

    transitions = [t for level in engine.graph.levels.values() for t in level if t.guard is not None]
    assert transitions
    back = pickle.loads(pickle.dumps(transitions))
    env = {"stick": (0.3, 0.1), "crouch": True, "wave": False, "hand_up": False, "time_in_state": 0.5}
    env.update({k: v.default for k, v in engine.graph.variables.items() if k not in env})
    for t, u in zip(transitions, back):
        assert isinstance(u, CompiledTransition) and u.guard is not None and u.guard is not t.guard
        same = [f.name for f in dataclasses.fields(t) if f.name != "guard"]
        assert [getattr(u, f) for f in same] == [getattr(t, f) for f in same]
        assert u.guard(env) == t.guard(env)
    assert copy.deepcopy(transitions[0]) is transitions[0]  # immutable: shared


def _no_getstate(owner, name):
    raise AttributeError(name)  # (as on Python 3.10, where object has no __getstate__)


@pytest.mark.parametrize("make", [copy.deepcopy, _pickled], ids=["deepcopy", "pickle"])
def test_a_copy_without_getstate_as_on_python_3_10_steps_as_the_original(engine, make, monkeypatch):
    from engine.runtime import copying
    from engine.runtime.character import Character
    from engine.runtime.engine import GraphCharacter

    original, reference = engine.spawn(), engine.spawn()
    _run(original, range(40))
    _run(reference, range(40))
    states = [copying._default_state(x) for x in (original, original.character)]
    if hasattr(object, "__getstate__"):  # Python 3.11 on: the fallback gives what the default gives
        assert states[0] is original.__getstate__() and states[1] is original.character.__getstate__()
    for kind in (Character, GraphCharacter):
        monkeypatch.setattr(kind, "__getstate__", property(lambda self: _no_getstate(self, "__getstate__")),
                            raising=False)
    assert getattr(original.character, "__getstate__", None) is None
    made = make(original)
    assert made.character is not original.character
    assert np.shares_memory(made.character._st.root_pos, made.character._st.buffers[0])
    _same(_run(made, range(40, 100)), _run(reference, range(40, 100)))


def test_the_default_state_matches_pythons_for_slots_and_empty_objects():
    from engine.runtime import copying

    class Plain:
        pass

    class Slotted:
        __slots__ = ("a", "__b", "unset")

        def __init__(self):
            self.a, self.__b = 1, 2

    class Both(Slotted):
        def __init__(self):
            super().__init__()
            self.c = 3

    empty, plain = Plain(), Plain()
    plain.x = 1
    assert copying._default_state(empty) is None and copying._default_state(plain) is plain.__dict__
    assert copying._default_state(Slotted()) == (None, {"a": 1, "_Slotted__b": 2})
    assert copying._default_state(Both()) == ({"c": 3}, {"a": 1, "_Slotted__b": 2})
    if hasattr(object, "__getstate__"):
        for x in (empty, plain, Slotted(), Both()):
            assert copying._default_state(x) == x.__getstate__()


def test_one_deepcopy_keeps_a_graph_character_and_its_character_linked(engine):
    g = engine.spawn()
    _run(g, range(10))
    for pair in ([g, g.character], [g.character, g]):
        a, b = copy.deepcopy(pair)
        made, character = (a, b) if pair[0] is g else (b, a)
        assert made.character is character and character is not g.character
    made, db = copy.deepcopy([g, g.character.db])
    assert db is g.character.db is made.character.db  # shared, however the deepcopy reaches it
    made, view = copy.deepcopy([g.character, g.character._st.root_pos])
    assert np.shares_memory(view, made._st.buffers[0])  # the copy's own view, not a loose array
