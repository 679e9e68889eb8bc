"""The runtime state machine: triggers, after, priorities, any-state, nesting, writes, policy, determinism."""

from __future__ import annotations

import random

import pytest

from engine.core.errors import GraphError
from engine.graph.compile import compile_report
from engine.graph.machine import StateMachine
from engine.graph.validate import validate_graph_text
from engine.search.policy import MatchPolicy


def machine(text: str) -> StateMachine:
    report = validate_graph_text(text, "m.yaml")
    assert report.ok, [d.message for d in report.diagnostics]
    return StateMachine(compile_report(report))


LOCO = """
variables:
  speed: {type: float, range: [0, 10]}
  gait: {type: enum, values: [walk, run]}
  crouch: {type: bool}
  jump: {type: trigger}
  count: {type: int}
states:
  idle:
    match: idle
    search: {continuing_pose_bias: -0.05}
  loco:
    match: "{gait} & !crouch"
    weights: {trajectory_position: 2.0}
    initial: walk
    set: {count: 1}
    states:
      walk: {search: {favour_tags: {walk: 0.5}}}
      run: {set: {gait: run}, set_on_exit: {gait: walk}, interrupt: force, tags: [fast]}
    transitions:
      - {from: walk, to: run, when: "speed > 3"}
      - {from: run, to: walk, when: "speed < 2.5"}
  jumping:
    match: airborne
transitions:
  - {from: idle, to: loco, when: "speed > 0.1"}
  - {from: loco, to: idle, when: "speed < 0.05"}
  - {from: "*", to: jumping, trigger: jump}
  - {from: jumping, to: idle, after: 0.5}
"""


def test_initial_chain_entered_on_first_tick():
    m = machine(LOCO)
    assert m.active == ("idle",)
    r = m.tick(0.1)
    assert [(e["type"], e["state"]) for e in r.events] == [("state_entered", "idle")]
    assert r.events[0]["transition"] is None
    assert m.tick(0.1).events == ()


def test_nested_entry_exit_writes_and_events():
    m = machine(LOCO)
    m.tick(0.1)
    r = m.tick(0.1, {"speed": 1.0})
    assert r.active == ("loco", "walk") and r.fired == ("idle->loco",)
    assert [(e["type"], e["state"]) for e in r.events] == [
        ("state_exited", "idle"), ("state_entered", "loco"), ("state_entered", "walk")]
    assert m.values["count"] == 1
    r = m.tick(0.1, {"speed": 4.0})
    assert r.active == ("loco", "run") and m.values["gait"] == "run"
    assert r.events[-1] == {"type": "state_entered", "state": "run", "transition": "walk->run", "tags": ["fast"]}
    r = m.tick(0.1, {"speed": 2.0})
    assert r.active == ("loco", "walk") and m.values["gait"] == "walk"  # exit write


def test_one_transition_per_level_deeper_first():
    m = machine(LOCO)
    m.tick(0.1, {"speed": 1.0})
    m.tick(0.1, {"speed": 4.0})
    assert m.active == ("loco", "run")
    # In one tick: the inner level fires run->walk, then the top level fires loco->idle.
    r = m.tick(0.1, {"speed": 0.0})
    assert r.fired == ("run->walk", "loco->idle")
    assert [(e["type"], e["state"]) for e in r.events] == [
        ("state_exited", "run"), ("state_entered", "walk"), ("state_exited", "walk"),
        ("state_exited", "loco"), ("state_entered", "idle")]


def test_trigger_consumed_and_any_state_and_after():
    m = machine(LOCO)
    m.tick(0.1, {"speed": 1.0})
    r = m.tick(0.1, {"jump": True})
    assert r.active == ("jumping",) and r.fired == ("*->jumping",)
    assert m.values["jump"] is False  # consumed
    # any-state never re-enters the active state, even with the trigger armed again
    r = m.tick(0.1, {"jump": True})
    assert r.fired == () and m.values["jump"] is True
    m.tick(0.2)
    assert m.active == ("jumping",)
    assert m.time_in_state() == pytest.approx(0.3)
    r = m.tick(0.2)  # 0.5 s in jumping: `after` holds
    assert r.active == ("idle",)
    # list order: idle->loco (speed is still 1) comes before the any-state jump...
    assert m.tick(0.1).active == ("loco", "walk")
    # ...and the still-armed trigger fires from there
    r = m.tick(0.1)
    assert r.active == ("jumping",) and m.values["jump"] is False


def test_trigger_expiry():
    m = machine("""
variables:
  go: {type: trigger, expires: 0.25}
  ok: {type: bool}
states:
  a: {}
  b: {}
transitions:
  - {from: a, to: b, trigger: go, when: ok}
  - {from: b, to: a, when: "not ok"}
""")
    m.tick(0.1, {"go": True})
    m.tick(0.1)
    assert m.values["go"] is True
    m.tick(0.2)
    assert m.values["go"] is False  # expired unused
    r = m.tick(0.1, {"ok": True})
    assert r.active == ("a",)


def test_priority_is_list_order():
    m = machine("""
variables:
  x: {type: float}
states:
  a: {}
  b: {}
  c: {}
transitions:
  - {from: a, to: b, when: "x > 1"}
  - {from: a, to: c, when: "x > 0"}
  - {from: [b, c], to: a, when: "x < 0"}
""")
    assert m.tick(0.1, {"x": 2.0}).active == ("b",)
    m.tick(0.1, {"x": -1.0})
    assert m.tick(0.1, {"x": 0.5}).active == ("c",)


def test_policy_interpolates_and_inherits():
    m = machine(LOCO)
    p = m.tick(0.1).policy
    assert isinstance(p, MatchPolicy)
    assert p.tags == "idle" and p.settings.continuing_pose_bias == -0.05 and p.source == "idle"
    p = m.tick(0.1, {"speed": 1.0}).policy
    assert p.tags == "walk & !crouch" and p.settings.channel_weights == {"trajectory_position": 2.0}
    assert p.settings.favour_tags == {"walk": 0.5} and p.interrupt == "on_subset_change"
    assert p.settings.continuing_pose_bias == -0.01  # default; idle's override is not an ancestor
    p = m.tick(0.1, {"speed": 5.0}).policy
    assert p.tags == "run & !crouch" and p.interrupt == "force" and p.source == "run"
    assert m.policy() is p  # cached


def test_transition_interrupt_and_blend_override():
    m = machine("""
variables:
  x: {type: bool}
states:
  a: {match: walk}
  b: {match: run}
transitions:
  - {from: a, to: b, when: x, interrupt: force, blend: {mode: inertialize, halflife: 0.2}}
  - {from: b, to: a, when: not x}
""")
    r = m.tick(0.1, {"x": True})
    assert r.policy.interrupt == "force" and r.blend.halflife == 0.2
    r = m.tick(0.1)
    assert r.policy.interrupt == "on_subset_change" and r.blend is None


def test_on_montage_transition():
    m = machine("""
variables:
  wave: {type: trigger}
montages:
  hello: {segments: [{clip: wave_clip}]}
states:
  idle: {match: idle}
  waving: {kind: montage, montage: hello, match: idle}
transitions:
  - {from: idle, to: waving, trigger: wave}
  - {from: waving, to: idle, on_montage: blending_out}
""")
    r = m.tick(0.1, {"wave": True})
    assert r.active == ("waving",)
    assert [c.montage for c in r.montage_calls] == ["hello"]
    assert m.tick(0.1).active == ("waving",)
    m.montage_event("blending_out", "other")
    assert m.tick(0.1).active == ("waving",)
    m.montage_event("blending_out", "hello")
    assert m.tick(0.1).active == ("idle",)
    with pytest.raises(GraphError):
        m.montage_event("started")


def test_damping_clamping_and_vec2():
    m = machine("""
variables:
  speed: {type: float, range: [0, 4], damping: 0.5}
  move: {type: vec2, max_length: 1.0}
states:
  a: {}
""")
    m.tick(0.5, {"speed": 100.0, "move": (3.0, 4.0)})
    assert m.values["speed"] == pytest.approx(2.0, abs=1e-3)  # halfway to the clamped goal 4 in one halflife
    assert m.values["move"] == pytest.approx((0.6, 0.8))
    m.tick(0.5)
    assert m.values["speed"] == pytest.approx(3.0, abs=1e-3)  # keeps following the last input


@pytest.mark.parametrize("inputs, text", [
    ({"sped": 1.0}, "did you mean 'speed'"),
    ({"speed": "fast"}, "float variable"),
    ({"speed": float("nan")}, "finite"),
    ({"gait": "rnu"}, "did you mean 'run'"),
    ({"crouch": 1}, "bool variable"),
    ({"count": 1.5}, "whole number"),
])
def test_bad_inputs_are_graph_errors(inputs, text):
    m = machine(LOCO)
    with pytest.raises(GraphError) as info:
        m.tick(0.1, inputs)
    assert text in str(info.value)


def test_bad_dt():
    m = machine(LOCO)
    for dt in (-0.1, float("inf"), float("nan"), "x"):
        with pytest.raises(GraphError):
            m.tick(dt)


def test_deterministic_and_reset():
    rng = random.Random(7)
    script = [(rng.choice([0.016, 0.033, 0.1]), {"speed": rng.uniform(0, 6), "jump": rng.random() < 0.1,
                                                 "crouch": rng.random() < 0.2}) for _ in range(300)]

    def run(m: StateMachine) -> list:
        out = []
        for dt, inputs in script:
            r = m.tick(dt, inputs)
            out.append((r.active, r.fired, r.events, r.policy.tags, dict(m.values)))
        return out

    first = machine(LOCO)
    a = run(first)
    b = run(machine(LOCO))
    assert a == b
    first.reset()
    assert run(first) == a
    assert len({x[0] for x in a}) >= 3  # the script visits several states


def test_set_variable_and_fire_api():
    m = machine(LOCO)
    m.set_variable("speed", 1.0)
    assert m.tick(0.1).active == ("loco", "walk")
    m.fire("jump")
    assert m.tick(0.1).active == ("jumping",)
    with pytest.raises(GraphError):
        m.set_variable("nope", 1)
    with pytest.raises(GraphError):
        m.time_in_state("loco")


def test_notifies_write_variables():
    m = machine("""
variables:
  can_combo: {type: bool}
  hits: {type: int}
  punch: {type: trigger}
montages:
  jab:
    segments: [{clip: c, start: 0.0, end: 1.0}]
    notifies: [{name: impact, time: 0.3}]
    notify_states: [{name: hit_window, begin: 0.2, end: 0.5}]
on_notify: {impact: {set: {hits: 1}}}
states:
  idle: {}
  jabbing:
    kind: montage
    montage: jab
    on_notify: {hit_window: {set: {can_combo: true}}, impact: {set: {hits: 2}}}
    on_notify_end: {hit_window: {set: {can_combo: false}}}
transitions:
  - {from: idle, to: jabbing, trigger: punch}
  - {from: jabbing, to: idle, on_montage: ended}
""")
    m.notify("hit_window")
    assert m.values["can_combo"] is False  # idle has no action for it
    m.tick(0.1, {"punch": True})
    m.notify("hit_window")
    assert m.values["can_combo"] is True
    m.notify("impact")
    assert m.values["hits"] == 1  # the state's write, then the graph's (which comes last)
    m.notify("hit_window", end=True)
    assert m.values["can_combo"] is False


def test_the_per_input_fast_coercers_answer_as_the_general_coercion():
    """`_fast_coercer` (the per-frame path of `tick`) gives `_coerce`'s value, or its error, for each input."""
    m = machine("""
variables:
  speed: {type: float, range: [0, 4]}
  free: {type: float}
  gait: {type: enum, values: [walk, run]}
  crouch: {type: bool}
  jump: {type: trigger}
  count: {type: int}
  move: {type: vec2, max_length: 1.0}
  aim: {type: vec2}
states:
  a: {}
""")
    values = [0.5, -3.0, 9.0, 2, True, False, float("nan"), float("inf"), "walk", "run", "jog", None,
              (3.0, 4.0), (0.1, 0.2), (1, 2), [0.3, 0.4], (float("nan"), 0.0), (1.0, 2.0, 3.0)]
    for name in ("speed", "free", "gait", "crouch", "jump", "count", "move", "aim"):
        spec = m._spec(name)
        fast = m._fast_coercer(spec)
        for value in values:
            try:
                want = m._coerce(spec, value)
            except GraphError as error:
                with pytest.raises(GraphError) as got:
                    fast(value)
                assert str(got.value) == str(error), (name, value)
                continue
            got = fast(value)
            assert got == want and type(got) is type(want), (name, value, got, want)
