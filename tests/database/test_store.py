"""The .npz store: lossless round trip, and clear errors for corrupt, foreign or mismatched stores."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from engine.core.errors import DatabaseError
from engine.database import store
from engine.database.build import build_database
from engine.database.manifest import manifest_from_text
from engine.database.model import MotionDatabase

MANIFEST = """\
clips:
  - generated: walk_forward
    tags: {walk: all}
    exclude: [0, 3]
    cost_bias: 0.1
  - generated: walk_strafe_left
    mirror: both
    block_transition_in: "0s..0.2s"
clustering: {frames_per_cluster: 32, seed: 3}
"""


@pytest.fixture(scope="module")
def manifest():
    return manifest_from_text(MANIFEST, "store.yaml")


@pytest.fixture(scope="module")
def db(manifest):
    return build_database(manifest)


def test_round_trip_is_lossless(db, tmp_path):
    path = tmp_path / "db.npz"
    db.save(path)
    loaded = MotionDatabase.load(path)
    for name in store.ARRAYS:
        a, b = getattr(db, name), getattr(loaded, name)
        assert a.dtype == b.dtype, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    np.testing.assert_array_equal(loaded.skeleton.offsets, db.skeleton.offsets)
    np.testing.assert_array_equal(loaded.skeleton.parents, db.skeleton.parents)
    assert loaded.skeleton.names == db.skeleton.names
    assert loaded.skeleton.end_sites == db.skeleton.end_sites
    assert loaded.feature_layout == db.feature_layout
    assert loaded.range_names == db.range_names
    assert loaded.tag_names == db.tag_names
    assert loaded.fps == db.fps
    for key, value in db.header.items():
        assert loaded.header[key] == value, key
    assert loaded.header["format_version"] == store.FORMAT_VERSION
    # Derived data agrees too.
    np.testing.assert_array_equal(loaded.frame_mask("walk & !slow"), db.frame_mask("walk & !slow"))
    c1, c2 = db.clusters("walk"), loaded.clusters("walk")
    np.testing.assert_array_equal(c1.members, c2.members)
    np.testing.assert_array_equal(c1.radii, c2.radii)


def test_save_keeps_the_exact_name_and_needs_no_pickle(db, tmp_path):
    path = tmp_path / "store.bin"
    db.save(path)
    assert path.is_file() and not (tmp_path / "store.bin.npz").exists()
    with np.load(path, allow_pickle=False) as data:
        assert all(data[name].dtype != object for name in data.files)


def test_from_arrays_databases_round_trip(tmp_path):
    db = MotionDatabase.from_arrays(np.arange(12, dtype=np.float32).reshape(6, 2), [[0, 4], [4, 6]],
                                    tag_names=("a",), tag_bits=np.array([1, 0, 1, 0, 1, 1], dtype=np.uint64))
    db.save(tmp_path / "small.npz")
    loaded = MotionDatabase.load(tmp_path / "small.npz")
    np.testing.assert_array_equal(loaded.features, db.features)
    np.testing.assert_array_equal(loaded.ranges, db.ranges)
    np.testing.assert_array_equal(loaded.frame_mask("a"), [True, False, True, False, True, True])


def test_missing_store(tmp_path):
    with pytest.raises(DatabaseError) as info:
        MotionDatabase.load(tmp_path / "nothing.npz")
    assert "no database store" in info.value.message
    assert "statematch build MANIFEST -o" in info.value.hint


def test_truncated_store(db, tmp_path):
    path = tmp_path / "db.npz"
    db.save(path)
    data = path.read_bytes()
    for cut in (len(data) // 2, 100, 10):
        (tmp_path / "cut.npz").write_bytes(data[:cut])
        with pytest.raises(DatabaseError) as info:
            MotionDatabase.load(tmp_path / "cut.npz")
        assert "truncated or corrupt" in info.value.message
        assert "statematch build" in info.value.hint


def test_garbage_and_foreign_npz(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"definitely not a zip file" * 10)
    with pytest.raises(DatabaseError, match="truncated or corrupt"):
        MotionDatabase.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "foreign.npz", x=np.zeros(3))
    with pytest.raises(DatabaseError, match="not a statematch database store"):
        MotionDatabase.load(tmp_path / "foreign.npz")


def rewrite(path, out, *, header_change=None, drop=None, replace=None):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(arrays["header"].tobytes())
    if header_change:
        header_change(header)
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    for name in drop or ():
        del arrays[name]
    arrays.update(replace or {})
    with open(out, "wb") as handle:
        np.savez(handle, **arrays)


def test_other_format_version(db, tmp_path):
    db.save(tmp_path / "db.npz")
    rewrite(tmp_path / "db.npz", tmp_path / "v2.npz", header_change=lambda h: h.update(format_version=2))
    with pytest.raises(DatabaseError) as info:
        MotionDatabase.load(tmp_path / "v2.npz")
    assert "format version 2" in info.value.message and f"reads version {store.FORMAT_VERSION}" in info.value.message
    assert "statematch build" in info.value.hint


def test_missing_array_and_bad_shapes(db, tmp_path):
    db.save(tmp_path / "db.npz")
    rewrite(tmp_path / "db.npz", tmp_path / "missing.npz", drop=["tag_bits"])
    with pytest.raises(DatabaseError, match="arrays missing: tag_bits"):
        MotionDatabase.load(tmp_path / "missing.npz")
    rewrite(tmp_path / "db.npz", tmp_path / "shape.npz", replace={"contacts": np.zeros((3, 2), dtype=bool)})
    with pytest.raises(DatabaseError, match="contacts has shape"):
        MotionDatabase.load(tmp_path / "shape.npz")
    rewrite(tmp_path / "db.npz", tmp_path / "header.npz", header_change=lambda h: h.pop("feature_layout"))
    with pytest.raises(DatabaseError, match="corrupt"):
        MotionDatabase.load(tmp_path / "header.npz")


def test_manifest_hash_check(db, manifest, tmp_path):
    path = tmp_path / "db.npz"
    db.save(path)
    assert MotionDatabase.load(path, manifest=manifest).num_frames == db.num_frames
    manifest_file = tmp_path / "store.yaml"
    manifest_file.write_text(MANIFEST)
    MotionDatabase.load(path, manifest=manifest_file)  # the same content from a file matches
    changed = tmp_path / "changed.yaml"
    changed.write_text(MANIFEST.replace("cost_bias: 0.1", "cost_bias: 0.2"))
    with pytest.raises(DatabaseError) as info:
        MotionDatabase.load(path, manifest=changed)
    assert str(changed) in info.value.message and str(path) in info.value.message
    assert info.value.hint == f"rebuild it with `statematch build {changed} -o {path}`"
    other_schema = tmp_path / "schema.yaml"
    other_schema.write_text(MANIFEST + "features:\n  - {kind: trajectory_position, times: [0.5]}\n")
    with pytest.raises(DatabaseError, match="was not built from manifest"):
        MotionDatabase.load(path, manifest=other_schema)


def test_store_is_a_plain_zip_of_npy(db, tmp_path):
    path = tmp_path / "db.npz"
    db.save(path)
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
    assert {"features.npy", "header.npy", "tag_bits.npy", "skeleton_offsets.npy"} <= names


def test_source_files_check(tmp_path):
    from engine.motion.bvh import save_bvh
    from engine.motion.synth import generate_clip

    save_bvh(generate_clip("walk_forward", fps=30.0), tmp_path / "a.bvh")
    save_bvh(generate_clip("idle", fps=30.0), tmp_path / "b.bvh")
    manifest = tmp_path / "files.yaml"
    manifest.write_text("clips:\n  - file: '*.bvh'\n")
    db = build_database(manifest)
    assert sorted(db.header["source_files"]) == ["a.bvh", "b.bvh"]
    db.save(tmp_path / "db.npz")
    MotionDatabase.load(tmp_path / "db.npz", manifest=manifest, check_sources=True)
    original = (tmp_path / "a.bvh").read_bytes()
    save_bvh(generate_clip("idle", fps=30.0), tmp_path / "c.bvh")
    with pytest.raises(DatabaseError, match="source c.bvh is not in"):
        MotionDatabase.load(tmp_path / "db.npz", manifest=manifest, check_sources=True)
    (tmp_path / "c.bvh").unlink()
    save_bvh(generate_clip("walk_forward_fast", fps=30.0), tmp_path / "a.bvh")
    MotionDatabase.load(tmp_path / "db.npz", manifest=manifest)  # not checked unless asked
    with pytest.raises(DatabaseError, match="source a.bvh changed since"):
        MotionDatabase.load(tmp_path / "db.npz", manifest=manifest, check_sources=True)
    (tmp_path / "a.bvh").unlink()
    with pytest.raises(DatabaseError, match="no longer lists: a.bvh"):
        MotionDatabase.load(tmp_path / "db.npz", manifest=manifest, check_sources=True)
    (tmp_path / "a.bvh").write_bytes(original)
    MotionDatabase.load(tmp_path / "db.npz", manifest=manifest, check_sources=True)
