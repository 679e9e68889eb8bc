"""Montage curves: interpolation, validation (M017-M019, G029/G030), exact sampling at any dt, and the
graph plumbing (`on_curve` writes a variable a guard reads; `GraphFrame.curves`)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from montage_helpers import make_layer, small_skeleton, wavy_clip
from engine.montage.curves import CurveSpec, compile_curve
from engine.montage.model import MontageSpec
from engine.montage.source import ClipPoseSource
from engine.montage.validate import codes, validate_montage

SOURCE = ClipPoseSource({"act": wavy_clip("act", 4.0)})
SKELETON = small_skeleton()


def curve(keys, interpolation="linear", name="c"):
    return compile_curve(CurveSpec.model_validate({"name": name, "interpolation": interpolation, "keys": keys}))


def test_linear_step_and_hold():
    c = curve([{"time": 0.5, "value": 1.0}, {"time": 1.5, "value": 3.0}])
    assert c.sample(0.0) == 1.0 and c.sample(0.5) == 1.0  # held before the first key
    assert c.sample(1.0) == pytest.approx(2.0)
    assert c.sample(1.5) == 3.0 and c.sample(9.0) == 3.0  # held after the last key
    s = curve([{"time": 0.0, "value": 0.0}, {"time": 1.0, "value": 1.0}], interpolation="step")
    assert s.sample(0.999) == 0.0 and s.sample(1.0) == 1.0


def test_per_key_interpolation_overrides_the_curve_default():
    c = curve([{"time": 0.0, "value": 0.0, "interpolation": "step"}, {"time": 1.0, "value": 1.0},
               {"time": 2.0, "value": 0.0}])
    assert c.sample(0.5) == 0.0  # step segment
    assert c.sample(1.5) == pytest.approx(0.5)  # the curve's linear default


def test_cubic_passes_through_keys_and_is_smooth():
    keys = [{"time": 0.0, "value": 0.0}, {"time": 0.4, "value": 1.0}, {"time": 1.0, "value": -0.5},
            {"time": 1.3, "value": 0.25}]
    c = curve(keys, interpolation="cubic")
    for k in keys:
        assert c.sample(k["time"]) == pytest.approx(k["value"])
    h = 1e-6
    for k in keys[1:-1]:  # left and right slopes agree at interior keys (C1)
        t = k["time"]
        left = (c.sample(t) - c.sample(t - h)) / h
        right = (c.sample(t + h) - c.sample(t)) / h
        assert left == pytest.approx(right, abs=1e-3)
    assert (c.sample(h) - c.sample(0.0)) / h == pytest.approx(0.0, abs=1e-3)  # flat at the first key


def test_curve_model_rejects_non_finite_and_empty():
    with pytest.raises(ValueError):
        CurveSpec.model_validate({"name": "c", "keys": []})
    with pytest.raises(ValueError):
        CurveSpec.model_validate({"name": "c", "keys": [{"time": 0.0, "value": math.nan}]})
    with pytest.raises(ValueError):
        CurveSpec.model_validate({"name": "c", "keys": [{"time": 0.0, "value": 1.0, "interpolation": "bezier"}]})


def _spec(curves):
    return MontageSpec.model_validate({"segments": [{"clip": "act", "end": 2.0}], "curves": curves})


def test_validation_codes():
    clips = {"act": SOURCE.info("act")}
    good = _spec([{"name": "a", "keys": [{"time": 0, "value": 0}, {"time": 2.0, "value": 1}]}])
    assert validate_montage("m", good, clips=clips) == []
    late = _spec([{"name": "a", "keys": [{"time": 0, "value": 0}, {"time": 2.5, "value": 1}]}])
    assert codes(validate_montage("m", late, clips=clips)) == ["M017"]
    assert codes(validate_montage("m", late)) == []  # without clip lengths the end is unknown
    unordered = _spec([{"name": "a", "keys": [{"time": 1.0, "value": 0}, {"time": 1.0, "value": 1}]}])
    assert codes(validate_montage("m", unordered)) == ["M018"]
    twice = _spec([{"name": "a", "keys": [{"time": 0, "value": 0}]}, {"name": "a", "keys": [{"time": 0, "value": 1}]}])
    diags = validate_montage("m", twice)
    assert codes(diags) == ["M019"] and "curves[1].name" in diags[0].message


GRAPH_BAD = """\
variables:
  weight: {type: float}
  flag: {type: bool}
montages:
  m:
    segments: [{clip: act.bvh}]
    curves:
      - name: arm
        keys: [{time: 0.5, value: 0}, {time: 0.2, value: 1}]
on_curve: {arm: flag, leg: weight}
states:
  idle: {}
"""


def test_graph_diagnostics_are_located(tmp_path):
    from engine.graph.validate import validate_graph

    path = tmp_path / "g.yaml"
    path.write_text(GRAPH_BAD, encoding="utf-8")
    report = validate_graph(path)
    found = {d.code: d for d in report.diagnostics}
    assert {"M018", "G029", "G030"} <= set(found)
    assert (found["M018"].line, found["M018"].col) == (9, 46)  # the second key's `time` value
    assert found["G030"].line == 10 and found["G030"].severity == "error"
    assert found["G029"].line == 10 and found["G029"].severity == "warning"


CURVED = {
    "segments": [{"clip": "act", "end": 3.0}],
    "slot": "FullBody",
    "blend_in": {"time": 0.1},
    "blend_out": {"time": 0.2},
    "curves": [
        {"name": "ramp", "keys": [{"time": 0.0, "value": 0.0}, {"time": 3.0, "value": 3.0}]},
        {"name": "gate", "interpolation": "step",
         "keys": [{"time": 0.0, "value": 0.0}, {"time": 1.0, "value": 1.0}, {"time": 2.0, "value": 2.0}]},
        {"name": "wave", "interpolation": "cubic",
         "keys": [{"time": 0.0, "value": 0.0}, {"time": 0.7, "value": 1.0}, {"time": 2.2, "value": -1.0},
                  {"time": 3.0, "value": 0.0}]},
    ],
}
REFERENCE = {c["name"]: compile_curve(CurveSpec.model_validate(c)) for c in CURVED["curves"]}
DTS = st.sampled_from([0.0, 1 / 60, 1 / 30, 0.1, 0.25, 1 / 3, 0.37, 0.5, 1.0, 2.5])
# The timeline's authored times (segment bounds, curve keys): a position within SNAP_EPS of one is that
# time (`MontageTimeline.snap`), so a float sum of ticks meant to reach a key reaches it exactly.
AUTHORED = sorted({0.0, 3.0} | {float(k["time"]) for c in CURVED["curves"] for k in c["keys"]})
SNAP_EPS = 1e-9


def _snapped(position: float) -> float:
    near = min(AUTHORED, key=lambda t: abs(t - position))
    return near if abs(near - position) <= SNAP_EPS else position


def _check_curves(dts: list[float], rate: float) -> list[float]:
    """Each tick reports every curve at the montage position the tick ended on (computed here from the
    rate and the summed dt, independently of the player), until the tick the montage ends on; returns
    the reference's unsnapped positions.

    The reference snaps to the authored times like the timeline does: the summed ticks land within float
    noise (~1e-16 s) of where they were meant to, which decides a step key (the gate at 1.0 s) and the
    montage's end (3.0 s); `test_step_keys_land_exactly_after_float_sums` pins the snapping itself."""
    layer = make_layer(SOURCE, SKELETON, curved=CURVED)
    layer.play("curved", rate=rate)
    elapsed = 0.0
    ended = False
    raw = []
    for dt in dts:
        layer.advance(dt)
        if ended:
            assert layer.curves == {}
            continue
        elapsed = math.fsum([elapsed, dt])
        travel = min(abs(rate) * elapsed, 3.0)
        raw.append(travel if rate > 0 else 3.0 - travel)
        position = _snapped(raw[-1])
        assert set(layer.curves) == {"ramp", "gate", "wave"}
        for name, ref in REFERENCE.items():
            assert layer.curves[name] == pytest.approx(ref.sample(position), abs=1e-9), (name, position)
        ended = position == (3.0 if rate > 0 else 0.0)
    return raw


@settings(max_examples=60, deadline=None)
@given(dts=st.lists(DTS, min_size=1, max_size=40), rate=st.sampled_from([1.0, 2.0, 0.5, -1.0, -3.0]))
def test_curves_are_sampled_exactly_at_any_dt(dts, rate):
    _check_curves(dts, rate)


@pytest.mark.parametrize("dts, rate, key", [
    # Ticks meant to reach the gate's step key at 1.0 s sum to 0.9999999999999999.
    ([0.0, 0.5, 1 / 3, 1 / 30, 0.1, 1 / 30], 1.0, 1.0),
    # Ticks meant to reach the montage's end (3.0 s at rate 0.5) fall 4e-16 s short; the next tick has no curves.
    ([0.5, 1 / 3, 1 / 3, 2.5, 1.0, 1.0, 1 / 3, 1 / 3], 0.5, 3.0),
])
def test_curve_positions_within_float_noise_of_a_key_are_the_key(dts, rate, key):
    """The float-noise cases random property examples once drew, pinned so that they always run."""
    raw = _check_curves(dts, rate)
    assert any(r != key and abs(r - key) <= SNAP_EPS for r in raw)  # the noise the snapping absorbs


def test_step_keys_land_exactly_after_float_sums():
    """Sixty 1/60 s ticks do not sum to exactly 1.0 in floats; the step at 1.0 s still switches on
    the sixtieth tick (curve keys are snapping points of the timeline)."""
    layer = make_layer(SOURCE, SKELETON, curved=CURVED)
    layer.play("curved")
    values = []
    for _ in range(61):
        layer.advance(1 / 60)
        values.append(layer.curves["gate"])
    assert values[58] == 0.0 and values[59] == 1.0


def test_later_play_wins_and_ended_montages_leave():
    other = dict(CURVED, slot="UpperBody", curves=[{"name": "ramp", "keys": [{"time": 0.0, "value": -5.0}]}])
    layer = make_layer(SOURCE, SKELETON, curved=CURVED, other=other)
    layer.play("curved")
    layer.advance(0.5)
    assert layer.curves["ramp"] == pytest.approx(0.5)
    layer.play("other")
    layer.advance(0.5)
    assert layer.curves["ramp"] == -5.0 and layer.curves["gate"] == 1.0  # other's ramp, curved's gate
    layer.stop(blend_out=0.0)
    layer.advance(0.1)  # the stop ends both on this tick: still sampled where they stopped
    assert layer.curves["ramp"] == -5.0
    layer.advance(0.1)
    assert layer.curves == {}


MANIFEST = """\
name: tiny_curve
clips:
  - {generated: idle, tags: {stand: all}}
  - {generated: wave, tags: {waving: all}}
"""

GRAPH = """\
database: tiny_curve.yaml
variables:
  hello: {type: trigger}
  lift: {type: float, range: [0, 1]}
montages:
  greet:
    segments: [{clip: wave, start: 0.0, end: 1.0}]
    slot: UpperBody
    blend_in: {time: 0.1}
    blend_out: {time: 0.2}
    curves:
      - name: arm_up
        keys: [{time: 0.0, value: 0.0}, {time: 0.5, value: 2.0}, {time: 1.0, value: 0.0}]
on_curve: {arm_up: lift}
states:
  idle: {match: stand}
  waving: {kind: montage, montage: greet, match: stand}
  raised: {match: stand, terminal: true}
transitions:
  - {from: idle, to: waving, trigger: hello}
  - {from: waving, to: raised, when: lift > 0.6}
"""


def test_on_curve_drives_a_guard(tmp_path):
    from engine.runtime.character import FrameOutput
    from engine.runtime.engine import Engine

    (tmp_path / "tiny_curve.yaml").write_text(MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(GRAPH, encoding="utf-8")
    hero = Engine.load(tmp_path / "g.yaml", cache_dir=tmp_path / "cache").spawn()
    out = hero.update(1 / 30)
    assert isinstance(out, FrameOutput) and out.curves == {}
    seen = []
    for i in range(30):
        out = hero.update(1 / 30, {"hello": i == 0})
        seen.append((hero.state, out.curves.get("arm_up"), hero.machine.values["lift"]))
        if hero.state == "raised":
            break
    assert hero.state == "raised"
    first = next(k for k, s in enumerate(seen) if s[1] is not None)
    # The curve rises 4 per second from the montage's start; lift is clamped into [0, 1] and read by the
    # guard on the tick after the write.
    state, value, lift = seen[first + 5]
    assert value == pytest.approx(4 * 6 / 30) and lift == pytest.approx(min(value, 1.0))
    crossed = next(k for k, s in enumerate(seen) if s[2] > 0.6)
    assert seen[crossed + 1][0] == "raised" and seen[crossed][0] == "waving"
