"""`validate` sees what `Engine.load` sees: tags against a graph's manifest (built or not), montage clips
and clip lengths, manifests' files and generated names, graph variables shadowing character inputs, and
it names the checks it had to skip."""

from __future__ import annotations

import json

import pytest

from engine.cli.main import main
from engine.core.errors import GraphError
from engine.graph.validate import validate_graph
from engine.motion.bvh import save_bvh
from engine.motion.synth import generate_clip
from engine.runtime.engine import Engine

MANIFEST = """\
# yaml-language-server: $schema=../schemas/database.schema.json
name: tiny
fps: 30
clips:
  - file: walk.bvh
    tags: {walk: all}
  - generated: idle
    tags: {idle: all}
"""

GRAPH = """\
name: g
database: db.yaml
variables:
  go: {type: bool}
  wave: {type: trigger}
states:
  idle: {match: idle}
  walk: {match: walk}
  waving: {kind: montage, montage: hello}
transitions:
  - {from: idle, to: walk, when: go}
  - {from: walk, to: idle, when: not go}
  - {from: idle, to: waving, trigger: wave}
  - {from: waving, to: idle, on_montage: ended}
montages:
  hello:
    segments: [{clip: wave.bvh}]
    notifies: [{name: hand_up, time: 0.5}]
"""


@pytest.fixture()
def project(tmp_path, monkeypatch):
    root = tmp_path / "project"
    root.mkdir()
    save_bvh(generate_clip("walk_forward", fps=30), root / "walk.bvh")
    save_bvh(generate_clip("idle", fps=30), root / "wave.bvh")
    (root / "db.yaml").write_text(MANIFEST, encoding="utf-8")
    (root / "g.yaml").write_text(GRAPH, encoding="utf-8")
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    return root


def _codes(report):
    return [d.code for d in report.diagnostics]


def test_the_project_validates_clean_and_loads(project):
    assert _codes(validate_graph(project / "g.yaml")) == []
    Engine.load(project / "g.yaml")


def test_tag_typo_is_found_when_the_database_is_an_unbuilt_manifest(project):
    graph = project / "g.yaml"
    graph.write_text(GRAPH.replace("{match: walk}", "{match: wlak}"), encoding="utf-8")
    report = validate_graph(graph)
    assert _codes(report) == ["G003"]
    assert "did you mean 'walk'?" in report.diagnostics[0].hint
    assert report.skipped and any("G012" in s for s in report.skipped)  # frames were not looked at


def test_a_fresh_cached_store_makes_every_check_run(project):
    Engine.load(project / "g.yaml")  # builds and caches the store
    graph = project / "g.yaml"
    graph.write_text(GRAPH.replace("{match: walk}", "{match: \"walk & idle\"}"), encoding="utf-8")
    report = validate_graph(graph)
    assert _codes(report) == ["G012"] and report.skipped == []


def test_typoed_montage_bvh_path_is_located(project):
    graph = project / "g.yaml"
    graph.write_text(GRAPH.replace("clip: wave.bvh", "clip: wvae.bvh"), encoding="utf-8")
    report = validate_graph(graph)
    assert _codes(report) == ["M001"]
    d = report.diagnostics[0]
    assert "no file at" in d.hint and "did you mean 'wave.bvh'?" in d.hint
    assert (d.line, "wvae.bvh" in d.message) == (GRAPH.splitlines().index("    segments: [{clip: wave.bvh}]") + 1, True)
    with pytest.raises(GraphError):
        Engine.load(graph)  # load fails where validate said, with the same located diagnostic


def test_typoed_range_clip_is_found_with_the_built_database(project, capsys):
    graph = project / "g.yaml"
    graph.write_text(GRAPH.replace("clip: wave.bvh", "clip: idel"), encoding="utf-8")
    assert _codes(validate_graph(graph)) == []  # may be a range of the database not built yet...
    assert main(["validate", str(graph)]) == 0
    assert "skipped" in capsys.readouterr().out  # ...and validate says it could not tell
    report = validate_graph(graph, check_graph_database=True)  # --build
    assert _codes(report) == ["M001"] and "did you mean 'idle'?" in report.diagnostics[0].hint
    assert main(["validate", "--build", str(graph)]) == 1


def test_notify_past_the_end_of_a_file_montage(project):
    graph = project / "g.yaml"
    graph.write_text(GRAPH.replace("time: 0.5", "time: 99"), encoding="utf-8")
    report = validate_graph(graph)
    assert _codes(report) == ["M005"] and "99 s, past the montage end" in report.diagnostics[0].message


def test_montage_clip_on_another_skeleton(project):
    from engine.motion.clip import Clip

    walk = generate_clip("walk_forward", fps=30)
    sk = walk.skeleton
    renamed = type(sk)(tuple(n + "_x" for n in sk.names), sk.parents, sk.offsets, sk.end_sites)
    save_bvh(Clip(renamed, walk.fps, walk.local_rotations, walk.local_positions), project / "wave.bvh")
    report = validate_graph(project / "g.yaml", check_graph_database=True)
    assert _codes(report) == ["M016"] and "another skeleton" in report.diagnostics[0].message


@pytest.mark.parametrize("decl, expect", [
    ("gait: {type: enum, values: [walk, jog]}", ["G028"]),
    ("gait: {type: enum, values: [walk, run, sprint]}", []),
    ("gait: {type: float, range: [0, 2]}", []),
    ("stick: {type: float}", ["G028"]),
    ("stick: {type: vec2, max_length: 1.0}", []),
    ("strafe: {type: bool}", []),
    ("desired_velocity: {type: vec2}", ["G028"]),
    ("path: {type: enum, values: [north]}", ["G028"]),
    ("camera_yaw: {type: bool}", ["G028"]),
])
def test_variables_shadowing_character_inputs(project, decl, expect):
    graph = project / "g.yaml"
    graph.write_text(GRAPH.replace("  go: {type: bool}\n", f"  go: {{type: bool}}\n  {decl}\n"), encoding="utf-8")
    report = validate_graph(graph)
    assert _codes(report) == expect
    if expect:
        assert report.diagnostics[0].severity == "warning" and report.diagnostics[0].hint


def test_character_input_names_match_the_runtime():
    import dataclasses

    from engine.graph.known_database import CHARACTER_GAITS, CHARACTER_INPUTS
    from engine.runtime.intent import GAITS, Inputs

    assert CHARACTER_INPUTS == tuple(f.name for f in dataclasses.fields(Inputs))
    assert CHARACTER_GAITS == GAITS


def test_validate_manifest_checks_files_and_generated_names_without_building(project, capsys):
    manifest = project / "db.yaml"
    manifest.write_text(MANIFEST.replace("file: walk.bvh", "file: wakl.bvh").replace("generated: idle",
                                                                                     "generated: idel"),
                        encoding="utf-8")
    assert main(["validate", "--format", "json", str(manifest)]) == 1
    diags = json.loads(capsys.readouterr().out)
    assert [(d["code"], d["line"]) for d in diags] == [("D201", 5), ("D202", 7)]
    assert "did you mean 'idle'?" in diags[1]["hint"]
    assert not (project.parent / "cache").exists()  # nothing was built


def test_without_any_database_the_skipped_checks_are_named(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text(GRAPH.replace("database: db.yaml\n", "").replace("wave.bvh", "wave_range"), encoding="utf-8")
    assert main(["validate", "--format", "json", str(graph)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == []
    assert "note: skipped" in captured.err and "G003" in captured.err and "G025" in captured.err


def test_structure_and_semantic_errors_are_reported_together():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures" / "invalid"))
    from corpus_db import CorpusDatabase
    from engine.graph.validate import validate_graph_text

    text = (
        "variables:\n"
        "  speed: {type: float, range: [0, 10], colour: red}\n"
        "  mode: {type: enum, values: [a, b], default: c}\n"
        "states:\n"
        "  idle: {match: idle, bogus: 1}\n"
        "  walk: {match: \"wlak\"}\n"
        "transitions:\n"
        "  - {from: idle, to: walk, when: \"speed > 0.5\"}\n"
        "  - {from: walk, to: idle, when: \"speed < 0.2\"}\n"
    )
    report = validate_graph_text(text, "g.yaml", database=CorpusDatabase())
    got = [(d.line, d.code) for d in report.diagnostics]
    assert got == [(2, "S001"), (5, "S001"), (3, "G004"), (6, "G003")]
    assert not report.ok and report.index is None  # nothing is compiled from a graph with structure errors
    # a graph whose states cannot be read at all gets its structure errors only, no guesses
    broken = validate_graph_text("states: [idle, walk]\n", "b.yaml")
    assert {d.code for d in broken.diagnostics} <= {"S002", "S003", "S004", "S005", "S006"}
