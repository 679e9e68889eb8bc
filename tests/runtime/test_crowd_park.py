"""Parked crowd characters (`engine.runtime.crowd_park`): a steady character's Python objects are left alone
between frames, its machine's clocks kept in arrays; any outside touch — a read of its state, a montage
started, a variable written, settings replaced through a reference kept from before, its inputs changed —
wakes it with exactly the state its steady ticks would have left, so it moves as a separate character."""

from __future__ import annotations

import collections
import copy
import dataclasses
import pickle

import numpy as np
import pytest

from engine.data import DATA_DIR
from engine.graph.machine import StateMachine
from engine.montage.player import MontageLayer
from engine.runtime.character import Character
from engine.runtime.crowd_park import parked_class
from engine.runtime.engine import Engine, GraphCharacter

DT = 1.0 / 60.0


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))


def _rows(sticks: np.ndarray) -> list[dict]:
    return [{"stick": (float(x), float(y))} for x, y in sticks]


def _same_frame(together, alone_out, n: int, where: str) -> None:
    for i in range(n):
        mine, single = together[i], alone_out[i]
        assert np.max(np.abs(mine.global_positions - single.global_positions)) <= 1e-6, (where, i)
        assert np.max(np.abs(mine.root_position - single.root_position)) <= 1e-6, (where, i)
        assert (mine.db_frame, mine.searched, mine.jumped) == (single.db_frame, single.searched, single.jumped), \
            (where, i)
        assert [e["type"] for e in mine.events] == [e["type"] for e in single.events], (where, i)


def _same_machine(crowd_g, alone_g, where: str) -> None:
    assert crowd_g.state == alone_g.state, where
    assert crowd_g.machine.time == alone_g.machine.time, where
    assert crowd_g.machine._times == alone_g.machine._times, where
    assert crowd_g.machine.values == alone_g.machine.values, where


def _step(crowd, alone, sticks, columns: bool = False):
    rows = _rows(sticks)
    together = crowd.update(DT, {"stick": sticks.copy()} if columns else rows)
    singles = [a.update(DT, r) for a, r in zip(alone, rows)]
    return together, singles


@pytest.mark.parametrize("columns", [False, True], ids=["mappings", "columns"])
def test_parked_characters_move_as_separate_characters(demo_engine, columns):
    """Held sticks, nothing read between frames but the outputs: most characters stay parked for many
    frames, and their motion, events and (read at the end, which wakes them) machines equal separate ones'."""
    engine = demo_engine
    n, frames = 8, 300
    rng = np.random.default_rng(5)
    sticks = np.zeros((n, 2))
    crowd = engine.spawn_crowd(n)
    alone = [engine.spawn() for _ in range(n)]
    parked_frames = 0
    for k in range(frames):
        change = rng.random(n) < 0.02
        if change.any():
            sticks[change] = rng.choice([0.0, 0.3, -0.8, 1.0], size=(int(change.sum()), 2))
        together, singles = _step(crowd, alone, sticks, columns)
        _same_frame(together, singles, n, f"frame {k}")
        parked_frames += int(crowd._park.parked.sum())
    assert parked_frames > n * frames // 2, "most held frames are parked"
    assert crowd._park.parked.any()
    for i in range(n):
        _same_machine(crowd.characters[i], alone[i], f"character {i}")
    assert not crowd._park.parked.any(), "reading every character woke them all"
    # And they go on (re-parked) as separate characters after the reads.
    for k in range(60):
        together, singles = _step(crowd, alone, sticks, columns)
        _same_frame(together, singles, n, f"after the reads, frame {k}")
    for i in range(n):
        _same_machine(crowd.characters[i], alone[i], f"character {i} at the end")


def _parked_crowd(engine, n: int, frames: int = 90):
    """A crowd and separate characters with held sticks until every character is parked."""
    sticks = np.tile(np.array([[0.0, 0.6]]), (n, 1))
    sticks[::2] = (0.5, 0.5)
    crowd = engine.spawn_crowd(n)
    alone = [engine.spawn() for _ in range(n)]
    for k in range(frames):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, n, f"warm-up frame {k}")
    assert crowd._park.parked.all(), "held sticks park every character"
    return crowd, alone, sticks


def test_an_outside_read_wakes_only_that_character(demo_engine):
    crowd, alone, sticks = _parked_crowd(demo_engine, 6)
    g = crowd.characters[3]
    assert type(g) is parked_class(GraphCharacter, True) and isinstance(g, GraphCharacter)
    assert g.state == alone[3].state  # the read wakes it first
    assert type(g) is GraphCharacter
    assert not crowd._park.parked[3] and crowd._park.parked[[0, 1, 2, 4, 5]].all()
    _same_machine(g, alone[3], "woken by a read")
    for k in range(30):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, 6, f"frame {k} after the read")
    _same_machine(crowd.characters[3], alone[3], "after the read")


def test_references_kept_from_before_wake_a_parked_character(demo_engine):
    """A machine, montage layer and Character taken before the character was parked: a variable written,
    a montage played and settings replaced through them wake it, and the crowd moves it as a separate one."""
    engine = demo_engine
    n = 5
    sticks = np.tile(np.array([[0.0, 0.7]]), (n, 1))
    crowd = engine.spawn_crowd(n)
    alone = [engine.spawn() for _ in range(n)]
    machine, layer, character = crowd.characters[1].machine, crowd.characters[2].montages, crowd.characters[4].character
    assert layer is not None
    for k in range(90):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, n, f"warm-up frame {k}")
    assert crowd._park.parked.all()
    machine.set_variable("crouch", True)
    alone[1].machine.set_variable("crouch", True)
    layer.play("wave")
    alone[2].montages.play("wave")
    character.settings = dataclasses.replace(character.settings, search_interval=0.05)
    alone[4].character.settings = dataclasses.replace(alone[4].character.settings, search_interval=0.05)
    assert not crowd._park.parked[[1, 2, 4]].any() and crowd._park.parked[[0, 3]].all()
    assert not alone[2].montages.idle
    own_path = 0
    for k in range(120):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, n, f"frame {k} after the touches")
        own_path += n - crowd.stepped_in_arrays
    assert own_path > 0, "the montage played (on the character's own path)"
    for i in range(n):
        _same_machine(crowd.characters[i], alone[i], f"character {i}")


def test_an_input_change_wakes_only_that_character(demo_engine):
    crowd, alone, sticks = _parked_crowd(demo_engine, 7)
    woken = crowd._park.woken
    sticks = sticks.copy()
    sticks[5] = (-0.9, 0.1)
    together, singles = _step(crowd, alone, sticks)
    _same_frame(together, singles, 7, "the frame of the change")
    assert crowd._park.woken == woken + 1 and not crowd._park.parked[5]
    assert crowd._park.parked[[0, 1, 2, 3, 4, 6]].all()
    for k in range(60):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, 7, f"frame {k} after the change")
    for i in range(7):
        _same_machine(crowd.characters[i], alone[i], f"character {i}")


def test_other_inputs_wake_every_parked_character_and_a_new_dt_keeps_them(demo_engine):
    """A frame whose inputs are not all held sticks (an extra name) wakes every parked character (each is
    then ticked on its own); a frame of another dt keeps them parked, their clocks on by that dt."""
    crowd, alone, sticks = _parked_crowd(demo_engine, 4)
    rows = [dict(r, crouch=False) for r in _rows(sticks)]
    together = crowd.update(DT, rows)
    singles = [a.update(DT, r) for a, r in zip(alone, rows)]
    _same_frame(together, singles, 4, "a frame with another input")
    assert crowd._park.woken >= 4
    for k in range(60):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, 4, f"frame {k}")
    assert crowd._park.parked.all()
    woken = crowd._park.woken
    for k in range(5):
        together = crowd.update(2.5 * DT, _rows(sticks))
        singles = [a.update(2.5 * DT, r) for a, r in zip(alone, _rows(sticks))]
        _same_frame(together, singles, 4, f"frame {k} of another dt")
    assert crowd._park.woken == woken and crowd._park.parked.all()
    for i in range(4):
        _same_machine(crowd.characters[i], alone[i], f"character {i}")


# The four kinds of object a parked character has switched: how to reach it from a graph character (before
# parking: afterwards the read would wake it), its plain class, and whether a read wakes it.
KINDS = {
    "graph character": (lambda g: g, GraphCharacter, True),
    "machine": (lambda g: g.machine, StateMachine, True),
    "montage layer": (lambda g: g.montages, MontageLayer, True),
    "character": (lambda g: g.character, Character, False),
}


def _same_state(a, b, seen: set | None = None) -> bool:
    """Whether a and b hold equal state all the way down (copies compared with their original)."""
    seen = set() if seen is None else seen
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, (bool, int, float, complex, str, bytes, type(None))):
        return a == b or (a != a and b != b)
    key = (id(a), id(b))
    if key in seen:
        return True
    seen.add(key)
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, (list, tuple, collections.deque)):
        return len(a) == len(b) and all(_same_state(x, y, seen) for x, y in zip(a, b))
    if isinstance(a, dict):
        return len(a) == len(b) and all(_same_state(ka, kb, seen) and _same_state(a[ka], b[kb], seen)
                                        for ka, kb in zip(a, b))
    slots = [n for cls in type(a).__mro__ for n in getattr(cls, "__slots__", ()) if hasattr(a, n)]
    if not hasattr(a, "__dict__") and not slots:  # e.g. an operator.itemgetter: equal if its reduction is
        if a == b:
            return True
        try:
            return _same_state(a.__reduce_ex__(4), b.__reduce_ex__(4), seen)
        except TypeError:
            return False
    if hasattr(a, "__dict__") and not _same_state(vars(a), vars(b), seen):
        return False
    return all(_same_state(getattr(a, n), getattr(b, n), seen) for n in slots)


def _pickled(obj):
    return pickle.loads(pickle.dumps(obj))


@pytest.mark.parametrize("kind", list(KINDS))
def test_pickling_and_copying_a_parked_object_give_awake_plain_objects(demo_engine, kind):
    """Row 0's object pickled, row 1's copied, row 2's deep-copied, while parked: each is woken first, the
    result is of the plain class, without the park mark, equal in state to the (woken) original; row 3
    stays parked; and the crowd goes on as separate characters."""
    take, plain, reads = KINDS[kind]
    engine = demo_engine
    n = 4
    sticks = np.tile(np.array([[0.0, 0.6]]), (n, 1))
    crowd = engine.spawn_crowd(n)
    alone = [engine.spawn() for _ in range(n)]
    objects = [take(g) for g in crowd.characters]
    for k in range(90):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, n, f"warm-up frame {k}")
    assert crowd._park.parked.all()
    parked = type(objects[0])
    assert parked is parked_class(plain, reads) and parked is not plain and isinstance(objects[0], plain)
    assert parked.__name__ == parked.__qualname__ == "Parked" + plain.__name__
    assert parked.__module__ == plain.__module__

    try:
        awake_pickle = _pickled(take(alone[0]))
    except Exception as error:  # noqa: BLE001 - the awake object's own pickling error, whatever it is
        with pytest.raises(type(error)) as raised:
            pickle.dumps(objects[0])
        assert str(raised.value) == str(error), "parking changes nothing about how it fails to pickle"
        result0 = None
    else:
        assert type(awake_pickle) is plain
        result0 = _pickled(objects[0])
    results = [result0, copy.copy(objects[1]), copy.deepcopy(objects[2])]
    assert not crowd._park.parked[:3].any() and crowd._park.parked[3], "only the touched rows woke"
    for i, result in enumerate(results):
        assert type(objects[i]) is plain
        if result is None:
            continue
        assert type(result) is plain and "_parked_in" not in vars(result), (kind, i)
        assert result is not objects[i] and _same_state(result, objects[i]), (kind, i)
    assert all(v is vars(objects[1])[k] for k, v in vars(results[1]).items()), "a shallow copy shares"
    results[1].probe = 1  # a write to the copy: no recursion, no wake-up elsewhere
    results[2].probe = 2
    assert crowd._park.parked[3] and "probe" not in vars(objects[1])
    for k in range(60):
        together, singles = _step(crowd, alone, sticks)
        _same_frame(together, singles, n, f"frame {k}")
    assert crowd._park.parked.all(), "the woken characters parked again"
    for i in range(n):
        _same_machine(crowd.characters[i], alone[i], f"{kind} {i} at the end")


def test_a_stray_parked_copy_gets_its_own_class_back(demo_engine):
    """An object of a parked class carrying a row's mark but not among that row's objects (a copy made
    around the copy hooks): its first write or read restores its own class and drops the mark, without
    waking the row or recursing."""
    engine = demo_engine
    crowd = engine.spawn_crowd(2)
    characters = [g.character for g in crowd.characters]
    machines = [g.machine for g in crowd.characters]
    sticks = np.tile(np.array([[0.0, 0.6]]), (2, 1))
    for k in range(90):
        crowd.update(DT, _rows(sticks))
    assert crowd._park.parked.all()
    woken = crowd._park.woken
    for original, plain in ((characters[0], Character), (machines[1], StateMachine)):
        stray = object.__new__(type(original))
        object.__getattribute__(stray, "__dict__").update(object.__getattribute__(original, "__dict__"))
        assert "_parked_in" in object.__getattribute__(stray, "__dict__")
        if plain is Character:  # wakes on writes only
            stray.probe = 1
        else:
            assert stray.time == object.__getattribute__(original, "time")
        assert type(stray) is plain and "_parked_in" not in vars(stray)
    assert crowd._park.parked.all() and crowd._park.woken == woken
