"""Test helpers for the search suite: random databases and a literal, loop-based oracle of the rules.

The oracle re-implements DESIGN.md §6 as plainly as possible (one frame at a time, rules in the
documented order) so the vectorised backends are checked against an independent reading of the rules.
On the dyadic grids the tests draw from, every cost is exact in float64, so the oracle's sums and the
backends' sums agree to the last bit and ties are real ties.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase
from engine.search import SearchRequest, SearchSettings

TAGS = ("t0", "t1", "t2")


def layout_for(dims: int) -> FeatureLayout:
    """Two channels `a` (first half, at least one column) and `b` (the rest, possibly empty → one channel)."""
    split = max(1, dims // 2)
    if split == dims:
        return FeatureLayout((FeatureChannel("a", "synthetic", 0, dims),))
    return FeatureLayout((FeatureChannel("a", "synthetic", 0, split), FeatureChannel("b", "synthetic", split, dims)))


def random_ranges(rng: np.random.Generator, frames: int) -> np.ndarray:
    cuts = sorted(set(rng.integers(1, frames, size=rng.integers(0, max(1, frames // 8) + 1)).tolist())) if frames > 1 else []
    if frames > 3 and rng.random() < 0.5:
        # A one-frame range somewhere inside.
        at = int(rng.integers(1, frames - 1))
        cuts = sorted(set(cuts) | {at, at + 1})
    edges = [0, *cuts, frames]
    return np.array([[a, b] for a, b in zip(edges[:-1], edges[1:])], dtype=np.int64)


def random_database(seed: int, frames: int, dims: int, *, grid: bool, fps: float = 30.0,
                    p_excluded: float = 0.05, p_block: float = 0.05, biased: bool = True) -> MotionDatabase:
    """A random database: dyadic-grid features (exact costs, many ties) or smooth float trajectories."""
    rng = np.random.default_rng(seed)
    if grid:
        feats = rng.integers(-4, 5, size=(frames, dims)) * 0.25
        if frames > 2:
            dup = rng.integers(0, frames, size=max(1, frames // 10))
            feats[dup] = feats[rng.integers(0, frames, size=len(dup))]
    else:
        feats = np.cumsum(rng.normal(size=(frames, dims)) * 0.2, axis=0)
    bits = rng.integers(0, 8, size=frames).astype(np.uint64)
    cost_bias = np.zeros(frames)
    if biased:
        marked = rng.random(frames) < 0.2
        cost_bias[marked] = rng.integers(-4, 5, size=int(marked.sum())) * 0.125
    return MotionDatabase.from_arrays(
        feats,
        random_ranges(rng, frames),
        fps=fps,
        tag_names=TAGS,
        tag_bits=bits,
        excluded=rng.random(frames) < p_excluded,
        block_transition_in=rng.random(frames) < p_block,
        cost_bias=cost_bias,
        feature_layout=layout_for(dims),
    )


@dataclass(frozen=True)
class Expected:
    frame: int
    status: str
    cost: float
    discarded: dict[str, int]
    candidates: int


def oracle(db: MotionDatabase, request: SearchRequest, subset_mask: np.ndarray) -> Expected:
    """The rules of DESIGN.md §6 applied one frame at a time."""
    s: SearchSettings = request.settings
    fps = db.fps
    q = request.query.astype(np.float64)
    x = db.features.astype(np.float64)
    weights = np.ones(db.num_features)
    for channel in db.feature_layout.channels:
        weights[channel.start : channel.stop] = s.channel_weights.get(channel.name, 1.0)
    range_of = {}
    for r, (a, b) in enumerate(db.ranges):
        for f in range(a, b):
            range_of[f] = (r, int(a), int(b))

    def multiplier(f: int) -> float:
        m = 1.0
        for tag, factor in s.favour_tags.items():
            if int(db.tag_bits[f]) >> db.tag_names.index(tag) & 1:
                m *= factor
        return m

    def cost(f: int) -> float:
        total = 0.0
        for d in range(db.num_features):
            total += weights[d] * (x[f, d] - q[d]) ** 2
        return multiplier(f) * total + float(db.cost_bias[f])

    current = request.current_frame
    recent = {f for f, secs in request.history if secs < s.reselect_history_s}
    half_window = math.floor(s.jump_threshold_s * fps + 1e-9)
    counts = dict.fromkeys(
        ("outside_subset", "excluded", "block_transition_in", "range_end", "jump_threshold", "reselect_history"), 0
    )
    best, best_cost = -1, math.inf
    for f in range(db.num_frames):
        _, start, stop = range_of[f]
        if not subset_mask[f]:
            reason = "outside_subset"
        elif db.excluded[f]:
            reason = "excluded"
        elif db.block_transition_in[f]:
            reason = "block_transition_in"
        elif (stop - 1 - f) < s.range_end_margin_s * fps - 1e-9:
            reason = "range_end"
        elif current is not None and range_of[current][0] == range_of[f][0] and abs(f - current) <= half_window:
            reason = "jump_threshold"
        elif f in recent:
            reason = "reselect_history"
        else:
            reason = None
        if reason is not None:
            counts[reason] += 1
            continue
        c = cost(f)
        if c < best_cost:  # strict: the first (lowest) frame wins ties
            best, best_cost = f, c
    n_candidates = db.num_frames - sum(counts.values())
    can_continue = (
        current is not None
        and subset_mask[current]
        and not db.excluded[current]
        and current != range_of[current][2] - 1
    )
    if can_continue:
        continuing = cost(current) + s.continuing_pose_bias
        if best >= 0 and best_cost < continuing - s.selection_threshold:
            return Expected(best, "jump", best_cost, counts, n_candidates)
        return Expected(current, "continue", continuing, counts, n_candidates)
    if best >= 0:
        return Expected(best, "jump", best_cost, counts, n_candidates)
    return Expected(-1 if current is None else current, "no_candidate", math.inf, counts, n_candidates)
