"""One search as every backend runs it: the `SearchPlan` record, and `SearchPlans` for a batch.

A search asks for the lowest-cost frame below a bound. Whatever the backend (brute, aabb, bvh, cluster;
numpy or compiled), it needs the same eight things, and they travel together as one record:

  q (D,) float64       the query, normalised;
  w (D,) float64       channel weights per dimension;
  mult (F,) float64    favour multiplier per frame (None on the numpy path: all 1);
  bias (F,) float64    cost bias per frame (the frame's cost = mult * weighted distance + bias);
  bound float          a jump must cost less than this (the continuing cost minus the selection threshold);
  lo_win, hi_win int   same-range frames skipped around the current frame (lo > hi: none);
  hist (H,) int64      recently selected frames skipped (sorted, unique candidates outside the window).

The structures (boxes, hierarchy, balls) and their per-box terms come from the subset and settings; the
plan is what one request adds. `SearchPlans` holds n of them as columns (queries (n, D), bounds, windows,
the histories concatenated with offsets); `plan_at(plans, i)` is request i's record — the batched search
(`search_batch`, and a crowd's one search per frame through it) runs that loop inside one compiled call.
Both are plain named tuples, so the compiled kernels (`engine.search.kernels_numba`) take them as they are.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class SearchPlan(NamedTuple):
    """One request's search (fields: see the module docstring)."""

    q: FloatArray
    w: FloatArray
    mult: Optional[FloatArray]
    bias: FloatArray
    bound: float
    lo_win: int
    hi_win: int
    hist: IntArray


class SearchPlans(NamedTuple):
    """n requests' searches sharing weights and frame terms: request i is `plan_at(plans, i)`."""

    queries: FloatArray
    w: FloatArray
    mult: Optional[FloatArray]
    bias: FloatArray
    bounds: FloatArray
    lo_win: IntArray
    hi_win: IntArray
    hist: IntArray
    hist_offsets: IntArray


def plan_at(plans: SearchPlans, i: int) -> SearchPlan:
    """Request i of a batch as its own record (the history a view of the batch's)."""
    return SearchPlan(plans.queries[i], plans.w, plans.mult, plans.bias, plans.bounds[i], plans.lo_win[i],
                      plans.hi_win[i], plans.hist[plans.hist_offsets[i]:plans.hist_offsets[i + 1]])


__all__ = ["SearchPlan", "SearchPlans", "plan_at"]
