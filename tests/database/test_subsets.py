"""Subsets and clusters: cached per normalised query, deterministic, bounds hold for every member."""

from __future__ import annotations

import numpy as np
import pytest

from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase

TAGS = ("walk", "run", "idle")


def make_db(frames: int = 600, seed: int = 0, clustering: dict | None = None) -> MotionDatabase:
    rng = np.random.default_rng(seed)
    features = rng.normal(size=(frames, 9)).astype(np.float32)
    layout = FeatureLayout(
        (
            FeatureChannel("left_foot_position", "bone_position", 0, 3, 0.75, "left_foot_position", "left_foot"),
            FeatureChannel("trajectory_position", "trajectory_position", 3, 9, 1.0, "trajectory_position",
                           times=(1 / 3, 2 / 3, 1.0)),
        )
    )
    flags = rng.random((frames, 3)) < 0.5
    bits = sum(flags[:, i].astype(np.uint64) << np.uint64(i) for i in range(3)).astype(np.uint64)
    db = MotionDatabase.from_arrays(features, tag_names=TAGS, tag_bits=bits, feature_layout=layout)
    if clustering is not None:
        db.header["clustering"] = clustering
    return db


def test_subset_cache_hits_and_misses():
    db = make_db()
    assert db.cache_stats() == {"hits": 0, "misses": 0}
    a = db.subset("walk|run")
    assert db.cache_stats() == {"hits": 0, "misses": 1}
    b = db.subset("  walk | run ")  # same canonical query
    assert b is a
    assert db.cache_stats() == {"hits": 1, "misses": 1}
    c = db.subset("run | walk")  # different text order is a different key
    assert c is not a
    np.testing.assert_array_equal(c.mask, a.mask)
    assert db.cache_stats() == {"hits": 1, "misses": 2}
    assert db.subset(None) is db.subset("")
    assert db.cache_stats() == {"hits": 2, "misses": 3}


def test_subset_contents_and_read_only():
    db = make_db()
    sub = db.subset("walk & !idle")
    expected = np.flatnonzero(db.frame_mask("walk") & ~db.frame_mask("idle"))
    np.testing.assert_array_equal(sub.indices, expected)
    assert sub.size == len(expected)
    assert sub.query == "walk & !idle"
    with pytest.raises(ValueError):
        sub.mask[0] = not sub.mask[0]


def test_clusters_bound_every_member_in_full_space():
    db = make_db(clustering={"frames_per_cluster": 20, "seed": 4, "max_iterations": 30})
    sub = db.subset("walk")
    clusters = db.clusters("walk")
    assert clusters.num_clusters == pytest.approx(round(sub.size / 20), abs=2)
    np.testing.assert_array_equal(np.sort(clusters.members), sub.indices)
    assert clusters.offsets[0] == 0 and clusters.offsets[-1] == sub.size
    assert np.all(np.diff(clusters.offsets) > 0)  # no empty clusters
    for k in range(clusters.num_clusters):
        members = clusters.members[clusters.offsets[k] : clusters.offsets[k + 1]]
        dist = np.linalg.norm(db.features[members] - clusters.centroids[k], axis=1)
        assert np.all(dist <= clusters.radii[k])
        np.testing.assert_allclose(clusters.centroids[k], db.features[members].mean(0), atol=1e-5)


def test_clusters_group_on_trajectory_columns():
    # Two trajectory blobs far apart, bone columns pure noise: 2 clusters must split by blob.
    rng = np.random.default_rng(1)
    features = rng.normal(size=(200, 9)).astype(np.float32)
    blob = np.repeat([0, 1], 100)
    features[:, 3:] = rng.normal(scale=0.05, size=(200, 6)) + 20.0 * blob[:, None]
    db = make_db(frames=200)
    db = MotionDatabase.from_arrays(features, feature_layout=db.feature_layout)
    db.header["clustering"] = {"k": {"": 2}}
    clusters = db.clusters(None)
    assert clusters.num_clusters == 2
    groups = {tuple(sorted(blob[clusters.members[clusters.offsets[k]:clusters.offsets[k + 1]]])) for k in range(2)}
    assert groups == {(0,) * 100, (1,) * 100}


def test_clusters_are_cached_and_deterministic():
    db = make_db(clustering={"frames_per_cluster": 16, "seed": 9})
    first = db.clusters("run")
    assert db.clusters("run ") is first
    other = make_db(clustering={"frames_per_cluster": 16, "seed": 9}).clusters("run")
    np.testing.assert_array_equal(first.members, other.members)
    np.testing.assert_array_equal(first.centroids, other.centroids)
    np.testing.assert_array_equal(first.radii, other.radii)
    reseeded = make_db(clustering={"frames_per_cluster": 16, "seed": 10}).clusters("run")
    assert not np.array_equal(first.centroids, reseeded.centroids)


def test_clusters_of_an_empty_subset():
    db = make_db()
    clusters = db.clusters("walk & !walk")
    assert clusters.num_clusters == 0
    assert clusters.members.size == 0
    np.testing.assert_array_equal(clusters.offsets, [0])


def test_explicit_k_per_query():
    db = make_db(clustering={"k": {"walk | run": 7}})
    assert db.clusters("walk|run").num_clusters == 7


def test_repeated_text_skips_parsing(monkeypatch):
    from engine.database import tagquery

    db = make_db()
    db.subset("walk & run")
    calls = []
    original = tagquery.normalise_query
    monkeypatch.setattr(tagquery, "normalise_query", lambda q: calls.append(q) or original(q))
    for _ in range(5):
        db.subset("walk & run")
    assert calls == []
    db.subset("walk&run")
    assert calls == ["walk&run"]
    assert db.cache_stats() == {"hits": 6, "misses": 1}
