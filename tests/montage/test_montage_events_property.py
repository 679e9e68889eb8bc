"""Property: over random play / stop / jump / set_next / rate / advance scripts, notify windows pair up,
notifies never repeat within a pass, and each instance ends exactly once."""

from __future__ import annotations

from collections import defaultdict

from hypothesis import given, settings
from hypothesis import strategies as st

from montage_helpers import ONESHOT, WAVE, make_layer, small_skeleton, wavy_clip
from engine.montage.source import ClipPoseSource

SOURCE = ClipPoseSource({"act": wavy_clip("act", 4.0), "act2": wavy_clip("act2", 4.0)})
SKELETON = small_skeleton()
ROLL = {
    "segments": [{"clip": "act2", "end": 3.0}],
    "slot": "FullBody",
    "sections": [{"name": "a", "next": "b"}, {"name": "b", "start": 1.0, "next": "a"}],
    "notifies": [{"name": "r1", "time": 0.5}, {"name": "r2", "time": 1.0}, {"name": "r3", "time": 3.0}],
    "notify_states": [{"name": "ra", "begin": 0.0, "end": 1.0}, {"name": "rb", "begin": 0.8, "end": 3.0}],
    "blend_in": {"time": 0.1, "curve": "sine"},
    "blend_out": {"time": 0.0},
    "loop_intentional": True,
}
SECTIONS = {"wave": ["intro", "loop", "outro"], "oneshot": ["Default"], "roll": ["a", "b"]}
DTS = [0.0, 1 / 60, 0.1, 0.25, 0.37, 1.0, 2.5]

op = st.one_of(
    st.tuples(st.just("play"), st.sampled_from(sorted(SECTIONS)), st.sampled_from([1.0, 2.0, -1.0, 0.5, -3.0]),
              st.booleans()),
    st.tuples(st.just("stop"), st.sampled_from([None, 0.0, 0.3])),
    st.tuples(st.just("jump"), st.integers(0, 2)),
    st.tuples(st.just("next"), st.integers(0, 2), st.integers(-1, 2)),
    st.tuples(st.just("pause"), st.booleans()),
    st.tuples(st.just("advance"), st.sampled_from(DTS)),
    st.tuples(st.just("advance"), st.sampled_from(DTS)),
)


def run_script(script, allow_rate_flips):
    layer = make_layer(SOURCE, SKELETON, wave=WAVE, oneshot=ONESHOT, roll=ROLL)
    ticks = []
    for step in script:
        kind = step[0]
        if kind == "play":
            _, name, rate, with_section = step
            if not allow_rate_flips:
                rate = abs(rate)
            section = SECTIONS[name][len(ticks) % len(SECTIONS[name])] if with_section else None
            layer.play(name, section=section, rate=rate)
        elif kind == "stop":
            layer.stop(blend_out=step[1])
        elif kind in ("jump", "next") and layer.active():
            inst = layer.active()[len(ticks) % len(layer.active())]
            names = SECTIONS[inst.name]
            if kind == "jump":
                layer.jump_to_section(names[step[1] % len(names)], montage=inst.name) if len(
                    [i for i in layer.active() if i.name == inst.name]) == 1 else None
            elif len([i for i in layer.active() if i.name == inst.name]) == 1:
                nxt = None if step[2] < 0 else names[step[2] % len(names)]
                layer.set_next_section(names[step[1] % len(names)], nxt, montage=inst.name)
        elif kind == "pause":
            layer.pause() if step[1] else layer.resume()
        elif kind == "advance":
            ticks.append((step[1], layer.advance(step[1])))
    # Wind everything down: stop, resume and advance until no instance is left.
    layer.stop(blend_out=0.2)
    layer.resume()
    for _ in range(5):
        ticks.append((0.1, layer.advance(0.1)))
    assert not layer.instances
    return ticks


def check(ticks, no_repeats):
    open_windows: dict[tuple, bool] = defaultdict(bool)
    seen_in_pass: dict[int, set] = defaultdict(set)
    blending_out: dict[int, int] = defaultdict(int)
    ended: dict[int, int] = defaultdict(int)
    silenced: set[int] = set()
    for dt, events in ticks:
        # A section change starts a new pass at its instant; by the documented type order the entry
        # notifies of the new pass come before the section_changed event at that same offset.
        changes = [(e["instance"], e["offset"]) for e in events if e["type"] == "section_changed"]

        def starts_new_pass(instance: int, offset: float) -> bool:
            for change in changes:
                if change[0] == instance and abs(change[1] - offset) <= 1e-9:
                    changes.remove(change)
                    return True
            return False

        offsets = [e["offset"] for e in events]
        assert offsets == sorted(offsets)
        assert all(-1e-12 <= o <= dt + 1e-9 for o in offsets)
        for e in events:
            i = e["instance"]
            assert ended[i] == 0, f"event after montage_ended: {e}"
            key = (i, e["name"])
            if e["type"] == "notify_begin":
                assert i not in silenced
                assert not open_windows[key], f"begin twice: {e}"
                open_windows[key] = True
            elif e["type"] == "notify_end":
                assert open_windows[key], f"end without begin: {e}"
                open_windows[key] = False
            elif e["type"] == "notify":
                assert i not in silenced
                if starts_new_pass(i, e["offset"]):
                    seen_in_pass[i] = set()
                if no_repeats:
                    mark = (e["name"], e["time"])
                    assert mark not in seen_in_pass[i], f"notify repeated within a pass: {e}"
                    seen_in_pass[i].add(mark)
            elif e["type"] == "section_changed":
                if starts_new_pass(i, e["offset"]):
                    seen_in_pass[i] = set()
            elif e["type"] == "montage_blending_out":
                blending_out[i] += 1
                if e["interrupted"]:
                    silenced.add(i)
            elif e["type"] == "montage_ended":
                assert blending_out[i] == 1
                assert not any(v for (j, _), v in open_windows.items() if j == i), "window open at montage end"
                ended[i] += 1
    assert not any(open_windows.values())
    assert set(blending_out) == set(ended) and all(v == 1 for v in ended.values())


@settings(max_examples=150, deadline=None)
@given(st.lists(op, max_size=30))
def test_pairing_and_no_repeats_forward(script):
    check(run_script(script, allow_rate_flips=False), no_repeats=True)


@settings(max_examples=100, deadline=None)
@given(st.lists(op, max_size=30))
def test_pairing_with_negative_rates(script):
    check(run_script(script, allow_rate_flips=True), no_repeats=False)


command = st.one_of(
    st.tuples(st.just("play"), st.sampled_from(sorted(SECTIONS)), st.sampled_from([1.0, 2.0, 0.5, -1.0])),
    st.tuples(st.just("stop"), st.sampled_from([None, 0.0, 0.3])),
    st.tuples(st.just("jump"), st.integers(0, 2)),
    st.tuples(st.just("next"), st.integers(0, 2), st.integers(-1, 2)),
)


def run_timed(commands, split):
    """Apply each command, then advance its interval either in one go or in the given pieces."""
    layer = make_layer(SOURCE, SKELETON, wave=WAVE, oneshot=ONESHOT, roll=ROLL)
    events = []
    for (cmd, interval), pieces in zip(commands, split):
        kind = cmd[0]
        if kind == "play":
            layer.play(cmd[1], rate=cmd[2])
        elif kind == "stop":
            layer.stop(blend_out=cmd[1])
        elif len(layer.active()) == 1:
            inst = layer.active()[0]
            names = SECTIONS[inst.name]
            if kind == "jump":
                layer.jump_to_section(names[cmd[1] % len(names)])
            else:
                layer.set_next_section(names[cmd[1] % len(names)], None if cmd[2] < 0 else names[cmd[2] % len(names)])
        weights = [p / sum(pieces) for p in pieces]
        for w in weights:
            events.extend(layer.advance(interval * w))
    by_instance = defaultdict(list)
    for e in events:
        by_instance[e["instance"]].append((e["type"], e["name"], round(e["time"], 6), e.get("reason"),
                                           e.get("interrupted")))
    return dict(by_instance)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(command, st.sampled_from([0.25, 0.5, 1.0, 1.7, 3.0])), min_size=1, max_size=8),
       st.data())
def test_events_do_not_depend_on_how_time_is_sliced(commands, data):
    split = [data.draw(st.lists(st.integers(1, 9), min_size=1, max_size=12)) for _ in commands]
    whole = run_timed(commands, [[1]] * len(commands))
    sliced = run_timed(commands, split)
    assert sliced == whole


def test_a_section_looping_onto_itself_fires_its_entry_notify_once_per_pass():
    # Found by the property test: `intro` [0, 1) relinked to itself, one 1-second tick.
    ticks = run_script([("play", "wave", 1.0, False), ("next", 0, 0), ("advance", 1.0)], allow_rate_flips=False)
    first = [(e["type"], e["name"], e["offset"]) for e in ticks[0][1]]
    assert first == [("notify", "start", 0.0), ("notify", "start", 1.0), ("section_changed", "intro", 1.0)]
    check(ticks, no_repeats=True)
