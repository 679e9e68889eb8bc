"""The output-only metrics of `statematch run` come from the BVH-level pose alone: re-reading motion.bvh
with the project's BVH reader and scoring it gives the figures of metrics.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from engine.cli.main import main
from engine.database.model import MotionDatabase
from engine.eval.quality import feet_of, output_figures, pose_positions
from engine.motion.bvh import load_bvh

SCENARIOS = Path(__file__).resolve().parents[2] / "graphs" / "scenarios"


@pytest.mark.parametrize("scenario, fps", [("start_stop", 60.0), ("zigzag", 45.0)])
def test_metrics_json_equals_the_metrics_of_the_reread_bvh(small_store, tmp_path, scenario, fps):
    out = tmp_path / "run"
    assert main(["run", "--database", str(small_store), "--scenario", str(SCENARIOS / f"{scenario}.yaml"),
                 "--out", str(out), "--fps", str(fps)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    db = MotionDatabase.load(small_store)
    clip = load_bvh(out / "motion.bvh")
    assert clip.fps == pytest.approx(fps)
    assert list(clip.skeleton.names) == list(db.skeleton.names)  # joint names as in the source rig
    positions = pose_positions(clip.local_rotations, clip.local_positions, clip.skeleton.parents)
    figures = output_figures(np.arange(clip.num_frames) / clip.fps, positions, metrics["metric_fps"], feet_of(db))
    assert metrics["metric_fps"] == db.fps
    for key in ("foot_skate_cm_s", "touchdown_skid_m_s", "acc_p99_m_s2", "acc_max_m_s2"):
        if metrics[key] is None:
            assert figures[key] is None, key
        else:
            assert figures[key] == pytest.approx(metrics[key], rel=2e-3, abs=1e-3), key
    assert metrics["acc_p99_ratio"] == pytest.approx(metrics["acc_p99_m_s2"] / metrics["raw_acc_p99_m_s2"])
    assert metrics["foot_skate_cm_s"] > 0.0 and metrics["raw_foot_skate_cm_s"] >= 0.0


def test_output_metrics_ignore_the_contact_labels(small_db):
    """Relabelling every frame as contact changes the label-based skate, never the output-only figures."""
    from engine.eval.runner import compute_metrics, run_scenario, steps
    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.runtime.character import Character

    scenario = load_scenario(SCENARIOS / "turns_90.yaml")
    record = run_scenario(Character(small_db), ScriptedInput(scenario), steps(6.0, 30.0), small_db)
    before = compute_metrics(record, small_db)
    saved = small_db.contacts.copy()
    try:
        small_db.contacts[:] = True
        small_db._cache.clear()
        after = compute_metrics(record, small_db)
    finally:
        small_db.contacts[:] = saved
        small_db._cache.clear()
    for key in ("foot_skate_cm_s", "touchdown_skid_m_s", "acc_p99_ratio", "raw_foot_skate_cm_s"):
        assert after[key] == before[key], key
    assert after["locked_skate_cm_s"] != before["locked_skate_cm_s"]
