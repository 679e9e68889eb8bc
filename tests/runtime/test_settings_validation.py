"""The runtime's settings refuse bad values when they are made: one line naming the field, the value, the
range and a fix; every field has a rule (or says why it takes anything); valid values and defaults pass."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given, settings as hsettings, strategies as st

from engine.core.settings_check import SettingsError, unchecked
from engine.runtime import settings_rules as rules
from engine.runtime.footlock import FootLockSettings
from engine.runtime.intent import GaitSpeeds, IntentSettings
from engine.runtime.settings import CHARACTER_RULES, CharacterSettings
from engine.runtime.trajectory import SimulationSettings
from engine.runtime.warp import WarpSettings

TABLES = [(CharacterSettings, CHARACTER_RULES), (FootLockSettings, rules.FOOT_LOCK), (WarpSettings, rules.WARP),
          (SimulationSettings, rules.SIMULATION), (IntentSettings, rules.INTENT), (GaitSpeeds, rules.GAIT_SPEEDS)]
_GAIT = {"forward": 1.0, "side": 1.0, "back": 1.0}  # GaitSpeeds has no defaults


def _make(cls, **changes):
    return cls(**{**_GAIT, **changes}) if cls is GaitSpeeds else cls(**changes)


FIELDS = [(cls, name, rule) for cls, table in TABLES for name, rule in table.items()]
NUMBERS = [(cls, name, rule) for cls, name, rule in FIELDS if rule.bounds is not None]
FLAGS = [(cls, name, rule) for cls, name, rule in FIELDS if rule.expected == "true or false"]
_ID = [f"{cls.__name__}.{name}" for cls, name, _ in FIELDS]


@pytest.mark.parametrize("cls,table", TABLES, ids=[c.__name__ for c, _ in TABLES])
def test_every_field_has_a_rule(cls, table):
    assert unchecked(cls, table) == []
    for name, rule in table.items():  # a rule that takes anything must say why
        assert rule.expected != "any value" or rule.note, name


@pytest.mark.parametrize("cls,table", TABLES, ids=[c.__name__ for c, _ in TABLES])
def test_defaults_pass_their_own_rules(cls, table):
    made = _make(cls)
    for name, rule in table.items():
        assert rule.test(getattr(made, name)) is None, name


def _refused(cls, name, value) -> SettingsError:
    with pytest.raises(SettingsError) as info:
        _make(cls, **{name: value})
    error = info.value
    text = str(error)
    assert "\n" not in text and "Traceback" not in text
    assert f"{cls.__name__}.{name}: expected " in text  # the field and what it takes
    assert "got " in text and "hint:" in text  # the value and a fix
    assert error.field == name and error.owner == cls.__name__
    return error


@pytest.mark.parametrize("cls,name,rule", FIELDS, ids=_ID)
def test_wrong_types_are_refused(cls, name, rule):
    for value in ("fast", None, [1.0], {"a": 1}):
        if rule.test(value) is None:  # (a field whose rule takes this: a string choice, say)
            continue
        _refused(cls, name, value)


@pytest.mark.parametrize("cls,name,rule", NUMBERS, ids=[f"{c.__name__}.{n}" for c, n, _ in NUMBERS])
def test_numbers_refuse_nan_minus_inf_and_bools(cls, name, rule):
    for value in (math.nan, -math.inf, True):
        error = _refused(cls, name, value)
        assert repr(value) in str(error)
    lo, hi, lo_open, hi_open, inf_ok = rule.bounds
    if not inf_ok:
        _refused(cls, name, math.inf)
    if lo > -math.inf:  # below the range (a negative halflife, radius or rate)
        _refused(cls, name, lo - 1.0)
        if lo_open:
            _refused(cls, name, lo)
    if hi < math.inf:
        _refused(cls, name, hi + 1.0)


def _inside(value: float, bounds) -> bool:
    lo, hi, lo_open, hi_open, inf_ok = bounds
    if math.isnan(value) or value == -math.inf or (value == math.inf and not inf_ok):
        return False
    return (lo < value if lo_open else lo <= value) and (value < hi if hi_open else value <= hi)


@pytest.mark.parametrize("cls,name,rule", NUMBERS, ids=[f"{c.__name__}.{n}" for c, n, _ in NUMBERS])
@hsettings(max_examples=40, deadline=None)
@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                       st.floats(-2.0, 4.0)))
def test_a_number_is_taken_exactly_when_it_is_in_range(cls, name, rule, value):
    if _inside(float(value), rule.bounds):
        assert getattr(_make(cls, **{name: value}), name) == value  # kept as given
    else:
        _refused(cls, name, value)


@pytest.mark.parametrize("cls,name,rule", FLAGS, ids=[f"{c.__name__}.{n}" for c, n, _ in FLAGS])
def test_flags_take_only_booleans(cls, name, rule):
    for value in (1, 0, "true", "yes"):
        _refused(cls, name, value)
    assert getattr(_make(cls, **{name: False}), name) is False


def test_a_zero_search_interval_fails_at_construction_instead_of_hanging():
    error = _refused(CharacterSettings, "search_interval", 0.0)
    assert "> 0" in str(error) and "0.1" in str(error)  # the range and the default


def test_replace_is_checked_too():
    with pytest.raises(SettingsError, match=r"FootLockSettings\.release_halflife"):
        dataclasses.replace(FootLockSettings(), release_halflife=-0.2)
    with pytest.raises(SettingsError, match=r"CharacterSettings\.clamp_angle"):
        dataclasses.replace(CharacterSettings(), clamp_angle=4.0)


def test_nested_settings_must_be_settings_objects():
    _refused(CharacterSettings, "foot_lock", {"enabled": False})
    _refused(CharacterSettings, "start_position", (0.0, 0.0))
    _refused(CharacterSettings, "start_position", (0.0, math.nan, 0.0))
    assert CharacterSettings(start_position=[1, 0, 2]).start_position == [1, 0, 2]


def test_choices_and_gaits():
    _refused(CharacterSettings, "search_backend", "fastest")
    _refused(CharacterSettings, "pose_kernel", "gpu")
    walk = GaitSpeeds(1.0, 1.0, 1.0)
    _refused(IntentSettings, "gaits", {"walk": walk, "run": walk})  # a gait number blends all three
    _refused(IntentSettings, "gaits", {"walk": walk, "run": walk, "sprint": (5.0, 4.0, 3.0)})
    with pytest.raises(SettingsError, match=r"IntentSettings\.default_gait.*'jog'"):
        IntentSettings(default_gait="jog")
    mine = {"walk": walk, "run": walk, "sprint": walk, "jog": walk}
    assert IntentSettings(gaits=mine, default_gait="jog").default_gait == "jog"


def test_numpy_scalars_are_numbers():
    np = pytest.importorskip("numpy")
    assert FootLockSettings(soft_reach=np.float32(0.9), enabled=np.bool_(True)).soft_reach == np.float32(0.9)


def test_a_character_yaml_error_is_located(tmp_path: Path):
    from engine.distributed.tuned import load_character_settings

    path = tmp_path / "character.yaml"
    path.write_text("search_interval: 0.2\nfoot_lock:\n  soft_reach: 1.5\n", encoding="utf-8")
    with pytest.raises(SettingsError) as info:
        load_character_settings(path)
    assert str(info.value).startswith(f"{path}:3:15: FootLockSettings.soft_reach: expected")
    assert info.value.field == "foot_lock.soft_reach"
    path.write_text("simulation: {velocity_halflife: -1}\n", encoding="utf-8")
    with pytest.raises(SettingsError, match=r":1:33: SimulationSettings\.velocity_halflife"):
        load_character_settings(path)
    path.write_text("warp: {max_angel: 0.3}\n", encoding="utf-8")
    with pytest.raises(Exception, match=r":1:8: unknown character setting 'warp.max_angel'.*max_angle"):
        load_character_settings(path)
    path.write_text("search_interval: 0.3\nwarp: {orientation: true}\nsimulation: {rotation_halflife: 0.2}\n",
                    encoding="utf-8")
    loaded = load_character_settings(path)
    assert (loaded.search_interval, loaded.warp.orientation, loaded.simulation.rotation_halflife) == (0.3, True, 0.2)
