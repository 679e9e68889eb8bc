"""Ball bounds from the database's k-means clusters, and the numpy scan that prunes with them.

Each cluster's members are filtered to the subset's candidates; its radius is recomputed over the
surviving members in the weighted metric of the request (so the bound is tight and exact for any
channel weights): for every member f, |f - c|_w <= r, hence cost(f) >= m_min (|q - c|_w - r)^2 + b_min.
Clusters are scanned nearest bound first; `probe` > 0 scans only that many (approximate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError, StatematchError
from engine.database.model import MotionDatabase
from engine.search.aabb import evaluate_positions
from engine.search.candidates import Candidates
from engine.search.cost import BOUND_ABS, BOUND_REL
from engine.search.plan import SearchPlan

# Radii are inflated by this relative amount so round-off in the radius never excludes a member.
_RADIUS_REL = 1e-6
_CHUNK = 4


@dataclass(frozen=True, eq=False)
class Balls:
    """Candidate clusters: members `frames[offsets[k]:offsets[k+1]]` (sorted by frame), centroids (K, D) float64."""

    frames: npt.NDArray[np.int64]
    offsets: npt.NDArray[np.int64]
    centroids: npt.NDArray[np.float64]
    centroids_t: npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class BallTerms:
    """Per cluster (K,): radius in one weighted metric, smallest favour multiplier and cost bias."""

    radius: npt.NDArray[np.float64]
    m: npt.NDArray[np.float64]
    b: npt.NDArray[np.float64]


def balls(db: MotionDatabase, cand: Candidates) -> Balls:
    """The database clusters of the candidates' subset, restricted to the candidates; cached."""
    found = cand.structures.get("balls")
    if found is None:
        try:
            clusters = db.clusters(cand.subset.query)
        except StatematchError:
            raise
        except AttributeError:
            raise SearchError("this database has no clusters", hint="use backend='aabb' or 'brute'") from None
        members = np.asarray(clusters.members, dtype=np.int64)
        offsets = np.asarray(clusters.offsets, dtype=np.int64)
        label = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
        keep = cand.mask[members]
        if not np.all(np.isin(cand.frames, members[keep], assume_unique=True)):
            # Clusters of another subset than asked: fall back to the clusters of every frame.
            clusters = db.clusters(None)
            members = np.asarray(clusters.members, dtype=np.int64)
            offsets = np.asarray(clusters.offsets, dtype=np.int64)
            label = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
            keep = cand.mask[members]
        members, label = members[keep], label[keep]
        order = np.lexsort((members, label))
        members, label = members[order], label[order]
        used, counts = np.unique(label, return_counts=True)
        new_offsets = np.zeros(len(used) + 1, dtype=np.int64)
        np.cumsum(counts, out=new_offsets[1:])
        centroids = np.ascontiguousarray(np.asarray(clusters.centroids, dtype=np.float64)[used])
        found = Balls(np.ascontiguousarray(members), new_offsets, centroids, np.ascontiguousarray(centroids.T))
        cand.structures["balls"] = found
    return found


def ball_terms(
    features: npt.NDArray[np.float32],
    cand: Candidates,
    bl: Balls,
    w: npt.NDArray[np.float64],
    mult: npt.NDArray[np.float64],
    bias: npt.NDArray[np.float64],
    key: object,
) -> BallTerms:
    """Radii in the metric of w and per-cluster multiplier/bias minima; cached per (w, favour) key."""
    found = cand.structures.get(("ball_terms", key))
    if found is None:
        k = len(bl.offsets) - 1
        radius = np.zeros(k, dtype=np.float64)
        m = np.ones(k, dtype=np.float64)
        b = np.zeros(k, dtype=np.float64)
        if k:
            label = np.repeat(np.arange(k), np.diff(bl.offsets))
            dist = np.empty(len(bl.frames), dtype=np.float64)
            for s in range(0, len(bl.frames), 65536):
                rows = features[bl.frames[s : s + 65536]].astype(np.float64)
                t = rows - bl.centroids[label[s : s + 65536]]
                dist[s : s + 65536] = np.sqrt((t * t) @ w)
            radius = np.maximum.reduceat(dist, bl.offsets[:-1])
            radius = radius * (1.0 + _RADIUS_REL) + BOUND_ABS
            m = np.minimum.reduceat(mult[bl.frames], bl.offsets[:-1])
            b = np.minimum.reduceat(bias[bl.frames], bl.offsets[:-1])
        found = BallTerms(radius, m, b)
        cand.structures[("ball_terms", key)] = found
    return found


def ball_lower_bounds(bl: Balls, terms: BallTerms, q: npt.NDArray[np.float64], w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(K,) conservative lower bounds per cluster, computed in the same order as the compiled kernel."""
    acc = np.zeros(len(bl.centroids), dtype=np.float64)
    for d in range(len(q)):
        t = q[d] - bl.centroids[:, d]
        acc += w[d] * (t * t)
    gap = np.sqrt(acc) - terms.radius
    v = np.where(gap > 0.0, terms.m * (gap * gap), 0.0)
    return (v + terms.b) - (BOUND_REL * (v + np.abs(terms.b)) + BOUND_ABS)


def cluster_numpy(
    features: npt.NDArray[np.float32],
    bl: Balls,
    terms: BallTerms,
    p: SearchPlan,
    probe: int = 0,
) -> tuple[int, float, int]:
    """Best frame below `p.bound` (ties: lower frame), its cost and frames evaluated; -1 when none."""
    q, w, bound = p.q, p.w, p.bound
    lbs = ball_lower_bounds(bl, terms, q, w)
    order = np.argsort(lbs, kind="stable")
    if probe > 0:
        order = order[:probe]
    best, evaluated = -1, 0
    for start in range(0, len(order), _CHUNK):
        chunk = order[start : start + _CHUNK]
        chunk = chunk[lbs[chunk] <= bound]
        if chunk.size == 0:
            break
        pos = np.concatenate([np.arange(bl.offsets[k], bl.offsets[k + 1]) for k in chunk])
        f, c, e = evaluate_positions(features, bl.frames[pos], p)
        evaluated += e
        if f >= 0 and (c < bound or (c == bound and best >= 0 and f < best)):
            best, bound = f, c
    return best, (bound if best >= 0 else np.inf), evaluated
