"""Mermaid and DOT output: golden files for graphs/locomotion.yaml (regenerate with `statematch graph`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.graph.diagram import to_dot, to_mermaid
from engine.graph.validate import validate_graph, validate_graph_text

REPO = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "golden"


@pytest.mark.parametrize("fmt, suffix", [("mermaid", "mmd"), ("dot", "dot")])
def test_locomotion_golden(fmt, suffix):
    report = validate_graph(REPO / "graphs" / "locomotion.yaml")
    text = to_mermaid(report.index, "locomotion") if fmt == "mermaid" else to_dot(report.index, "locomotion")
    assert text == (GOLDEN / f"locomotion.{suffix}").read_text(encoding="utf-8"), (
        f"regenerate: statematch graph graphs/locomotion.yaml --format {fmt} > tests/graph/golden/locomotion.{suffix}")


def test_odd_names_and_labels_are_escaped():
    report = validate_graph_text("""
variables:
  x: {type: float}
states:
  "my state": {terminal: true}
  b-2: {}
transitions:
  - {from: b-2, to: "my state", when: "x > 1 and x < 2"}
initial: b-2
""", "odd.yaml")
    assert report.ok, report.diagnostics
    mermaid = to_mermaid(report.index, "odd")
    assert 'state "my state" as my_state' in mermaid and "b_2 --> my_state : x > 1 and x < 2" in mermaid
    assert "my_state --> [*]" in mermaid
    dot = to_dot(report.index, 'a "quoted" name')
    assert dot.startswith('digraph "a \\"quoted\\" name" {')
    assert '"b-2" -> "my state" [label="x > 1 and x < 2"];' in dot
