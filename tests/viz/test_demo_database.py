"""The cached demo database: built once, loaded after, rebuilt when damaged or when its inputs change."""

from __future__ import annotations

import numpy as np

from engine.data import demo_manifest_path
from engine.viz.demo_database import cache_key, cache_root, demo_database


def test_built_once_then_loaded_from_the_cache(tmp_path):
    first = demo_database(root=tmp_path)
    assert not first.from_cache and first.path.is_file() and first.path.parent == tmp_path
    second = demo_database(root=tmp_path)
    assert second.from_cache and second.path == first.path
    np.testing.assert_array_equal(second.db.features, first.db.features)
    assert second.db.tag_names == first.db.tag_names
    assert [p.name for p in tmp_path.iterdir()] == [first.path.name]  # no temporary files left behind


def test_a_damaged_store_is_rebuilt(tmp_path):
    path = demo_database(root=tmp_path).path
    path.write_bytes(b"not a store")
    again = demo_database(root=tmp_path)
    assert not again.from_cache and again.db.num_ranges == 27


def test_the_key_follows_the_manifest(tmp_path):
    text = demo_manifest_path().read_text()
    changed = tmp_path / "manifest.yaml"
    changed.write_text(text.replace("tags: {wave: all, idle: all}", "tags: {wave: all}"))
    assert cache_key(changed) != cache_key(demo_manifest_path())
    assert cache_key(demo_manifest_path()) == cache_key(demo_manifest_path())


def test_no_cache_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "c"))
    assert cache_root() == tmp_path / "c"
    result = demo_database(cache=False)
    assert result.path is None and not result.from_cache and not (tmp_path / "c").exists()
