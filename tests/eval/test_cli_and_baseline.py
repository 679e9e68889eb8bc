"""`statematch run` / `statematch eval` end to end on a small store, and the baseline controller."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from engine.cli.main import main
from engine.eval.baseline import BaselineController, choose_clips
from engine.eval.metrics import METRIC_NAMES
from engine.eval.runner import compute_metrics, run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.intent import Inputs

SCENARIOS = Path(__file__).resolve().parents[2] / "graphs" / "scenarios"


def test_run_writes_the_run_directory(small_store, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--database", str(small_store), "--scenario", str(SCENARIOS / "turns_90.yaml"),
                 "--out", str(out), "--fps", "30"]) == 0
    frames = np.load(out / "frames.npz", allow_pickle=False)
    n = len(frames["t"])
    assert n == 16 * 30
    assert frames["global_positions"].dtype == np.float32 and frames["global_positions"].shape[0] == n
    for key in ("joint_names", "parents", "root_positions", "root_yaw", "sim_positions", "desired_trajectory",
                "matched_trajectory", "db_frame", "range_index", "state", "searched", "jumped"):
        assert frames[key].shape[0] in (n, len(frames["joint_names"])), key
    assert frames["desired_trajectory"].shape == (n, 3, 3)
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events and all({"t", "frame", "type"} <= set(e) for e in events)
    assert {"search", "jump"} <= {e["type"] for e in events}
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(METRIC_NAMES) <= set(metrics)
    assert metrics["tag_compliance"] == 100.0
    assert (out / "motion.bvh").read_text().startswith("HIERARCHY")


def test_run_reports_bad_input_without_traceback(small_store, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 1\nkeys: [{t: 0, stick: [0, 9]}]\n")
    assert main(["run", "--database", str(small_store), "--scenario", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "bad.yaml:2" in err and "Traceback" not in err
    assert main(["run", "--database", str(tmp_path / "missing.npz"), "--scenario", str(SCENARIOS / "circle.yaml"),
                 "--out", str(tmp_path / "o")]) == 1
    assert "no database store" in capsys.readouterr().err


def test_eval_prints_and_writes_the_table(small_store, tmp_path, capsys):
    out = tmp_path / "table.json"
    scenario = SCENARIOS / "start_stop.yaml"
    assert main(["eval", "--database", str(small_store), "--scenarios", str(scenario), "--compare", "baseline",
                 "--json", str(out), "--fps", "30"]) == 0
    text = capsys.readouterr().out
    assert "start_stop" in text and "baseline" in text and "tracking_error_m" in text
    assert text.index("foot_skate_cm_s") < text.index("locked_skate_cm_s") < text.index("tracking_error_m")
    table = json.loads(out.read_text())
    assert set(table) == {"start_stop", "(mean)"}
    for row in (table["start_stop"], table["(mean)"]):
        assert set(row) == {"raw", "baseline", "mm"}
        assert set(METRIC_NAMES) <= set(row["mm"]) and set(METRIC_NAMES) <= set(row["baseline"])
    raw, mm = table["start_stop"]["raw"], table["start_stop"]["mm"]
    assert raw["foot_skate_cm_s"] == mm["raw_foot_skate_cm_s"] and raw["acc_p99_ratio"] == 1.0
    assert table["(mean)"]["mm"]["foot_skate_cm_s"] == mm["foot_skate_cm_s"]  # one scenario: its own mean


def test_baseline_picks_clips_by_speed_and_follows_input(small_db):
    clips = choose_clips(small_db, BaselineController(small_db).settings)
    assert {"idle", "walk", "run"} <= set(clips)
    speed = {k: np.hypot(*c.velocity) for k, c in clips.items()}
    assert speed["idle"] < speed["walk"] < speed["run"]
    b = BaselineController(small_db)
    states = []
    for i in range(120):
        out = b.update(1 / 30, Inputs(stick=(0, 1)) if i >= 30 else Inputs())
        states.append(b.state)
    assert states[10] == "idle" and states[-1] == "run"
    assert np.isfinite(out.global_positions).all()
    assert out.root_position[2] > 2.0  # it moved forward with the run clip's root motion


def test_mm_tracks_better_than_the_baseline(small_db):
    from engine.runtime.character import Character

    sc = ScriptedInput(load_scenario(SCENARIOS / "turns_90.yaml"))
    dts = steps(sc.duration, 30.0)
    mm = compute_metrics(run_scenario(Character(small_db), sc, dts, small_db), small_db)
    base = compute_metrics(run_scenario(BaselineController(small_db), sc, dts, small_db), small_db)
    assert mm["tracking_error_m"] < base["tracking_error_m"]
    assert mm["tracking_error_m"] <= 0.15
