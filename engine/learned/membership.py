"""The subset membership set: which tag subsets the database frame nearest to a state lies in, without
the database.

Tag compliance is the share of output frames whose nearest database frame lies in the active subset.
The stepper drifts out of a subset within a few frames (a tagged run ends, or its state slides nearer a
neighbouring subset's frames); cutting the rollout there, so the character searches and jumps back
into the subset as pose lookup does at a subset run's end, keeps every frame inside — but the runtime
has no database to find the nearest frame in. This set stands in for it: a condensed nearest-neighbour
set (Hart 1968) of the database's features, grown from the subset codebook's frames by adding, round
after round, frames whose nearest set member has other memberships, until the set classifies all but
`max_error` of the database's frames as the full database does (or `rounds` rounds have run). Its
members are sorted into k-means cells, so a lookup scans the few cells nearest to the state
(`engine.learned.kernels.nearest_labels`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]
MAX_SUBSETS = 24  # the labels are bit masks (int32; 24 bits kept from when they were float32)
RUNTIME_PROBE = 4  # cells the runtime scans per lookup (engine.runtime.learned_source reads this constant)


def _nearest(points: F32, queries: F32, chunk: int = 4096) -> I64:
    """Index into `points` of each query's nearest point (squared Euclidean, brute force in chunks)."""
    norms = (points.astype(np.float64) ** 2).sum(1).astype(np.float32)
    out = np.empty(len(queries), dtype=np.int64)
    for a in range(0, len(queries), chunk):
        out[a:a + chunk] = np.argmin(norms[None] - 2.0 * (queries[a:a + chunk] @ points.T), axis=1)
    return out


def quantise(features: F32) -> tuple[npt.NDArray[np.int8], F32, F32]:
    """Features (F, D) as int8 codes with a per-column scale and offset (value = code * scale + offset,
    codes -127..127 spanning each column's range): a quarter of float32's bytes."""
    lo, hi = features.min(0).astype(np.float64), features.max(0).astype(np.float64)
    scale = np.maximum((hi - lo) / 254.0, 1e-9)
    offset = lo + 127.0 * scale
    codes = np.clip(np.round((features - offset) / scale), -127, 127).astype(np.int8)
    return codes, scale.astype(np.float32), offset.astype(np.float32)


def membership_set(features: F32, masks: npt.NDArray[np.bool_], start: I64, max_error: float = 0.002,
                   rounds: int = 12, cells: int = 256, seed: int = 0,
                   probes: F32 | None = None) -> dict[str, npt.NDArray]:
    """The arrays of the membership set (stored in the model file):

    membership_features (M, D) int8: the members' features, sorted by cell, as codes of
    membership_scale / membership_offset (D,) float32 (`quantise`); membership_labels (M,) int32: each
    member's subsets as a bit mask (bit k: masks[:, k]); membership_centroids (C, D) float32 and
    membership_cell_starts (C + 1,) int32: the cells' centres and where each cell's members start.
    features (F, D): the database's normalised features; masks (F, K): each frame's memberships of the
    K tag subsets (at most MAX_SUBSETS); start: the frames to grow from. The set is grown with its
    members as stored (quantised), so `max_error` holds for what the runtime reads.
    probes (P, D): states off the database's frames that the set must place as the database does too
    (the stepper's rollouts, which is what the runtime asks about); a misplaced probe adds the database
    frame nearest to it. Hart's rule alone only guarantees the database's own frames, and on Bandai
    most of a learned run's frames outside its subset were stepped states that the set misplaced.
    """
    if masks.shape[1] > MAX_SUBSETS:
        raise ValueError(f"the membership set holds at most {MAX_SUBSETS} tag subsets")
    rng = np.random.default_rng(seed)
    x = np.ascontiguousarray(features, dtype=np.float32)
    codes, scale, offset = quantise(x)
    labels = (masks.astype(np.int64) << np.arange(masks.shape[1])).sum(1)
    chosen = np.unique(np.asarray(start, dtype=np.int64))
    # the points the set is checked on: every frame, then each probe as its nearest frame's stand-in
    points, owners = x, np.arange(len(x))
    if probes is not None and len(probes):
        p = np.ascontiguousarray(probes, dtype=np.float32)
        points, owners = np.concatenate([x, p]), np.concatenate([owners, _nearest(x, p)])
    for _ in range(rounds):
        # checked as the runtime reads the set: its cells, RUNTIME_PROBE of them scanned per lookup (an exact
        # search over the set missed the states whose nearest member lies in a cell the runtime never scans)
        arrays = _packed(codes, scale, offset, labels, chosen, cells, rng)
        wrong = np.flatnonzero(_labels_of(arrays, points) != labels[owners])
        if len(wrong) <= max_error * len(points):
            return arrays
        add = np.unique(owners[rng.choice(wrong, min(len(wrong), max(256, len(chosen) // 2)), replace=False)])
        chosen = np.unique(np.concatenate([chosen, add]))
    return _packed(codes, scale, offset, labels, chosen, cells, rng)


def _labels_of(arrays: dict[str, npt.NDArray], points: F32) -> I64:
    """The subset bit mask the runtime's lookup (`kernels.nearest_labels`) gives each point."""
    from engine.learned.kernels import nearest_labels

    return nearest_labels(np.ascontiguousarray(points, dtype=np.float32), arrays["membership_features"],
                          arrays["membership_labels"].astype(np.int64), arrays["membership_centroids"],
                          arrays["membership_cell_starts"].astype(np.int64), RUNTIME_PROBE,
                          arrays["membership_scale"], arrays["membership_offset"])


def _packed(codes: npt.NDArray[np.int8], scale: F32, offset: F32, labels: I64, chosen: I64, cells: int,
            rng: np.random.Generator) -> dict[str, npt.NDArray]:
    """The chosen frames as the stored set: sorted into k-means cells (a few Lloyd iterations are enough
    for an index), their codes, labels and the cells' centres and starts."""
    members = (codes[chosen] * scale + offset).astype(np.float32)
    centroids = members[rng.choice(len(members), min(cells, len(members)), replace=False)].copy()
    for _ in range(8):
        cell = _nearest(centroids, members)
        for c in range(len(centroids)):
            inside = members[cell == c]
            if len(inside):
                centroids[c] = inside.mean(0)
    cell = _nearest(centroids, members)
    order = np.argsort(cell, kind="stable")
    starts = np.searchsorted(cell[order], np.arange(len(centroids) + 1))
    return {"membership_features": codes[chosen][order], "membership_scale": scale, "membership_offset": offset,
            "membership_labels": labels[chosen][order].astype(np.int32),
            "membership_centroids": centroids.astype(np.float32),
            "membership_cell_starts": starts.astype(np.int32)}
