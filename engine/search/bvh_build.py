"""The bvh's k-d order built in one compiled call (numba), with the numpy build as the fallback.

`engine.search.bvh.kd_order` splits a candidate set top-down, one numpy call sequence per node: on the
real databases that is thousands of nodes per subset and most of `Engine.load`'s time (it prepares
every state's subset plan). `kd_order` here gives the identical permutation — the same widest-spread
dimension per node (the first one on ties, its spread in the rows' own dtype), the same children (the
smallest by value, then by frame) and leaves in that order — from a compiled loop over an explicit
stack, splitting each node in linear time (a selection, not a sort); without numba, or with
`$STATEMATCH_SEARCH_KERNEL=numpy`, it runs the numpy build.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

try:  # the compiled build; the numpy one below runs without numba
    from numba import njit
except ImportError:  # pragma: no cover - exercised only without numba
    njit = None


def _kth_smallest(values, k):
    """The k-th smallest (0-based) of `values` (reordered in place): a three-way quickselect, linear on
    average and on runs of equal values (np.partition would do, but costs numba ~25 s to compile)."""
    lo, hi = 0, len(values) - 1
    while lo < hi:
        a, b, c = values[lo], values[(lo + hi) // 2], values[hi]
        pivot = max(min(a, b), min(max(a, b), c))  # the median of three
        lt, i, gt = lo, lo, hi
        while i <= gt:  # [lo, lt) < pivot, [lt, i) == pivot, (gt, hi] > pivot
            v = values[i]
            if v < pivot:
                values[i], values[lt] = values[lt], v
                lt += 1
                i += 1
            elif v > pivot:
                values[i], values[gt] = values[gt], v
                gt -= 1
            else:
                i += 1
        if k < lt:
            hi = lt - 1
        elif k > gt:
            lo = gt + 1
        else:
            return pivot
    return values[lo]


def _kd_order_loop(rows, leaf):
    """Permutation of rows such that aligned power-of-two runs of `leaf`-row leaves are k-d subtrees."""
    n, dims = rows.shape
    perm = np.arange(n)
    stack = np.empty((128, 2), dtype=np.int64)  # depth-first: at most 2 entries per level of the tree
    stack[0, 0], stack[0, 1] = 0, n
    top = 1
    while top > 0:
        top -= 1
        a, b = stack[top, 0], stack[top, 1]
        size = b - a
        if size <= leaf:
            continue
        leaves = (size + leaf - 1) // leaf
        power = 1
        while power < leaves:
            power *= 2
        left = leaf * (power // 2)  # the largest power-of-two leaf count below all of them
        best_dim = 0
        best = rows[perm[a], 0] - rows[perm[a], 0]
        for d in range(dims):
            lo = rows[perm[a], d]
            hi = lo
            for i in range(a + 1, b):
                v = rows[perm[i], d]
                if v < lo:
                    lo = v
                if v > hi:
                    hi = v
            spread = hi - lo
            if spread > best:
                best = spread
                best_dim = d
        # The children's frame sets: the `left` smallest by (value, frame). Every segment is kept in frame
        # order (the root's is), so the split scans in frame order and ties at the threshold go left first.
        seg = perm[a:b].copy()
        values = np.empty(size, dtype=rows.dtype)
        for i in range(size):
            values[i] = rows[seg[i], best_dim]
        threshold = _kth_smallest(values.copy(), left - 1)
        below = 0
        for i in range(size):
            if values[i] < threshold:
                below += 1
        ties_left = left - below
        li, ri = a, a + left
        for i in range(size):
            v = values[i]
            if v < threshold or (v == threshold and ties_left > 0):
                if v == threshold:
                    ties_left -= 1
                perm[li] = seg[i]
                li += 1
            else:
                perm[ri] = seg[i]
                ri += 1
        # A child that is a leaf is not split again: it keeps this node's order, by value then frame.
        for c0, c1 in ((a, a + left), (a + left, b)):
            if c1 - c0 <= leaf:
                for i in range(c0 + 1, c1):  # insertion sort, stable, of at most `leaf` frames
                    f = perm[i]
                    v = rows[f, best_dim]
                    j = i - 1
                    while j >= c0 and rows[perm[j], best_dim] > v:
                        perm[j + 1] = perm[j]
                        j -= 1
                    perm[j + 1] = f
        stack[top, 0], stack[top, 1] = a, a + left
        stack[top + 1, 0], stack[top + 1, 1] = a + left, b
        top += 2
    return perm


if njit is not None:
    _kth_smallest = njit(cache=True, nogil=True)(_kth_smallest)
    _kd_order_compiled = njit(cache=True, nogil=True)(_kd_order_loop)
else:  # pragma: no cover - exercised only without numba
    _kd_order_compiled = None

# Below this many rows the numpy build is fast enough (tens of ms) and a run that only builds such trees
# (the demo database's) does not compile this kernel at all on its first run.
COMPILED_MIN_ROWS = 16384


def compiled_available() -> bool:
    """Whether the compiled build runs (numba installed and the search kernel not forced to numpy)."""
    if _kd_order_compiled is None:
        return False
    from engine.search.api import resolve_kernel

    return resolve_kernel("auto") == "numba"


def kd_order(rows: npt.NDArray[np.floating]) -> npt.NDArray[np.int64]:
    """`engine.search.bvh.kd_order`'s permutation of `rows` (N, D), compiled when numba is present."""
    from engine.search import bvh

    if len(rows) < COMPILED_MIN_ROWS or not compiled_available():
        return bvh.kd_order(rows)
    return _kd_order_compiled(np.ascontiguousarray(rows), bvh.LEAF).astype(np.int64, copy=False)


__all__ = ["compiled_available", "kd_order"]
