"""glTF 2.0 in: `.glb` / `.gltf` files as manifest clip sources, round-tripped with our own GLB export."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.database.build import build_database
from engine.motion.gltf_read import load_gltf
from engine.motion.roles import bone_roles
from engine.motion.synth import generate_clip
from engine.viz.gltf import clips_to_gltf, save_glb
from engine.viz.recorder import Recorder


@pytest.fixture(scope="module")
def run_files(tmp_path_factory):
    """A motion-matched run of the demo database, exported as GLB and BVH."""
    from engine.data import demo_manifest_path
    from engine.runtime.character import Character

    db = build_database(demo_manifest_path())
    character = Character(db)
    rec = Recorder(db.skeleton, fps=30.0, name="run")
    for frame in range(150):
        stick = (0.0, 0.0) if frame < 10 else ((0.0, 1.0) if frame < 90 else (0.8, 0.3))
        rec.add(character.update(1 / 30, {"stick": stick}))
    out = tmp_path_factory.mktemp("gltf")
    rec.save_glb(out / "run.glb")
    rec.save_bvh(out / "run.bvh")
    return out, rec


def _manifest(folder, name, file):
    path = folder / f"{name}.yaml"
    path.write_text(f"name: {name}\nfps: 30\nclips:\n  - {{file: {file}, tags: {{moving: all}}}}\n", encoding="utf-8")
    return path


def test_a_run_exported_as_glb_builds_the_same_database_as_its_bvh(run_files):
    folder, rec = run_files
    from_glb = build_database(_manifest(folder, "from_glb", "run.glb"))
    from_bvh = build_database(_manifest(folder, "from_bvh", "run.bvh"))
    assert from_glb.num_frames == from_bvh.num_frames == 150
    assert from_glb.skeleton.names == from_bvh.skeleton.names
    for field in ("local_positions", "root_positions", "root_rotations", "features"):
        np.testing.assert_allclose(getattr(from_glb, field), getattr(from_bvh, field), atol=1e-4, err_msg=field)
    # Same frames as recorded: the database's poses put every joint where the run had it.
    clip = load_gltf(folder / "run.glb")
    np.testing.assert_allclose(clip.global_positions(), rec.arrays()["global_positions"], atol=1e-4)
    assert bone_roles(clip.skeleton) == bone_roles(rec.skeleton)  # role detection as for BVH rigs


def test_gltf_json_with_a_skin_and_a_mesh_node(tmp_path):
    clip = generate_clip("walk_forward", fps=30.0)
    doc, binary = clips_to_gltf(clip)
    joints = len(clip.skeleton.names)
    doc["buffers"] = [{"byteLength": len(binary),
                       "uri": "data:application/octet-stream;base64," + base64.b64encode(binary).decode()}]
    doc["nodes"].append({"name": "Body", "mesh": 0})
    doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    doc["skins"] = [{"joints": list(range(joints))}]
    (tmp_path / "walk.gltf").write_text(json.dumps(doc), encoding="utf-8")
    got = load_gltf(tmp_path / "walk.gltf")
    assert got.skeleton.names == clip.skeleton.names and got.num_frames == clip.num_frames
    np.testing.assert_allclose(got.global_positions(), clip.global_positions(), atol=1e-5)
    db = build_database(_manifest(tmp_path, "walk", "walk.gltf"))
    assert db.num_frames == clip.num_frames


def test_bad_gltf_sources_are_located_errors(tmp_path):
    clip = generate_clip("idle", fps=30.0)
    doc, binary = clips_to_gltf(clip)
    doc["animations"] = []
    (tmp_path / "still.gltf").write_text(json.dumps({**doc, "buffers": []}), encoding="utf-8")
    with pytest.raises(StatematchError) as caught:
        build_database(_manifest(tmp_path, "still", "still.gltf"))
    assert "D203" in str(caught.value) or getattr(caught.value, "line", None) == 4
    assert "has no animation" in str(caught.value)
    (tmp_path / "junk.glb").write_bytes(b"not a gltf at all")
    with pytest.raises(StatematchError, match="neither a .glb nor glTF JSON"):
        load_gltf(tmp_path / "junk.glb")
    save_glb(clip, tmp_path / "ok.glb")
    assert load_gltf(tmp_path / "ok.glb").num_frames == clip.num_frames
