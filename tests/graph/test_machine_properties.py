"""Invariants of the state machine on seeded random graphs and inputs (no exceptions, consistent events)."""

from __future__ import annotations

import random

from engine.graph.compile import compile_report
from engine.graph.machine import StateMachine
from engine.graph.validate import validate_graph_text


def random_graph(rng: random.Random) -> str:
    groups = rng.randint(1, 3)
    lines = ["variables:", "  x: {type: float, range: [0, 10]}", "  g: {type: enum, values: [a, b]}",
             "  t: {type: trigger}", "states:"]
    tops = []
    for k in range(groups):
        kids = [f"s{k}_{i}" for i in range(rng.randint(0, 3))]
        tops.append(f"top{k}")
        if kids:
            lines += [f"  top{k}:", f"    initial: {kids[0]}", "    states:"]
            lines += [f"      {c}: {{set: {{g: {rng.choice('ab')}}}}}" for c in kids]
            lines.append("    transitions:")
            for _ in range(rng.randint(1, 4)):
                src = rng.choice(kids + ["*"])
                lines.append(f"      - {{from: \"{src}\", to: {rng.choice(kids)}, when: \"x > {rng.randint(0, 9)}\"}}")
        else:
            lines.append(f"  top{k}: {{set_on_exit: {{g: {rng.choice('ab')}}}}}")
    lines.append("transitions:")
    for _ in range(rng.randint(1, 6)):
        src = rng.choice(tops + ["*"])
        cond = rng.choice(["when: \"x < 5\"", "trigger: t", "after: 0.1", "when: \"g == 'a'\""])
        lines.append(f"  - {{from: \"{src}\", to: {rng.choice(tops)}, {cond}}}")
    return "\n".join(lines) + "\n"


def test_random_graphs_keep_invariants():
    rng = random.Random(99)
    ran = 0
    for _ in range(40):
        report = validate_graph_text(random_graph(rng), "r.yaml")
        if not report.ok:
            continue
        graph = compile_report(report)
        machine = StateMachine(graph)
        active: list[str] = []
        before: tuple[str, ...] = machine.active
        for _ in range(200):
            inputs = {"x": rng.uniform(0, 10)}
            if rng.random() < 0.1:
                inputs["t"] = True
            result = machine.tick(rng.choice([0.0, 0.01, 0.05, 0.2]), inputs)
            # events replay the active path: exits pop the innermost state, entries push
            for event in result.events:
                if event["type"] == "state_exited":
                    assert active and active[-1] == event["state"]
                    active.pop()
                else:
                    active.append(event["state"])
            assert tuple(active) == result.active == machine.active
            # the active path is a chain of parent -> child
            for parent, child in zip(result.active, result.active[1:]):
                assert graph.state(child).parent == graph.index[parent]
            leaf = graph.state(result.active[-1])
            assert not leaf.children
            assert result.policy.source == leaf.name
            # at most one transition per level and tick: each fires strictly above the previous one
            assert len(result.fired) <= len(before)
            before = result.active
        ran += 1
    assert ran >= 20
