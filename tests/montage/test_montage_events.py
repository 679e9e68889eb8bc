"""Event order and exact timing of the montage player, on a tick harness."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core.errors import MontageError
from engine.montage.events import EVENT_TYPES
from montage_helpers import ONESHOT, WAVE, Harness, brief, make_layer

def layer_with(source, skeleton, **extra):
    return make_layer(source, skeleton, wave=WAVE, oneshot=ONESHOT, **extra)


def test_play_to_the_end(source, skeleton):
    layer = layer_with(source, skeleton)
    h = Harness(layer)
    layer.play("oneshot")
    h.run(0.25, 12)
    assert brief(h.all) == [
        ("notify_begin", "s"), ("notify", "a"), ("notify", "b"), ("notify_end", "s", "ended"), ("notify", "c"),
        ("montage_blending_out", "oneshot", False), ("montage_ended", "oneshot", False),
    ]
    times = [e["time"] for e in h.all]
    assert times == [0.25, 0.5, 1.0, 1.25, 1.5, 1.5, 2.0]
    # Each event on the tick where the position reaches it: tick k covers (0.25 k, 0.25 (k + 1)].
    ticks = {e["name"] + e["type"]: k for k, t in enumerate(h.ticks) for e in t}
    assert ticks["anotify"] == 1 and ticks["bnotify"] == 3 and ticks["snotify_end"] == 4
    assert not layer.instances


def test_every_event_has_the_common_fields(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("wave")
    h = Harness(layer)
    h.run(0.3, 10)
    layer.stop()
    h.run(0.3, 2)
    assert h.all
    for e in h.all:
        assert e["type"] in EVENT_TYPES
        assert {"type", "montage", "slot", "name", "time", "offset"} <= set(e)
        assert e["montage"] == "wave" and e["slot"] == "UpperBody"
        if e["type"] == "notify_end":
            assert e["reason"] in ("ended", "stopped")
        if e["type"].startswith("montage_"):
            assert isinstance(e["interrupted"], bool)


def test_loop_three_times_then_leave_with_set_next_section(source, skeleton):
    layer = layer_with(source, skeleton)
    h = Harness(layer)
    layer.play("wave")
    h.run(0.1, 70)  # 7 s: intro (1 s) + three 2 s passes of the loop
    events = h.all
    assert [e["name"] for e in events if e["type"] == "notify"] == ["start", "mid", "mid", "mid"]
    assert [e["name"] for e in events if e["type"] == "section_changed"] == ["loop", "loop", "loop", "loop"]
    assert sum(e["type"] == "notify_begin" for e in events) == 3
    assert sum(e["type"] == "notify_end" for e in events) == 3
    assert layer.instances[0].section_name == "loop"
    layer.set_next_section("loop", "outro")
    h.ticks.clear()
    h.run(0.1, 40)
    assert brief(h.all) == [
        ("notify_begin", "window"), ("notify", "mid"), ("notify_end", "window", "ended"),
        ("section_changed", "outro"), ("notify", "late"), ("montage_blending_out", "wave", False),
        ("notify", "last"), ("montage_ended", "wave", False),
    ]
    assert [e["time"] for e in h.all if e["type"] == "montage_blending_out"] == [pytest.approx(3.75)]


def test_large_dt_crosses_several_notifies_and_loop_passes(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("oneshot")
    events = layer.advance(1.0)
    assert brief(events) == [("notify_begin", "s"), ("notify", "a"), ("notify", "b")]
    assert [e["offset"] for e in events] == [0.25, 0.5, 1.0]
    layer.play("wave")  # interrupts oneshot (same group) at 1.0
    events = layer.advance(5.4)  # intro, loop pass 1 (1..3), pass 2 (3..5 = 1..3), and 0.4 s into pass 3
    kinds = [(e["type"], e["name"], e["montage"]) for e in events]
    assert kinds[:2] == [("notify_end", "s", "oneshot"), ("notify", "start", "wave")]
    mids = [e for e in events if e["type"] == "notify" and e["name"] == "mid"]
    assert [e["offset"] for e in mids] == [pytest.approx(1.5), pytest.approx(3.5)]
    begins = [e["offset"] for e in events if e["type"] == "notify_begin" and e["montage"] == "wave"]
    assert begins == [pytest.approx(1.2), pytest.approx(3.2), pytest.approx(5.2)]
    offsets = [e["offset"] for e in events]
    assert offsets == sorted(offsets)


def test_same_result_for_any_tick_size(source, skeleton):
    def run(dt, n):
        layer = layer_with(source, skeleton)
        layer.play("wave")
        out = []
        for _ in range(n):
            out.extend(layer.advance(dt))
        layer.set_next_section("loop", "outro")
        for _ in range(n):
            out.extend(layer.advance(dt))
        return [(e["type"], e["name"], round(e["time"], 9)) for e in out]

    reference = run(0.5, 12)  # 6 s, then 6 s more
    assert run(1 / 60, 360) == reference
    assert run(0.125, 48) == reference
    assert run(6.0, 1) == reference


def test_interrupt_by_same_group_montage(source, skeleton):
    layer = make_layer(source, skeleton, wave=WAVE, oneshot=ONESHOT,
                       roll={"segments": [{"clip": "act2"}], "slot": "FullBody", "notifies": [{"name": "r", "time": 0.0}]})
    h = Harness(layer)
    layer.play("roll")
    layer.play("oneshot")
    h.run(0.5, 1)
    layer.play("wave")
    events = h.tick(0.1)
    assert brief(events) == [
        ("notify_end", "s", "interrupted"), ("notify", "start"), ("montage_blending_out", "oneshot", True),
    ]
    assert [e["montage"] for e in events] == ["oneshot", "wave", "oneshot"]
    events = h.run(0.1, 5)
    assert brief(events) == [("montage_ended", "oneshot", True)]
    # The full-body montage (another group) was not interrupted.
    assert [i.name for i in layer.instances] == ["roll", "wave"]
    # No notify of the interrupted montage after the interruption.
    assert all(e["montage"] != "oneshot" or e["type"] == "montage_ended" for e in events)


def test_interrupted_montage_blends_out_with_its_own_blend_out(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("oneshot")  # blend_out 0.5 s
    layer.advance(0.5)
    layer.play("wave")
    ended_at = None
    t = 0.0
    for _ in range(20):
        for e in layer.advance(0.05):
            if e["type"] == "montage_ended":
                ended_at = t + e["offset"]
        t += 0.05
    assert ended_at == pytest.approx(0.5)


def test_stop(source, skeleton):
    layer = layer_with(source, skeleton)
    h = Harness(layer)
    layer.play("oneshot")
    h.run(0.5, 1)
    layer.stop(blend_out=0.2)
    assert brief(h.tick(0.1)) == [("notify_end", "s", "stopped"), ("montage_blending_out", "oneshot", True)]
    assert brief(h.tick(0.1)) == [("montage_ended", "oneshot", True)]
    assert not layer.instances
    with pytest.raises(MontageError, match="no montage is playing"):
        layer.jump_to_section("intro")


def test_stop_with_zero_blend_ends_on_the_next_tick(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("wave")
    layer.advance(0.1)
    layer.stop(blend_out=0.0)
    assert brief(layer.advance(0.1)) == [("montage_blending_out", "wave", True), ("montage_ended", "wave", True)]


def test_jump_to_section(source, skeleton):
    layer = layer_with(source, skeleton)
    h = Harness(layer)
    layer.play("wave")
    h.run(0.1, 14)  # into the window (1.2..1.8)
    assert layer.instances[0].open == [True]
    layer.jump_to_section("outro")
    events = h.tick(0.1)
    assert brief(events) == [("notify_end", "window", "jumped"), ("section_changed", "outro")]
    assert events[1]["via"] == "jump" and events[1]["previous"] == "loop" and events[1]["time"] == 3.0
    layer.jump_to_section("intro")
    events = h.tick(0.0)
    assert brief(events) == [("notify", "start"), ("section_changed", "intro")]
    with pytest.raises(MontageError, match="no section 'outr'"):
        layer.jump_to_section("outr")


def test_negative_rate_plays_backwards(source, skeleton):
    layer = layer_with(source, skeleton)
    h = Harness(layer)
    layer.play("oneshot", rate=-1.0)
    assert layer.instances[0].position == 2.0
    h.run(0.25, 10)
    assert brief(h.all) == [
        ("notify", "c"), ("notify_begin", "s"), ("notify", "b"), ("notify", "a"),
        ("montage_blending_out", "oneshot", False), ("notify_end", "s", "ended"), ("montage_ended", "oneshot", False),
    ]
    assert [e["time"] for e in h.all] == [1.5, 1.25, 1.0, 0.5, 0.5, 0.25, 0.0]


def test_negative_rate_loops_backwards(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("wave", section="loop", rate=-2.0)
    events = layer.advance(2.0)  # 4 montage seconds: two backward passes of the 2 s loop
    assert [e["name"] for e in events if e["type"] == "notify"] == ["mid", "mid"]
    assert sum(e["type"] == "section_changed" for e in events) == 2
    pairs = [e["type"] for e in events if e["type"].startswith("notify_")]
    assert pairs == ["notify_begin", "notify_end"] * 2


def test_direction_change_inside_a_window(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("oneshot")
    layer.advance(1.25)  # exactly at the window end: it closed
    layer.set_play_rate(-1.0)
    events = layer.advance(0.5)
    assert brief(events) == [("notify_begin", "s"), ("notify", "b")]
    assert events[0]["time"] == 1.25 and events[0]["offset"] == 0.0


def test_notify_on_a_section_boundary_belongs_to_the_next_section(source, skeleton):
    m = {"segments": [{"clip": "act"}], "slot": "UpperBody",
         "sections": [{"name": "a", "next": "a"}, {"name": "b", "start": 2.0}],
         "notifies": [{"name": "at2", "time": 2.0}, {"name": "at0", "time": 0.0}], "loop_intentional": True}
    layer = make_layer(source, skeleton, m=m)
    layer.play("m")
    events = layer.advance(4.5)
    assert [e["name"] for e in events if e["type"] == "notify"] == ["at0", "at0", "at0"]
    layer.set_next_section("a", "b")
    events = layer.advance(2.0)
    assert [(e["name"], e["offset"]) for e in events if e["type"] == "notify"] == [("at2", 1.5)]


def test_pause_and_resume(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("oneshot")
    layer.advance(0.4)
    layer.pause()
    assert layer.advance(1.0) == []
    assert layer.instances[0].position == pytest.approx(0.4)
    layer.resume()
    assert [e["name"] for e in layer.advance(0.2)] == ["a"]


def test_blend_out_trigger_and_auto_blend_out(source, skeleton):
    trig = dict(ONESHOT, blend_out_trigger=1.0, blend_out={"time": 0.1})
    hold = dict(ONESHOT, auto_blend_out=False)
    layer = make_layer(source, skeleton, trig=trig, hold=hold)
    layer.play("trig")
    events = layer.advance(1.2)
    assert [(e["type"], e["time"]) for e in events if e["type"].startswith("montage")] == [
        ("montage_blending_out", 1.0), ("montage_ended", pytest.approx(1.1))]
    # The blend ended before the montage end: open windows end with the montage.
    assert ("notify_end", "s", "montage_ended") in brief(events)
    layer.play("hold")
    events = layer.advance(5.0)
    assert not any(e["type"].startswith("montage") for e in events)
    assert layer.instances[0].position == 2.0 and layer.instances[0].weight() == 1.0
    layer.stop(blend_out=0.5)
    assert brief(layer.advance(1.0)) == [("montage_blending_out", "hold", True), ("montage_ended", "hold", True)]


def test_unknown_names_raise_with_hints(source, skeleton):
    layer = layer_with(source, skeleton)
    with pytest.raises(MontageError, match="did you mean 'wave'"):
        layer.play("wav")
    with pytest.raises(MontageError, match="unknown slot"):
        layer.play("wave", slot="Upper")
    layer.play("wave")
    with pytest.raises(MontageError, match="no section"):
        layer.set_next_section("loop", "outr")
    with pytest.raises(MontageError):
        layer.advance(-1.0)


def test_float_tick_sums_land_exactly_on_authored_times(source, skeleton):
    m = {"segments": [{"clip": "act", "end": 1.0}], "slot": "UpperBody",
         "notifies": [{"name": "n", "time": 0.3}, {"name": "m", "time": 0.7}]}
    layer = make_layer(source, skeleton, m=m)
    layer.play("m")
    h = Harness(layer)
    h.run(0.1, 8)  # 0.1 + 0.1 + 0.1 == 0.30000000000000004 in floats
    fired = [(k, e["name"], e["time"], e["offset"]) for k, t in enumerate(h.ticks) for e in t if e["type"] == "notify"]
    assert fired == [(2, "n", 0.3, 0.1), (6, "m", 0.7, 0.1)]


def test_backwards_start_time_on_a_section_start_belongs_to_the_section_before(source, skeleton):
    layer = layer_with(source, skeleton)
    inst = layer.play("wave", rate=-1.0, start_time=1.0)
    assert inst.section_name == "intro" and inst.position == 1.0
    events = layer.advance(0.5)
    assert events == [] and inst.position == 0.5


def test_notify_at_the_end_fires_only_when_playback_rests_there(source, skeleton):
    m = {"segments": [{"clip": "act", "end": 1.0}], "slot": "UpperBody", "sections": [{"name": "a", "next": "a"}],
         "notifies": [{"name": "end", "time": 1.0}, {"name": "zero", "time": 0.0}], "loop_intentional": True}
    layer = make_layer(source, skeleton, m=m)
    layer.play("m")
    events = layer.advance(3.5)
    assert [e["name"] for e in events if e["type"] == "notify"] == ["zero"] * 4
    layer.set_next_section("a", None)
    events = layer.advance(1.0)
    assert [(e["name"], e["offset"]) for e in events if e["type"] == "notify"] == [("end", 0.5)]


def test_is_current_tells_a_replay_from_the_instance_it_interrupted(source, skeleton):
    layer = layer_with(source, skeleton)
    layer.play("oneshot")
    layer.advance(0.5)
    layer.play("oneshot")  # a state re-entered: the old instance blends out, interrupted
    events = layer.advance(0.1)
    old = [e for e in events if e["type"] == "montage_blending_out"]
    assert len(old) == 1 and old[0]["interrupted"] and not layer.is_current(old[0])
    events = layer.advance(5.0)
    ends = [(e["interrupted"], layer.is_current(e)) for e in events if e["type"] == "montage_ended"]
    assert ends == [(True, False), (False, True)]


def test_advance_idle_is_an_idle_update_without_the_pose(source, skeleton):
    """`advance_idle` (a graph character's idle frames) leaves the layer as `update` would: no root motion,
    no state change, a bad dt refused the same way."""
    layer = layer_with(source, skeleton)
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (skeleton.num_joints, 1))
    pos = np.zeros((skeleton.num_joints, 3))
    for dt in (0.0, 1 / 60, 0.5):
        layer.advance_idle(dt)
        kept = layer.root_motion
        assert layer.idle and np.array_equal(kept.translation, np.zeros(3)) and kept.yaw == 0.0
        _, events = layer.update(dt, rot, pos)
        assert events == [] and layer.idle
        assert np.array_equal(layer.root_motion.translation, kept.translation) and layer.root_motion.yaw == kept.yaw
    for bad in (-0.1, float("nan")):
        with pytest.raises(MontageError):
            layer.advance_idle(bad)
        with pytest.raises(MontageError):
            layer.update(bad, rot, pos)
