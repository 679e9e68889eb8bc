"""Compiled (numba) scan kernels for the aabb and cluster backends; imported only when numba is present.

They follow `engine.search.cost` exactly: costs accumulate in float64 in dimension order as
`acc += w[d] * (t * t)` with `t = float64(x) - q[d]`, then `m * acc + b`, so the numpy and compiled
paths agree bit for bit. A frame whose partial cost already exceeds the bound stops early (terms
are non-negative, so the partial sum is a lower bound). Ties go to the lower frame index.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from engine.search.cost import BOUND_ABS as _ABS
from engine.search.cost import BOUND_REL as _REL

# Check the partial cost against the bound every this many dimensions (power of two minus one mask).
_CHECK_MASK = 7


@njit(cache=True, nogil=True)
def _box_lb(lo, hi, j, q, w, m, b):
    acc = 0.0
    for d in range(q.shape[0]):
        x = q[d]
        low = np.float64(lo[j, d])
        if x < low:
            t = low - x
            acc += w[d] * (t * t)
        else:
            high = np.float64(hi[j, d])
            if x > high:
                t = x - high
                acc += w[d] * (t * t)
    v = m * acc
    return (v + b) - (_REL * (abs(v) + abs(b)) + _ABS)


@njit(cache=True, nogil=True)
def _frame_cost(X, f, q, w, m, b, bound):
    """Full cost of frame f, or +inf as soon as its partial cost exceeds bound."""
    acc = 0.0
    for d in range(q.shape[0]):
        t = np.float64(X[f, d]) - q[d]
        acc += w[d] * (t * t)
        if (d & _CHECK_MASK) == _CHECK_MASK and m * acc + b > bound:
            return np.inf
    return m * acc + b


@njit(cache=True, nogil=True)
def _in_history(f, hist, h0, h1):
    for i in range(h0, h1):
        if hist[i] == f:
            return True
    return False


@njit(cache=True, nogil=True)
def _scan(X, frames, mult, bias, q, w, p0, p1, lo_win, hi_win, hist, h0, h1, bound, best, evaluated):
    """Evaluate candidate positions [p0, p1); returns the updated (bound, best frame, evaluated)."""
    for p in range(p0, p1):
        f = frames[p]
        if lo_win <= f <= hi_win:
            continue
        if h1 > h0 and _in_history(f, hist, h0, h1):
            continue
        evaluated += 1
        c = _frame_cost(X, f, q, w, mult[f], bias[f], bound)
        if c < bound or (c == bound and best >= 0 and f < best):
            bound = c
            best = f
    return bound, best, evaluated


@njit(cache=True, nogil=True)
def _aabb_one(X, frames, mult, bias, q, w, s_lo, s_hi, s_m, s_b, l_lo, l_hi, l_m, l_b, small, per_large,
              bound, lo_win, hi_win, hist, h0, h1, lb_buf):
    n = frames.shape[0]
    n_large = l_lo.shape[0]
    n_small = s_lo.shape[0]
    best = -1
    evaluated = 0
    # Pass 1: every large box's bound; the most promising box is scanned first to tighten the bound.
    seed = -1
    seed_lb = np.inf
    for j in range(n_large):
        v = _box_lb(l_lo, l_hi, j, q, w, l_m[j], l_b[j])
        lb_buf[j] = v
        if v < seed_lb:
            seed_lb = v
            seed = j
    for it in range(n_large + 1):
        if it == 0:
            j = seed
            if j < 0:
                continue
        else:
            j = it - 1
            if j == seed:
                continue
        if lb_buf[j] > bound:
            continue
        s0 = j * per_large
        s1 = min(s0 + per_large, n_small)
        for s in range(s0, s1):
            if _box_lb(s_lo, s_hi, s, q, w, s_m[s], s_b[s]) > bound:
                continue
            p0 = s * small
            p1 = min(p0 + small, n)
            bound, best, evaluated = _scan(X, frames, mult, bias, q, w, p0, p1, lo_win, hi_win, hist, h0, h1,
                                           bound, best, evaluated)
    return best, bound, evaluated


@njit(cache=True, nogil=True)
def aabb_batch(X, frames, mult, bias, Q, w, s_lo, s_hi, s_m, s_b, l_lo, l_hi, l_m, l_b, small, per_large,
               bounds, lo_win, hi_win, hist, hist_off):
    """Best frame (-1: none below the bound), its cost and frames evaluated, for each query row of Q."""
    nq = Q.shape[0]
    best = np.empty(nq, dtype=np.int64)
    cost = np.empty(nq, dtype=np.float64)
    evaluated = np.empty(nq, dtype=np.int64)
    lb_buf = np.empty(max(l_lo.shape[0], 1), dtype=np.float64)
    for i in range(nq):
        b, c, e = _aabb_one(X, frames, mult, bias, Q[i], w, s_lo, s_hi, s_m, s_b, l_lo, l_hi, l_m, l_b, small,
                            per_large, bounds[i], lo_win[i], hi_win[i], hist, hist_off[i], hist_off[i + 1], lb_buf)
        best[i] = b
        cost[i] = c
        evaluated[i] = e
    return best, cost, evaluated


@njit(cache=True, nogil=True)
def _ball_lb(cent, k, radius, q, w, m, b):
    acc = 0.0
    for d in range(q.shape[0]):
        t = q[d] - cent[k, d]
        acc += w[d] * (t * t)
    gap = np.sqrt(acc) - radius
    v = 0.0
    if gap > 0.0:
        v = m * (gap * gap)
    return (v + b) - (_REL * (v + abs(b)) + _ABS)


@njit(cache=True, nogil=True)
def cluster_batch(X, frames, mult, bias, Q, w, cent, radius, c_m, c_b, offsets, probe,
                  bounds, lo_win, hi_win, hist, hist_off):
    """Ball-bound search over clusters (members `frames[offsets[k]:offsets[k+1]]`), nearest bound first.

    probe > 0 scans only that many clusters (approximate); probe <= 0 is exact.
    radius (K,) is each cluster's radius in the weighted metric of w.
    """
    nq = Q.shape[0]
    k_count = cent.shape[0]
    best = np.empty(nq, dtype=np.int64)
    cost = np.empty(nq, dtype=np.float64)
    evaluated = np.empty(nq, dtype=np.int64)
    lbs = np.empty(k_count, dtype=np.float64)
    for i in range(nq):
        q = Q[i]
        for k in range(k_count):
            lbs[k] = _ball_lb(cent, k, radius[k], q, w, c_m[k], c_b[k])
        order = np.argsort(lbs, kind="mergesort")
        bound = bounds[i]
        b_frame = -1
        ev = 0
        limit = k_count if probe <= 0 else min(probe, k_count)
        for r in range(limit):
            k = order[r]
            if lbs[k] > bound:
                break
            bound, b_frame, ev = _scan(X, frames, mult, bias, q, w, offsets[k], offsets[k + 1], lo_win[i], hi_win[i],
                                       hist, hist_off[i], hist_off[i + 1], bound, b_frame, ev)
        best[i] = b_frame
        cost[i] = bound
        evaluated[i] = ev
    return best, cost, evaluated
