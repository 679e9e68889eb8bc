"""Quiet ticks (engine.graph.batch_tick): the same results, states, variables and clocks as plain ticks."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from engine.graph.batch_tick import QuietTicks
from engine.graph.compile import compile_report, load_graph
from engine.graph.machine import StateMachine
from engine.graph.validate import validate_graph_text

GRAPHS = sorted((Path(__file__).resolve().parents[2] / "graphs").glob("*.yaml"))

TIMED = """
variables:
  x: {type: float, range: [0, 10]}
  g: {type: enum, values: [a, b]}
  t: {type: trigger, expires: 0.2}
  s: {type: vec2, max_length: 1.0}
initial: idle
states:
  idle: {match: "idle"}
  moving:
    initial: slow
    states:
      slow: {match: "walk"}
      fast: {match: "{g}"}
    transitions:
      - {from: slow, to: fast, when: "x > 6 and time_in_state > 0.3"}
      - {from: fast, to: slow, when: "x < 4", after: 0.25}
  busy: {match: "idle"}
transitions:
  - {from: idle, to: moving, when: "length(s) > 0.2"}
  - {from: moving, to: idle, when: "length(s) < 0.1", after: 0.15}
  - {from: "*", to: busy, trigger: t}
  - {from: busy, to: idle, after: 0.4}
"""


def _value(rng: random.Random, spec):
    if spec.type == "float":
        lo, hi = (spec.lo, spec.hi) if spec.lo is not None else (-5.0, 5.0)
        return rng.choice([lo, hi, rng.uniform(lo, hi)])
    if spec.type == "int":
        return rng.randint(0, 5)
    if spec.type == "bool":
        return rng.random() < 0.3
    if spec.type == "enum":
        return rng.choice(list(spec.values))
    if spec.type == "vec2":
        return rng.choice([(0.0, 0.0), (-0.0, 0.0), (0.0, 1.0), (rng.uniform(-1, 1), rng.uniform(-1, 1))])
    return None


def _fresh(value, rng: random.Random):
    """An equal value made anew (a game's fresh tuple per frame), a zero's sign sometimes flipped."""
    if type(value) is tuple:
        return tuple((-x if x == 0.0 and rng.random() < 0.5 else x * 1.0) for x in value)
    if type(value) is float:
        return -value if value == 0.0 and rng.random() < 0.5 else value * 1.0
    return value


def _bits(inputs: dict) -> dict:
    """An input mapping as its names and each value's type and bits (repr tells -0.0 from 0.0)."""
    return {name: (type(v), tuple((type(x), repr(x)) for x in v) if type(v) is tuple else repr(v))
            for name, v in inputs.items()}


def _drive(graph, seed: int, frames: int = 600, fresh: bool = False, steady: bool = False,
           many: bool = False) -> int:
    """One machine ticked plainly, one through QuietTicks, on the same held random inputs (with triggers,
    montage events and writes between ticks); every result and the machines' state agree. `fresh`: each
    frame's inputs made anew (equal, zeros of either sign) and ticked as a crowd does (`quiet_tick` on the
    frame's mapping as given, the full tick when it declines); `steady`: a `steady_tick` tried first, as a
    crowd does (its result then the memo's); `many`: `steady_ticks` tried first where the inputs have last
    frame's names and bits, as a crowd that compares every character's inputs at once does."""
    rng = random.Random(seed)
    plain, batched = StateMachine(graph), StateMachine(graph)
    quiet, memo = QuietTicks(), None
    steady_hits = 0
    last_bits = None
    specs = [s for s in graph.variables.values()]
    held: dict = {}
    for k in range(frames):
        if rng.random() < 0.08:  # a new held input (the stick of a random scenario, a gait, ...)
            spec = rng.choice(specs)
            if spec.type != "trigger":
                held[spec.name] = _value(rng, spec)
        inputs = {name: _fresh(value, rng) for name, value in held.items()} if fresh else dict(held)
        triggers = [s.name for s in specs if s.type == "trigger"]
        if triggers and rng.random() < 0.03:
            inputs[rng.choice(triggers)] = True
        if rng.random() < 0.02:
            event = rng.choice(["blending_out", "ended"])
            plain.montage_event(event)
            batched.montage_event(event)
        writable = [s for s in specs if s.type != "trigger"]
        if writable and rng.random() < 0.02:
            spec = rng.choice(writable)
            value = _value(rng, spec)
            plain.set_variable(spec.name, value)
            batched.set_variable(spec.name, value)
        dt = rng.choice([1 / 60, 1 / 60, 1 / 60, 1 / 30, 0.0, 0.1])
        a = plain.tick(dt, dict(inputs))
        b = None
        bits, last_bits = _bits(inputs), last_bits
        if many and memo is not None and type(dt) is float and bits == last_bits \
                and not quiet.steady_ticks([batched], [memo], [k], dt):
            b = memo.result
            steady_hits += 1
        last_bits = bits
        if b is None and steady and memo is not None and type(dt) is float and quiet.steady_tick(batched, memo, dt, inputs):
            b = memo.result
            steady_hits += 1
        if b is None and fresh and memo is not None:
            b = quiet.quiet_tick(batched, memo, dt, inputs)
            if b is None:
                b, memo = quiet.full_tick(batched, memo, dt, dict(inputs))
        if b is None:
            b, memo = quiet.tick(batched, memo, dt, dict(inputs))
        assert a.policy is b.policy, k
        assert (a.events, a.active, a.fired, a.montage_calls, a.blend) == \
            (b.events, b.active, b.fired, b.montage_calls, b.blend), k
        assert plain.values == batched.values and plain.time == batched.time, k
        assert [repr(v) for v in plain.values.values()] == [repr(v) for v in batched.values.values()], k
        assert plain._times == batched._times and plain._armed_at == batched._armed_at, k
    return steady_hits if steady or many else quiet.quiet


@pytest.mark.parametrize("path", GRAPHS, ids=lambda p: p.name)
def test_authored_graphs_tick_the_same_quietly(path):
    graph = load_graph(path)
    assert sum(_drive(graph, seed) for seed in range(3)) > 0


def test_timed_transitions_and_time_in_state_tick_the_same_quietly():
    report = validate_graph_text(TIMED, "timed.yaml")
    assert report.ok, [d.message for d in report.diagnostics]
    graph = compile_report(report)
    assert any(t.reads_time for ts in graph.levels.values() for t in ts)
    assert sum(_drive(graph, seed, 1500) for seed in range(4)) > 100


@pytest.mark.parametrize("path", GRAPHS[:3], ids=lambda p: p.name)
def test_fresh_equal_inputs_tick_the_same_quietly(path):
    """Inputs equal to the last frame's but new objects (a zero's sign flipped at random): a quiet tick
    keeps the coerced value only when it is the same bit for bit, so the variables match a plain tick's."""
    graph = load_graph(path)
    assert sum(_drive(graph, seed, fresh=True) for seed in range(3)) > 0
    report = validate_graph_text(TIMED, "timed.yaml")
    assert sum(_drive(compile_report(report), seed, 1500, fresh=True) for seed in range(3)) > 100


@pytest.mark.parametrize("path", GRAPHS[:3], ids=lambda p: p.name)
def test_steady_ticks_tick_the_same(path):
    """A steady tick (inputs of the memo's bits) tried before the quiet one: the same results and state."""
    graph = load_graph(path)
    assert sum(_drive(graph, seed, fresh=True, steady=True) for seed in range(3)) > 0
    report = validate_graph_text(TIMED, "timed.yaml")
    assert sum(_drive(compile_report(report), seed, 1500, fresh=True, steady=True) for seed in range(3)) > 100
    assert sum(_drive(compile_report(report), seed, 1500, steady=True) for seed in range(3)) > 100


@pytest.mark.parametrize("path", GRAPHS[:3], ids=lambda p: p.name)
def test_steady_ticks_of_inputs_compared_at_once_tick_the_same(path):
    """`steady_ticks` (a crowd's: the inputs' bits compared with last frame's by the caller, the machine's own
    conditions checked there) tried first: the same results and state as plain ticks, writes, triggers and
    montage events between frames included."""
    graph = load_graph(path)
    assert sum(_drive(graph, seed, fresh=True, many=True) for seed in range(3)) > 0
    report = validate_graph_text(TIMED, "timed.yaml")
    assert sum(_drive(compile_report(report), seed, 1500, fresh=True, many=True) for seed in range(3)) > 100
    assert sum(_drive(compile_report(report), seed, 1500, many=True, steady=True) for seed in range(3)) > 100


def test_a_quiet_tick_skips_the_guards():
    report = validate_graph_text(TIMED, "timed.yaml")
    graph = compile_report(report)
    machine, quiet, memo = StateMachine(graph), QuietTicks(), None
    for _ in range(4):  # the first tick has the initial state's entry events: the second is a full one too
        result, memo = quiet.tick(machine, memo, 1 / 60, {"s": (0.0, 0.0)})
    assert quiet.quiet == 2 and result.active == ("idle",) and machine.time == pytest.approx(4 / 60)
    result, memo = quiet.tick(machine, memo, 1 / 60, {"s": (0.0, 1.0)})  # a changed input: the full tick
    assert quiet.quiet == 2 and result.fired == ("idle->moving",)
