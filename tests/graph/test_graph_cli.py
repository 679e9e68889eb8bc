"""`statematch validate`, `graph` and `schema`: output formats, exit codes, determinism, schema drift."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from engine.cli.cmd_schema import render_schemas
from engine.cli.main import main

REPO = Path(__file__).resolve().parents[2]
CORPUS = REPO / "tests" / "fixtures" / "invalid"

GOOD = """\
# yaml-language-server: $schema=../schemas/graph.schema.json
variables:
  speed: {type: float, range: [0, 10]}
  jump: {type: trigger}
states:
  idle: {match: idle}
  loco:
    initial: walk
    states:
      walk: {match: walk}
      run: {match: run, kind: motion}
    transitions:
      - {from: walk, to: run, when: "speed > 3"}
      - {from: run, to: walk, when: "speed < 2.5"}
  hop: {kind: montage, montage: hop, match: idle}
montages:
  hop: {segments: [{clip: hop_clip, start: 0.0, end: 1.0}]}
transitions:
  - {from: idle, to: loco, when: "speed > 0.1"}
  - {from: loco, to: idle, when: "speed < 0.05"}
  - {from: "*", to: hop, trigger: jump}
  - {from: hop, to: idle, on_montage: ended}
"""

WARN = GOOD.replace("  - {from: hop, to: idle, on_montage: ended}\n", "")


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_validate_clean_exit_0(tmp_path, capsys):
    path = write(tmp_path, "good.yaml", GOOD)
    assert main(["validate", str(path)]) == 0
    assert "1 file checked: no problems" in capsys.readouterr().out


def test_validate_warning_and_strict(tmp_path, capsys):
    path = write(tmp_path, "warn.yaml", WARN)
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "warning[G006]" in out and "1 warning" in out
    assert main(["validate", "--strict", str(path)]) == 1
    assert "error[G006]" in capsys.readouterr().out


def test_validate_json_lists_all_files(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(CORPUS)
    assert main(["validate", "--format", "json", "G001_unknown_target.yaml", "S001_unknown_field.yaml"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert [(d["file"], d["line"], d["col"], d["code"]) for d in data] == [
        ("G001_unknown_target.yaml", 9, 22, "G001"), ("S001_unknown_field.yaml", 6, 10, "S001")]
    assert set(data[0]) >= {"file", "line", "col", "severity", "code", "message", "hint"}


def test_validate_text_snippet(monkeypatch, capsys):
    monkeypatch.chdir(CORPUS)
    assert main(["validate", "G001_unknown_target.yaml"]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "G001_unknown_target.yaml:9:22: error[G001] unknown state 'idel' in `to`"
    assert out[1].strip().startswith("9 |") and out[2].endswith("^^^^")
    assert out[3] == "  hint: did you mean 'idle'?"


def test_validate_github(monkeypatch, capsys):
    monkeypatch.chdir(CORPUS)
    assert main(["validate", "--format", "github", "G006_trap.yaml"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("::warning file=G006_trap.yaml,line=6,col=3,title=G006::state 'walk'")


def test_validate_folder_and_usage_errors(tmp_path, capsys):
    write(tmp_path, "a.yaml", GOOD)
    write(tmp_path, "b.yml", "states: [\n")
    write(tmp_path, "notes.txt", "ignored")
    assert main(["validate", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "2 files checked" in out and "Y001" in out
    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2
    with pytest.raises(SystemExit) as info:
        main(["validate", "--format", "xml", str(tmp_path)])
    assert info.value.code == 2
    assert main(["validate", "--database", str(tmp_path / "nope.npz"), str(tmp_path / "a.yaml")]) == 2


def test_graph_diagrams_deterministic(tmp_path, capsys):
    path = write(tmp_path, "good.yaml", GOOD)
    assert main(["graph", str(path)]) == 0
    first = capsys.readouterr().out
    assert main(["graph", str(path), "--format", "mermaid"]) == 0
    assert capsys.readouterr().out == first
    assert first.splitlines()[0] == "stateDiagram-v2"
    assert "    state loco {" in first and "        walk --> run : speed > 3" in first
    assert "    idle --> hop : any, trigger hop" not in first and "    idle --> hop : any, trigger jump" in first
    assert "    [*] --> idle" in first
    assert main(["graph", str(path), "--format", "dot"]) == 0
    dot = capsys.readouterr().out
    assert dot.startswith('digraph "good" {') and dot.rstrip().endswith("}")
    assert '"walk" -> "run" [label="speed > 3"];' in dot
    assert 'subgraph "cluster_loco"' in dot and '"hop" [label="hop", shape=octagon];' in dot


def test_graph_of_broken_file(monkeypatch, capsys):
    monkeypatch.chdir(CORPUS)
    assert main(["graph", "G001_unknown_target.yaml"]) == 1
    assert "G001" in capsys.readouterr().err
    assert main(["graph", "nothing.yaml"]) == 2


def test_schema_committed_and_current(tmp_path, capsys):
    rendered = render_schemas()
    assert "graph.schema.json" in rendered
    committed = (REPO / "schemas" / "graph.schema.json").read_text(encoding="utf-8")
    assert committed == rendered["graph.schema.json"], "run `statematch schema --out schemas/`"
    assert main(["schema", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "graph.schema.json").read_text(encoding="utf-8") == committed
    assert main(["schema", "--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "graph.schema.json").write_text("{}", encoding="utf-8")
    assert main(["schema", "--out", str(tmp_path), "--check"]) == 1
    schema = json.loads(committed)
    assert schema["additionalProperties"] is False and "states" in schema["required"]
    assert "from" in schema["$defs"]["Transition"]["properties"]


def test_validate_routes_manifests_to_the_database_layer(tmp_path, capsys):
    manifest = write(tmp_path, "db.yaml", "# yaml-language-server: $schema=../schemas/database.schema.json\n"
                     "fsp: 30\nclips:\n  - {generated: walk}\n")
    assert main(["validate", "--format", "json", str(manifest)]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data and data[0]["line"] == 2 and data[0]["col"] == 1 and "fsp" in data[0]["message"]


def test_repository_graph_folders_validate_clean(capsys):
    import os

    if not Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO.parent / "shared" / "data" / "mocap")).is_dir():
        pytest.skip("the shipped manifests and montages read ../shared/data/mocap, which is absent")
    assert main(["validate", str(REPO / "graphs"), str(REPO / "graphs" / "databases")]) == 0
    assert "no problems" in capsys.readouterr().out
