"""Semantic checks that need more than the corpus shows: databases, enum combinations, includes, stores."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from engine.graph.compile import compile_report, load_graph
from engine.core.errors import GraphError
from engine.graph.validate import validate_graph, validate_graph_text

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures" / "invalid"))
from corpus_db import CorpusDatabase  # noqa: E402


def codes(report) -> list[tuple[str, int]]:
    return [(d.code, d.line) for d in report.diagnostics]


# (the enum is not named `gait`: a `gait` variable reaches the character too, and `airborne` is no gait: G028)
BASE = """\
variables:
  speed: {type: float, range: [0, 10]}
  style: {type: enum, values: [walk, run, airborne]}
states:
  idle: {match: idle, search: {favour_tags: {idel: 0.5}}}
  moving: {match: "{style} & !idle"}
transitions:
  - {from: idle, to: moving, when: "speed > 0.5"}
  - {from: moving, to: idle, when: "speed < 0.2"}
"""


def test_database_checks_every_enum_combination():
    # walk & !idle, run & !idle and airborne & !idle all select frames: only the favour_tags typo remains.
    report = validate_graph_text(BASE, "g.yaml", database=CorpusDatabase())
    assert codes(report) == [("G003", 5)]
    assert report.diagnostics[0].hint == "did you mean 'idle'?"


def test_zero_frames_names_the_combination():
    text = BASE.replace("[walk, run, airborne]", "[walk, crouch]").replace("{idel: 0.5}", "{idle: 0.5}")
    report = validate_graph_text(text, "g.yaml", database=CorpusDatabase())
    assert codes(report) == [("G012", 6)]
    assert "style=crouch" in report.diagnostics[0].message
    assert report.diagnostics[0].col == 19  # the query's opening quote


def test_without_database_no_tag_checks():
    report = validate_graph_text(BASE, "g.yaml")
    assert report.diagnostics == []


def test_graph_database_field_loads_a_store(tmp_path, monkeypatch):
    from engine.graph import validate as v

    loaded = []

    def fake_load(spec, base):
        if spec is None:
            return None, None, None
        loaded.append((spec, base))
        return CorpusDatabase(), str(spec), None

    monkeypatch.setattr(v, "load_database", fake_load)
    (tmp_path / "db.yaml").write_text("clips: []\n")
    (tmp_path / "db.npz").write_bytes(b"")
    path = tmp_path / "g.yaml"
    path.write_text("database: db.yaml\n" + BASE, encoding="utf-8")
    assert codes(validate_graph(path)) == [] and loaded == []  # a manifest: existence only by default
    report = validate_graph(path, check_graph_database=True)
    assert loaded == [("db.yaml", tmp_path)]
    assert [d.code for d in report.diagnostics] == ["G003"]
    path.write_text("database: db.npz\n" + BASE, encoding="utf-8")
    report = validate_graph(path)  # a store is always loaded
    assert loaded[-1] == ("db.npz", tmp_path)
    assert [d.code for d in report.diagnostics] == ["G003"]  # checked against the loaded database


def test_bad_store_is_a_diagnostic(tmp_path):
    (tmp_path / "db.npz").write_bytes(b"not a zip")
    path = tmp_path / "g.yaml"
    path.write_text("database: db.npz\n" + BASE, encoding="utf-8")
    report = validate_graph(path)
    assert [d.code for d in report.diagnostics] == ["G020"] and report.diagnostics[0].line == 1


def test_included_states_keep_their_positions(tmp_path):
    (tmp_path / "states.yaml").write_text("idle: {match: idle}\nwalk: {match: walk, set: {sped: 1}}\n")
    path = tmp_path / "g.yaml"
    path.write_text("variables:\n  speed: {type: float}\nstates: !include states.yaml\ntransitions:\n"
                    "  - {from: idle, to: walk, when: \"speed > 1\"}\n  - {from: walk, to: idle, when: \"speed < 1\"}\n")
    report = validate_graph(path)
    (d,) = report.diagnostics
    assert (d.code, d.file, d.line, d.col) == ("G002", str(tmp_path / "states.yaml"), 2, 27)
    assert d.include_chain == ((str(path), 3, 9),)


def test_load_graph_raises_with_all_diagnostics(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("states:\n  a: {}\ntransitions:\n  - {from: a, to: b}\n  - {from: c, to: a}\n")
    with pytest.raises(GraphError) as info:
        load_graph(path)
    err = info.value
    assert [d.code for d in err.diagnostics] == ["G001", "G001"]
    assert (err.line, err.col) == (4, 19) and "unknown state 'b'" in str(err)


def test_warnings_do_not_block_compiling():
    report = validate_graph_text("states:\n  a: {}\n  b: {}\n", "w.yaml")
    assert [d.code for d in report.diagnostics] == ["G005", "G006"]  # b unreachable, a a trap
    graph = compile_report(report)
    assert graph.diagnostics and graph.state("a").kind == "motion"


@pytest.mark.parametrize("text, code", [
    ("states:\n  a: {set: {v: yes}}\nvariables:\n  v: {type: bool}\n", "G015"),
    ("states:\n  a: {set: {v: [1]}}\nvariables:\n  v: {type: vec2}\n", "G015"),
    ("states:\n  a: {set: {v: 11}}\nvariables:\n  v: {type: int, range: [0, 10]}\n", "G023"),
    ("states:\n  a: {set: {v: 2}}\nvariables:\n  v: {type: enum, values: [x]}\n", "G015"),
    ("states:\n  a: {set: {v: true}}\nvariables:\n  v: {type: trigger}\n", None),
    ("states:\n  a: {initial: b}\n", "G007"),
    ("states:\n  a: {initial: c, states: {b: {}}}\n", "G001"),
    ("states:\n  a: {match: \"walk &\"}\n", "G011"),
    ("states:\n  a: {}\ntransitions:\n  - {from: [\"*\", a], to: a}\n", "G018"),
    ("states:\n  a: {}\n  b: {}\ntransitions:\n  - {from: a, to: b, when: false}\n  - {from: a, to: b}\n"
     "  - {from: b, to: a}\n", "G013"),
])
def test_semantic_codes(text, code):
    report = validate_graph_text(text, "s.yaml")
    assert [d.code for d in report.diagnostics] == ([code] if code else [])


def test_yaml11_word_in_set_gets_the_hint():
    report = validate_graph_text("states:\n  a: {set: {v: on}}\nvariables:\n  v: {type: bool}\n", "s.yaml")
    (d,) = report.diagnostics
    assert "write true or false" in d.hint
