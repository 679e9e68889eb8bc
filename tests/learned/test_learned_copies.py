"""Deep-copied and pickled learned characters run on their own and share what their source derives once.

A copy steps the same inputs to the same poses (and reported database frames) as the original going on;
stepping a copy leaves the original alone; the model, the database's nearest-frame index and the arrays the
source derives from the model (codebook, membership set) stay shared, by identity (engine.runtime.copying).
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from engine.learned import DecompressorOnly
from engine.runtime.character import Character
from engine.search import MatchPolicy

KINDS = ["learned", "decompressor"]


def _character(kind: str, model, db) -> Character:
    learned = model if kind == "learned" else DecompressorOnly(model)
    return Character(db, learned=learned, policy=MatchPolicy(tags="walk"))  # a tag query: the membership set cuts


def _inputs(k: int, shift: float = 0.0) -> dict:
    return {"stick": (float(np.sin(k / 45.0 + shift)), 0.3 + 0.7 * abs(float(np.cos(k / 70.0 + shift))))}


def _run(c: Character, frames: range, shift: float = 0.0) -> list:
    return [c.update(1 / 60, _inputs(k, shift)) for k in frames]


def _same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b)):
        for name in ("global_positions", "local_rotations", "root_position", "root_rotation", "sim_position"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=f"{name} at {k}")
        assert (x.db_frame, x.range_index, x.time, x.jumped) == (y.db_frame, y.range_index, y.time, y.jumped), k


def _pickled(c):
    return pickle.loads(pickle.dumps(c))


@pytest.mark.parametrize("make", [copy.deepcopy, _pickled], ids=["deepcopy", "pickle"])
@pytest.mark.parametrize("kind", KINDS)
def test_a_copy_steps_the_same_inputs_to_the_same_poses_as_the_original(booked, demo_db, kind, make):
    original, reference = _character(kind, booked, demo_db), _character(kind, booked, demo_db)
    _same(_run(original, range(40)), _run(reference, range(40)))
    made = make(original)
    ahead = _run(reference, range(40, 160))
    assert sum(o.jumped for o in ahead) >= 2  # (buffer swaps happen in the stretch compared)
    _same(_run(made, range(40, 160)), ahead)
    _same(_run(original, range(40, 160)), ahead)


@pytest.mark.parametrize("make", [copy.deepcopy, _pickled], ids=["deepcopy", "pickle"])
@pytest.mark.parametrize("kind", KINDS)
def test_stepping_a_learned_copy_leaves_the_original_alone(booked, demo_db, kind, make):
    original, reference = _character(kind, booked, demo_db), _character(kind, booked, demo_db)
    _run(original, range(40))
    _run(reference, range(40))
    made = make(original)
    _run(made, range(40, 140), shift=2.0)  # other inputs: other jumps, other buffers
    _same(_run(original, range(40, 140)), _run(reference, range(40, 140)))


@pytest.mark.parametrize("kind", KINDS)
def test_a_deep_copy_shares_the_model_the_index_and_the_model_derived_arrays(booked, demo_db, kind):
    original = _character(kind, booked, demo_db)
    _run(original, range(30))
    made = copy.deepcopy(original)
    c, m = original._learned, made._learned
    assert m is not c and m.model is c.model and m.report_db is c.report_db is demo_db
    assert m._tables is c._tables
    for name in type(c)._TABLES:  # each model-derived attribute: the very same object
        assert getattr(m, name) is getattr(c, name), name
    if kind == "learned":
        assert c._nearest is not None and m._nearest is c._nearest
        assert m._members is not None and m._members[0] is booked.arrays["membership_features"]
        assert m._book is not None
    else:
        assert m._latents is booked.arrays["latents"]
    # its own state: the report cache and the per-buffer arrays are its own
    assert m._reported is not c._reported


def test_a_pickle_carries_the_nearest_index_once(booked, demo_db):
    both = pickle.loads(pickle.dumps([_character("learned", booked, demo_db) for _ in range(2)]))
    assert both[0]._learned._nearest is both[1]._learned._nearest
    assert both[0]._learned.model is both[1]._learned.model
    assert both[0]._learned._tables is not both[1]._learned._tables  # (each source made its own)
    for c in both:
        assert c._learned._members is c._learned._tables.values["_members"]
