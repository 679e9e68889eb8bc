"""The built-store cache is keyed on content: a source BVH edited behind a cached store is rebuilt, never
returned stale; unchanged sources reuse the store without being re-read; `statematch cache list|clear`."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from engine.cli.main import main
from engine.core.cache import list_entries
from engine.database.build import build_database
from engine.database.cache import cached_store
from engine.motion.bvh import load_bvh, save_bvh
from engine.motion.synth import generate_clip
from engine.runtime.engine import Engine

MANIFEST = """\
name: clips
fps: 30
clips:
  - file: walk.bvh
    tags: {walk: all}
  - generated: idle
    tags: {idle: all}
"""

GRAPH = """\
name: g
database: db.yaml
variables:
  go: {type: bool}
states:
  idle: {match: idle}
  walk: {match: walk}
transitions:
  - {from: idle, to: walk, when: go}
  - {from: walk, to: idle, when: not go}
"""


@pytest.fixture()
def project(tmp_path):
    root = tmp_path / "project"
    root.mkdir()
    save_bvh(generate_clip("walk_forward", fps=30), root / "walk.bvh")
    (root / "db.yaml").write_text(MANIFEST, encoding="utf-8")
    (root / "g.yaml").write_text(GRAPH, encoding="utf-8")
    return root


def _walk_range(db):
    start, stop = db.ranges[list(db.range_names).index("walk")]
    return db.local_positions[start:stop]


def test_edited_source_bvh_behind_a_cached_store_is_rebuilt(project, tmp_path):
    cache = tmp_path / "cache"
    first = Engine.load(project / "g.yaml", cache_dir=cache).db
    (store,) = cache.glob("clips-*.npz")
    # same skeleton, other motion: the running clip written over the walking one
    save_bvh(generate_clip("run_forward", fps=30), project / "walk.bvh")
    second = Engine.load(project / "g.yaml", cache_dir=cache).db
    fresh = build_database(project / "db.yaml")
    assert not np.array_equal(_walk_range(first), _walk_range(second))
    np.testing.assert_array_equal(_walk_range(second), _walk_range(fresh))
    assert second.header["source_files"] == fresh.header["source_files"]
    entries = list_entries(cache)
    assert len(entries) == 1 and entries[0].path != store  # the stale entry is gone, not kept beside


def test_same_size_edit_with_the_mtime_put_back_is_still_rebuilt(project, tmp_path):
    cache = tmp_path / "cache"
    bvh = project / "walk.bvh"
    first = Engine.load(project / "g.yaml", cache_dir=cache).db
    text = bvh.read_text(encoding="utf-8")
    stamp = bvh.stat()
    head, motion = text.split("MOTION", 1)
    lines = motion.split("\n")
    row = lines[3].split(" ")
    row[0] = f"{float(row[0]) + 1.0:.6f}"[: len(row[0])].ljust(len(row[0]), "0")  # hips x moved, same width
    lines[3] = " ".join(row)
    edited = head + "MOTION" + "\n".join(lines)
    assert len(edited) == len(text) and edited != text
    bvh.write_text(edited, encoding="utf-8")
    os.utime(bvh, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))
    second = Engine.load(project / "g.yaml", cache_dir=cache).db
    assert not np.array_equal(_walk_range(first)[0], _walk_range(second)[0])
    np.testing.assert_array_equal(_walk_range(second), _walk_range(build_database(project / "db.yaml")))


def test_an_unchanged_project_reuses_the_store(project, tmp_path):
    cache = tmp_path / "cache"
    Engine.load(project / "g.yaml", cache_dir=cache)
    (store,) = cache.glob("clips-*.npz")
    stamp = store.stat().st_mtime_ns
    again = cached_store(project / "db.yaml", cache_dir=cache)
    assert again is not None and store.stat().st_mtime_ns == stamp
    (project / "walk.bvh").write_text((project / "walk.bvh").read_text() + "\n", encoding="utf-8")
    assert cached_store(project / "db.yaml", cache_dir=cache) is None  # stale: not returned


def test_a_store_damaged_in_the_cache_is_rebuilt(project, tmp_path):
    cache = tmp_path / "cache"
    good = Engine.load(project / "g.yaml", cache_dir=cache).db
    (store,) = cache.glob("clips-*.npz")
    store.write_bytes(store.read_bytes()[:1000])
    again = Engine.load(project / "g.yaml", cache_dir=cache).db
    np.testing.assert_array_equal(good.features, again.features)
    assert load_bvh(project / "walk.bvh").num_frames > 0


def test_cache_list_and_clear(project, tmp_path, capsys):
    cache = tmp_path / "cache"
    Engine.load(project / "g.yaml", cache_dir=cache)
    (cache / "notes.txt").write_text("not ours", encoding="utf-8")
    assert main(["cache", "list", "--cache-dir", str(cache), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["entries"]
    assert [(e["name"], e["status"]) for e in listed] == [("clips", "fresh")]
    assert listed[0]["manifest"] == str((project / "db.yaml").resolve())
    save_bvh(generate_clip("run_forward", fps=30), project / "walk.bvh")
    assert main(["cache", "list", "--cache-dir", str(cache)]) == 0
    assert "stale" in capsys.readouterr().out
    assert main(["cache", "clear", "--cache-dir", str(cache)]) == 0
    assert "removed 3 files" in capsys.readouterr().out  # store, its sidecar, the digest memo
    assert sorted(p.name for p in cache.iterdir()) == ["notes.txt"]
