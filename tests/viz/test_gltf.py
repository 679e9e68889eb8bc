"""The hand-written .glb exporter: container structure per the glTF 2.0 spec and the animation read back."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import StatematchError
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton
from engine.motion.synth import generate_clip
from engine.viz.gltf import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, glb_bytes, clips_to_gltf, read_accessor, read_glb, save_glb


@pytest.fixture(scope="module")
def clips():
    return [generate_clip("walk_forward", fps=30.0), generate_clip("wave", fps=30.0)]


@pytest.fixture(scope="module")
def glb(clips, tmp_path_factory):
    path = save_glb(clips, tmp_path_factory.mktemp("gltf") / "motion.glb")
    return path.read_bytes()


def test_container_header_and_chunks_follow_the_spec(glb):
    magic, version, length = struct.unpack_from("<III", glb, 0)
    assert (magic, version, length) == (GLB_MAGIC, 2, len(glb))
    json_len, json_type = struct.unpack_from("<II", glb, 12)
    assert json_type == CHUNK_JSON and json_len % 4 == 0
    text = glb[20 : 20 + json_len]
    assert set(text[len(text.rstrip(b" ")) :]) <= {0x20}
    json.loads(text)
    bin_len, bin_type = struct.unpack_from("<II", glb, 20 + json_len)
    assert bin_type == CHUNK_BIN and bin_len % 4 == 0
    assert 20 + json_len + 8 + bin_len == len(glb)


def test_padding_bytes_are_spaces_for_json_and_zeros_for_bin():
    doc = {"asset": {"version": "2.0"}, "x": "a"}
    data = glb_bytes(doc, b"\x01\x02\x03")
    json_len = struct.unpack_from("<I", data, 12)[0]
    raw = data[20 : 20 + json_len]
    body = json.dumps(doc, separators=(",", ":"), sort_keys=True).encode()
    assert raw == body + b" " * (json_len - len(body)) and json_len % 4 == 0
    bin_len = struct.unpack_from("<I", data, 20 + json_len)[0]
    assert bin_len == 4 and data[-4:] == b"\x01\x02\x03\x00"


def test_accessors_and_buffer_views_are_consistent(glb):
    doc, binary = read_glb(glb)
    assert doc["asset"]["version"] == "2.0"
    assert doc["buffers"][0]["byteLength"] <= len(binary) < doc["buffers"][0]["byteLength"] + 4
    sizes = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
    for accessor in doc["accessors"]:
        view = doc["bufferViews"][accessor["bufferView"]]
        assert accessor["componentType"] == 5126
        assert view["byteOffset"] % 4 == 0
        assert view["byteLength"] == accessor["count"] * sizes[accessor["type"]] * 4
        assert view["byteOffset"] + view["byteLength"] <= doc["buffers"][0]["byteLength"]


def test_node_hierarchy_is_the_skeleton(glb, clips):
    doc, _ = read_glb(glb)
    skeleton = clips[0].skeleton
    nodes = doc["nodes"]
    parent_of = {child: i for i, node in enumerate(nodes) for child in node.get("children", [])}
    for j, name in enumerate(skeleton.names):
        assert nodes[j]["name"] == name
        assert parent_of.get(j, -1) == skeleton.parents[j]
        np.testing.assert_allclose(nodes[j].get("translation", [0, 0, 0]), skeleton.offsets[j])
    ends = nodes[skeleton.num_joints :]
    assert len(ends) == len(skeleton.end_sites)
    assert doc["scenes"][doc["scene"]]["nodes"] == [0]


def test_animation_samplers_and_time_inputs(glb, clips):
    doc, binary = read_glb(glb)
    assert [a["name"] for a in doc["animations"]] == ["walk_forward", "wave"]
    for animation, clip in zip(doc["animations"], clips):
        targets = {(c["target"]["node"], c["target"]["path"]) for c in animation["channels"]}
        assert {(j, "rotation") for j in range(clip.skeleton.num_joints)} <= targets
        assert (0, "translation") in targets
        for sampler in animation["samplers"]:
            assert sampler["interpolation"] == "LINEAR"
            time = doc["accessors"][sampler["input"]]
            out = doc["accessors"][sampler["output"]]
            assert time["count"] == out["count"] == clip.num_frames
            assert time["min"] == [0.0] and time["max"][0] == pytest.approx(clip.duration, abs=1e-6)
            times = read_accessor(doc, binary, sampler["input"])
            assert np.all(np.diff(times) > 0)


def test_animation_reads_back_as_the_source_clip(glb, clips):
    doc, binary = read_glb(glb)
    for animation, clip in zip(doc["animations"], clips):
        rotations = np.zeros_like(clip.local_rotations)
        positions = np.broadcast_to(clip.skeleton.offsets, clip.local_positions.shape).copy()
        for channel in animation["channels"]:
            data = read_accessor(doc, binary, animation["samplers"][channel["sampler"]]["output"])
            node = channel["target"]["node"]
            if channel["target"]["path"] == "rotation":
                rotations[:, node] = data[:, [3, 0, 1, 2]]  # glTF (x, y, z, w) -> (w, x, y, z)
                # Consecutive keys are in the same hemisphere so LINEAR slerps take the short way.
                assert np.all(np.sum(data[1:] * data[:-1], axis=-1) >= 0)
            else:
                positions[:, node] = data
        assert np.all(quat.angle_between(rotations, clip.local_rotations) < 1e-3)
        np.testing.assert_allclose(positions, clip.local_positions, atol=1e-5)


def test_mismatched_skeletons_and_bad_files_raise():
    other = Skeleton(("a", "b"), np.array([-1, 0]), np.zeros((2, 3)))
    stray = Clip(other, 30.0, quat.identity((3, 2)), np.zeros((3, 2, 3)), name="stray")
    with pytest.raises(StatematchError, match="different skeleton"):
        clips_to_gltf([generate_clip("idle", fps=10.0), stray])
    with pytest.raises(StatematchError, match="not a glTF 2 binary"):
        read_glb(b"\x00" * 32)
    with pytest.raises(StatematchError, match="nothing to export"):
        clips_to_gltf([])
