"""An exact nearest-database-frame index for the learned runtime's reports.

With a database given, every output frame of a learned character reports the database frame nearest to
its features (`LearnedSource.report`: how tag compliance is measured). A brute-force scan reads every
frame's features (10 MB on Bandai) at every update, which cost ~10x a lookup update. This index sorts the
frames, turned onto their principal axes (a rotation: the same distances; the first columns then tell
most of a distance, so a frame's scan stops after a few), into k-means cells with each cell's radius, so a query scans the cells in the order of their lower
bound (distance to the centre less the radius) and stops where that bound exceeds the best distance found:
the same frame as the full scan (squared Euclidean distance in float64; ties to the lowest frame index),
reading a few cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

CACHE_KEY = "learned.nearest_index"
CELLS = 256
LLOYD_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class NearestIndex:
    """features (F, D) float64 on the principal axes, sorted by cell; frames (F,) each sorted row's
    database frame; mean (D,) and axes (D, D): a query's turn onto them ((x - mean) @ axes); centroids
    (C, D) float64; radii (C,) float64 (the largest member distance, a hair up); starts (C + 1,)."""

    features: npt.NDArray[np.float64]
    frames: npt.NDArray[np.int64]
    centroids: npt.NDArray[np.float64]
    radii: npt.NDArray[np.float64]
    starts: npt.NDArray[np.int64]
    mean: npt.NDArray[np.float64]
    axes: npt.NDArray[np.float64]
    rows: npt.NDArray[np.int64]  # (F,) each database frame's row in `features`

    def nearest(self, x: npt.ArrayLike, near: int = -1) -> int:
        """The database frame nearest to features x (D,) (normalised, as the database's). near: a frame
        likely near it (the last answer): it and the frame after it are measured first, which only makes
        the scan shorter (the answer is the same)."""
        from engine.learned.kernels import nearest_frame

        q = (np.asarray(x, dtype=np.float64) - self.mean) @ self.axes
        hints = self._hints
        if 0 <= near < len(self.rows):
            hints[0] = self.rows[near]
            hints[1] = self.rows[near + 1] if near + 1 < len(self.rows) else -1
        else:
            hints[0] = hints[1] = -1
        return int(nearest_frame(q, self.features, self.frames, self.centroids, self.radii, self.starts, hints))


def _assign(points: npt.NDArray[np.float64], centroids: npt.NDArray[np.float64], chunk: int = 8192):
    norms = (centroids ** 2).sum(1)
    out = np.empty(len(points), dtype=np.int64)
    for a in range(0, len(points), chunk):
        out[a:a + chunk] = np.argmin(norms[None] - 2.0 * (points[a:a + chunk] @ centroids.T), axis=1)
    return out


def nearest_index(features: npt.ArrayLike, cells: int = CELLS, seed: int = 0) -> NearestIndex:
    """The index of a database's features (F, D) (a few Lloyd rounds: the cells only need to be compact)."""
    x = np.asarray(features, dtype=np.float64)
    mean = x.mean(0)
    axes = np.linalg.svd(x - mean, full_matrices=False)[2].T  # (D, D), by decreasing variance
    points = np.ascontiguousarray((x - mean) @ axes)
    n = len(points)
    k = max(1, min(cells, n // 16 + 1))
    rng = np.random.default_rng(seed)
    centroids = points[rng.choice(n, k, replace=False)].copy()
    for _ in range(LLOYD_ROUNDS):
        cell = _assign(points, centroids)
        sums = np.zeros_like(centroids)
        np.add.at(sums, cell, points)
        counts = np.bincount(cell, minlength=k)
        full = counts > 0
        centroids[full] = sums[full] / counts[full, None]
    cell = _assign(points, centroids)
    order = np.lexsort((points[:, 0], cell))  # by cell, each cell's rows by their first column (nearest_frame)
    starts = np.searchsorted(cell[order], np.arange(k + 1)).astype(np.int64)
    dist = np.sqrt(((points - centroids[cell]) ** 2).sum(1))
    radii = np.zeros(k)
    np.maximum.at(radii, cell, dist)
    # (a hair up: the bound then never skips a cell whose member ties the best within round-off)
    radii = radii * (1.0 + 1e-9) + 1e-9
    rows = np.empty(n, dtype=np.int64)
    rows[order] = np.arange(n)
    made = NearestIndex(np.ascontiguousarray(points[order]), order.astype(np.int64), centroids, radii, starts,
                        mean, np.ascontiguousarray(axes), rows)
    object.__setattr__(made, "_hints", np.full(2, -1, dtype=np.int64))  # (scratch: the two rows measured first)
    return made


def cached_nearest_index(db) -> NearestIndex:
    """The database's index, made once and kept on it (a database's characters share it)."""
    found = db._cache.get(CACHE_KEY)
    if found is None:
        found = db._cache[CACHE_KEY] = nearest_index(db.features)
    return found
