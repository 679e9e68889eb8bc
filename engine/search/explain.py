"""Why a search chose what it chose: the best few candidates of one request, ranked exactly, for debuggers.

`explain(db, request, top=5)` is off the hot path (the viewer, `statematch play`, recorded runs): it
computes every frame of the request's subset by brute force in numpy with the same arithmetic as the
search backends (`cost.weighted_sq_distance_columns`, then favour multiplier and `cost_bias`), applies
the same rules in the same precedence (`candidates.REASONS`) and the same decision (api.py's module
docstring), and returns the cheapest surviving candidates, the cheapest frames a rule removed (with the
rule), the continuation and the choice, each with its clip name, time in the clip and cost per channel.
Its choice equals `search(db, request).frame` for the exact backends (tested).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError
from engine.database.model import MotionDatabase
from engine.search.candidates import (
    REASONS,
    channel_weight_vector,
    cost_bias_vector,
    db_cache,
    favour_multipliers,
    frame_info,
    jump_window_frames,
    range_end_frames,
    resolve_subset,
)
from engine.search.cost import channel_costs, weighted_sq_distance_columns
from engine.search.request import SearchRequest
from engine.search.result import CONTINUE, JUMP, NO_CANDIDATE

DEFAULT_TOP = 5


@dataclass(frozen=True)
class Candidate:
    """One frame as the search saw it: where it lies (range, clip name, seconds into the clip), its total
    cost (channels + biases), the cost per channel, the bias terms, and the rule that removed it (None
    for a live jump candidate; "continuing" for the continuation, whose cost includes its bias)."""

    frame: int
    range_index: int
    clip: str
    time: float
    cost: float
    channel_costs: dict[str, float]
    bias: dict[str, float]
    discarded: str | None


@dataclass(frozen=True)
class Explanation:
    """The ranked answer to one request: `best` (the cheapest jump candidates, cheapest first, ties to the
    lower frame), `near_misses` (the cheapest frames of the subset a rule removed), `continuing` (the
    continuation when allowed), the decision (`status`, `frame`) and the discard counts per rule."""

    status: str
    frame: int
    best: tuple[Candidate, ...]
    near_misses: tuple[Candidate, ...]
    continuing: Candidate | None
    discarded: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready form (what run directories and the play page carry)."""
        return {"status": self.status, "frame": self.frame, "best": [asdict(c) for c in self.best],
                "near_misses": [asdict(c) for c in self.near_misses],
                "continuing": asdict(self.continuing) if self.continuing is not None else None,
                "discarded": dict(self.discarded)}


def _subset_reasons(db: MotionDatabase, request: SearchRequest, idx: npt.NDArray[np.int64]) -> npt.NDArray[np.int8]:
    """(N,) index into `REASONS` of the first rule removing each subset frame `idx` from the request's jump
    candidates (never 0, `outside_subset`), -1 for a frame that survives every rule."""
    settings = request.settings
    info = frame_info(db)
    reason = np.full(len(idx), -1, dtype=np.int8)
    cur = request.current_frame
    window = np.zeros(len(idx), dtype=bool)
    if cur is not None:
        w = jump_window_frames(settings, db.fps)
        lo, hi = max(cur - w, int(info.range_start[cur])), min(cur + w, int(info.range_stop[cur]) - 1)
        window = (idx >= lo) & (idx <= hi)
    recent_frames = []
    for frame, seconds in request.history:
        if not 0 <= frame < db.num_frames:
            raise SearchError(f"history frame {frame} is outside the database's {db.num_frames} frames")
        if seconds < settings.reselect_history_s:
            recent_frames.append(frame)
    recent = np.isin(idx, np.asarray(recent_frames, dtype=np.int64))
    rules = (np.asarray(db.excluded, dtype=bool)[idx], np.asarray(db.block_transition_in, dtype=bool)[idx],
             (info.range_stop[idx] - 1 - idx) < range_end_frames(settings, db.fps), window, recent)
    for i in range(len(rules) - 1, -1, -1):  # the first rule in REASONS order wins
        reason[rules[i]] = i + 1
    return reason


def discard_reasons(db: MotionDatabase, request: SearchRequest) -> npt.NDArray[np.int8]:
    """(F,) index into `REASONS` of the first rule removing each frame from the request's jump candidates,
    -1 for a frame that survives every rule."""
    _, subset = resolve_subset(db, request.tags)
    idx = np.asarray(subset.indices, dtype=np.int64)
    reason = np.zeros(db.num_frames, dtype=np.int8)  # outside_subset
    reason[idx] = _subset_reasons(db, request, idx)
    return reason


def explain(db: MotionDatabase, request: SearchRequest, top: int = DEFAULT_TOP) -> Explanation:
    """The best `top` candidates of `request` (and the best `top` discarded frames), ranked exactly."""
    if top < 0:
        raise SearchError(f"top must be >= 0, got {top}")
    if request.query.shape[0] != db.num_features:
        raise SearchError(f"query has {request.query.shape[0]} values; this database's feature vectors have "
                          f"{db.num_features}", hint="build the query with the database's feature layout")
    cur = request.current_frame
    if cur is not None and not 0 <= cur < db.num_frames:
        raise SearchError(f"current_frame {cur} is outside the database's {db.num_frames} frames")
    settings = request.settings
    key, subset = resolve_subset(db, request.tags)
    idx = np.asarray(subset.indices, dtype=np.int64)
    reason = _subset_reasons(db, request, idx)
    q = request.query.astype(np.float64)
    w = channel_weight_vector(db, settings)
    mult = favour_multipliers(db, settings)
    bias = cost_bias_vector(db)
    info = frame_info(db)
    features = np.asarray(db.features, dtype=np.float32)

    def costs(frames: npt.NDArray[np.int64], columns: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        acc = weighted_sq_distance_columns(columns, q, w)  # the backends' arithmetic, frame by frame
        if mult is not None:
            acc = mult[frames] * acc
        return acc + bias[frames]

    every = costs(idx, _subset_columns(db, key, idx))  # (N,) the subset's frames

    def ranked(pick: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        frames, c = idx[pick], every[pick]
        if top < len(frames):  # the `top` cheapest (and any tied with the last) before the exact sort
            keep = c <= np.partition(c, top - 1)[top - 1] if top else np.zeros(len(frames), dtype=bool)
            frames, c = frames[keep], c[keep]
        order = np.lexsort((frames, c))[:top]  # cheapest first, ties to the lower frame (as the backends)
        return frames[order], c[order]

    def describe(frames: npt.NDArray[np.int64], total: npt.NDArray[np.float64], why: list[str | None]
                 ) -> tuple[Candidate, ...]:
        if not len(frames):
            return ()
        per = channel_costs(features[frames], q, w, db.feature_layout)
        distance = per.sum(axis=1)
        names = db.feature_layout.names()
        out = []
        for k, f in enumerate(frames.tolist()):
            r = int(info.range_index[f])
            favour = 0.0 if mult is None else float((mult[f] - 1.0) * distance[k])
            out.append(Candidate(
                frame=f, range_index=r, clip=_clip_name(db, r), time=float((f - info.range_start[f]) / db.fps),
                cost=float(total[k]), channel_costs=dict(zip(names, per[k].tolist())),
                bias={"favour_tags": favour, "cost_bias": float(bias[f])}, discarded=why[k]))
        return tuple(out)

    best_frames, best_costs = ranked(reason < 0)
    # Near misses: frames of the subset that a rule other than the subset itself removed.
    miss_frames, miss_costs = ranked(reason > 0)
    miss_why = reason[np.searchsorted(idx, miss_frames)]
    best = describe(best_frames, best_costs, [None] * len(best_frames))
    misses = describe(miss_frames, miss_costs, [REASONS[int(r)] for r in miss_why.tolist()])
    continuing = None
    if (cur is not None and bool(subset.mask[cur]) and not bool(db.excluded[cur])
            and cur != int(info.range_stop[cur]) - 1):
        at = np.array([cur], dtype=np.int64)
        own = costs(at, np.ascontiguousarray(features[at].T))
        (c,) = describe(at, own + settings.continuing_pose_bias, ["continuing"])
        continuing = Candidate(**{**asdict(c), "bias": {**c.bias, "continuing_pose_bias": settings.continuing_pose_bias}})
    bound = continuing.cost - settings.selection_threshold if continuing is not None else math.inf
    if best and best[0].cost < bound:
        status, frame = JUMP, best[0].frame
    elif continuing is not None:
        status, frame = CONTINUE, cur
    else:
        status, frame = NO_CANDIDATE, -1 if cur is None else cur
    counts = np.bincount(reason[reason > 0], minlength=len(REASONS)).tolist()
    discarded = {name: int(counts[i]) for i, name in enumerate(REASONS)}
    discarded[REASONS[0]] = db.num_frames - len(idx)
    return Explanation(status, int(frame), best, misses, continuing, discarded)


# Query subsets' transposed features are kept (a graph searches a few subsets over and over), this many.
_MAX_KEPT_COLUMNS = 16


def _subset_columns(db: MotionDatabase, key: Any, idx: npt.NDArray[np.int64]) -> npt.NDArray[np.float32]:
    """(D, N) float32 features of the subset frames `idx`, transposed so each dimension is one contiguous
    pass; kept per tag query (explicit masks and frame lists are gathered afresh)."""
    if key[0] != "query":
        return np.ascontiguousarray(np.asarray(db.features, dtype=np.float32)[idx].T)
    kept = db_cache(db).setdefault("explain.columns", {})
    found = kept.get(key)
    if found is None:
        while len(kept) >= _MAX_KEPT_COLUMNS:
            kept.pop(next(iter(kept)))
        found = kept[key] = np.ascontiguousarray(np.asarray(db.features, dtype=np.float32)[idx].T)
    return found


def _clip_name(db: MotionDatabase, r: int) -> str:
    names = getattr(db, "range_names", ())
    return str(names[r]) if 0 <= r < len(names) else f"range_{r}"


__all__ = ["Candidate", "DEFAULT_TOP", "Explanation", "discard_reasons", "explain"]
