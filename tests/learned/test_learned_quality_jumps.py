"""benchmarks/learned_quality.py --jumps: the jump landings it records and its skate split by jump age."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bench_module(benchmark_script):
    return benchmark_script("learned_quality")


@pytest.mark.slow
def test_jump_report_splits_the_skate_and_reads_each_jump(bench_module, tiny, demo_db):
    from engine.eval.runner import compute_metrics, run_scenario, steps
    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.runtime import learned_source
    from engine.runtime.character import Character

    bench = bench_module
    search = learned_source.LearnedSource.search
    landings, restore = bench._watch_jumps(demo_db)
    try:
        scenario = load_scenario(Path(__file__).resolve().parents[2] / "graphs" / "scenarios" / "walk_run_changes.yaml")
        character = Character(demo_db, learned=tiny[0])
        record = run_scenario(character, ScriptedInput(scenario), steps(4.0, scenario.fps), demo_db)
    finally:
        restore()
    assert learned_source.LearnedSource.search is search  # unwrapped: later tests run the plain runtime
    figures = bench._jump_figures(landings, record, demo_db)
    # one landing per jump the runtime reported (the frame loop's first jump included)
    assert len(landings) == int(np.count_nonzero(record.jumped)) > 0
    distances = np.asarray(landings)
    # the database's nearest frame is the best a landing can be among the subset's playable frames
    assert np.all(distances[:, 2] <= distances[:, 1] + 1e-4)
    assert figures["jump_landing"]["jumps"] == len(landings)
    # what the spans add (cm/s) sums to the run's own output-only skate (the same pairs, weights and resampling)
    spans = figures["skate_by_jump_age"].values()
    assert all(span["adds_cm_s"] <= span["mean_cm_s"] + 0.01 for span in spans)  # a span's part of the mean
    shares = sum(span["adds_cm_s"] for span in spans)
    assert shares == pytest.approx(compute_metrics(record, demo_db)["foot_skate_cm_s"], abs=0.05)
