"""Compiled (numba) scan kernels for the aabb, bvh and cluster backends, and `bvh_search`, a whole
single-request search in one call; imported only when numba is present.

They follow `engine.search.cost` exactly: a frame's cost accumulates in float64 in dimension order as
`acc += w[d] * (t * t)` with `t = float64(x) - q[d]`, then `m * acc + b`, so the numpy and compiled
paths agree bit for bit. Loops run over boxes or over the 16 frames of a block in the inner loop
(features stored block-transposed), which keeps them branch-free and lets LLVM vectorise them
without reordering any frame's own sum. Ties go to the lower frame index. The bvh leaves are stored
with their widest-spread dimensions first and summed in that order only to prune (with the same
round-off margin as box bounds); a frame that may win is always re-costed in dimension order.

Every kernel answers the same record, `engine.search.plan.SearchPlan` (query, weights, frame terms,
bound, jump window, history), and the batch kernels take a `SearchPlans` and loop `plan_at` over it;
what differs between them is only the structure they prune with (boxes, hierarchy, balls).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from engine.search.cost import BOUND_ABS as _ABS
from engine.search.cost import BOUND_REL as _REL
from engine.search.plan import SearchPlan, plan_at

# Request i of a `SearchPlans` batch as its `SearchPlan`, compiled (the same function as the numpy path's).
_plan_at = njit(cache=True, nogil=True)(plan_at)

# Helpers that never allocate are compiled with `_nrt=False`: without it every call of a helper taking
# arrays increments and decrements each array's reference count (atomic operations), which cost a
# bvh leaf scan ~190 ns instead of ~65 ns and a whole single search ~15% (Bandai, 2,000 realistic
# queries). Such a helper cannot allocate (numba refuses to compile it), so none of them does.
# Check a scalar-evaluated frame's partial cost against the bound every this many dimensions + 1.
_CHECK_MASK = 7


@njit(cache=True, nogil=True, _nrt=False)
def _shave(v, b):
    return (v + b) - (_REL * (abs(v) + abs(b)) + _ABS)


@njit(cache=True, nogil=True, _nrt=False)
def _all_box_lbs(lo_t, hi_t, q, w, m, b, out):
    """Lower bounds of every box; lo_t/hi_t (D, B) so the inner loop runs over boxes."""
    n = lo_t.shape[1]
    for j in range(n):
        out[j] = 0.0
    for d in range(q.shape[0]):
        qd = q[d]
        wd = w[d]
        for j in range(n):
            t = max(np.float64(lo_t[d, j]) - qd, 0.0) + max(qd - np.float64(hi_t[d, j]), 0.0)
            out[j] += wd * (t * t)
    for j in range(n):
        out[j] = _shave(m[j] * out[j], b[j])


@njit(cache=True, nogil=True, _nrt=False)
def _box_lb(lo, hi, s, q, w, m, b):
    acc = 0.0
    for d in range(q.shape[0]):
        t = max(np.float64(lo[s, d]) - q[d], 0.0) + max(q[d] - np.float64(hi[s, d]), 0.0)
        acc += w[d] * (t * t)
    return _shave(m * acc, b)


@njit(cache=True, nogil=True, _nrt=False)
def _box_lb_bounded(lo, hi, s, q, w, m, b, bound):
    """`_box_lb`, stopping early (with a still-valid, larger-than-bound value) once it exceeds bound."""
    acc = 0.0
    dims = q.shape[0]
    for d in range(dims):
        t = max(np.float64(lo[s, d]) - q[d], 0.0) + max(q[d] - np.float64(hi[s, d]), 0.0)
        acc += w[d] * (t * t)
        if (d & _CHECK_MASK) == _CHECK_MASK and d + 1 < dims:
            v = _shave(m * acc, b)
            if v > bound:
                return v
    return _shave(m * acc, b)


@njit(cache=True, nogil=True, _nrt=False)
def _in_history(f, hist):
    for i in range(hist.shape[0]):
        if hist[i] == f:
            return True
    return False


@njit(cache=True, nogil=True, _nrt=False)
def _skipped(p, f):
    """A frame the plan's per-request rules leave out: in the jump window or the reselect history."""
    return (p.lo_win <= f <= p.hi_win) or (p.hist.shape[0] > 0 and _in_history(f, p.hist))


@njit(cache=True, nogil=True, _nrt=False)
def _scan_block(xb, fb, s, p, bound, best, acc):
    """Evaluate the frames of block s (xb (S, D, K) block-transposed, fb (S, K) frame ids, -1 = padding)
    for plan p, against `bound` (p.bound tightened so far)."""
    q, w, mult, bias = p.q, p.w, p.mult, p.bias
    k_count = xb.shape[2]
    for k in range(k_count):
        acc[k] = 0.0
    for d in range(q.shape[0]):
        qd = q[d]
        wd = w[d]
        for k in range(k_count):
            t = np.float64(xb[s, d, k]) - qd
            acc[k] += wd * (t * t)
    evaluated = 0
    for k in range(k_count):
        f = fb[s, k]
        if f < 0 or _skipped(p, f):
            continue
        evaluated += 1
        c = mult[f] * acc[k] + bias[f]
        if c < bound or (c == bound and best >= 0 and f < best):
            bound = c
            best = f
    return bound, best, evaluated


# The bvh leaf scan checks partial sums after this many (reordered) dimensions, then every _LEAF_STEP.
_LEAF_FIRST = 6
_LEAF_STEP = 3


# Inlined into the descent (numba IR inlining): ~2% of a single bvh search on Bandai.
@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _scan_block_ordered(xb, fb, s, X, p, qp, wp, bound, best, acc, m_min, b_min):
    """Evaluate block s whose dimensions are stored reordered (xb[s, j] is dimension perm[j]; qp, wp the
    query and weights in that order), dropping it once every partial cost exceeds the bound.

    The reordered sums only prune: terms are >= 0, so a partial sum never exceeds the full cost by
    more than round-off, which `_shave` covers; a frame that may beat the bound gets its canonical
    cost (`row_cost`, dimension order) and only that cost is compared and reported.
    """
    q, w, mult, bias = p.q, p.w, p.mult, p.bias
    k_count = xb.shape[2]
    dims = qp.shape[0]
    for k in range(k_count):
        acc[k] = 0.0
    d0 = 0
    d1 = min(_LEAF_FIRST, dims)
    while True:
        for d in range(d0, d1):
            qd = qp[d]
            wd = wp[d]
            for k in range(k_count):
                t = np.float64(xb[s, d, k]) - qd
                acc[k] += wd * (t * t)
        if d1 >= dims:
            break
        lowest = acc[0]
        for k in range(1, k_count):
            lowest = min(lowest, acc[k])
        if _shave(m_min * lowest, b_min) > bound:
            return bound, best, 0
        d0 = d1
        d1 = min(d1 + _LEAF_STEP, dims)
    evaluated = 0
    for k in range(k_count):
        f = fb[s, k]
        if f < 0 or _skipped(p, f):
            continue
        evaluated += 1
        if _shave(mult[f] * acc[k], bias[f]) > bound:
            continue
        c = row_cost(X, f, q, w, mult[f], bias[f])
        if c < bound or (c == bound and best >= 0 and f < best):
            bound = c
            best = f
    return bound, best, evaluated


@njit(cache=True, nogil=True)
def _aabb_one(xb, fb, s_lo, s_hi, s_m, s_b, l_lo_t, l_hi_t, l_m, l_b, per_large, p, lbs, order, acc):
    q, w, bound = p.q, p.w, p.bound
    n_large = l_lo_t.shape[1]
    n_small = s_lo.shape[0]
    best = -1
    evaluated = 0
    if n_large == 0:
        return best, bound, evaluated
    _all_box_lbs(l_lo_t, l_hi_t, q, w, l_m, l_b, lbs)
    # The most promising large box first: it usually sets a bound that prunes almost everything else.
    seed = 0
    for j in range(1, n_large):
        if lbs[j] < lbs[seed]:
            seed = j
    for it in range(2):
        if it == 0:
            count = 1
            order[0] = seed
        else:
            count = 0
            for j in range(n_large):
                if lbs[j] <= bound and j != seed:
                    order[count] = j
                    count += 1
            if count > 1:
                keys = np.empty(count, dtype=np.float64)
                for i in range(count):
                    keys[i] = lbs[order[i]]
                ranked = np.argsort(keys, kind="mergesort")
                picked = order[:count].copy()
                for i in range(count):
                    order[i] = picked[ranked[i]]
        for i in range(count):
            j = order[i]
            if lbs[j] > bound:
                break
            s0 = j * per_large
            s1 = min(s0 + per_large, n_small)
            for s in range(s0, s1):
                if _box_lb(s_lo, s_hi, s, q, w, s_m[s], s_b[s]) > bound:
                    continue
                bound, best, e = _scan_block(xb, fb, s, p, bound, best, acc)
                evaluated += e
    return best, bound, evaluated


@njit(cache=True, nogil=True, _nrt=False)
def row_cost(X, f, q, w, m, b):
    """The canonical cost of one frame (used for the continuing pose)."""
    acc = 0.0
    for d in range(q.shape[0]):
        t = np.float64(X[f, d]) - q[d]
        acc += w[d] * (t * t)
    return m * acc + b


@njit(cache=True, nogil=True)
def aabb_batch(xb, fb, s_lo, s_hi, s_m, s_b, l_lo_t, l_hi_t, l_m, l_b, per_large, ps):
    """Best frame (-1: none below the bound), its cost and frames evaluated, for each plan of ps (`SearchPlans`)."""
    nq = ps.queries.shape[0]
    best = np.empty(nq, dtype=np.int64)
    cost = np.empty(nq, dtype=np.float64)
    evaluated = np.empty(nq, dtype=np.int64)
    n_large = l_lo_t.shape[1]
    lbs = np.empty(max(n_large, 1), dtype=np.float64)
    order = np.empty(max(n_large, 1), dtype=np.int64)
    acc = np.empty(xb.shape[2], dtype=np.float64)
    for i in range(nq):
        b, c, e = _aabb_one(xb, fb, s_lo, s_hi, s_m, s_b, l_lo_t, l_hi_t, l_m, l_b, per_large, _plan_at(ps, i),
                            lbs, order, acc)
        best[i] = b
        cost[i] = c
        evaluated[i] = e
    return best, cost, evaluated


@njit(cache=True, nogil=True, _nrt=False)
def _frame_cost(X, f, q, w, m, b, bound):
    """Full cost of frame f, or +inf as soon as its partial cost exceeds bound (terms are >= 0)."""
    acc = 0.0
    for d in range(q.shape[0]):
        t = np.float64(X[f, d]) - q[d]
        acc += w[d] * (t * t)
        if (d & _CHECK_MASK) == _CHECK_MASK and m * acc + b > bound:
            return np.inf
    return m * acc + b


@njit(cache=True, nogil=True)
def cluster_batch(X, frames, cent_t, radius, c_m, c_b, offsets, probe, ps):
    """Ball-bound search over clusters (members `frames[offsets[k]:offsets[k+1]]`), nearest bound first.

    cent_t (D, K) centroids transposed; radius (K,) in the weighted metric of w; probe > 0 scans only
    that many clusters (approximate), probe <= 0 is exact.
    """
    nq = ps.queries.shape[0]
    k_count = cent_t.shape[1]
    mult, bias, w = ps.mult, ps.bias, ps.w
    best = np.empty(nq, dtype=np.int64)
    cost = np.empty(nq, dtype=np.float64)
    evaluated = np.empty(nq, dtype=np.int64)
    lbs = np.empty(k_count, dtype=np.float64)
    for i in range(nq):
        p = _plan_at(ps, i)
        q = p.q
        for k in range(k_count):
            lbs[k] = 0.0
        for d in range(q.shape[0]):
            qd = q[d]
            wd = w[d]
            for k in range(k_count):
                t = qd - cent_t[d, k]
                lbs[k] += wd * (t * t)
        for k in range(k_count):
            gap = np.sqrt(lbs[k]) - radius[k]
            v = 0.0
            if gap > 0.0:
                v = c_m[k] * (gap * gap)
            lbs[k] = (v + c_b[k]) - (_REL * (v + abs(c_b[k])) + _ABS)
        order = np.argsort(lbs, kind="mergesort")
        bound = p.bound
        b_frame = -1
        ev = 0
        limit = k_count if probe <= 0 else min(probe, k_count)
        for r in range(limit):
            k = order[r]
            if lbs[k] > bound:
                break
            for r_ in range(offsets[k], offsets[k + 1]):
                f = frames[r_]
                if _skipped(p, f):
                    continue
                ev += 1
                c = _frame_cost(X, f, q, w, mult[f], bias[f], bound)
                if c < bound or (c == bound and b_frame >= 0 and f < b_frame):
                    bound = c
                    b_frame = f
        best[i] = b_frame
        cost[i] = bound
        evaluated[i] = ev
    return best, cost, evaluated


@njit(cache=True, nogil=True, _nrt=False)
def _rotate_query(q, mean, scale, basis, out):
    """out = ((q - mean) * scale) @ basis, summed in one fixed order (the single and batched searches agree
    bit for bit): the query in a rotated hierarchy's box coordinates (`engine.search.bvh.Rotation`)."""
    dims = out.shape[0]
    for d in range(dims):
        out[d] = 0.0
    for j in range(q.shape[0]):
        y = (q[j] - mean[j]) * scale[j]
        for d in range(dims):
            out[d] += y * basis[j, d]


@njit(cache=True, nogil=True, _nrt=False)
def _children_lbs(c_lo, c_hi, c_m, c_b, row, q, w, out):
    """Bounds of one parent's FANOUT children at once (c_lo/c_hi (P, D, FANOUT)): independent sums side by side."""
    fan = c_lo.shape[2]
    for k in range(fan):
        out[k] = 0.0
    for d in range(q.shape[0]):
        qd = q[d]
        wd = w[d]
        for k in range(fan):
            t = max(np.float64(c_lo[row, d, k]) - qd, 0.0) + max(qd - np.float64(c_hi[row, d, k]), 0.0)
            out[k] += wd * (t * t)
    for k in range(fan):
        out[k] = _shave(c_m[row, k] * out[k], c_b[row, k])


@njit(cache=True, nogil=True, _nrt=False)
def _bvh_one(xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, p,
             st_level, st_node, st_lb, acc, child_lb, child_id, lbs4, keys, ranked, qp, wp, qb, wb):
    """Depth-first descent, nearest child first, for plan p; t_lo/t_hi (D, n_top) top corners transposed;
    keys/ranked: (n_top,) scratch. The boxes bound the query qb with weights wb: p.q and p.w, or the
    query rotated into the boxes' coordinates (`engine.search.bvh.Rotation`) with unit weights; the
    leaves are scanned and costed in the frames' own coordinates either way."""
    q, w, bound = p.q, p.w, p.bound
    n_levels = level_count.shape[0]
    best = -1
    evaluated = 0
    if n_levels == 0 or level_count[0] == 0:
        return best, bound, evaluated
    fan = c_lo.shape[2]
    top = n_levels - 1
    n_top = level_count[top]
    for d in range(perm.shape[0]):
        qp[d] = q[perm[d]]
        wp[d] = w[perm[d]]
    # Every top box's bound at once (t_lo/t_hi (D, n_top): the boxes side by side, each summed in dimension
    # order), then a stable insertion sort of those within the bound (the top level is small).
    _all_box_lbs(t_lo, t_hi, qb, wb, t_m, t_b, keys)
    n_in = 0
    for j in range(n_top):
        v = keys[j]
        if v > bound:
            continue
        i = n_in
        while i > 0 and keys[ranked[i - 1]] > v:
            ranked[i] = ranked[i - 1]
            i -= 1
        ranked[i] = j
        n_in += 1
    sp = 0
    for r in range(n_in - 1, -1, -1):  # largest first, so the smallest bound is popped first
        j = ranked[r]
        st_level[sp] = top
        st_node[sp] = j
        st_lb[sp] = keys[j]
        sp += 1
    while sp > 0:
        sp -= 1
        level = st_level[sp]
        node = st_node[sp]
        if st_lb[sp] > bound:
            continue
        if level == 0:
            if top == 0:
                m_min = t_m[node]
                b_min = t_b[node]
            else:
                m_min = c_m[parent_start[1] + node // fan, node % fan]
                b_min = c_b[parent_start[1] + node // fan, node % fan]
            bound, best, e = _scan_block_ordered(xb, fb, node, X, p, qp, wp, bound, best, acc, m_min, b_min)
            evaluated += e
            continue
        row = parent_start[level] + node
        _children_lbs(c_lo, c_hi, c_m, c_b, row, qb, wb, lbs4)
        child_level = level - 1
        count = 0
        first = node * fan
        for k in range(min(fan, level_count[child_level] - first)):
            v = lbs4[k]
            if v > bound:
                continue
            i = count  # keep the list sorted by descending bound
            while i > 0 and child_lb[i - 1] < v:
                child_lb[i] = child_lb[i - 1]
                child_id[i] = child_id[i - 1]
                i -= 1
            child_lb[i] = v
            child_id[i] = first + k
            count += 1
        for i in range(count):
            st_level[sp] = child_level
            st_node[sp] = child_id[i]
            st_lb[sp] = child_lb[i]
            sp += 1
    return best, bound, evaluated


@njit(cache=True, nogil=True)
def _bvh_queries(first, step, xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start,
                 level_count, ps, r_mean, r_scale, r_basis, best, cost, evaluated):
    """`_bvh_one` for plans first, first + step, ... of ps (results written in place), with one set of
    scratch buffers for them all; r_basis (D, D) with r_mean, r_scale: the boxes' rotation (none: (0, 0))."""
    Q = ps.queries
    n_levels = level_count.shape[0]
    fan = c_lo.shape[2]
    top = level_count[n_levels - 1] if n_levels else 0
    cap = top + fan * (n_levels + 1) + 8
    st_level = np.empty(cap, dtype=np.int64)
    st_node = np.empty(cap, dtype=np.int64)
    st_lb = np.empty(cap, dtype=np.float64)
    acc = np.empty(xb.shape[2], dtype=np.float64)
    child_lb = np.empty(fan, dtype=np.float64)
    child_id = np.empty(fan, dtype=np.int64)
    lbs4 = np.empty(fan, dtype=np.float64)
    keys = np.empty(max(top, 1), dtype=np.float64)
    ranked = np.empty(max(top, 1), dtype=np.int64)
    qp = np.empty(Q.shape[1], dtype=np.float64)
    wp = np.empty(Q.shape[1], dtype=np.float64)
    qb = np.empty(Q.shape[1], dtype=np.float64)
    ones = np.ones(Q.shape[1], dtype=np.float64)
    rotated = r_basis.shape[0] > 0
    for i in range(first, Q.shape[0], step):
        p = _plan_at(ps, i)
        if rotated:
            _rotate_query(p.q, r_mean, r_scale, r_basis, qb)
            b, c, e = _bvh_one(xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count,
                               p, st_level, st_node, st_lb, acc, child_lb, child_id, lbs4, keys, ranked, qp, wp, qb, ones)
        else:
            b, c, e = _bvh_one(xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count,
                               p, st_level, st_node, st_lb, acc, child_lb, child_id, lbs4, keys, ranked, qp, wp, p.q, p.w)
        best[i] = b
        cost[i] = c
        evaluated[i] = e


@njit(cache=True, nogil=True)
def bvh_batch(xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, ps, r_mean,
              r_scale, r_basis):
    """Best-first descent of the hierarchy for each plan of ps: (best frame or -1, cost, evaluated).
    t_lo/t_hi: the top level's corners as (D, n_top) (`Hierarchy.top_transposed`); r_mean, r_scale (D,) and
    r_basis (D, D): the `Rotation` the boxes live in (`bvh.hierarchy_rotated`), or r_basis (0, 0): none."""
    if t_lo.shape[0] != perm.shape[0]:
        raise ValueError("bvh_batch: the top corners must be (D, n_top): pass Hierarchy.top_transposed()")
    nq = ps.queries.shape[0]
    best = np.empty(nq, dtype=np.int64)
    cost = np.empty(nq, dtype=np.float64)
    evaluated = np.empty(nq, dtype=np.int64)
    _bvh_queries(0, 1, xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, ps,
                 r_mean, r_scale, r_basis, best, cost, evaluated)
    return best, cost, evaluated


@njit(cache=True, nogil=True, parallel=True)
def bvh_batch_parallel(xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, ps,
                       r_mean, r_scale, r_basis):
    """`bvh_batch` with the plans spread over the CPU cores (each plan's result is unchanged)."""
    if t_lo.shape[0] != perm.shape[0]:
        raise ValueError("bvh_batch: the top corners must be (D, n_top): pass Hierarchy.top_transposed()")
    nq = ps.queries.shape[0]
    best = np.empty(nq, dtype=np.int64)
    cost = np.empty(nq, dtype=np.float64)
    evaluated = np.empty(nq, dtype=np.int64)
    chunks = min(nq, 64)
    for part in prange(chunks):
        _bvh_queries(part, chunks, xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start,
                     level_count, ps, r_mean, r_scale, r_basis, best, cost, evaluated)
    return best, cost, evaluated


@njit(cache=True, nogil=True, _nrt=False)
def _insertion_sort(a, n):
    """Sort a[:n] ascending in place. Stands in for `np.sort` on a request's few history frames (integers, so
    no NaN policy to match): compiling numba's `np.sort` costs a fresh cache seconds on the first search."""
    for i in range(1, n):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v


@njit(cache=True, nogil=True)
def _request_history(hist_f, hist_s, limit, cmask, lo_win, hi_win):
    """Sorted unique history frames that are candidates outside the jump window and younger than limit."""
    picked = np.empty(hist_f.shape[0], dtype=np.int64)
    return picked[:_request_history_into(hist_f, hist_s, limit, cmask, lo_win, hi_win, picked)]


@njit(cache=True, nogil=True, _nrt=False)
def _request_history_into(hist_f, hist_s, limit, cmask, lo_win, hi_win, picked):
    """`_request_history` written into picked[:count] (at least hist_f's length); returns count."""
    count = 0
    for i in range(hist_f.shape[0]):
        f = hist_f[i]
        if hist_s[i] < limit and cmask[f] and not (lo_win <= f <= hi_win):
            picked[count] = f
            count += 1
    _insertion_sort(picked, count)
    unique = 0
    for i in range(count):
        if unique == 0 or picked[i] != picked[unique - 1]:
            picked[unique] = picked[i]
            unique += 1
    return unique


# `bvh_search`'s packed buffers: i64 starts with this header (levels, channels, top boxes, parents, fanout,
# rotated: 1 when the boxes live in a `Rotation`'s coordinates).
PACK_HEADER = 6


@njit(cache=True, nogil=True)
def bvh_search(X, xb, masks, f32, f64, i64, q32, cur, hist_f, hist_s, chans):
    """A whole single-request search in one call: continuation cost, per-request rules, bvh descent and
    the chosen frame's explanation (the same numbers as the generic path in `engine.search.api`).

    X (F, D) features, xb (S, D, K) leaf blocks, masks (2, F) continuation allowed and static candidate;
    everything else packed into three flat buffers (each array argument costs the call ~0.1 µs), in
    the order `engine.search.fast` writes them and `_search_core` reads them: i64 = header (levels L,
    channels C, top boxes n, parents P, fanout, rotated) + range index/start/stop (3, F) + candidate prefix
    (F + 1) + block frames (S, K) + dimension order (D) + parent start rows and box counts (2, L) +
    channel start/stop columns (2, C); f64 = multipliers/biases (2, F) + top terms (2, n) + children
    terms (2, P, fanout) + weights (D) + box rotation mean, scale (D each) and basis (D, D) + box weights (D)
    + params (continuing_pose_bias, selection_threshold, jump
    window half-width in frames, reselect history seconds, fps); f32 = top corners (2, D, n) +
    children corners (2, P, D, fanout). chans (C,), zeros: receives the chosen frame's channel costs (an
    array passed in, not returned: boxing a returned array costs the call a pickle look-up, ~1 µs).
    Returns (frame, status 0 jump / 1 continue / 2 none, total cost, continuing cost, eligible, frames
    evaluated, jump_discarded, history_discarded, favour term, cost bias, range index, time).
    """
    n_frames = X.shape[0]
    # All scratch allocated here, so the search itself (`_search_core`) runs without reference counting.
    fs, ns = _scratch(xb, i64, q32.shape[0])
    lo_win, hi_win = _jump_window(cur, f64, i64, n_frames)
    hist = hist_f  # empty
    if hist_f.shape[0] > 0:
        hist = _request_history(hist_f, hist_s, f64[f64.shape[0] - 2], masks[1], lo_win, hi_win)
    (frame, status, total, cont_cost, eligible, evaluated, jump, favour, cb, ri,
     time) = _search_core(X, xb, masks, f32, f64, i64, q32, cur, hist, lo_win, hi_win, fs, ns, chans)
    return frame, status, total, cont_cost, eligible, evaluated, jump, hist.shape[0], favour, cb, ri, time


@njit(cache=True, nogil=True)
def _scratch(xb, i64, dims):
    """The float and int scratch buffers of one BVH search, sized from the plan's header (levels,
    top boxes, fanout) and the block size."""
    n_levels = i64[0]
    fan = i64[4]
    n_top = i64[2]
    cap = n_top + fan * (n_levels + 1) + 8
    fs = np.empty(cap + xb.shape[2] + 2 * fan + n_top + 5 * dims, dtype=np.float64)
    ns = np.empty(2 * cap + fan + n_top, dtype=np.int64)
    return fs, ns


@njit(cache=True, nogil=True, _nrt=False)
def _jump_window(cur, f64, i64, n_frames):
    """The same-range frames within the jump threshold of `cur` (lo > hi: none), from a plan's buffers."""
    if cur < 0:
        return 1, 0
    half = np.int64(f64[f64.shape[0] - 3])  # params: ..., jump window half-width, reselect seconds, fps
    lo_win = max(cur - half, i64[PACK_HEADER + n_frames + cur])
    hi_win = min(cur + half, i64[PACK_HEADER + 2 * n_frames + cur] - 1)
    return lo_win, hi_win


@njit(cache=True, nogil=True)
def bvh_search_rows(X, xb, masks, f32, f64, i64, Q32, curs, hist_f, hist_s, hist_off, rows, ints, floats, chans):
    """`bvh_search` for the requests `rows` of a batch in one call, with one set of scratch buffers: request i
    has query Q32[i], current frame curs[i] (-1: none) and history hist_f/hist_s[hist_off[i]:hist_off[i + 1]];
    its answer goes to row i of ints (n, 8): frame, result code (2 * status + kept_current), candidates left,
    evaluated, range index, status, jump_discarded, history_discarded; floats (n, 5): cost (inf: no
    candidate), continuing cost (nan where the result has none), time, favour term, cost bias; chans (n, C),
    zeros. The first five and three columns are a result's scalar fields as `engine.search.fast` stores them.
    A batch of several plans calls this once per plan with that plan's rows, into the same outputs."""
    fs, ns = _scratch(xb, i64, Q32.shape[1])  # shared by every request
    # Every request's history frames fit in one buffer of the longest history (no allocation per request).
    longest = 0
    for r in range(rows.shape[0]):
        longest = max(longest, hist_off[rows[r] + 1] - hist_off[rows[r]])
    picked = np.empty(longest, dtype=np.int64)
    _search_rows(X, xb, masks, f32, f64, i64, Q32, curs, hist_f, hist_s, hist_off, rows, ints, floats, chans, fs, ns,
                 picked)


@njit(cache=True, nogil=True, _nrt=False)
def _search_rows(X, xb, masks, f32, f64, i64, Q32, curs, hist_f, hist_s, hist_off, rows, ints, floats, chans, fs, ns,
                 picked):
    """`bvh_search_rows` after its allocations (no reference counting inside the loop)."""
    n_frames = X.shape[0]
    reselect = f64[f64.shape[0] - 2]
    size = i64[PACK_HEADER + 4 * n_frames]  # the candidate prefix's last entry: the subset's candidates
    u = _unpack(X, xb, f32, f64, i64)
    for r in range(rows.shape[0]):
        i = rows[r]
        cur = curs[i]
        lo_win, hi_win = _jump_window(cur, f64, i64, n_frames)
        n_hist = 0
        h0 = hist_off[i]
        h1 = hist_off[i + 1]
        if h1 > h0:
            n_hist = _request_history_into(hist_f[h0:h1], hist_s[h0:h1], reselect, masks[1], lo_win, hi_win, picked)
        (frame, status, total, cont_cost, eligible, evaluated, jump, favour, cb, ri,
         time) = _search_unpacked(X, xb, masks, u, Q32[i], cur, picked[:n_hist], lo_win, hi_win, fs, ns, chans[i])
        ints[i, 0] = frame
        ints[i, 1] = 2 * status + (status == 1 or (status == 2 and frame >= 0))
        ints[i, 2] = size - jump - n_hist
        ints[i, 3] = evaluated
        ints[i, 4] = ri
        ints[i, 5] = status
        ints[i, 6] = jump
        ints[i, 7] = n_hist
        floats[i, 0] = np.inf if status == 2 else total
        floats[i, 1] = cont_cost if status == 1 or (status == 0 and eligible) else np.nan
        floats[i, 2] = time
        floats[i, 3] = favour
        floats[i, 4] = cb


@njit(cache=True, nogil=True, _nrt=False)
def _search_core(X, xb, masks, f32, f64, i64, q32, cur, hist, lo_win, hi_win, fs, ns, chans):
    """`bvh_search` after its allocations: fs/ns float and int scratch, chans (C,) zeroed output."""
    return _search_unpacked(X, xb, masks, _unpack(X, xb, f32, f64, i64), q32, cur, hist, lo_win, hi_win, fs, ns,
                            chans)


@njit(cache=True, nogil=True, _nrt=False)
def _unpack(X, xb, f32, f64, i64):
    """A plan's three flat buffers as the named views `_search_unpacked` reads (once per batch, not per query)."""
    n_frames = X.shape[0]
    dims = X.shape[1]
    n_blocks = xb.shape[0]
    k_count = xb.shape[2]
    n_levels = i64[0]
    n_chan = i64[1]
    n_top = i64[2]
    n_par = i64[3]
    fan = i64[4]
    o = PACK_HEADER
    frame_i = i64[o : o + 3 * n_frames].reshape(3, n_frames)
    o += 3 * n_frames
    prefix = i64[o : o + n_frames + 1]
    o += n_frames + 1
    fb = i64[o : o + n_blocks * k_count].reshape(n_blocks, k_count)
    o += n_blocks * k_count
    perm = i64[o : o + dims]
    o += dims
    levels = i64[o : o + 2 * n_levels].reshape(2, n_levels)
    o += 2 * n_levels
    chan = i64[o : o + 2 * n_chan].reshape(2, n_chan)
    o = 0
    mb = f64[o : o + 2 * n_frames].reshape(2, n_frames)
    o += 2 * n_frames
    top_mb = f64[o : o + 2 * n_top].reshape(2, n_top)
    o += 2 * n_top
    child_mb = f64[o : o + 2 * n_par * fan].reshape(2, n_par, fan)
    o += 2 * n_par * fan
    w = f64[o : o + dims]
    o += dims
    r_mean = f64[o : o + dims]
    o += dims
    r_scale = f64[o : o + dims]
    o += dims
    r_basis = f64[o : o + dims * dims].reshape(dims, dims)
    o += dims * dims
    wb = f64[o : o + dims]
    o += dims
    params = f64[o : o + 5]
    top_box = f32[: 2 * n_top * dims].reshape(2, dims, n_top)
    child_box = f32[2 * n_top * dims : 2 * n_top * dims + 2 * n_par * dims * fan].reshape(2, n_par, dims, fan)
    mult = mb[0]
    bias = mb[1]
    range_index = frame_i[0]
    range_start = frame_i[1]
    t_lo = top_box[0]
    t_hi = top_box[1]
    t_m = top_mb[0]
    t_b = top_mb[1]
    c_lo = child_box[0]
    c_hi = child_box[1]
    c_m = child_mb[0]
    c_b = child_mb[1]
    parent_start = levels[0]
    level_count = levels[1]
    chan_start = chan[0]
    chan_stop = chan[1]
    return (n_levels, n_chan, n_top, n_par, fan, mult, bias, range_index, range_start, prefix, fb, perm, t_lo, t_hi,
            t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, chan_start, chan_stop, w, r_mean, r_scale,
            r_basis, wb, params, i64[5] != 0)


@njit(cache=True, nogil=True, _nrt=False)
def _search_unpacked(X, xb, masks, u, q32, cur, hist, lo_win, hi_win, fs, ns, chans):
    """One request's search over a plan unpacked by `_unpack`."""
    (n_levels, n_chan, n_top, n_par, fan, mult, bias, range_index, range_start, prefix, fb, perm, t_lo, t_hi,
     t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, chan_start, chan_stop, w, r_mean, r_scale,
     r_basis, wb, params, rotated) = u
    dims = X.shape[1]
    k_count = xb.shape[2]
    cont_ok = masks[0]
    cap = n_top + fan * (n_levels + 1) + 8
    e0 = cap + k_count + 2 * fan + n_top
    q = fs[e0 + 2 * dims : e0 + 3 * dims]
    terms = fs[e0 + 3 * dims : e0 + 4 * dims]
    for d in range(dims):
        q[d] = np.float64(q32[d])
    qb = q
    if rotated:
        # The query in the boxes' coordinates: ((q - mean) * scale) @ basis (`engine.search.bvh.Rotation`).
        qb = fs[e0 + 4 * dims : e0 + 5 * dims]
        _rotate_query(q, r_mean, r_scale, r_basis, qb)
    cpb = params[0]
    eligible = cur >= 0 and cont_ok[cur]
    cont_cost = np.inf
    bound = np.inf
    if eligible:
        cont_cost = row_cost(X, cur, q, w, mult[cur], bias[cur]) + cpb
        bound = cont_cost - params[1]
    jump = 0
    if cur >= 0:
        jump = prefix[hi_win + 1] - prefix[lo_win]
    best = -1
    best_cost = np.inf
    evaluated = 0
    if n_levels > 0 and level_count[0] > 0:
        # The same record as every other search: the plan of this request.
        p = SearchPlan(q, w, mult, bias, bound, lo_win, hi_win, hist)
        best, best_cost, evaluated = _bvh_one(
            xb, fb, X, perm, t_lo, t_hi, t_m, t_b, c_lo, c_hi, c_m, c_b, parent_start, level_count, p,
            ns[:cap], ns[cap : 2 * cap], fs[:cap],
            fs[cap : cap + k_count], fs[cap + k_count : cap + k_count + fan], ns[2 * cap : 2 * cap + fan],
            fs[cap + k_count + fan : cap + k_count + 2 * fan], fs[cap + k_count + 2 * fan : e0],
            ns[2 * cap + fan :], fs[e0 : e0 + dims], fs[e0 + dims : e0 + 2 * dims], qb, wb)
    if eligible:
        evaluated += 1
    if best >= 0:
        frame = best
        status = 0
        total = best_cost
    elif eligible:
        frame = cur
        status = 1
        total = cont_cost
    else:
        frame = cur
        status = 2
        total = np.inf
    favour = 0.0
    cb = 0.0
    ri = -1
    time = np.nan
    if frame >= 0:
        ri = range_index[frame]
        time = (frame - range_start[frame]) / params[4]
    if status != 2:
        # The explanation of the chosen frame, summed exactly like `engine.search.cost`.
        dist = 0.0
        for d in range(dims):
            t = np.float64(X[frame, d]) - q[d]
            terms[d] = w[d] * (t * t)
            dist += terms[d]
        for c in range(chan_start.shape[0]):
            # numpy's reduceat: the first term plus the (short, sequential) sum of the others.
            if chan_stop[c] > chan_start[c]:
                acc = 0.0
                for d in range(chan_start[c] + 1, chan_stop[c]):
                    acc += terms[d]
                chans[c] = terms[chan_start[c]] + acc
        favour = (mult[frame] - 1.0) * dist
        cb = bias[frame]
    return frame, status, total, cont_cost, eligible, evaluated, jump, favour, cb, ri, time
