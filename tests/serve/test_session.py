"""PlaySession without a browser: bindings from the graph's variables, hot reload keeping the character's
place and state, the old graph running on through a broken edit, inputs ignored when unknown."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.graph.validate import validate_graph
from engine.serve.bindings import apply_overrides, derive_bindings, inputs_from_controls, load_bindings
from engine.serve.session import PlaySession

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = [ROOT / "engine" / "data" / "demo" / "graph.yaml", ROOT / "graphs" / "locomotion.yaml",
           ROOT / "graphs" / "character.yaml"]

MANIFEST = """\
name: tiny_session
clips:
  - {generated: idle, tags: {stand: all}}
  - {generated: walk_forward, tags: {walk: all}}
"""

GRAPH = """\
database: tiny.yaml
variables:
  go: {type: bool}
  mood: {type: enum, values: [calm, busy]}
  hop: {type: trigger}
  level: {type: float, range: [0, 2]}
  count: {type: int, range: [0, 2]}
  seen: {type: bool}
states:
  idle: {match: stand, set: {seen: true}}
  moving: {match: walk}
transitions:
  - {from: idle, to: moving, when: go}
  - {from: moving, to: idle, when: not go}
"""


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_graph_gets_bindings_without_clashes(path):
    graph = validate_graph(path).graph
    b = derive_bindings(graph)
    assert b.items[0].kind == "stick" and b.items[0].input == "stick"
    keys = [k for item in b.items[1:] for k in item.keys]
    assert len(keys) == len(set(keys)) and all(keys)  # every other input has its own key
    written = {"has_waved", "hand_up"}
    assert not written & {item.input for item in b.items}  # variables the graph writes are not inputs


def test_bindings_by_type_and_overrides(tmp_path):
    (tmp_path / "g.yaml").write_text(GRAPH, encoding="utf-8")
    graph = validate_graph(tmp_path / "g.yaml").graph
    b = derive_bindings(graph)
    kinds = {item.input: item.kind for item in b.items}
    assert kinds == {"stick": "stick", "hop": "press", "go": "hold", "mood": "cycle", "level": "hold",
                     "count": "step"}
    assert b.get("hop").keys == ("space",) and b.get("hop").buttons == ("button0",)
    assert b.get("level").keys == ("v",)  # l (a look key) and e (camera turn) are reserved
    state: dict = {}
    got = inputs_from_controls(b, held={"g", "v"}, pressed={"space", "m", "c"}, stick=(0.0, 1.0), state=state)
    assert got == {"stick": (0.0, 1.0), "hop": True, "go": True, "mood": "busy", "level": 2.0, "count": 1}
    got = inputs_from_controls(b, held=set(), pressed={"m", "c", "c"}, state=state)
    assert got["mood"] == "calm" and got["count"] == 2 and got["go"] is False and got["level"] == 0.0
    moved = apply_overrides(b, {"keys": {"x": "go"}, "gamepad": {"button5": "hop"}})
    assert moved.get("go").keys == ("x",) and moved.get("hop").buttons == ("button5",)
    with pytest.raises(StatematchError, match="unknown input 'og'"):
        apply_overrides(b, {"keys": {"x": "og"}})
    (tmp_path / "keys.yaml").write_text("keys: {z: go}\ngamepad: {button9: go}\n", encoding="utf-8")
    with pytest.raises(StatematchError, match="unknown gamepad control 'button9'"):
        load_bindings(graph, tmp_path / "keys.yaml")


def test_reload_keeps_place_state_and_variables(tmp_path):
    (tmp_path / "tiny.yaml").write_text(MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(GRAPH, encoding="utf-8")
    s = PlaySession(tmp_path / "g.yaml", cache_dir=tmp_path / "cache")
    assert s.version == 1 and s.state == "idle"
    s.set_inputs({"go": True, "stick": [0.0, 1.0], "mood": "busy", "nonsense": 3})
    for _ in range(45):
        frame = s.step()
    assert s.state == "moving" and frame["state"] == "moving"
    place = np.array(frame["root"])
    assert np.linalg.norm(place[[0, 2]]) > 0.3  # it walked
    assert not s.files_changed()
    (tmp_path / "g.yaml").write_text(GRAPH.replace("idle:", "rest:").replace("from: idle", "from: rest")
                                     .replace("to: idle", "to: rest"), encoding="utf-8")
    assert s.files_changed()
    assert s.commit(s.prepare()) and s.version == 2
    assert s.state == "moving" and s.hero.machine.values["mood"] == "busy"
    frame = s.step()
    assert np.linalg.norm(np.array(frame["root"]) - place) < 0.2  # it goes on from where it was
    # A broken edit: diagnostics, no switch; the running graph keeps stepping.
    (tmp_path / "g.yaml").write_text(GRAPH.replace("match: walk", "match: walk &"), encoding="utf-8")
    assert s.files_changed() and not s.commit(s.prepare())
    assert s.version == 2 and any(d["code"] == "G011" for d in s.diagnostics)
    assert all(d["where"].startswith(str(tmp_path / "g.yaml") + ":") for d in s.diagnostics)
    assert s.step() is not None and s.status()["graph_version"] == 2
    # Triggers are pulses: one step sees them.
    s.set_inputs({"hop": True})
    assert "hop" in s._pulses
    s.step()
    assert not s._pulses


def test_a_graph_broken_at_start_serves_diagnostics_and_recovers(tmp_path):
    (tmp_path / "tiny.yaml").write_text(MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(GRAPH.replace("type: bool}", "type: boool}", 1), encoding="utf-8")
    s = PlaySession(tmp_path / "g.yaml", cache_dir=tmp_path / "cache")
    assert s.version == 0 and s.state == "" and s.step() is None
    assert s.status()["diagnostics"][0]["line"] == 3
    (tmp_path / "g.yaml").write_text(GRAPH, encoding="utf-8")
    assert s.commit(s.prepare()) and s.version == 1 and s.step()["state"] == "idle"


def test_search_frames_carry_the_details_and_the_chosen_pose(tmp_path):
    (tmp_path / "tiny.yaml").write_text(MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(GRAPH, encoding="utf-8")
    s = PlaySession(tmp_path / "g.yaml", cache_dir=tmp_path / "cache")
    s.set_inputs({"go": True, "stick": [0.0, 1.0]})
    found = []
    for _ in range(40):
        frame = s.step()
        if "search" in frame:
            found.append(frame)
    assert len(found) >= 3
    frame = found[-1]
    summary = frame["search"]
    event = next(e for e in frame["events"] if e["type"] == "search")
    assert event["clip"] == summary["clip"] in s.engine.db.range_names and event["reason"] == summary["reason"]
    assert set(summary["channel_costs"]) == set(s.engine.db.feature_layout.names())
    ghost = np.array(summary["ghost"]).reshape(-1, 3)
    shown = np.array(frame["positions"]).reshape(-1, 3)
    assert ghost.shape == shown.shape
    # The chosen pose stands where the character stands (same place to within a stride).
    assert np.linalg.norm(ghost.mean(axis=0)[[0, 2]] - shown.mean(axis=0)[[0, 2]]) < 0.5
