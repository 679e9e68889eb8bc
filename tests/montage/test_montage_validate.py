"""The montage/slot models reject bad structure; validation finds cross-reference and timing problems."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from engine.core.diagnostics import Diagnostic
from engine.core.errors import MontageError
from engine.core.yamlio import Mark
from engine.montage.model import BlendSpec, MontageSpec, SegmentSpec, SlotSpec
from engine.montage.source import ClipInfo
from engine.montage.timeline import compile_montage
from engine.montage.validate import (
    MONTAGE_CODES,
    MontageRequest,
    codes,
    validate_all,
    validate_montage,
    validate_requests,
    validate_slots,
)

CLIPS = {"wave": ClipInfo(duration=4.0, fps=30.0), "walk": ClipInfo(duration=8.0, fps=30.0)}


def spec(**kw) -> MontageSpec:
    base = {"segments": [{"clip": "wave"}]}
    base.update(kw)
    return MontageSpec.model_validate(base)


def test_every_model_field_has_a_description():
    from engine.montage import model

    for cls in (model.MontageSpec, model.SlotSpec, model.SegmentSpec, model.SectionSpec, model.NotifySpec,
                model.NotifyStateSpec, model.BlendSpec):
        for name, field in cls.model_fields.items():
            assert field.description, f"{cls.__name__}.{name} has no description"


@pytest.mark.parametrize("bad", [
    {"segments": [{"clip": "wave"}], "unknown_key": 1},
    {"segments": []},
    {"segments": [{"clip": "wave", "start": 1.0, "start_frame": 3}]},
    {"segments": [{"clip": "wave", "start": 2.0, "end": 1.0}]},
    {"segments": [{"clip": "wave", "play_rate": 0}]},
    {"segments": [{"clip": "wave"}], "blend_in": {"time": 0.2, "curve": "linear", "halflife": 0.1}},
    {"segments": [{"clip": "wave"}], "blend_out": {"curve": "bouncy"}},
    {"segments": [{"clip": "wave"}], "root_motion": "sometimes"},
])
def test_structural_errors_are_pydantic_errors(bad):
    with pytest.raises(ValidationError):
        MontageSpec.model_validate(bad)


def test_slot_spec_rules():
    with pytest.raises(ValidationError):
        SlotSpec(root="Spine", bones=["Head"])
    with pytest.raises(ValidationError):
        SlotSpec(depth=2)
    with pytest.raises(ValidationError):
        SlotSpec(weights={"Spine": 1.5})
    assert SlotSpec(root="Spine", depth=1, group="Upper").group == "Upper"


def test_inertialize_halflife_default_and_explicit():
    assert BlendSpec(time=0.4, curve="inertialize").effective_halflife == pytest.approx(0.1)
    assert BlendSpec(time=0.0, curve="inertialize").effective_halflife == pytest.approx(0.05)
    assert BlendSpec(time=0.4, curve="inertialize", halflife=0.2).effective_halflife == 0.2


def test_valid_montage_has_no_diagnostics():
    m = spec(sections=[{"name": "a", "start": 0, "next": "b"}, {"name": "b", "start": 1.0}],
             notifies=[{"name": "n", "time": 4.0}], notify_states=[{"name": "w", "begin": 0.5, "end": 3.0}])
    assert validate_montage("m", m, clips=CLIPS, slots={"FullBody": SlotSpec()}) == []


def test_every_code_is_documented():
    assert set(MONTAGE_CODES) == {f"M{i:03d}" for i in range(1, 20)}


@pytest.mark.parametrize("kw, code, severity, needle", [
    ({"segments": [{"clip": "wav"}]}, "M001", "error", "did you mean 'wave'"),
    ({"sections": [{"name": "a", "next": "bb"}, {"name": "b", "start": 1}]}, "M002", "error", "did you mean 'b'"),
    ({"slot": "UpperBdy"}, "M003", "error", "did you mean 'UpperBody'"),
    ({"sections": [{"name": "a", "next": "b"}, {"name": "b", "start": 1, "next": "a"}]}, "M004", "warning", "loop_intentional"),
    ({"notifies": [{"name": "late", "time": 4.5}]}, "M005", "error", "0..4"),
    ({"notify_states": [{"name": "w", "begin": 1.0, "end": 9.0}]}, "M005", "error", "0..4"),
    ({"sections": [{"name": "a", "start": 0.5}]}, "M006", "error", "start: 0"),
    ({"sections": [{"name": "a"}, {"name": "b", "start": 5.0}]}, "M006", "error", "below 4"),
    ({"sections": [{"name": "a"}, {"name": "b", "start": 2.0}, {"name": "c", "start": 1.0}]}, "M006", "error", "time order"),
    ({"notify_states": [{"name": "w", "begin": 2.0, "end": 1.0}]}, "M007", "error", "after the begin"),
    ({"segments": [{"clip": "wave", "end": 5.0}]}, "M010", "error", "120 frames"),
    ({"segments": [{"clip": "wave", "start_frame": 200}]}, "M010", "error", "0..4"),
    ({"sections": [{"name": "a"}, {"name": "a", "start": 1.0}]}, "M011", "error", "unique"),
    ({"sections": [{"name": "a", "next": "a"}], "loop_intentional": True, "notifies": [{"name": "n", "time": 4.0}]},
     "M014", "warning", "a little earlier"),
])
def test_each_problem_has_its_code(kw, code, severity, needle):
    slots = {"FullBody": SlotSpec(), "UpperBody": SlotSpec(root="Spine")}
    diags = validate_montage("m", spec(**kw), clips=CLIPS, slots=slots)
    found = [d for d in diags if d.code == code]
    assert found, diags
    assert found[0].severity == severity
    assert needle in found[0].message + " " + found[0].hint


def test_self_loop_warns_unless_intentional():
    looping = {"sections": [{"name": "a", "next": "a"}]}
    assert codes(validate_montage("m", spec(**looping), clips=CLIPS)) == ["M004"]
    assert validate_montage("m", spec(loop_intentional=True, **looping), clips=CLIPS) == []
    # A loop with an exit from code is still a loop in the links; a chain that ends is not.
    chain = {"sections": [{"name": "a", "next": "b"}, {"name": "b", "start": 1.0}]}
    assert validate_montage("m", spec(**chain), clips=CLIPS) == []


def test_two_cycles_warn_once_each():
    m = spec(sections=[{"name": "a", "next": "a"}, {"name": "b", "start": 1, "next": "c"}, {"name": "c", "start": 2, "next": "b"}])
    assert codes(validate_montage("m", m, clips=CLIPS)) == ["M004", "M004"]


def test_without_clips_no_clip_checks_and_no_length_checks():
    m = spec(segments=[{"clip": "nope"}], notifies=[{"name": "n", "time": 99.0}])
    assert validate_montage("m", m) == []


def test_locate_callback_places_diagnostics():
    seen = []

    def locate(path):
        seen.append(path)
        return ("graph.yaml", 12, 7)

    diags = validate_montage("m", spec(sections=[{"name": "a", "next": "zz"}]), clips=CLIPS, locate=locate)
    assert [(d.file, d.line, d.col, d.code) for d in diags] == [("graph.yaml", 12, 7, "M002")]
    assert seen == [("montages", "m", "sections", 0, "next")]
    mark = Mark("g.yaml", 3, 4, 3, 6)
    d = validate_montage("m", spec(slot="x"), slots={"FullBody": SlotSpec()}, locate=lambda p: mark)[0]
    assert (d.file, d.line, d.col, d.end_col) == ("g.yaml", 3, 4, 6)


def test_unlocated_diagnostics_name_the_path():
    d = validate_montage("m", spec(sections=[{"name": "a", "next": "zz"}]), clips=CLIPS)[0]
    assert isinstance(d, Diagnostic)
    assert d.message.startswith("montages.m.sections[0].next: ")


def test_slot_bones_checked_against_skeleton(skeleton):
    slots = {
        "Upper": SlotSpec(root="Spin"),
        "Arms": SlotSpec(bones=["ArmL", "HandX"]),
        "W": SlotSpec(weights={"Chest": 0.5, "Heda": 1.0}),
        "Empty": SlotSpec(bones=[]),
        "Ok": SlotSpec(root="Spine", depth=1),
    }
    diags = validate_slots(slots, skeleton)
    assert codes(diags) == ["M009", "M009", "M009", "M013"]
    assert "did you mean 'Spine'" in diags[0].hint
    assert diags[1].message.startswith("slots.Arms.bones[1]")
    assert "did you mean 'Head'" in diags[2].hint


def test_requests_of_one_state():
    slots = {"FullBody": SlotSpec(group="Full"), "UpperBody": SlotSpec(group="Upper", root="Spine"),
             "Arms": SlotSpec(group="Upper", root="ArmL")}
    montages = {"wave": spec(slot="UpperBody"), "point": spec(slot="Arms"), "roll": spec(),
                "combo": spec(sections=[{"name": "one"}])}
    ok = [MontageRequest("wave"), MontageRequest("roll")]
    assert validate_requests(ok, montages, slots, state="s") == []
    clash = [MontageRequest("wave", path=("states", "s", "play", 0)), MontageRequest("point", path=("states", "s", "play", 1))]
    diags = validate_requests(clash, montages, slots, state="s")
    assert codes(diags) == ["M008"]
    assert "'Upper'" in diags[0].message and diags[0].message.startswith("states.s.play[1]")
    bad = [MontageRequest("wav"), MontageRequest("roll", slot="Nope"), MontageRequest("combo", section="two")]
    assert codes(validate_requests(bad, montages, slots)) == ["M012", "M003", "M002"]


def test_validate_all_combines(skeleton):
    diags = validate_all({"m": spec(slot="Nope")}, {"FullBody": SlotSpec(root="Hipz")}, clips=CLIPS, skeleton=skeleton)
    assert codes(diags) == ["M003", "M009"]


class _Info:
    def __init__(self, infos):
        self.infos = infos

    def info(self, clip):
        return self.infos.get(clip)

    def sample(self, clip, time):  # pragma: no cover - compile never samples
        raise AssertionError


def test_compile_resolves_timeline_and_raises_on_errors():
    m = spec(segments=[{"clip": "wave", "start": 1.0, "end": 3.0, "play_rate": 2.0},
                       {"clip": "walk", "start_frame": 30, "end_frame": 90}],
             sections=[{"name": "a", "next": "b"}, {"name": "b", "start": 0.5}],
             notifies=[{"name": "z", "time": 2.0}, {"name": "y", "time": 0.2}])
    c = compile_montage("m", m, _Info(CLIPS))
    assert c.length == pytest.approx(1.0 + 2.0)
    assert c.section_names == ("a", "b") and c.section_ends == (0.5, c.length) and c.section_next == (1, -1)
    assert c.notify_names == ("y", "z")
    assert c.clip_time(0.5) == ("wave", 2.0)
    assert c.clip_time(2.0) == ("walk", pytest.approx(2.0))
    with pytest.raises(MontageError, match="M001"):
        compile_montage("m", spec(segments=[{"clip": "nope"}]), _Info(CLIPS))
    assert SegmentSpec(clip="x").play_rate == 1.0


def test_root_motion_outside_the_root_joint_warns(skeleton):
    from engine.montage.validate import validate_root_motion

    slots = {"FullBody": SlotSpec(), "UpperBody": SlotSpec(root="Spine")}
    montages = {"roll": spec(root_motion="apply"), "wave": spec(slot="UpperBody", root_motion="apply"),
                "nod": spec(slot="UpperBody")}
    diags = validate_root_motion(montages, slots, skeleton, root_joint="Hips")
    assert codes(diags) == ["M015"] and "'wave'" in diags[0].message
    assert codes(validate_all(montages, slots, skeleton=skeleton)) == ["M015"]  # hips found by its role
