"""Fuzzing `validate`: random and mutated YAML only ever produce diagnostics, never an exception."""

from __future__ import annotations

import random
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.core.diagnostics import Diagnostic, render_github, render_json, render_text
from engine.graph.validate import validate_graph_text

GRAPHS = Path(__file__).resolve().parents[2] / "graphs"
CORPUS = Path(__file__).resolve().parents[1] / "fixtures" / "invalid"

SEED_TEXT = """\
variables:
  speed: {type: float, range: [0, 10], damping: 0.1}
  gait: {type: enum, values: [walk, run]}
  jump: {type: trigger}
  move: {type: vec2}
states:
  idle: {match: idle, set: {gait: walk}}
  loco:
    match: "{gait} & !crouch"
    initial: walk
    states:
      walk: {search: {continuing_pose_bias: -0.02}}
      run: {weights: {trajectory_position: 2}}
    transitions:
      - {from: walk, to: run, when: "speed > 3 and length(move) > 0.5"}
      - {from: run, to: walk, when: "speed < 2.5"}
transitions:
  - {from: idle, to: loco, when: "speed > 0.1"}
  - {from: "*", to: idle, trigger: jump, after: 0.2}
"""

TOKENS = ["states:", "variables:", "transitions:", "- ", "{", "}", "[", "]", ": ", "from:", "to:", "when:",
          "kind: montage", "kind: motion", "initial:", "match:", "\"*\"", "on", "yes", "~", "1e-3", "&a", "*a",
          "<<:", "!include x.yaml", "!!python/object", "'", "\"", "\t", "\n", "  ", "speed > ", "(", ")", "and",
          "not", "__import__", "type: float", "type: enum", "values: [a, b]", "range: [5, 1]", ",", "#", "%",
          "\x00", "\ufeff", "---", "...", "? ", "|", ">"]


def _check(text: str) -> None:
    report = validate_graph_text(text, "fuzz.yaml")
    assert all(isinstance(d, Diagnostic) for d in report.diagnostics)
    # Every rendering works on whatever came out.
    render_text(report.diagnostics, report.sources)
    render_json(report.diagnostics)
    render_github(report.diagnostics)
    for d in report.diagnostics:
        assert d.line >= 1 and d.col >= 1 and d.code and d.message


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(TOKENS), max_size=40))
def test_token_soup(tokens):
    _check("".join(tokens))


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=200))
def test_random_text(text):
    _check(text)


def _mutations(text: str, rng: random.Random, count: int) -> list[str]:
    out = []
    lines = text.splitlines(keepends=True)
    for _ in range(count):
        kind = rng.randrange(6)
        mutated = list(lines)
        i = rng.randrange(len(mutated))
        if kind == 0:
            del mutated[i]
        elif kind == 1:
            mutated.insert(i, rng.choice(mutated))
        elif kind == 2:
            line = mutated[i]
            j = rng.randrange(len(line) + 1)
            mutated[i] = line[:j] + rng.choice(TOKENS) + line[j:]
        elif kind == 3:
            line = mutated[i]
            if len(line) > 1:
                j = rng.randrange(len(line) - 1)
                mutated[i] = line[:j] + line[j + 1:]
        elif kind == 4:
            mutated[i] = mutated[i].replace("  ", " ", 1) if rng.random() < 0.5 else "  " + mutated[i]
        else:
            a, b = rng.randrange(len(mutated)), rng.randrange(len(mutated))
            mutated[a], mutated[b] = mutated[b], mutated[a]
        out.append("".join(mutated))
    return out


def test_mutated_graphs():
    rng = random.Random(1234)
    seeds = [SEED_TEXT] + [p.read_text(encoding="utf-8") for p in sorted(GRAPHS.glob("*.yaml"))]
    seeds += [p.read_text(encoding="utf-8") for p in sorted(CORPUS.glob("[GS]*.yaml"))][:20]
    for seed in seeds:
        for text in _mutations(seed, rng, 40):
            _check(text)


def test_seed_is_valid():
    report = validate_graph_text(SEED_TEXT, "seed.yaml")
    assert report.ok, report.diagnostics
