"""Scenario files: tracks and interpolation, the random stick, located errors, the shipped scenarios."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from engine.core.errors import ScenarioError
from engine.eval.scenario import ScriptedInput, load_scenario, parse_scenario, random_keys, RandomStick, scenario_files

SCENARIOS = Path(__file__).resolve().parents[2] / "graphs" / "scenarios"
REQUIRED = {"straight_run", "turns_90", "reversals_180", "start_stop", "circle", "zigzag", "strafe_box",
            "walk_run_changes", "random_60s"}


def test_tracks_interpolate_and_hold():
    s = ScriptedInput(parse_scenario("""
duration: 4
keys:
  - {t: 0, stick: [0, 0], gait: walk, camera_yaw_deg: 0}
  - {t: 1, stick: [0, 1]}
  - {t: 2, gait: run, strafe: true, camera_yaw_deg: 90, variables: {speed: 2.0, mode: fast}}
  - {t: 3, variables: {speed: 4.0}}
"""))
    assert s.at(0.5).inputs.stick == pytest.approx((0.0, 0.5))
    assert s.at(1.5).inputs.stick == pytest.approx((0.0, 1.0))  # after its last key a track holds
    assert s.at(1.5).inputs.gait == "walk" and s.at(2.0).inputs.gait == "run"  # strings hold
    assert s.at(1.0).inputs.camera_yaw == pytest.approx(math.radians(45))  # camera keys at 0 and 2
    assert not s.at(1.9).inputs.strafe and s.at(2.1).inputs.strafe
    assert s.at(2.5).variables == {"speed": pytest.approx(3.0), "mode": "fast"}
    assert s.at(0.0).variables == {}  # before a track's first key the field is unset


def test_step_interpolation():
    s = ScriptedInput(parse_scenario("duration: 2\ninterpolation: step\nkeys: [{t: 0, stick: [0, 0]}, {t: 1, stick: [0, 1]}]\n"))
    assert s.at(0.99).inputs.stick == (0.0, 0.0) and s.at(1.0).inputs.stick == (0.0, 1.0)


def test_random_stick_is_seeded():
    a = random_keys(RandomStick(seed=3), 30.0)
    b = random_keys(RandomStick(seed=3), 30.0)
    c = random_keys(RandomStick(seed=4), 30.0)
    assert a == b and a != c
    assert all(-1.0 <= v <= 1.0 for k in a if k.stick for v in k.stick)
    assert a[-1].t >= 25.0


@pytest.mark.parametrize("text, fragment, line", [
    ("duration: 2\nkeys:\n  - {t: 0, stik: [0, 1]}\n", "unknown field 'stik'", 3),
    ("duration: 2\nkeys:\n  - {t: 0, stick: [0, 3]}\n", "-1..1", 3),
    ("duration: -1\nkeys: [{t: 0}]\n", "greater than 0", 1),
    ("duration: 2\n", "keys", 1),
    ("duration: 2\nkeys:\n  - {t: 1}\n  - {t: 0.5}\n", "time order", 1),
])
def test_errors_are_located(text, fragment, line):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "bad")
    assert fragment in str(info.value)
    assert info.value.line == line and info.value.path == "<bad>"


def test_file_errors_name_the_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("duration: 2\nkeys:\n  - {t: 0, gait: 3, strafe: yes}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.path == str(path) and info.value.line == 3


def test_shipped_scenarios_load():
    names = {load_scenario(p).name for p in scenario_files(SCENARIOS)}
    assert REQUIRED <= names
    for p in scenario_files(SCENARIOS):
        s = ScriptedInput(load_scenario(p))
        assert s.duration >= 10.0
        assert any(s.at(t).inputs.stick != (0.0, 0.0) for t in range(int(s.duration)))
