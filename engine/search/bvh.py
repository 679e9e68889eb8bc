"""A bounding-volume hierarchy of boxes over spatially grouped candidates, and its numpy scan.

Where `aabb` groups candidates by time (consecutive frames, as in the classic 16/64-frame scheme),
`bvh` groups them by space: a k-d split (widest dimension, left part a power-of-two number of
16-frame leaves) orders the candidates so that every aligned run of 16, 128, 1024, ... frames is one
subtree. Level k holds the boxes of runs of 16 * 8**k frames; boxes of nearby poses stay tight at
every level, so a best-first descent touches a few hundred boxes instead of every block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.search import bvh_build
from engine.search.aabb import box_lower_bounds, evaluate_positions
from engine.search.candidates import Candidates
from engine.search.plan import SearchPlan

LEAF = 16
# Children per box: 8 beat 4 by about 10% on the Bandai database (fewer levels, fewer random reads).
FANOUT = 8
# The top level holds at most this many boxes (it is scanned in full).
_TOP = 64
# Rotated hierarchies kept per candidate record (one per weight vector; a tuner may try many).
_ROTATED_KEPT = 8


@dataclass(frozen=True, eq=False)
class Hierarchy:
    """order: (N,) candidate frames in k-d order; lo/hi: per level (n_k, D) float32 corners, level 0 = leaves;
    for the compiled kernel: blocks (S, D, 16) float32 with the dimensions in `dim_order` (most spread
    first, so a leaf's partial sums exceed the bound after few dimensions) and block_frames (S, 16)
    (-1 pads)."""

    order: npt.NDArray[np.int64]
    lo: tuple[npt.NDArray[np.float32], ...]
    hi: tuple[npt.NDArray[np.float32], ...]
    blocks: npt.NDArray[np.float32]
    block_frames: npt.NDArray[np.int64]
    dim_order: npt.NDArray[np.int64]

    def top_transposed(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """The top level's corners as (D, n_top), the layout the compiled descent bounds them in."""
        found = self.__dict__.get("_top_t")
        if found is None:
            found = (np.ascontiguousarray(self.lo[-1].T), np.ascontiguousarray(self.hi[-1].T))
            object.__setattr__(self, "_top_t", found)
        return found

    def packed(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """For the kernel: children corners grouped by parent, (P, D, FANOUT) over every parent level
        stacked (level k >= 1 starts at row parent_start[k]), and each level's box count."""
        found = self.__dict__.get("_packed")
        if found is None:
            counts = np.array([len(x) for x in self.lo], dtype=np.int64)
            found = (*_group_children(self.lo, self.hi, counts), counts)
            object.__setattr__(self, "_packed", found)
        return found


@dataclass(frozen=True, eq=False)
class HierarchyTerms:
    """Per level (n_k,): smallest favour multiplier and cost bias of each box's frames."""

    m: tuple[npt.NDArray[np.float64], ...]
    b: tuple[npt.NDArray[np.float64], ...]

    def packed(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Children minima grouped by parent, (P, FANOUT), in the row order of `Hierarchy.packed`."""
        found = self.__dict__.get("_packed")
        if found is None:
            m, b = [], []
            for level in range(1, len(self.m)):
                n_parent = -(-len(self.m[level - 1]) // FANOUT)
                for src, out in ((self.m[level - 1], m), (self.b[level - 1], b)):
                    grouped = np.ones(n_parent * FANOUT, dtype=np.float64)
                    grouped[: len(src)] = src
                    out.append(grouped.reshape(n_parent, FANOUT))
            found = (
                np.ascontiguousarray(np.concatenate(m)) if m else np.zeros((0, FANOUT)),
                np.ascontiguousarray(np.concatenate(b)) if b else np.zeros((0, FANOUT)),
            )
            object.__setattr__(self, "_packed", found)
        return found


def _group_children(lo, hi, counts):
    """(P, D, FANOUT) lo and hi of each parent's children over every parent level, and level start rows."""
    dims = lo[0].shape[1]
    glo, ghi, starts = [], [], [0, 0]
    for level in range(1, len(lo)):
        n_parent = len(lo[level])
        for src, out in ((lo[level - 1], glo), (hi[level - 1], ghi)):
            grouped = np.zeros((n_parent * FANOUT, dims), dtype=np.float32)
            grouped[: len(src)] = src
            out.append(grouped.reshape(n_parent, FANOUT, dims).transpose(0, 2, 1))
        starts.append(starts[-1] + n_parent)
    if not glo:
        empty = np.zeros((0, dims, FANOUT), dtype=np.float32)
        return empty, empty.copy(), np.zeros(len(lo), dtype=np.int64)
    return (np.ascontiguousarray(np.concatenate(glo)), np.ascontiguousarray(np.concatenate(ghi)),
            np.array(starts[: len(lo)], dtype=np.int64))


def kd_order(rows: npt.NDArray[np.float32]) -> npt.NDArray[np.int64]:
    """Permutation of rows such that aligned power-of-two runs of 16-row leaves are k-d subtrees."""
    n = len(rows)
    perm = np.arange(n, dtype=np.int64)
    stack = [(0, n)]
    while stack:
        a, b = stack.pop()
        size = b - a
        if size <= LEAF:
            continue
        leaves = -(-size // LEAF)
        left = LEAF * (1 << int(np.ceil(np.log2(leaves)) - 1))  # largest power-of-two leaf count below all
        seg = perm[a:b]
        pts = rows[seg]
        dim = int(np.argmax(pts.max(0) - pts.min(0)))
        # Stable tie order (by frame) keeps the build deterministic across platforms.
        part = np.lexsort((seg, pts[:, dim]))
        perm[a:b] = seg[part]
        stack.append((a, a + left))
        stack.append((a + left, b))
    return perm


def _group(values: npt.NDArray, ufunc: np.ufunc) -> npt.NDArray:
    return ufunc.reduceat(values, np.arange(0, len(values), FANOUT), axis=0)


def hierarchy(features: npt.NDArray[np.float32], cand: Candidates) -> Hierarchy:
    """The candidates' hierarchy, built once per candidate record."""
    found = cand.structures.get("bvh")
    if found is None:
        rows = features[cand.frames]
        found = cand.structures["bvh"] = _hierarchy(features, cand, rows, None)
    return found


@dataclass(frozen=True, eq=False)
class Rotation:
    """An orthonormal change of coordinates for the box bounds: y = ((x - mean) * scale) @ basis.

    scale = sqrt(w), basis the principal axes of the scaled candidates (columns, largest variance
    first), so |y(x) - y(q)|^2 = sum_d w_d (x_d - q_d)^2: the weighted distance is the plain one in y.
    Boxes around the candidates' y hug their correlated spread far tighter than boxes in x (the
    channels of a pose move together), so a descent expands fewer of them.
    """

    mean: npt.NDArray[np.float64]
    scale: npt.NDArray[np.float64]
    basis: npt.NDArray[np.float64]


def hierarchy_rotated(features: npt.NDArray[np.float32], cand: Candidates,
                      w: npt.NDArray[np.float64]) -> tuple[Hierarchy, Rotation | None]:
    """The compiled search's hierarchy: `rotated_hierarchy` where the channel weights are all equal, else
    (`weighted_hierarchy`, None). Measured on the scenarios' requests (`benchmarks/search_batch.py`), rotated boxes
    cut the descent's work by 20-45 % on every evenly weighted subset of Bandai and LaFAN1, but cost up to
    45 % more on three of the four subsets whose states re-weight channels (their queries lie off the data
    along the re-weighted channels, which the features' own axes bound better)."""
    if w.shape[0] and np.all(w == w[0]):
        return rotated_hierarchy(features, cand, w)
    return weighted_hierarchy(features, cand, w), None


def weighted_hierarchy(features: npt.NDArray[np.float32], cand: Candidates,
                       w: npt.NDArray[np.float64]) -> Hierarchy:
    """`hierarchy` split by the weighted spread: the k-d split of the sqrt(w)-scaled candidates and the
    leaves' dimensions in order of weighted spread, so a re-weighted state's boxes are tight along the
    channels that count and its leaf scans meet the heavy dimensions first. The boxes and leaves still hold
    the frames' own features (bounded and costed exactly as `hierarchy`'s). Cached per candidate record and
    weights; `hierarchy` where the weights are equal, negative or not finite (the same split)."""
    if not _uneven(w):
        return hierarchy(features, cand)
    key = ("bvh_weighted", w.tobytes())
    found = cand.structures.get(key)
    if found is None:
        rows = features[cand.frames]
        scaled = (rows.astype(np.float64) * np.sqrt(w)).astype(np.float32)
        found = _hierarchy(features, cand, scaled, None, w)
        _bounded(cand.structures, "bvh_weighted")
        cand.structures[key] = found
    return found


def _bounded(structures: dict, kind: str) -> None:
    """Make room for one more `kind` entry of a candidate record's structures (a tuner trying many weights)."""
    kept = [k for k in structures if isinstance(k, tuple) and k[:1] == (kind,)]
    for old in kept[:max(0, len(kept) - _ROTATED_KEPT + 1)]:
        del structures[old]


def rotated_hierarchy(features: npt.NDArray[np.float32], cand: Candidates,
                      w: npt.NDArray[np.float64]) -> tuple[Hierarchy, Rotation | None]:
    """A hierarchy whose split and boxes live in the principal axes of the w-scaled candidates (`Rotation`);
    its leaves still hold the frames' own features (scanned and costed exactly as `hierarchy`'s). Cached per
    candidate record and weights. (`hierarchy`, None) where a rotation cannot help or is not defined (too
    few candidates, a negative or non-finite weight)."""
    key = ("bvh_rotated", w.tobytes())
    found = cand.structures.get(key)
    if found is None:
        rows = features[cand.frames]
        if len(rows) <= LEAF or not np.all(np.isfinite(w)) or np.any(w < 0):
            found = (hierarchy(features, cand), None)
        else:
            rot = _principal_axes(rows, w)
            y = ((rows.astype(np.float64) - rot.mean) * rot.scale) @ rot.basis
            found = (_hierarchy(features, cand, y.astype(np.float32), y), rot)
        _bounded(cand.structures, "bvh_rotated")
        cand.structures[key] = found
    return found


def terms_key(favour_key: object, rot: Rotation | None, w: npt.NDArray[np.float64]) -> object:
    """The `hierarchy_terms` cache key of a favour setting over `hierarchy_rotated`'s hierarchy (rotated,
    weighted or plain: each orders the frames its own way)."""
    if rot is not None:
        return (favour_key, "rotated", w.tobytes())
    if _uneven(w):
        return (favour_key, "weighted", w.tobytes())
    return favour_key


def _uneven(w: npt.NDArray[np.float64]) -> bool:
    """Weights `weighted_hierarchy` splits by (not all equal, all finite and >= 0)."""
    return bool(w.shape[0]) and not np.all(w == w[0]) and bool(np.all(np.isfinite(w))) and not np.any(w < 0)


def rotation_arrays(rot: Rotation | None, dims: int):
    """(mean, scale, basis) for the compiled descent; basis (0, 0) when the boxes are not rotated."""
    if rot is None:
        return np.zeros(dims), np.ones(dims), np.zeros((0, 0))
    return rot.mean, rot.scale, rot.basis


def _principal_axes(rows: npt.NDArray[np.float32], w: npt.NDArray[np.float64]) -> Rotation:
    scale = np.sqrt(w)
    mean = rows.astype(np.float64).mean(axis=0)
    centred = (rows.astype(np.float64) - mean) * scale
    # Not `centred.T @ centred`: that runs OpenBLAS's threaded kernel, whose threads spin while they wait; on
    # a busy machine (other processes on every core, as in a game or on a shared box) one subset's product
    # took 3-5 s instead of 15 ms and `Engine.load` 30 s. numpy's own einsum loop (optimize=False: no BLAS)
    # runs on the calling thread, in about 1.5x the single-threaded BLAS time.
    values, vectors = np.linalg.eigh(np.einsum("ni,nj->ij", centred, centred, optimize=False))
    basis = np.ascontiguousarray(vectors[:, np.argsort(-values, kind="stable")])
    return Rotation(mean, scale, basis)


# Rotated box corners widen by this much (times 1 + the largest coordinate) before rounding outward to
# float32: far above the float64 round-off of rotating a frame or a query (|error| < D * 2**-52 * scale),
# so a rotated box always contains its frames' exact rotated points and bounds them from below.
_ROTATED_MARGIN = 1e-9


def _outward(lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], pad: float):
    """float32 corners containing [lo - pad, hi + pad]."""
    lo32 = np.nextafter((lo - pad).astype(np.float32), np.float32(-np.inf))
    hi32 = np.nextafter((hi + pad).astype(np.float32), np.float32(np.inf))
    return lo32, hi32


def _hierarchy(features: npt.NDArray[np.float32], cand: Candidates, split: npt.NDArray[np.float32],
               boxed: npt.NDArray[np.float64] | None, w: npt.NDArray[np.float64] | None = None) -> Hierarchy:
    """The hierarchy of the candidates ordered by a k-d split of `split` (their rows, scaled or rotated rows),
    with boxes around `boxed` (rotated float64 rows, rounded outward) or around the rows themselves (None);
    the leaves' dimensions ordered by spread, weighted by w when given."""
    rows = features[cand.frames]
    perm = bvh_build.kd_order(split)  # compiled when numba is present; the same order as kd_order
    order = cand.frames[perm]
    rows = rows[perm]
    n, dims = rows.shape
    n_leaf = -(-n // LEAF)
    starts = np.arange(0, n, LEAF)
    if n:
        if boxed is None:
            lo = [np.minimum.reduceat(rows, starts, axis=0)]
            hi = [np.maximum.reduceat(rows, starts, axis=0)]
        else:
            y = boxed[perm]
            pad = _ROTATED_MARGIN * (1.0 + float(np.max(np.abs(y))))
            low, high = _outward(np.minimum.reduceat(y, starts, axis=0), np.maximum.reduceat(y, starts, axis=0), pad)
            lo, hi = [low], [high]
        while len(lo[-1]) > _TOP:
            lo.append(_group(lo[-1], np.minimum))
            hi.append(_group(hi[-1], np.maximum))
    else:
        lo, hi = [np.zeros((0, dims), np.float32)], [np.zeros((0, dims), np.float32)]
    padded = np.empty((n_leaf * LEAF, dims), dtype=np.float32)
    padded[:n] = rows
    padded[n:] = rows[-1] if n else 0.0
    ids = np.full(n_leaf * LEAF, -1, dtype=np.int64)
    ids[:n] = order
    # Widest-spread dimensions first (stable, so the order is deterministic).
    spread = rows.std(axis=0, dtype=np.float64) if n else np.zeros(dims)
    if w is not None:
        spread = spread * np.sqrt(w)
    dim_order = np.argsort(-spread, kind="stable").astype(np.int64)
    return Hierarchy(
        order,
        tuple(np.ascontiguousarray(x) for x in lo),
        tuple(np.ascontiguousarray(x) for x in hi),
        np.ascontiguousarray(padded[:, dim_order].reshape(n_leaf, LEAF, dims).transpose(0, 2, 1)),
        ids.reshape(n_leaf, LEAF),
        dim_order,
    )


def hierarchy_terms(cand: Candidates, h: Hierarchy, mult: npt.NDArray[np.float64], bias: npt.NDArray[np.float64],
                    key: object) -> HierarchyTerms:
    """Per-box multiplier and bias minima for one favour setting; cached."""
    found = cand.structures.get(("bvh_terms", key))
    if found is None:
        if len(h.order):
            starts = np.arange(0, len(h.order), LEAF)
            m = [np.minimum.reduceat(mult[h.order], starts)]
            b = [np.minimum.reduceat(bias[h.order], starts)]
            for _ in range(1, len(h.lo)):
                m.append(_group(m[-1], np.minimum))
                b.append(_group(b[-1], np.minimum))
        else:
            m, b = [np.zeros(0)], [np.zeros(0)]
        found = HierarchyTerms(tuple(m), tuple(b))
        cand.structures[("bvh_terms", key)] = found
    return found


def bvh_numpy(
    features: npt.NDArray[np.float32],
    h: Hierarchy,
    terms: HierarchyTerms,
    p: SearchPlan,
) -> tuple[int, float, int]:
    """Best frame below `p.bound` (ties: lower frame), its cost and frames evaluated; -1 when none.

    Level by level: keep the boxes whose bound is below the best cost so far, expand them; at the
    leaves, scan in bound order a few at a time so the bound tightens as it goes.
    """
    n = len(h.order)
    if n == 0:
        return -1, np.inf, 0
    q, w, bound = p.q, p.w, p.bound
    best, evaluated = -1, 0
    top = len(h.lo) - 1
    nodes = np.arange(len(h.lo[top]))
    for level in range(top, -1, -1):
        lbs = box_lower_bounds(h.lo[level][nodes], h.hi[level][nodes], q, w, terms.m[level][nodes], terms.b[level][nodes])
        keep = lbs <= bound
        nodes, lbs = nodes[keep], lbs[keep]
        if nodes.size == 0:
            break
        if level == 0:
            ranked = np.argsort(lbs, kind="stable")
            nodes, lbs = nodes[ranked], lbs[ranked]
            offsets = np.arange(LEAF)
            for start in range(0, len(nodes), 4):
                chunk = nodes[start : start + 4][lbs[start : start + 4] <= bound]
                if chunk.size == 0:
                    break
                pos = (chunk[:, None] * LEAF + offsets).ravel()
                pos = pos[pos < n]
                f, c, e = evaluate_positions(features, h.order[pos], p)
                evaluated += e
                if f >= 0 and (c < bound or (c == bound and best >= 0 and f < best)):
                    best, bound = f, c
            break
        children = (nodes[:, None] * FANOUT + np.arange(FANOUT)).ravel()
        nodes = children[children < len(h.lo[level - 1])]
        if level == top and np.isinf(bound) and nodes.size:
            # Without a continuing pose there is no bound yet: take one from the greedy leaf first.
            f, c, e = _greedy_leaf(features, h, terms, p, level - 1, nodes)
            evaluated += e
            if f >= 0:
                best, bound = f, c
    return best, (bound if best >= 0 else np.inf), evaluated


def _greedy_leaf(features, h, terms, p, level, nodes):
    """Follow the smallest-bound child down to one leaf and evaluate it (a first finite bound)."""
    q, w = p.q, p.w
    while True:
        lbs = box_lower_bounds(h.lo[level][nodes], h.hi[level][nodes], q, w, terms.m[level][nodes], terms.b[level][nodes])
        node = int(nodes[int(np.argmin(lbs))])
        if level == 0:
            pos = np.arange(node * LEAF, min(node * LEAF + LEAF, len(h.order)))
            return evaluate_positions(features, h.order[pos], p)
        children = node * FANOUT + np.arange(FANOUT)
        nodes = children[children < len(h.lo[level - 1])]
        level -= 1
