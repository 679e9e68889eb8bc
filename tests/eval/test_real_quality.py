"""Motion quality on the real Bandai Namco locomotion database across the standard scenarios (slow).

Asserted goals (issue 5): tracking ≤ 0.20 m mean, 90 % heading response to 90° turns ≤ 0.6 s and better
than the baseline, motion matching better than the state-machine baseline on tracking and on both
responses, 100 % tag compliance. The output-only quality (skate, skid, acceleration, direction) of the
three corpora is in test_corpora_quality.py. `statematch eval` prints them all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = ["straight_run", "turns_90", "reversals_180", "start_stop", "circle", "zigzag", "strafe_box",
             "walk_run_changes", "random_60s"]  # every standard scenario


@pytest.fixture(scope="module")
def table(corpus_table):
    every = corpus_table("bandai")  # shared with test_corpora_quality.py
    return {name: every[name] for name in SCENARIOS}


@pytest.mark.slow
def test_tracking_and_compliance(table):
    for name, row in table.items():
        assert row["mm"]["tracking_error_m"] <= 0.20, name
        assert row["mm"]["tag_compliance"] == 100.0, name
        assert row["mm"]["tracking_error_m"] < row["baseline"]["tracking_error_m"], name


@pytest.mark.slow
def test_heading_response_to_turns(table):
    assert table["turns_90"]["mm"]["heading_response_s"] <= 0.6
    assert table["turns_90"]["mm"]["heading_response_s"] < table["turns_90"]["baseline"]["heading_response_s"]


@pytest.mark.slow
def test_speed_response_beats_the_baseline(table):
    mm = [row["mm"]["speed_response_s"] for row in table.values() if row["mm"]["speed_response_s"] is not None]
    base = [row["baseline"]["speed_response_s"] for row in table.values()
            if row["baseline"]["speed_response_s"] is not None]
    assert mm and base
    assert np.mean(mm) < np.mean(base)
