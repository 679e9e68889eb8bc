"""The eval's settings refuse bad thresholds when they are made (one line naming the field and a fix)."""

from __future__ import annotations

import math

import pytest

from engine.core.settings_check import SettingsError, unchecked
from engine.eval import settings_rules as rules
from engine.eval.baseline import BaselineSettings
from engine.eval.metrics import MetricSettings
from engine.eval.output_metrics import OutputMetricSettings

TABLES = [(MetricSettings, rules.METRIC), (OutputMetricSettings, rules.OUTPUT_METRIC),
          (BaselineSettings, rules.BASELINE)]


@pytest.mark.parametrize("cls,table", TABLES, ids=[c.__name__ for c, _ in TABLES])
def test_every_field_has_a_rule_and_the_defaults_pass(cls, table):
    assert unchecked(cls, table) == []
    made = cls()
    assert all(rule.test(getattr(made, name)) is None for name, rule in table.items())


@pytest.mark.parametrize("cls,table", TABLES, ids=[c.__name__ for c, _ in TABLES])
def test_nan_negative_and_wrong_types_are_refused(cls, table):
    for name, rule in table.items():
        bad = [math.nan, "0.3", None] + ([-1.0] if rule.bounds is not None else [])
        for value in bad:
            with pytest.raises(SettingsError) as info:
                cls(**{name: value})
            text = str(info.value)
            assert text.startswith(f"{cls.__name__}.{name}: expected ") and "hint:" in text and "\n" not in text


def test_ranges_read_off_the_uses():
    with pytest.raises(SettingsError, match=r"ground_percentile: expected a finite number in \[0, 100\]"):
        OutputMetricSettings(ground_percentile=150.0)  # np.percentile would raise inside the metric
    with pytest.raises(SettingsError, match=r"loop_margin"):
        BaselineSettings(loop_margin=0.5)  # nothing of the clip left to loop
    with pytest.raises(SettingsError, match=r"response_fraction"):
        MetricSettings(response_fraction=0.0)
    assert MetricSettings(response_fraction=1.0).response_fraction == 1.0
