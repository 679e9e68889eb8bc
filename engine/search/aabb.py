"""Two-level axis-aligned bounding boxes over a subset's candidates, and the numpy scan that prunes with them.

Candidates (sorted by frame, so consecutive frames of a clip share boxes and the boxes stay tight)
are grouped into small blocks of `SMALL_BLOCK` and large blocks of `LARGE_BLOCK` frames. A box's lower
bound is the cost of the nearest point of the box, with the smallest favour multiplier and cost bias
of its frames; a box whose bound exceeds the best cost so far cannot hold the answer. The search
starts from the continuing pose's cost (the caller's bound), so most boxes die at the top level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.search.candidates import Candidates
from engine.search.cost import BOUND_ABS, BOUND_REL, frame_costs
from engine.search.plan import SearchPlan

SMALL_BLOCK = 16
LARGE_BLOCK = 64
# The numpy scan visits large boxes in bound order this many at a time, tightening the bound between.
_CHUNK = 8


@dataclass(frozen=True, eq=False)
class Boxes:
    """Box corners: small (S, D) and large (L, D) float32; small box s covers candidates [s*16, s*16+16).

    For the compiled kernel also: large corners transposed (D, L), and the candidates' features
    block-transposed, blocks (S, D, 16) float32 with their frame ids block_frames (S, 16) (-1 pads the
    last block), so a block's 16 costs are computed side by side.
    """

    small_lo: npt.NDArray[np.float32]
    small_hi: npt.NDArray[np.float32]
    large_lo: npt.NDArray[np.float32]
    large_hi: npt.NDArray[np.float32]
    large_lo_t: npt.NDArray[np.float32]
    large_hi_t: npt.NDArray[np.float32]
    blocks: npt.NDArray[np.float32]
    block_frames: npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class BoxTerms:
    """Per box: smallest favour multiplier and smallest cost bias of its frames, (S,) and (L,) float64."""

    small_m: npt.NDArray[np.float64]
    small_b: npt.NDArray[np.float64]
    large_m: npt.NDArray[np.float64]
    large_b: npt.NDArray[np.float64]


def _block_reduce(values: npt.NDArray, size: int, ufunc: np.ufunc) -> npt.NDArray:
    if len(values) == 0:
        return values[:0].copy()
    return ufunc.reduceat(values, np.arange(0, len(values), size), axis=0)


def boxes(features: npt.NDArray[np.float32], cand: Candidates) -> Boxes:
    """The candidates' boxes, built once per candidate record."""
    found = cand.structures.get("aabb")
    if found is None:
        rows = features[cand.frames]
        small_lo = _block_reduce(rows, SMALL_BLOCK, np.minimum)
        small_hi = _block_reduce(rows, SMALL_BLOCK, np.maximum)
        per = LARGE_BLOCK // SMALL_BLOCK
        large_lo = np.ascontiguousarray(_block_reduce(small_lo, per, np.minimum))
        large_hi = np.ascontiguousarray(_block_reduce(small_hi, per, np.maximum))
        n, dims = rows.shape
        n_small = len(small_lo)
        padded = np.empty((n_small * SMALL_BLOCK, dims), dtype=np.float32)
        padded[:n] = rows
        padded[n:] = rows[-1] if n else 0.0
        ids = np.full(n_small * SMALL_BLOCK, -1, dtype=np.int64)
        ids[:n] = cand.frames
        found = Boxes(
            np.ascontiguousarray(small_lo),
            np.ascontiguousarray(small_hi),
            large_lo,
            large_hi,
            np.ascontiguousarray(large_lo.T),
            np.ascontiguousarray(large_hi.T),
            np.ascontiguousarray(padded.reshape(n_small, SMALL_BLOCK, dims).transpose(0, 2, 1)),
            ids.reshape(n_small, SMALL_BLOCK),
        )
        cand.structures["aabb"] = found
    return found


def box_terms(cand: Candidates, mult: npt.NDArray[np.float64], bias: npt.NDArray[np.float64], key: object) -> BoxTerms:
    """Per-box multiplier and bias minima for one favour setting (`key` identifies `mult`)."""
    found = cand.structures.get(("aabb_terms", key))
    if found is None:
        m = mult[cand.frames]
        b = bias[cand.frames]
        sm = _block_reduce(m, SMALL_BLOCK, np.minimum)
        sb = _block_reduce(b, SMALL_BLOCK, np.minimum)
        per = LARGE_BLOCK // SMALL_BLOCK
        found = BoxTerms(sm, sb, _block_reduce(sm, per, np.minimum), _block_reduce(sb, per, np.minimum))
        cand.structures[("aabb_terms", key)] = found
    return found


def box_lower_bounds(
    lo: npt.NDArray[np.float32],
    hi: npt.NDArray[np.float32],
    q: npt.NDArray[np.float64],
    w: npt.NDArray[np.float64],
    m: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """(B,) conservative lower bounds of every frame cost inside each box."""
    t = np.maximum(lo - q, 0.0) + np.maximum(q - hi, 0.0)
    v = m * ((t * t) @ w)
    return (v + b) - (BOUND_REL * (np.abs(v) + np.abs(b)) + BOUND_ABS)


def evaluate_positions(
    features: npt.NDArray[np.float32],
    frames: npt.NDArray[np.int64],
    p: SearchPlan,
) -> tuple[int, float, int]:
    """Best (frame, cost, evaluated) among `frames` minus the plan's jump window and history; frame -1 if none
    (the plan's bound is not applied: callers compare)."""
    q, w, mult, bias, _, lo_win, hi_win, hist = p
    keep = (frames < lo_win) | (frames > hi_win)
    if hist.size:
        keep &= ~np.isin(frames, hist)
    f = frames[keep]
    if f.size == 0:
        return -1, np.inf, 0
    costs = frame_costs(features[f], q, w, None if mult is None else mult[f], bias[f])
    c = costs.min()
    best = int(f[costs == c].min())
    return best, float(c), int(f.size)


def aabb_numpy(
    features: npt.NDArray[np.float32],
    cand: Candidates,
    bx: Boxes,
    terms: BoxTerms,
    p: SearchPlan,
) -> tuple[int, float, int]:
    """Best frame with cost below `p.bound` (ties: lower frame), its cost, frames evaluated; -1 when none."""
    q, w, bound = p.q, p.w, p.bound
    frames = cand.frames
    n = len(frames)
    n_small = len(bx.small_lo)
    per = LARGE_BLOCK // SMALL_BLOCK
    lb_large = box_lower_bounds(bx.large_lo, bx.large_hi, q, w, terms.large_m, terms.large_b)
    order = np.argsort(lb_large, kind="stable")
    best, evaluated = -1, 0
    small_offsets = np.arange(per)
    frame_offsets = np.arange(SMALL_BLOCK)
    for start in range(0, len(order), _CHUNK):
        chunk = order[start : start + _CHUNK]
        chunk = chunk[lb_large[chunk] <= bound]
        if chunk.size == 0:
            break  # bounds are sorted: every later box is worse too
        small = (chunk[:, None] * per + small_offsets).ravel()
        small = small[small < n_small]
        lb_small = box_lower_bounds(bx.small_lo[small], bx.small_hi[small], q, w, terms.small_m[small], terms.small_b[small])
        small = small[lb_small <= bound]
        if small.size == 0:
            continue
        pos = (small[:, None] * SMALL_BLOCK + frame_offsets).ravel()
        pos = pos[pos < n]
        f, c, e = evaluate_positions(features, frames[pos], p)
        evaluated += e
        if f >= 0 and (c < bound or (c == bound and best >= 0 and f < best)):
            best, bound = f, c
    return best, (bound if best >= 0 else np.inf), evaluated
