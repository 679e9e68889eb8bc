"""`statematch tune`: beats the defaults on the demo database in a short budget, writes YAML that graphs
and manifests load, runs the same trials on Ray Tune, and scores by the documented objective."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import pytest

from engine.cli.main import main
from engine.distributed import tuned
from engine.distributed.objective import score
from engine.distributed.trials import Target, overlay, scenario_forms
from engine.distributed.tune import tune
from engine.distributed.tune_space import apply, candidates, parameters
from engine.eval.scenario import load_scenario

DEMO = Path(__file__).resolve().parents[2] / "engine" / "data" / "demo"


def _target(db, scenarios):
    from engine.cli.cmd_run import character_settings

    base = character_settings(db)
    return Target(db, None, base, scenario_forms([load_scenario(p) for p in scenarios]), 30.0), base


@pytest.fixture(scope="module")
def tuned_out(demo_store, short_scenarios, tmp_path_factory):
    out = tmp_path_factory.mktemp("tune")
    folder = short_scenarios[0].parent
    assert main(["tune", str(demo_store), "--scenarios", str(folder), "--trials", "6", "--budget-s", "60",
                 "--seed", "0", "--out", str(out)]) == 0
    return out


def test_tune_beats_the_defaults_and_writes_the_trial_table(tuned_out):
    data = json.loads((tuned_out / "trials.json").read_text())
    rows = {r["trial"]: r for r in data["trials"]}
    assert rows[0]["objective"] == 1.0 and rows[0]["feasible"]
    best = rows[data["best"]]
    assert data["best"] != 0 and best["feasible"] and best["objective"] < 1.0
    assert best["objective"] == min(r["objective"] for r in rows.values() if r["feasible"])
    with open(tuned_out / "trials.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows) == 6
    assert {"objective", "feasible", "search.continuing_pose_bias", "weights.trajectory_position",
            "character.inertialization_halflife", "simulation.velocity_halflife"} <= set(table[0])


def test_tuned_yaml_loads_into_a_graph_and_a_manifest(tuned_out, demo_db, tmp_path):
    from engine.database.manifest import load_manifest
    from engine.runtime.engine import Engine

    # `!include` reads only under the including file's folder: the tuned files go beside the graph.
    best = tmp_path / "best"
    shutil.copytree(tuned_out / "best", best)
    data = json.loads((tuned_out / "trials.json").read_text())
    values = next(r for r in data["trials"] if r["trial"] == data["best"])
    graph = tmp_path / "graph.yaml"
    graph.write_text(
        "states:\n"
        "  move:\n    match: \"walk | run\"\n"
        "    search: !include best/search.yaml\n    weights: !include best/weights.yaml\n"
        "  idle:\n    match: idle\n    search: {continuing_pose_bias: -0.02}\n"
        "transitions:\n  - {from: move, to: idle, when: \"length(stick) < 0.1\"}\n"
        "  - {from: idle, to: move, when: \"length(stick) > 0.2\"}\n"
        "variables:\n  stick: {type: vec2}\n", encoding="utf-8")
    engine = Engine.load(graph, database=demo_db)
    move, idle = engine.graph.state("move").settings, engine.graph.state("idle").settings
    assert move["continuing_pose_bias"] == values["search.continuing_pose_bias"]
    assert move["channel_weights"]["trajectory_position"] == values["weights.trajectory_position"]
    assert idle["continuing_pose_bias"] == -0.02 and "selection_threshold" not in idle

    text = (DEMO / "manifest.yaml").read_text(encoding="utf-8")
    manifest = tmp_path / "manifest.yaml"
    manifest.write_text(text.replace("clips:", "features: !include best/features.yaml\nclips:", 1),
                        encoding="utf-8")
    loaded = load_manifest(manifest)
    by_name = {f.channel_name: f for f in loaded.features}
    for channel in demo_db.feature_layout.channels:
        expected = channel.weight * math.sqrt(values[f"weights.{channel.name}"])
        assert by_name[channel.name].weight == pytest.approx(expected, abs=1e-6)

    settings = tuned.load_character_settings(best / "character.yaml")
    assert settings.inertialization_halflife == values["character.inertialization_halflife"]
    assert settings.simulation.rotation_halflife == values["simulation.rotation_halflife"]


def test_the_objective_scores_the_defaults_one_and_rejects_constraint_breaks():
    defaults = {"a": {"foot_skate_cm_s": 2.0, "tracking_error_m": 0.1, "tag_compliance": 100.0,
                      "heading_response_s": None}}
    assert score(defaults, defaults).objective == 1.0
    better = {"a": {**defaults["a"], "foot_skate_cm_s": 1.0}}
    assert score(better, defaults).objective < 1.0
    off_tags = {"a": {**defaults["a"], "foot_skate_cm_s": 0.0, "tag_compliance": 99.0}}
    s = score(off_tags, defaults)
    assert not s.feasible and s.objective == math.inf and "tag compliance" in s.violation
    drifting = {"a": {**defaults["a"], "foot_skate_cm_s": 0.0, "tracking_error_m": 0.2}}
    assert "tracking error" in score(drifting, defaults).violation
    assert score(drifting, defaults, max_tracking_m=0.3).feasible


def test_candidates_are_seeded_and_start_with_the_defaults(demo_db):
    from engine.runtime.settings import CharacterSettings
    from engine.search.settings import SearchSettings

    params = parameters(demo_db, CharacterSettings())
    a, b = candidates(params, 4, seed=3), candidates(params, 4, seed=3)
    assert a == b and a != candidates(params, 4, seed=4)
    character, search = apply(a[0], CharacterSettings())
    assert character == CharacterSettings()
    assert search.model_copy(update={"channel_weights": {}}) == SearchSettings()
    assert all(p.low <= a[1][p.name] <= p.high for p in params)


def test_graph_overlay_keeps_what_a_state_sets_itself(demo_db):
    from engine.runtime.engine import Engine
    from engine.search.settings import SearchSettings

    engine = Engine.load(DEMO / "graph.yaml", database=demo_db)
    tuned_graph = overlay(engine.graph, SearchSettings(continuing_pose_bias=-0.05,
                                                       channel_weights={"trajectory_position": 3.0}))
    assert tuned_graph.state("idle").settings["continuing_pose_bias"] == -0.02  # the state's own
    assert tuned_graph.state("walk").settings["continuing_pose_bias"] == -0.05
    assert tuned_graph.state("run").settings["channel_weights"]["trajectory_position"] == 1.2  # the state's own
    assert tuned_graph.state("walk").settings["channel_weights"]["trajectory_position"] == 3.0


def test_tune_a_graph_target(demo_db, tmp_path, capsys):
    scenario = tmp_path / "wave.yaml"
    scenario.write_text("name: wave\nduration: 3.0\nfps: 30\nkeys:\n  - {t: 0.0, stick: [0, 1]}\n"
                        "  - {t: 1.0, stick: [0, 0], triggers: [wave]}\n", encoding="utf-8")
    store = tmp_path / "demo.npz"
    demo_db.save(store)
    assert main(["tune", str(DEMO / "graph.yaml"), "--database", str(store), "--scenarios", str(scenario),
                 "--trials", "2", "--budget-s", "60", "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "best" / "search.yaml").is_file()
    assert "2 trial(s) run" in capsys.readouterr().out


def test_ray_tune_runs_the_serial_trials(ray_local, demo_db, short_scenarios):
    target, base = _target(demo_db, short_scenarios)
    params = parameters(demo_db, base)
    cands = candidates(params, 3, seed=1)
    serial = tune(target, params, cands, budget_s=120)
    spread = tune(target, params, cands, budget_s=120, workers=2)
    assert [t.index for t in spread.trials] == [0, 1, 2]
    assert [t.metrics for t in spread.trials] == [t.metrics for t in serial.trials]
    assert spread.best.index == serial.best.index


def test_tune_rejects_bad_targets(tmp_path, short_scenarios, capsys):
    odd = tmp_path / "odd.yaml"
    odd.write_text("name: x\n", encoding="utf-8")
    assert main(["tune", str(odd), "--scenarios", str(short_scenarios[0])]) == 1
    assert "neither a gameplay graph" in capsys.readouterr().err


def test_tune_a_manifest_target_builds_it(short_scenarios, tmp_path, capsys):
    assert main(["tune", str(DEMO / "manifest.yaml"), "--scenarios", str(short_scenarios[0]), "--trials", "1",
                 "--budget-s", "30", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "trials.json").read_text())["trials"]
    assert [r["trial"] for r in rows] == [0] and rows[0]["objective"] == 1.0
    assert "defaults 1.0000, best trial 0" in capsys.readouterr().out
