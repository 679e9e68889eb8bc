"""Scenario runs of the real graphs on the Bandai database (slow): `statematch run --graph`, tag
compliance in every scenario, walk/run input plays only walk/run frames, state-change latency, the
wave montage's events with their frame times, determinism."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from engine.cli.main import main
from engine.core.errors import ScenarioError
from engine.eval.runner import run_graph
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.montage.events import EVENT_TYPES, RANK
from engine.runtime.engine import Engine

REPO = Path(__file__).resolve().parents[2]
GRAPHS = REPO / "graphs"
SCENARIOS = sorted((GRAPHS / "scenarios").glob("*.yaml"))
SEARCH_INTERVAL = 0.1  # CharacterSettings().search_interval

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def locomotion(bandai_db) -> Engine:
    return Engine.load(GRAPHS / "locomotion.yaml", database=bandai_db)


@pytest.fixture(scope="session")
def character(bandai_db) -> Engine:
    return Engine.load(GRAPHS / "character.yaml", database=bandai_db)


def _fits(engine: Engine, path: Path) -> bool:
    """Whether a scenario only asks for what the graph declares (character.yaml has no sprint)."""
    try:
        from engine.eval.scenario import check_against_graph

        check_against_graph(load_scenario(path), engine.graph.variables)
    except ScenarioError:
        return False
    return True


@pytest.mark.parametrize("graph", ["locomotion", "character"])
def test_every_scenario_run_complies_with_its_state(graph, request):
    engine = request.getfixturevalue(graph)
    ran = 0
    for path in SCENARIOS:
        if not _fits(engine, path):
            continue
        for fps in (30.0, 60.0):
            record = run_graph(engine, path, fps=fps)
            outside = np.flatnonzero(~record.in_subset)
            assert not len(outside), f"{path.name} at {fps:g} Hz: frames {outside[:5]} outside {record.state[outside[0]]}"
            ran += 1
    assert ran >= 16


def _state_masks(engine: Engine) -> dict[str, np.ndarray]:
    machine_states = {"walk": "walk | walk-turn-left | walk-turn-right", "run": "run", "sprint": "dash",
                      "idle": "idle & !airborne"}
    return {name: engine.db.frame_mask(query) for name, query in machine_states.items()}


def test_walking_input_plays_walk_frames_and_running_input_run_frames(locomotion):
    path = GRAPHS / "scenarios" / "walk_run_changes.yaml"
    record = run_graph(locomotion, path, fps=30.0)
    script = ScriptedInput(load_scenario(path))
    masks = _state_masks(locomotion)
    gait_keys = [(k.t, k.gait) for k in script.keys if k.gait is not None]
    changes = [t for t, _ in gait_keys[1:]]
    checked = Counter()
    for i, t in enumerate(record.t):
        sample = script.at(t - 0.5 / 30.0)  # what the step saw
        moving = np.hypot(*sample.inputs.stick) > 0.5
        settled = all(not (c <= t < c + SEARCH_INTERVAL) for c in changes)
        if moving and settled and t > 1.0:
            gait = sample.inputs.gait
            state = {"walk": "walk", "run": "run", "sprint": "sprint"}[gait]
            assert record.state[i] == state and masks[state][record.db_frame[i]], (i, t, gait)
            checked[gait] += 1
    assert checked["walk"] > 150 and checked["run"] > 60 and checked["sprint"] > 60
    # the plain `walk` tag: share of the walk state's frames outside the turn clips
    walk_frames = record.db_frame[np.asarray(record.state) == "walk"]
    assert locomotion.db.frame_mask("walk")[walk_frames].mean() > 0.5


def _latencies(record, script, masks, change_times, target_state) -> list[float]:
    out = []
    for tc in change_times:
        after = np.flatnonzero((record.t > tc) & (np.asarray(record.state) == target_state))
        first = next(i for i in after if masks[target_state][record.db_frame[i]])
        out.append(float(record.t[first] - tc))
    return out


def test_state_change_latency_within_one_search_interval(locomotion):
    path = GRAPHS / "scenarios" / "walk_run_changes.yaml"
    script = ScriptedInput(load_scenario(path))
    masks = _state_masks(locomotion)
    for fps in (30.0, 60.0):
        record = run_graph(locomotion, path, fps=fps)
        gait_keys = [(k.t, k.gait) for k in script.keys if k.gait is not None][1:]
        latencies = []
        for t, gait in gait_keys:
            latencies += _latencies(record, script, masks, [t], gait)
        # start: the moment the stick passes the `start` guard (length > 0.2)
        grid = np.arange(0.0, 2.0, 1e-3)
        pushed = next(t for t in grid if np.hypot(*script.at(t).inputs.stick) > 0.2)
        latencies += _latencies(record, script, masks, [pushed], "walk")
        assert len(latencies) == 5 and max(latencies) <= SEARCH_INTERVAL + 1e-9, latencies


def test_graph_runs_are_deterministic(locomotion):
    path = GRAPHS / "scenarios" / "random_60s.yaml"
    a = run_graph(locomotion, path, fps=30.0)
    b = run_graph(locomotion, path, fps=30.0)
    assert np.array_equal(a.global_positions, b.global_positions) and a.state == b.state
    assert np.array_equal(a.db_frame, b.db_frame)
    assert json.dumps(a.events, default=float) == json.dumps(b.events, default=float)


def test_walk_wave_stop_cli_lists_the_montage_events(bandai_store, tmp_path, capsys):
    out = tmp_path / "wave"
    assert main(["run", "--graph", str(GRAPHS / "character.yaml"), "--database", str(bandai_store),
                 "--scenario", str(GRAPHS / "scenarios" / "walk_wave_stop.yaml"), "--out", str(out)]) == 0
    assert "walk_wave_stop" in capsys.readouterr().out
    events = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        t = frames["t"]
        states = frames["state"].tolist()
    dt = 1.0 / 60.0
    montage = [e for e in events if e["type"] in EVENT_TYPES]
    assert [e["type"] for e in montage] == ["notify", "montage_blending_out", "montage_ended"]
    for e in montage:
        assert {"t", "frame", "type", "montage", "slot", "name"} <= set(e)
        assert e["montage"] == "wave" and e["slot"] == "UpperBody"
        assert e["t"] == pytest.approx(t[e["frame"]] - dt + e["offset"])  # the frame's start + offset
        if e["type"].startswith("montage_"):
            assert e["interrupted"] is False
    for frame in {e["frame"] for e in montage}:
        ranks = [RANK[e["type"]] for e in montage if e["frame"] == frame]
        assert ranks == sorted(ranks)
    begins = Counter((e["instance"], e["name"]) for e in montage if e["type"] == "notify_begin")
    ends = Counter((e["instance"], e["name"]) for e in montage if e["type"] == "notify_end")
    assert begins == ends  # exactly one notify_end per notify_begin
    entered = next(e for e in events if e["type"] == "state_entered" and e["state"] == "waving")
    notify, blending_out, ended = montage
    assert entered["t"] == pytest.approx(2.5 + dt)  # the trigger's step
    assert notify["name"] == "hand_up" and notify["t"] - entered["t"] == pytest.approx(0.6, abs=dt + 1e-6)
    assert ended["t"] - blending_out["t"] == pytest.approx(0.35, abs=dt + 1e-6)  # the wave's blend-out time
    # the legs keep walking under the wave, the machine leaves `waving` on blend-out, walks on, and stops
    waving = [i for i, s in enumerate(states) if s == "waving"]
    assert waving[0] == entered["frame"] and states[waving[-1] + 1] in ("idle", "walk")
    assert blending_out["frame"] == waving[-1]
    assert "walk" in states[waving[-1] + 1:] and states[-1] == "idle"
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["tag_compliance"] == 100.0
