"""Deterministic k-means on a subset's trajectory columns, with ball bounds in the full feature space.

Clustering on the trajectory part groups frames by where the character is going (the part of the
query that changes most between searches); the bounds are then computed over every feature column so
a search can prune a whole cluster with `|q - c| - r` as an exact lower bound of the distance.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from engine.core.errors import DatabaseError
from engine.database.model import Clusters

# Distances are computed in blocks of this many frames so memory stays bounded on big subsets.
_BLOCK = 8192


@dataclass(frozen=True)
class ClusterSettings:
    """k-means settings: clusters per subset from `frames_per_cluster` unless `k` names a count per query."""

    frames_per_cluster: int = 256
    k: tuple[tuple[str, int], ...] = ()
    seed: int = 0
    max_iterations: int = 10
    columns: str = "trajectory"

    def clusters_for(self, query: str, frames: int) -> int:
        """Number of clusters for a subset of `frames` frames selected by the normalised `query`."""
        wanted = dict(self.k).get(query)
        if wanted is None:
            wanted = int(round(frames / max(self.frames_per_cluster, 1)))
        return int(min(max(wanted, 1), max(frames, 1)))

    def to_json(self) -> dict:
        out = asdict(self)
        out["k"] = {q: n for q, n in self.k}
        return out

    @classmethod
    def from_json(cls, data: dict | None) -> "ClusterSettings":
        if not data:
            return cls()
        data = dict(data)
        k = data.pop("k", {}) or {}
        return cls(k=tuple(sorted((str(q), int(n)) for q, n in dict(k).items())), **data)


def _assign(points: npt.NDArray[np.float32], centres: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """(N,) index of the nearest centre; |p|^2 is the same for every centre, so argmin(|c|^2 - 2 p.c)."""
    c32 = centres.astype(np.float32)
    bias = (c32 * c32).sum(1)
    scaled = np.ascontiguousarray(-2.0 * c32.T)
    labels = np.empty(len(points), dtype=np.int64)
    for start in range(0, len(points), _BLOCK):
        d = points[start : start + _BLOCK] @ scaled
        d += bias
        labels[start : start + _BLOCK] = np.argmin(d, axis=1)
    return labels


def _sums(labels: npt.NDArray[np.int64], values: npt.NDArray[np.floating], k: int) -> npt.NDArray[np.float64]:
    """(k, D) per-cluster sums of values (N, D) (bincount per column: much faster than np.add.at)."""
    return np.stack([np.bincount(labels, weights=values[:, d], minlength=k) for d in range(values.shape[1])], axis=1)


def kmeans_plus_plus(points: npt.NDArray[np.float64], k: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """k-means++ seeding: each new centre drawn with probability proportional to squared distance."""
    n = len(points)
    centres = np.empty((k, points.shape[1]), dtype=np.float64)
    first = int(rng.integers(n))
    centres[0] = points[first]
    closest = ((points - centres[0]) ** 2).sum(1)
    for i in range(1, k):
        total = closest.sum()
        if total <= 0.0:
            # Every point already coincides with a centre: the remaining ones are duplicates.
            centres[i:] = centres[0]
            break
        pick = int(np.searchsorted(np.cumsum(closest), rng.random() * total, side="right"))
        pick = min(pick, n - 1)
        centres[i] = points[pick]
        np.minimum(closest, ((points - centres[i]) ** 2).sum(1), out=closest)
    return centres


# Above this many point-centre pairs (N * k) one flat k-means is too slow (a million frames at one
# cluster per 256 is 4e9 pairs per pass), and k-means runs in two levels instead (see `kmeans`).
FLAT_LIMIT = 200_000_000
# The coarse level of the two-level k-means is fitted on at most this many sampled points.
_COARSE_SAMPLE = 100_000


def kmeans(
    points: npt.NDArray[np.floating], k: int, *, seed: int = 0, max_iterations: int = 10,
    flat_limit: int = FLAT_LIMIT,
) -> npt.NDArray[np.int64]:
    """(N,) cluster labels from k-means++ seeding and Lloyd iterations (deterministic for a seed).

    When N * k exceeds `flat_limit`, two levels: about sqrt(k) coarse clusters fitted on a sample and
    assigned to every point, then each coarse group split into its share of the k clusters by its own
    k-means. Cost drops from N * k to about N * 2 sqrt(k) per pass; labels stay deterministic, and the
    ball bounds (computed from the members afterwards) stay exact whatever the assignment.
    """
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    k = min(max(int(k), 1), n)
    if n * k > flat_limit and k > 3:
        return _two_level(points, k, seed, max_iterations)
    return _flat(points, k, seed, max_iterations)


def _two_level(points: npt.NDArray[np.float64], k: int, seed: int, max_iterations: int) -> npt.NDArray[np.int64]:
    n = len(points)
    rng = np.random.default_rng(seed)
    coarse_k = int(np.ceil(np.sqrt(k)))
    sample = points if n <= _COARSE_SAMPLE else points[np.sort(rng.choice(n, _COARSE_SAMPLE, replace=False))]
    coarse = _flat(sample, min(coarse_k, len(sample)), seed, max_iterations)
    centres = _sums(coarse, sample, int(coarse.max()) + 1) / np.maximum(
        np.bincount(coarse, minlength=int(coarse.max()) + 1), 1)[:, None]
    groups = _assign(points.astype(np.float32), centres)
    sizes = np.bincount(groups, minlength=len(centres))
    labels = np.empty(n, dtype=np.int64)
    next_label = 0
    for g in range(len(centres)):
        if sizes[g] == 0:
            continue
        at = np.flatnonzero(groups == g)
        # Each group gets its share of the k clusters (at least one).
        share = int(min(max(round(k * sizes[g] / n), 1), sizes[g]))
        labels[at] = next_label + _flat(points[at], share, seed + 1 + g, max_iterations)
        next_label += share
    return labels


def _flat(points: npt.NDArray[np.float64], k: int, seed: int, max_iterations: int) -> npt.NDArray[np.int64]:
    """One k-means++ seeded Lloyd run of k clusters (1 <= k <= N)."""
    rng = np.random.default_rng(seed)
    centres = kmeans_plus_plus(points, k, rng)
    points32 = points.astype(np.float32)
    labels = _assign(points32, centres)
    for _ in range(max_iterations):
        counts = np.bincount(labels, minlength=k).astype(np.float64)
        sums = _sums(labels, points, k)
        filled = counts > 0
        # An emptied cluster keeps its old centre; it simply ends up with no members.
        centres[filled] = sums[filled] / counts[filled, None]
        new_labels = _assign(points32, centres)
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
    return labels


def cluster_columns(layout, columns: str) -> npt.NDArray[np.int64]:
    """Feature columns k-means runs on: the trajectory channels, or every column (`all`)."""
    if columns == "all":
        return np.arange(layout.num_features)
    cols = [np.arange(c.start, c.stop) for c in layout.channels if c.kind.startswith("trajectory")]
    if not cols:
        return np.arange(layout.num_features)
    return np.concatenate(cols)


def build_clusters(
    features: npt.NDArray[np.float32],
    indices: npt.NDArray[np.int64],
    k: int,
    *,
    columns: npt.NDArray[np.int64] | None = None,
    seed: int = 0,
    max_iterations: int = 10,
    flat_limit: int = FLAT_LIMIT,
) -> Clusters:
    """Clusters of the frames `indices`, grouped on `columns`, bounded over every column.

    Centroids (K, D) are the members' mean in the full normalised space; radii (K,) are rounded up
    in float32 so that `|features[f] - centroids[k]| <= radii[k]` holds for every member in float32.
    """
    indices = np.asarray(indices, dtype=np.int64)
    dims = features.shape[1]
    if len(indices) == 0:
        return Clusters(
            members=np.zeros(0, dtype=np.int64),
            offsets=np.zeros(1, dtype=np.int64),
            centroids=np.zeros((0, dims), dtype=np.float32),
            radii=np.zeros(0, dtype=np.float32),
        )
    if columns is None:
        columns = np.arange(dims)
    if len(columns) == 0:
        raise DatabaseError("cannot cluster on zero feature columns")
    full = features[indices].astype(np.float64)
    labels = kmeans(full[:, columns], k, seed=seed, max_iterations=max_iterations, flat_limit=flat_limit)
    # Drop clusters that ended empty and renumber densely, keeping label order.
    used, labels = np.unique(labels, return_inverse=True)
    count = len(used)
    order = np.argsort(labels, kind="stable")  # members of a cluster stay in frame order
    members = indices[order]
    sizes = np.bincount(labels, minlength=count)
    offsets = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    centroids = (_sums(labels, full, count) / sizes[:, None]).astype(np.float32)
    # Radii measured in float32 arithmetic (how searches compute), then nudged up past round-off.
    diff = features[members].astype(np.float32) - np.repeat(centroids, sizes, axis=0)
    dist = np.sqrt((diff.astype(np.float64) ** 2).sum(1))
    radii64 = np.maximum.reduceat(dist, offsets[:-1]) if len(dist) else np.zeros(count)
    radii = (radii64 * (1.0 + 1e-5) + 1e-6).astype(np.float32)
    return Clusters(members=members, offsets=offsets, centroids=centroids, radii=radii)
