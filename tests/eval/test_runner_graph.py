"""run_graph / `statematch run --graph` on the generated demo database (no ../shared needed): states,
machine and montage events with their frame times, tag compliance, triggers, located scenario errors."""

from __future__ import annotations

import json
from collections import Counter
from itertools import groupby
from pathlib import Path

import numpy as np
import pytest

from engine.cli.main import main
from engine.core.errors import ScenarioError
from engine.eval.runner import run_graph, write_run
from engine.eval.scenario import parse_scenario, ScriptedInput
from engine.montage.events import EVENT_TYPES, RANK
from engine.runtime.character import Character
from engine.runtime.engine import Engine
from engine.runtime.player import subset_run_ends
from engine.search import MatchPolicy, SearchSettings
from engine.viz.demo_database import demo_database

GRAPH = """\
database: demo.npz
variables:
  stick: {type: vec2, max_length: 1.0}
  gait: {type: enum, values: [walk, run], default: walk}
  strafe: {type: bool}
  wave: {type: trigger, expires: 0.5}
  speed: {type: float, default: 0.0}
montages:
  greet:
    segments: [{clip: wave, start: 0.0, end: 1.5}]
    slot: UpperBody
    blend_in: {time: 0.2}
    blend_out: {time: 0.3}
    notifies: [{name: hand_up, time: 0.5}]
    notify_states: [{name: hand_window, begin: 0.3, end: 0.9}]
initial: idle
states:
  idle: {match: "idle & !airborne"}
  moving:
    initial: walk
    states:
      walk: {match: "walk & forward"}
      run: {match: "run & forward"}
    transitions:
      - {from: "*", to: run, when: "gait == 'run'"}
      - {from: "*", to: walk, when: "gait == 'walk'"}
  waving:
    kind: montage
    montage: greet
    match: "walk & forward"
transitions:
  - {name: start, from: idle, to: moving, when: "length(stick) > 0.2"}
  - {name: stop, from: moving, to: idle, when: "length(stick) < 0.1", after: 0.15}
  - {name: wave, from: moving, to: waving, trigger: wave}
  - {name: waved, from: waving, to: moving, on_montage: blending_out}
"""

SCENARIO = """\
name: demo_walk_wave_stop
duration: 7.0
fps: 30
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 1.5, triggers: [wave]}
  - {t: 3.5, gait: run}
  - {t: 5.0, gait: walk}
  - {t: 6.0, stick: [0, 1]}
  - {t: 6.2, stick: [0, 0]}
"""


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("graph_run")
    demo_database(cache=False).db.save(root / "demo.npz")
    (root / "g.yaml").write_text(GRAPH, encoding="utf-8")
    (root / "s.yaml").write_text(SCENARIO, encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def engine(project) -> Engine:
    return Engine.load(project / "g.yaml")


@pytest.fixture(scope="module")
def record(engine, project):
    return run_graph(engine, project / "s.yaml")


def test_states_follow_the_scenario_and_comply(record, engine):
    states = [k for k, _ in groupby(record.state)]
    assert states == ["idle", "walk", "waving", "walk", "run", "walk", "idle"]
    assert record.in_subset.all()  # tag compliance 100 %, every frame in its state's subset
    db = engine.db
    for state, query in (("walk", "walk & forward"), ("run", "run & forward"), ("idle", "idle & !airborne")):
        frames = record.db_frame[np.asarray(record.state) == state]
        assert len(frames) and db.frame_mask(query)[frames].all()
    t = record.t
    first_run = int(np.flatnonzero(np.asarray(record.state) == "run")[0])
    assert t[first_run] - 3.5 <= 0.1 and db.frame_mask("run")[record.db_frame[first_run]]  # within a search interval


def test_events_carry_frame_times(record):
    dt = 1.0 / 30.0
    events = record.events
    kinds = Counter(e["type"] for e in events)
    assert kinds["state_entered"] >= 6 and kinds["search"] > 0 and kinds["jump"] > 0
    montage = [e for e in events if e["type"] in EVENT_TYPES]
    assert [e["type"] for e in montage] == ["notify_begin", "notify", "notify_end", "montage_blending_out",
                                            "montage_ended"]
    for e in montage:
        assert e["montage"] == "greet" and e["slot"] == "UpperBody" and e["name"]
        start = record.t[e["frame"]] - dt
        assert e["t"] == pytest.approx(start + e["offset"]) and start - 1e-9 <= e["t"] <= record.t[e["frame"]] + 1e-9
    begin = next(e for e in montage if e["type"] == "notify_begin")
    notify = next(e for e in montage if e["type"] == "notify")
    end = next(e for e in montage if e["type"] == "notify_end")
    entered = next(e for e in events if e["type"] == "state_entered" and e["state"] == "waving")
    assert begin["t"] - entered["t"] == pytest.approx(0.3, abs=dt + 1e-6)  # montage seconds = run seconds
    assert notify["t"] - entered["t"] == pytest.approx(0.5, abs=dt + 1e-6)
    assert end["reason"] == "ended" and end["name"] == begin["name"] == "hand_window"
    assert all("interrupted" in e for e in montage if e["type"].startswith("montage_"))
    # within one frame montage events keep the documented type order
    for frame in {e["frame"] for e in montage}:
        ranks = [RANK[e["type"]] for e in montage if e["frame"] == frame]
        assert ranks == sorted(ranks)
    triggered = next(e for e in events if e["type"] == "state_exited" and e.get("transition") == "wave")
    assert triggered["frame"] == 45  # the step [1.5, 1.533) holds the trigger's time


def test_run_is_deterministic(engine, project, record):
    again = run_graph(engine, project / "s.yaml")
    for name in ("global_positions", "db_frame", "root_positions", "searched", "jumped"):
        assert np.array_equal(getattr(record, name), getattr(again, name))
    assert again.state == record.state
    assert json.dumps(again.events, default=float) == json.dumps(record.events, default=float)


def test_cli_graph_run_writes_the_run_directory(project, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--graph", str(project / "g.yaml"), "--scenario", str(project / "s.yaml"),
                 "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"frames.npz", "events.jsonl", "metrics.json", "motion.bvh"}
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        assert "waving" in set(frames["state"].tolist()) and len(frames["state"]) == len(frames["t"]) == 210
    lines = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert all({"t", "frame", "type"} <= set(e) for e in lines)
    assert [e["state"] for e in lines if e["type"] == "state_entered"][:2] == ["idle", "moving"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["tag_compliance"] == 100.0 and metrics["montage_events"] == 5
    assert "demo_walk_wave_stop" in capsys.readouterr().out


def test_cli_needs_a_graph_or_a_database(project, tmp_path, capsys):
    assert main(["run", "--scenario", str(project / "s.yaml"), "--out", str(tmp_path / "x")]) == 2
    assert "one of --graph GRAPH or --database DB is required" in capsys.readouterr().err
    # --database overrides the graph's own
    assert main(["run", "--graph", str(project / "g.yaml"), "--database", str(project / "demo.npz"),
                 "--scenario", str(project / "s.yaml"), "--out", str(tmp_path / "y"), "--fps", "20"]) == 0
    assert len(np.load(tmp_path / "y" / "frames.npz")["t"]) == 140


def test_write_run_from_the_record_alone(record, tmp_path):
    out = write_run(record, tmp_path / "r")
    assert (out / "motion.bvh").read_text().count("\n") > len(record.t)
    with np.load(out / "frames.npz") as frames:
        assert frames["state"].tolist() == list(record.state)


@pytest.mark.parametrize("key, message, at", [
    ("{t: 1.0, variables: {sped: 2.0}}", "unknown variable 'sped'", "sped"),
    ("{t: 1.0, variables: {wave: true}}", "is a trigger", "true"),
    ("{t: 1.0, triggers: [wav]}", "unknown trigger 'wav'", "wav"),
    ("{t: 1.0, triggers: [strafe]}", "not a trigger", "strafe"),
    ("{t: 1.0, gait: sprint}", "'sprint' is not a value of enum 'gait'", "sprint"),
    ("{t: 1.0, variables: {speed: fast}}", "is a float variable", "fast"),
])
def test_scenario_errors_are_located(engine, tmp_path, key, message, at):
    path = tmp_path / "bad.yaml"
    line = f"  - {key}"
    col = line.index(at) + 1
    path.write_text(f"duration: 2.0\nkeys:\n  - {{t: 0.0, stick: [0, 1]}}\n{line}\n", encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        run_graph(engine, path)
    err = info.value
    assert message in str(err) and err.path == str(path) and err.line == 4 and err.col == col
    if "sped" in key or "wav]" in key:
        assert "did you mean" in (err.hint or "")


def test_triggers_fire_once_and_vec2_variables_interpolate():
    script = ScriptedInput(parse_scenario(
        "duration: 2\nkeys:\n  - {t: 0.0, variables: {aim: [0, 0]}}\n  - {t: 0.5, triggers: [a, b]}\n"
        "  - {t: 1.0, variables: {aim: [1, -1]}, triggers: [a]}\n"))
    assert script.triggers_between(0.0, 0.5) == ()
    assert script.triggers_between(0.5, 0.6) == ("a", "b")
    assert script.triggers_between(0.0, 2.0) == ("a", "b", "a")
    assert script.at(0.75).variables["aim"] == pytest.approx((0.75, -0.75))  # its own track: keys at 0 and 1 s


def test_subset_run_ends():
    mask = np.array([1, 1, 0, 1, 1, 1, 1, 0, 1], dtype=bool)
    ends = subset_run_ends(np.array([[0, 5], [5, 9]]), mask)
    assert ends.tolist() == [1, 1, -1, 4, 4, 6, 6, -1, 8]


def test_character_never_plays_out_of_a_short_subset(engine):
    """A subset of short runs (the standing ends of starts and stops): the player searches before leaving
    a run and holds its last frame rather than play on out of the subset."""
    db = engine.db
    query = "idle & (start | stop)"
    mask = db.frame_mask(query)
    # a strong continuing-pose bias keeps playing the current run to its end instead of jumping early
    character = Character(db, policy=MatchPolicy(tags=query, settings=SearchSettings(continuing_pose_bias=-1e3)))
    reasons = Counter()
    for _ in range(240):
        out = character.update(1 / 30, {"stick": (0.0, 0.0)})
        assert mask[out.db_frame]
        reasons.update(e["reason"] for e in out.events if e["type"] == "search")
    assert reasons["subset_end"] > 0  # the runs are shorter than the 8 s played: leaving one was averted


def test_run_graph_from_a_path_and_a_loaded_scenario(project, engine, record):
    scenario = parse_scenario(SCENARIO, "inline")
    from_path = run_graph(project / "g.yaml", scenario, fps=30, database=engine.db)
    assert from_path.name == "demo_walk_wave_stop" and from_path.state == record.state
    assert np.array_equal(from_path.db_frame, record.db_frame)
    assert len(run_graph(engine, scenario, fps=10).t) == 70
    with pytest.raises(ScenarioError):
        run_graph(engine, scenario, database=engine.db)  # the engine already has its database
    with pytest.raises(ScenarioError):
        run_graph(engine, scenario, fps=0)
