"""State-machine tick speed: µs per `StateMachine.tick` on a 20-state / 40-transition graph.

    python benchmarks/graph.py [--ticks 20000] [--json OUT]

The graph (generated here) has 4 group states of 4 nested states each (20 states), guards
over floats, an enum, a vec2 and a trigger, and any-state edges; inputs change every tick (seeded).
Peers measured in the same run: a hand-written Python loop over the same transitions with hand-written
lambda guards (no validation, no events, no policy), and the bare cost of copying the inputs into a dict.
Goal (issue 6): <= 20 µs per tick.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from engine.graph.compile import compile_report  # noqa: E402
from engine.graph.machine import StateMachine  # noqa: E402
from engine.graph.validate import validate_graph_text  # noqa: E402

GROUPS = 4
CHILDREN = 4


def graph_text() -> str:
    """YAML of the benchmark graph: 20 states, 40 transitions."""
    lines = [
        "variables:",
        "  x: {type: float, range: [0, 10]}",
        "  y: {type: float, range: [0, 10]}",
        "  g: {type: enum, values: [a, b, c, d]}",
        "  v: {type: vec2, max_length: 1.0}",
        "  t: {type: trigger}",
        "states:",
    ]
    enum = "abcd"
    for k in range(GROUPS):
        lines += [f"  group{k}:", f"    match: \"tag{k} & !excluded\"", f"    initial: s{k}_0", "    states:"]
        for i in range(CHILDREN):
            lines.append(f"      s{k}_{i}: {{match: \"tag{k}_{i} | {{g}}\"}}")
        lines.append("    transitions:")
        for i in range(CHILDREN):  # ring of 4 + 2 any-state edges = 6 per group
            lines.append(f"      - {{from: s{k}_{i}, to: s{k}_{(i + 1) % CHILDREN}, "
                         f"when: \"x > {2 * i + 1} and g == '{enum[i]}'\"}}")
        lines.append(f"      - {{from: \"*\", to: s{k}_0, when: \"length(v) < 0.1 and y > 8\"}}")
        lines.append(f"      - {{from: \"*\", to: s{k}_2, when: \"v.x > 0.7 and y < 2\"}}")
    lines.append("transitions:")
    tops = [f"group{k}" for k in range(GROUPS)]
    for n, name in enumerate(tops):  # 4 per group = 16 top-level
        lines.append(f"  - {{from: {name}, to: {tops[(n + 1) % GROUPS]}, when: \"y > {n + 5.5} and x < 5\"}}")
        lines.append(f"  - {{from: {name}, to: {tops[(n + 2) % GROUPS]}, when: \"abs(x - y) > 7\", after: 0.2}}")
        lines.append(f"  - {{from: {name}, to: {tops[(n + 3) % GROUPS]}, trigger: t}}")
        lines.append(f"  - {{from: {name}, to: {tops[(n + 3) % GROUPS]}, when: \"g == 'd' and y > 9.5\"}}")
    return "\n".join(lines) + "\n"


def make_inputs(ticks: int, seed: int = 7) -> list[dict]:
    rng = random.Random(seed)
    x = y = 5.0
    out = []
    for i in range(ticks):
        x = min(max(x + rng.uniform(-1, 1), 0.0), 10.0)
        y = min(max(y + rng.uniform(-1, 1), 0.0), 10.0)
        frame = {"x": x, "y": y, "v": (rng.uniform(-1, 1), rng.uniform(-1, 1))}
        if i % 7 == 0:
            frame["g"] = "abcd"[rng.randrange(4)]
        if i % 50 == 0:
            frame["t"] = True
        out.append(frame)
    return out


def hand_written(inputs: list[dict], dt: float) -> int:
    """The same transitions as plain Python (guards as hand-written lambdas); returns transitions fired."""
    import math

    rings = {}
    for k in range(GROUPS):
        for i in range(CHILDREN):
            c = 2 * i + 1
            e = "abcd"[i]
            rings[f"s{k}_{i}"] = [(f"s{k}_{(i + 1) % CHILDREN}", lambda v, c=c, e=e: v["x"] > c and v["g"] == e),
                                  (f"s{k}_0", lambda v: math.hypot(*v["v"]) < 0.1 and v["y"] > 8),
                                  (f"s{k}_2", lambda v: v["v"][0] > 0.7 and v["y"] < 2)]
    tops = [f"group{k}" for k in range(GROUPS)]
    top_edges = {}
    for n, name in enumerate(tops):
        c = n + 5.5
        top_edges[name] = [(tops[(n + 1) % GROUPS], lambda v, c=c: v["y"] > c and v["x"] < 5, 0.0),
                           (tops[(n + 2) % GROUPS], lambda v: abs(v["x"] - v["y"]) > 7, 0.2),
                           (tops[(n + 3) % GROUPS], lambda v: v["t"], 0.0),
                           (tops[(n + 3) % GROUPS], lambda v: v["g"] == "d" and v["y"] > 9.5, 0.0)]
    values = {"x": 0.0, "y": 0.0, "g": "a", "v": (0.0, 0.0), "t": False}
    top, inner, t_top = "group0", "s0_0", 0.0
    fired = 0
    for frame in inputs:
        values.update(frame)
        t_top += dt
        for target, guard in rings[inner]:
            if target != inner and guard(values):
                inner = target
                fired += 1
                break
        for target, guard, after in top_edges[top]:
            if t_top >= after and guard(values):
                top, t_top = target, 0.0
                inner = f"s{target[5:]}_0"
                values["t"] = False
                fired += 1
                break
    return fired


def timed(fn, repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000, help="ticks per timed run (default 20000)")
    parser.add_argument("--json", metavar="OUT", help="write the figures as JSON here")
    args = parser.parse_args(argv)
    report = validate_graph_text(graph_text(), "benchmark.yaml")
    if not report.ok:
        print("benchmark graph does not validate:", [d.message for d in report.diagnostics], file=sys.stderr)
        return 1
    graph = compile_report(report)
    transitions = sum(len(v) for v in graph.levels.values())
    inputs = make_inputs(args.ticks)
    dt = 1.0 / 60.0

    def run_machine() -> None:
        machine = StateMachine(graph)
        for frame in inputs:
            machine.tick(dt, frame)

    def run_copy() -> None:
        values: dict = {}
        for frame in inputs:
            values.update(frame)

    counting = StateMachine(graph)
    fired = sum(len(counting.tick(dt, frame).fired) for frame in inputs)
    machine_s = timed(run_machine)
    hand_s = timed(lambda: hand_written(inputs, dt))
    copy_s = timed(run_copy)
    us = machine_s / args.ticks * 1e6
    figures = {
        "states": len(graph.states),
        "transitions": transitions,
        "ticks": args.ticks,
        "transitions_fired": fired,
        "us_per_tick": us,
        "hand_written_us_per_tick": hand_s / args.ticks * 1e6,
        "input_copy_us_per_tick": copy_s / args.ticks * 1e6,
        "ratio_vs_hand_written": machine_s / hand_s,
        "goal_us_per_tick": 20.0,
    }
    print(f"graph: {figures['states']} states, {transitions} transitions, {args.ticks} ticks, {fired} fired")
    print(f"StateMachine.tick        {us:8.2f} us/tick  (goal <= 20)")
    print(f"hand-written loop        {figures['hand_written_us_per_tick']:8.2f} us/tick  "
          f"(machine is {figures['ratio_vs_hand_written']:.1f}x; it also validates inputs, emits events "
          "and builds the policy)")
    print(f"input dict copy only     {figures['input_copy_us_per_tick']:8.2f} us/tick")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
