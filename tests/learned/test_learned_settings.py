"""`LearnSettings` refuses values training cannot use when it is made (one line naming the field, the range
and the default); no torch needed, nothing trained."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from engine.core.settings_check import SettingsError, unchecked
from engine.learned.settings_rules import FLAGS, LEARN
from engine.learned.train import LearnSettings

COUNTS = [name for name, rule in LEARN.items() if rule.expected.startswith("a whole number")]
NUMBERS = [name for name, rule in LEARN.items() if rule.expected.startswith("a finite number")]


def _refused(**fields) -> str:
    with pytest.raises(SettingsError) as info:
        LearnSettings(**fields)
    text = str(info.value)
    name = next(iter(fields))
    assert text.startswith(f"LearnSettings.{name}: expected ") and "hint:" in text and "\n" not in text
    assert info.value.field == name
    return text


def test_every_field_has_a_rule_and_the_defaults_pass():
    assert unchecked(LearnSettings, LEARN) == []
    made = LearnSettings()
    assert all(rule.test(getattr(made, name)) is None for name, rule in LEARN.items())
    assert len(COUNTS) >= 12 and len(NUMBERS) >= 8  # the two kinds below cover most fields


@pytest.mark.parametrize("name", COUNTS)
def test_counts_refuse_fractions_bools_strings_nan_and_values_below_their_floor(name):
    floor = int(LEARN[name].bounds[0])
    for value in (2.5, float(floor), True, "8", None, math.nan, floor - 1):
        text = _refused(**{name: value})
        assert f">= {floor}" in text
    default = getattr(LearnSettings(), name)
    assert f"the default {default:g}" in _refused(**{name: floor - 1})
    assert getattr(LearnSettings(**{name: np.int64(max(floor, 2))}), name) == max(floor, 2)  # numpy ints pass


@pytest.mark.parametrize("name", NUMBERS)
def test_weights_and_rates_refuse_nan_inf_negatives_and_strings(name):
    for value in (math.nan, math.inf, -1.0, "0.5", None, False):
        _refused(**{name: value})
    LearnSettings(**{name: 0.5})


def test_ranges_read_off_the_uses():
    assert "[0, 1)" in _refused(membership_error=1.0)  # a set that may misplace every point
    assert "> 0" in _refused(learning_rate=0.0)
    assert "> 0" in _refused(log_every_s=0.0)
    assert LearnSettings(log_every_s=math.inf).log_every_s == math.inf
    assert ">= 2" in _refused(stepper_window=1)  # a rollout is a state and at least one step


def test_per_stage_budgets_and_caps_name_the_stages():
    for bad in ({"stepr": 60.0}, {"stepper": 0.0}, {"stepper": math.nan}, {"stepper": -5.0}, [60.0], "60"):
        assert "decompressor, stepper, projector" in _refused(budget_s=bad)
    assert LearnSettings(budget_s={"stepper": math.inf}).budget_s == {"stepper": math.inf}
    for bad in ({"projecter": 10}, {"stepper": 0}, {"stepper": 2.5}, {"stepper": True}, None):
        assert "whole numbers >= 1" in _refused(iterations=bad)


def test_subsets_must_be_a_non_empty_sequence_of_queries():
    for bad in ((), ("", 3), "walk", None):
        _refused(subsets=bad)
    assert LearnSettings(subsets=("", "walk")).subsets == ("", "walk")


def test_a_curriculum_longer_than_the_window_is_refused_with_both_fields():
    text = _refused(stepper_window_from=30)
    assert "stepper_window (20)" in text and "got 30" in text
    _refused(stepper_window_from=1)
    assert LearnSettings(stepper_window=40, stepper_window_from=8).stepper_window_from == 8
    with pytest.raises(SettingsError, match="stepper_window_from"):  # replace checks again
        replace(LearnSettings(stepper_window=40, stepper_window_from=30), stepper_window=20)


def test_every_flag_names_a_field():
    fields = set(LEARN)
    assert set(FLAGS) <= fields and all(flag.startswith("--") for flag in FLAGS.values())


def test_the_learn_command_and_the_rules_name_the_trainer_stages():
    from engine.cli import cmd_learn
    from engine.learned import settings_rules, train

    assert cmd_learn._STAGES == train.STAGES == settings_rules._STAGES


def test_iterations_under_one_are_refused_naming_the_flag_and_a_fix():
    from engine.cli.cmd_learn import parse_iterations
    from engine.core.errors import StatematchError

    with pytest.raises(StatematchError) as caught:
        parse_iterations(["stepper=0"])
    assert "--iterations" in str(caught.value) and ">= 1" in str(caught.value)
    assert "e.g." in (caught.value.hint or "")
