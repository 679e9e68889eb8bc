"""Motion quality on the real Bandai Namco locomotion database across the standard scenarios (slow).

Asserted goals (issue 5): tracking ≤ 0.20 m mean, 90 % heading response to 90° turns ≤ 0.6 s and better
than the baseline, foot skate ≤ 1.5× the raw data's, motion matching better than the state-machine
baseline on tracking and on both responses, 100 % tag compliance. Pops are guarded against regressions
only: the goal (the largest post-jump acceleration ≤ the data's 99th percentile) is not met (≈ 1.3×;
the clips themselves score 1.2–1.6 on that max-over-a-window statistic, see `pops_data_ratio`).
`statematch eval` prints them all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = ["straight_run", "turns_90", "reversals_180", "start_stop", "circle", "zigzag", "strafe_box",
             "walk_run_changes", "random_60s"]  # every standard scenario


@pytest.fixture(scope="module")
def table(bandai_db):
    from engine.eval.evaluate import evaluate

    return evaluate(bandai_db, [REPO / "graphs" / "scenarios" / f"{name}.yaml" for name in SCENARIOS])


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
def test_foot_skate_near_the_raw_data(table):
    skate = np.mean([row["mm"]["foot_skate_cm_s"] for row in table.values()])
    raw = next(iter(table.values()))["raw"]["foot_skate_cm_s"]
    # Measured at each foot's planted point (the slower of ankle and toe): raw Bandai data ~6.4 cm/s,
    # motion matching ~8.7 cm/s over these scenarios (time warping, foot locks held through contact).
    assert raw < 10.0
    assert skate <= 1.5 * raw


@pytest.mark.slow
def test_pops_stay_near_the_data(table):
    pops = [row["mm"]["pops_ratio"] for row in table.values()]
    # The largest per-frame joint acceleration after jumps, over the data's own p99 of the same measure
    # (measured ≈ 1.34 mean, 1.57 max over these scenarios).
    assert np.mean(pops) <= 1.5
    assert max(pops) <= 2.0


@pytest.mark.slow
def test_speed_response_beats_the_baseline(table):
    mm = [row["mm"]["speed_response_s"] for row in table.values() if row["mm"]["speed_response_s"] is not None]
    base = [row["baseline"]["speed_response_s"] for row in table.values()
            if row["baseline"]["speed_response_s"] is not None]
    assert mm and base
    assert np.mean(mm) < np.mean(base)
