"""The two-level k-means used for big subsets keeps every guarantee of the flat one."""

from __future__ import annotations

import numpy as np

from engine.database.clusters import build_clusters, kmeans


def _points(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(n, 6)) * 0.1, axis=0).astype(np.float32)


def test_two_level_clusters_bound_every_member_and_cover_the_subset() -> None:
    feats = _points(6000, 1)
    indices = np.arange(0, 6000, 2)
    clusters = build_clusters(feats, indices, 60, columns=np.arange(3, 6), seed=3, flat_limit=1)
    np.testing.assert_array_equal(np.sort(clusters.members), indices)
    sizes = np.diff(clusters.offsets)
    assert np.all(sizes > 0)
    assert 40 <= len(sizes) <= 60 + 8  # about k: each coarse group gets its share (at least one)
    for k in range(len(sizes)):
        members = clusters.members[clusters.offsets[k] : clusters.offsets[k + 1]]
        dist = np.linalg.norm(feats[members].astype(np.float32) - clusters.centroids[k], axis=1)
        assert np.all(dist <= clusters.radii[k])
        np.testing.assert_allclose(clusters.centroids[k], feats[members].mean(0), atol=1e-5)


def test_two_level_kmeans_is_deterministic_and_seeded() -> None:
    pts = _points(4000, 2).astype(np.float64)
    a = kmeans(pts, 50, seed=5, flat_limit=1)
    b = kmeans(pts, 50, seed=5, flat_limit=1)
    c = kmeans(pts, 50, seed=6, flat_limit=1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # Labels are dense enough to be cluster ids and groups are spatially coherent: the mean within-cluster
    # spread is far below the data's spread.
    spread = np.mean([pts[a == k].std(0).mean() for k in np.unique(a)])
    assert spread < 0.5 * pts.std(0).mean()


def test_small_inputs_keep_the_flat_kmeans() -> None:
    pts = _points(500, 3).astype(np.float64)
    np.testing.assert_array_equal(kmeans(pts, 10, seed=1), kmeans(pts, 10, seed=1, flat_limit=10**12))
