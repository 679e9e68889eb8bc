"""Calmer jumps: a regular search jumps only past a relative margin and after a minimum segment time;
forced searches (start, input spikes, range ends) still jump."""

from __future__ import annotations

import numpy as np
import pytest

from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.search import MatchPolicy
from engine.search.settings import SearchSettings

TURNS = """
duration: 8.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.8, stick: [0, 1]}
  - {t: 2.5, stick: [0, 1]}
  - {t: 2.8, stick: [1, 0]}
  - {t: 4.5, stick: [1, 0]}
  - {t: 4.8, stick: [0, -1]}
  - {t: 6.0, stick: [0, -1], gait: walk}
  - {t: 6.3, stick: [0, 0]}
"""


def _run(db, **rules):
    scenario = parse_scenario(TURNS)
    character = Character(db, policy=MatchPolicy(settings=SearchSettings(**rules)))
    record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, 60.0), db)
    return record


def _searches(record):
    return [e for e in record.events if e["type"] == "search"]


def test_the_rules_are_validated():
    with pytest.raises(ValueError):
        SearchSettings(jump_margin=1.0)
    with pytest.raises(ValueError):
        SearchSettings(min_segment_s=-0.1)
    assert SearchSettings(jump_margin=0.2).key() != SearchSettings().key()


def test_min_segment_holds_regular_searches(small_db):
    free = _run(small_db, jump_margin=0.0, min_segment_s=0.0)
    calm = _run(small_db, jump_margin=0.0, min_segment_s=0.6)
    jump_t = np.asarray(calm.t)[np.asarray(calm.jumped)]
    held = [e for e in _searches(calm) if e.get("held") == "min_segment"]
    assert held, "some regular search wanted to jump inside the minimum segment"
    assert np.asarray(calm.jumped).sum() < np.asarray(free.jumped).sum()
    # Every jump inside 0.6 s of the previous one came from a forced search.
    reasons = [e["reason"] for e in _searches(calm) if not e["kept_current"]]
    gaps = np.diff(jump_t)
    assert len(reasons) == len(jump_t)
    for gap, reason in zip(gaps, reasons[1:]):
        if gap < 0.6 - 1e-9:
            assert reason != "interval", (gap, reason)


def test_jump_margin_is_relative_to_the_continuing_cost(small_db):
    calm = _run(small_db, jump_margin=0.3, min_segment_s=0.0)
    held = [e for e in _searches(calm) if e.get("held") == "jump_margin"]
    assert held
    free = _run(small_db, jump_margin=0.0, min_segment_s=0.0)
    assert np.asarray(calm.jumped).sum() < np.asarray(free.jumped).sum()


def test_forced_searches_still_jump(small_db):
    calm = _run(small_db, jump_margin=0.9, min_segment_s=100.0)
    forced = [e for e in _searches(calm) if e["reason"] != "interval" and not e["kept_current"]]
    assert forced, "start / input-spike / range-end searches must still be able to jump"
    assert all(e["reason"] != "interval" for e in _searches(calm) if not e["kept_current"])
