"""The reference backend: every candidate's cost, vectorised in numpy, the lowest (lowest frame on ties)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.search.candidates import Candidates
from engine.search.cost import weighted_sq_distance_columns
from engine.search.plan import SearchPlan


def candidate_columns(features: npt.NDArray[np.float32], cand: Candidates) -> npt.NDArray[np.float32]:
    """(D, N) float32 candidate features, transposed so each dimension is one contiguous pass; cached."""
    found = cand.structures.get("columns")
    if found is None:
        found = np.ascontiguousarray(features[cand.frames].T)
        cand.structures["columns"] = found
    return found


def brute_costs(
    features: npt.NDArray[np.float32],
    cand: Candidates,
    mult: npt.NDArray[np.float64] | None,
    bias: npt.NDArray[np.float64],
    q: npt.NDArray[np.float64],
    w: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """(N,) full cost of every candidate (order of `cand.frames`)."""
    acc = weighted_sq_distance_columns(candidate_columns(features, cand), q, w)
    if mult is not None:
        acc = mult[cand.frames] * acc
    return acc + bias[cand.frames]


def brute(
    features: npt.NDArray[np.float32],
    cand: Candidates,
    p: SearchPlan,
) -> tuple[int, float, int]:
    """Best frame with cost below `p.bound` (ties: lower frame), its cost and frames evaluated; -1 when none."""
    q, w, mult, bias, bound, lo_win, hi_win, hist = p
    frames = cand.frames
    if len(frames) == 0:
        return -1, np.inf, 0
    costs = brute_costs(features, cand, mult, bias, q, w)
    a, b = np.searchsorted(frames, [lo_win, hi_win + 1])
    skipped = 0
    if b > a:
        costs[a:b] = np.inf
        skipped += int(b - a)
    if hist.size:
        # History frames are unique candidates outside the window (see candidates.dynamic_rules).
        costs[np.searchsorted(frames, hist)] = np.inf
        skipped += int(len(hist))
    i = int(np.argmin(costs))  # first occurrence: frames are sorted, so ties go to the lower frame
    c = float(costs[i])
    if not c < bound:
        return -1, np.inf, len(frames) - skipped
    return int(frames[i]), c, len(frames) - skipped
