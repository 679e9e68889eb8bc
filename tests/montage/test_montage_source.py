"""Pose sources: clips and database ranges sampled in continuous time; chained lookup."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import MontageError
from engine.montage import ChainedPoseSource, ClipPoseSource, DatabasePoseSource, MontageRequest, PoseSource
from engine.montage.source import sample_clip
from montage_helpers import make_layer, wavy_clip


def test_sample_clip_is_exact_on_frames_and_interpolates_between():
    clip = wavy_clip("c", 1.0, fps=10.0)
    rot, pos = sample_clip(clip, 0.3)
    assert np.array_equal(rot, clip.local_rotations[3]) and np.array_equal(pos, clip.local_positions[3])
    rot, pos = sample_clip(clip, 0.35)
    expected = quat.slerp(clip.local_rotations[3], clip.local_rotations[4], 0.5)
    assert np.allclose(rot, expected, atol=1e-12)
    # Clamped outside the clip.
    assert np.array_equal(sample_clip(clip, -1.0)[0], clip.local_rotations[0])
    assert np.array_equal(sample_clip(clip, 9.0)[0], clip.local_rotations[-1])


def fake_db():
    a, b = wavy_clip("a", 1.0, fps=10.0), wavy_clip("b", 2.0, fps=10.0, phase=1.0)
    rot = np.concatenate([a.local_rotations, b.local_rotations]).astype(np.float32)
    pos = np.concatenate([a.local_positions, b.local_positions]).astype(np.float32)
    return SimpleNamespace(fps=10.0, ranges=np.array([[0, 11], [11, 32]]), range_names=("a", "b"),
                           local_rotations=rot, local_positions=pos), b


def test_database_source_reads_named_ranges():
    db, b = fake_db()
    src = DatabasePoseSource(db)
    assert isinstance(src, PoseSource)
    assert src.info("b").duration == pytest.approx(2.0) and src.info("zz") is None
    rot, _ = src.sample("b", 0.5)
    assert np.allclose(rot, b.local_rotations[5], atol=1e-6)
    rot, _ = src.sample("b", 0.55)
    assert np.allclose(quat.abs(rot), quat.abs(quat.slerp(b.local_rotations[5], b.local_rotations[6], 0.5)), atol=1e-6)
    with pytest.raises(MontageError, match="did you mean 'b'"):
        src.sample("B", 0.0)


def test_chained_source_takes_the_first_that_knows_a_clip():
    db, _ = fake_db()
    clips = ClipPoseSource({"a": wavy_clip("a", 3.0, fps=10.0, phase=2.0)})
    chain = ChainedPoseSource(clips, DatabasePoseSource(db))
    assert chain.info("a").duration == pytest.approx(3.0)
    assert chain.info("b").duration == pytest.approx(2.0)
    assert chain.info("c") is None
    with pytest.raises(MontageError):
        chain.sample("c", 0.0)


def test_from_files_uses_the_loader(tmp_path):
    loaded = []

    def loader(path):
        loaded.append(str(path))
        return wavy_clip("x", 1.0)

    src = ClipPoseSource.from_files({"x": tmp_path / "x.bvh"}, loader=loader)
    assert src.names == ("x",) and loaded == [str(tmp_path / "x.bvh")]


def test_play_request_and_json_events(source, skeleton):
    layer = make_layer(source, skeleton, m={"segments": [{"clip": "act", "end": 1.0}], "slot": "FullBody",
                                            "sections": [{"name": "a"}, {"name": "b", "start": 0.5}],
                                            "notifies": [{"name": "n", "time": 0.75}]})
    inst = layer.play_request(MontageRequest("m", slot="UpperBody", section="b", rate=0.5))
    assert (inst.slot, inst.section_name, inst.rate, inst.group) == ("UpperBody", "b", 0.5, "Upper")
    events = layer.advance(1.0)
    assert [e["type"] for e in events] == ["notify", "montage_blending_out", "montage_ended"]
    assert all(e["instance"] == inst.serial for e in events)
    json.dumps(events)  # plain JSON types only, for events.jsonl


def test_build_pose_source_from_files_and_database(tmp_path, skeleton):
    from engine.montage import MontageSpec
    from engine.montage.source import build_pose_source, clip_infos
    from engine.motion.skeleton import Skeleton

    (tmp_path / "clips").mkdir()
    (tmp_path / "clips" / "wave.bvh").write_text("stand-in: the loader below is a fake")
    db, _ = fake_db()
    loads = []

    def loader(path):
        loads.append(path.name)
        return wavy_clip("wave", 2.0)

    montages = {"w": MontageSpec(segments=[{"clip": "clips/wave.bvh"}, {"clip": "b"}, {"clip": "clips/wave.bvh"}])}
    src = build_pose_source(montages, base_dir=tmp_path, db=db, skeleton=skeleton, loader=loader)
    assert loads == ["wave.bvh"]
    infos = clip_infos(montages, src)
    assert infos["clips/wave.bvh"].duration == pytest.approx(2.0) and infos["b"].duration == pytest.approx(2.0)
    with pytest.raises(MontageError, match="not found"):
        build_pose_source({"w": MontageSpec(segments=[{"clip": "nope.bvh"}])}, base_dir=tmp_path, db=db, loader=loader)
    other = Skeleton(("A", "B"), np.array([-1, 0]), np.zeros((2, 3)))

    def other_loader(path):
        c = wavy_clip("x", 1.0)
        return c.__class__(other, c.fps, c.local_rotations[:, :2], c.local_positions[:, :2], name="x")

    with pytest.raises(MontageError, match="another skeleton"):
        build_pose_source(montages, base_dir=tmp_path, skeleton=skeleton, loader=other_loader)
