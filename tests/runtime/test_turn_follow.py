"""The turn follow (`CharacterSettings.adjustment_turn_follow_rate`): while the simulated facing turns fast
and the root lags it, the root turns at least at the simulation's rate — the share of the turn its clip
lacks is added, never past the simulation's facing; on by default (1 rad/s); the compiled frame and a crowd's kernels
apply it too (tests/runtime/test_compiled_frame.py, test_crowd_kernels.py: equal to the Python frame)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from engine.eval.metrics import heading_response
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.runtime.compiled_frame import covers
from engine.runtime.settings import CharacterSettings

DT = 1 / 60
TURNS = """
duration: 6.0
keys:
  - {t: 0.0, stick: [0, 1]}
  - {t: 1.4, stick: [0, 1]}
  - {t: 1.5, stick: [1, 0]}
  - {t: 2.9, stick: [1, 0]}
  - {t: 3.0, stick: [0, -1]}
  - {t: 4.4, stick: [0, -1]}
  - {t: 4.5, stick: [-1, 0]}
  - {t: 6.0, stick: [-1, 0]}
"""
ON = CharacterSettings(adjustment_turn_follow_rate=1.0)
OFF = CharacterSettings(adjustment_turn_follow_rate=0.0)


def _synced_yaw(db, settings: CharacterSettings, gap: float, sim_rate: float, clip_turn: float) -> float:
    """The root's facing after one sync step `gap` rad behind a simulation turning at `sim_rate` rad/s,
    its clip having turned it by `clip_turn` rad this frame."""
    c = Character(db, settings=settings)
    c.update(DT, {"stick": (0.0, 1.0)})
    c.sim = replace(c.sim, yaw=gap, angular_velocity=sim_rate)
    c.root_yaw = 0.0
    c._animation_move = (0.0, 0.0, clip_turn)
    c._sync(0.0, DT)
    return c.root_yaw


def test_on_by_default_and_the_same_as_off_where_it_does_not_apply(small_db):
    off = OFF
    fixed = _synced_yaw(small_db, off, 0.5, 4.0, 0.0)
    assert _synced_yaw(small_db, CharacterSettings(), 0.5, 4.0, 0.0) == _synced_yaw(small_db, ON, 0.5, 4.0, 0.0) != fixed
    assert math.isclose(_synced_yaw(small_db, ON, 0.5, 0.5, 0.0), fixed)  # turning slower than the rate
    assert math.isclose(_synced_yaw(small_db, ON, 0.5, 4.0, 4.0 * DT), fixed)  # the clip turns as fast
    assert math.isclose(_synced_yaw(small_db, ON, -0.5, 4.0, 0.0),
                        _synced_yaw(small_db, off, -0.5, 4.0, 0.0))  # the root is ahead of the turn


def test_the_root_turns_at_least_at_the_simulations_rate(small_db):
    off = OFF
    pull = _synced_yaw(small_db, off, 0.5, 4.0, 0.0)
    followed = _synced_yaw(small_db, ON, 0.5, 4.0, 0.0)
    assert followed > pull + 0.8 * 4.0 * DT  # the whole frame's turn added (the pull then on the rest)
    half = _synced_yaw(small_db, ON, 0.5, 4.0, 2.0 * DT)  # the clip turned half of it: the other half added
    assert followed > half > pull
    # never past the simulation's facing: a 0.01 rad gap is closed, not overshot
    assert _synced_yaw(small_db, ON, 0.01, 4.0, 0.0) == pytest.approx(0.01, abs=1e-12)


def test_the_root_follows_a_turn_sooner(small_db):
    scenario = parse_scenario(TURNS)
    dts = steps(scenario.duration, 60.0)
    lags, responses = {}, {}
    for name, settings in (("off", OFF), ("on", ON)):
        rec = run_scenario(Character(small_db, settings=settings), ScriptedInput(scenario), dts, small_db)
        lags[name] = float(np.mean(np.abs(np.angle(np.exp(1j * (rec.sim_yaw - rec.root_yaw))))))
        responses[name] = heading_response(rec.t, rec.desired_yaw, rec.root_yaw)
    assert lags["on"] < 0.8 * lags["off"]
    assert responses["off"] is not None and responses["on"] < responses["off"]


def test_a_character_with_it_on_stays_on_the_kernels(small_db):
    assert covers(Character(small_db, settings=ON)) == covers(Character(small_db, settings=OFF))  # the kernels apply it
