"""A graph transition's `blend:` decides how the jump it causes is shown: a cut, or its own halflife."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from engine.runtime.character import Character
from engine.search import MatchPolicy, SearchSettings


@dataclass(frozen=True)
class Blend:
    mode: str = "inertialize"
    halflife: float | None = None


@pytest.fixture(scope="module")
def db():
    from engine.viz.demo_database import demo_database

    return demo_database(cache=False).db


def _walk_then_run(db, blend):
    """Walk for a second, then switch to the run subset with `blend`; returns (character, jumped?)."""
    character = Character(db, policy=MatchPolicy(tags="walk"))
    for _ in range(60):
        character.update(1 / 60, {"stick": (0.0, 0.5)})
    out = character.update(1 / 60, {"stick": (0.0, 1.0)}, policy=MatchPolicy(tags="run"), blend=blend)
    return character, out.jumped


def test_default_blend_inertializes_the_jump(db):
    character, jumped = _walk_then_run(db, None)
    assert jumped
    assert not character.offsets.is_zero(1e-6)
    assert character._offset_halflife == character.settings.inertialization_halflife


def test_mode_none_cuts(db):
    character, jumped = _walk_then_run(db, Blend(mode="none"))
    assert jumped
    assert character.offsets.is_zero()


def test_a_transition_halflife_decays_its_jump(db):
    slow, jumped = _walk_then_run(db, Blend(halflife=0.6))
    assert jumped and slow._offset_halflife == 0.6
    fast, _ = _walk_then_run(db, None)
    for _ in range(12):  # 0.2 s later the long halflife keeps more of the offset
        slow.update(1 / 60, {"stick": (0.0, 1.0)})
        fast.update(1 / 60, {"stick": (0.0, 1.0)})
    assert abs(slow.offsets.rotation).sum() > abs(fast.offsets.rotation).sum()


def test_policy_settings_unchanged_by_blend(db):
    character, _ = _walk_then_run(db, Blend(mode="none"))
    assert character.policy == MatchPolicy(tags="run", settings=SearchSettings())
