"""Recorder: frames of a running character in, BVH / GLB / npz / a run directory out, all readable back."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.motion.bvh import load_bvh
from engine.viz.gltf import read_accessor, read_glb
from engine.viz.recorder import Recorder
from engine.viz.viewer import load_run


@pytest.fixture(scope="module")
def recording():
    from engine.data import demo_manifest_path
    from engine.database.build import build_database
    from engine.runtime.character import Character

    db = build_database(demo_manifest_path())
    character = Character(db)
    rec = Recorder(db.skeleton, fps=30.0, name="walk")
    outs = []
    for frame in range(45):
        out = character.update(1 / 30, {"stick": (0.0, 1.0) if frame > 5 else (0.0, 0.0)})
        rec.add(out, state="walking" if frame > 5 else "idle")
        outs.append(out)
    return db, rec, outs


def test_exports_hold_the_recorded_poses(recording, tmp_path):
    db, rec, outs = recording
    assert len(rec) == 45
    clip = load_bvh(rec.save_bvh(tmp_path / "r.bvh"))
    assert clip.num_frames == 45
    np.testing.assert_allclose(clip.global_positions()[-1], outs[-1].global_positions, atol=2e-3)
    doc, binary = read_glb(rec.save_glb(tmp_path / "r.glb"))
    sampler = doc["animations"][0]["samplers"][0]
    assert len(read_accessor(doc, binary, sampler["input"])) == 45
    with np.load(rec.save_npz(tmp_path / "r.npz")) as npz:
        assert npz["global_positions"].shape == (45, db.skeleton.num_joints, 3)
        assert list(npz["state"][:7]) == ["idle"] * 6 + ["walking"]
        assert npz["searched"].any() and npz["desired_trajectory"].shape[1] == 3
    run = load_run(rec.save_run(tmp_path / "run"))
    assert run["arrays"]["t"].shape == (45,) and any(e["type"] == "search" for e in run["events"])
    assert (tmp_path / "run" / "motion.bvh").is_file()


def test_bad_recordings_are_clear_errors(recording):
    db, _, outs = recording
    with pytest.raises(StatematchError, match="positive fps"):
        Recorder(db.skeleton, fps=0)
    with pytest.raises(StatematchError, match="nothing recorded"):
        Recorder(db.skeleton, fps=30).clip()


def test_with_the_database_search_events_carry_the_debugger_fields(tmp_path):
    from engine.runtime.engine import Engine
    from engine.viz.demo import DEMO_GRAPH
    from engine.viz.demo_database import demo_database

    db = demo_database().db
    hero = Engine.load(DEMO_GRAPH, database=db).spawn()
    rec = Recorder(db.skeleton, fps=30.0, db=db, candidates=3)
    for frame in range(40):
        rec.add(hero.update(1 / 30, {"stick": (0.0, 1.0) if frame > 5 else (0.0, 0.0)}), character=hero)
    searches = [e for e in load_run(rec.save_run(tmp_path / "run"))["events"] if e["type"] == "search"]
    assert searches and all(str(s) for s in rec.arrays()["state"])
    for e in searches:
        assert e["clip"] in db.range_names and set(e["channel_costs"]) == set(db.feature_layout.names())
        assert 1 <= len(e["best"]) <= 3 and len(e["request"]["query"]) == db.num_features
        if e["status"] == "jump":
            assert e["best"][0]["frame"] == e["best_frame"]
