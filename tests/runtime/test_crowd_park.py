"""Parked crowd characters (`engine.runtime.crowd_park`): a steady character's Python objects are left alone
between frames, its machine's clocks kept in arrays; any outside touch — a read of its state, a montage
started, a variable written, settings replaced through a reference kept from before, its inputs changed —
wakes it with exactly the state its steady ticks would have left, so it moves as a separate character."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.data import DATA_DIR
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
