"""Which frames may answer a search: the subset, the static rule masks and the per-request rules.

Static rules (subset, `exclude`, `block_transition_in`, range-end margin) are resolved once per
(database, subset, margin) into a `Candidates` record and cached; the per-request rules (jump window
around the current frame, reselect history) are a frame interval and a short list, checked by the
backends while they scan, and counted here in O(history) with a prefix sum.

Discard reasons are counted in this precedence, each frame under the first that applies:
outside_subset, excluded, block_transition_in, range_end, jump_threshold, reselect_history.
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError, StatematchError
from engine.database.model import MotionDatabase, Subset, end_ramp, future_horizon
from engine.search.settings import SearchSettings

REASONS = ("outside_subset", "excluded", "block_transition_in", "range_end", "jump_threshold", "reselect_history")

# Per-database caches live beside the database (weakly keyed) so the database layer stays unaware of them.
_DB_CACHES: "weakref.WeakKeyDictionary[MotionDatabase, dict[Any, Any]]" = weakref.WeakKeyDictionary()
# Explicit subsets (masks, index arrays, Subset objects) are cached too, but only this many per database.
_MAX_EXPLICIT_SUBSETS = 64
# Rounding guard when converting seconds to frame counts (0.33 s * 30 fps must give 9.9, not 9.900000001).
_FRAME_EPS = 1e-9


def db_cache(db: MotionDatabase) -> dict[Any, Any]:
    """The search layer's private cache for one database."""
    cache = _DB_CACHES.get(db)
    if cache is None:
        cache = {"explicit": OrderedDict()}
        _DB_CACHES[db] = cache
    return cache


@dataclass(frozen=True, eq=False)
class FrameInfo:
    """Per-frame range bookkeeping: range index, start and stop (exclusive) of each frame's range, (F,) each."""

    range_index: npt.NDArray[np.int64]
    range_start: npt.NDArray[np.int64]
    range_stop: npt.NDArray[np.int64]


def frame_info(db: MotionDatabase) -> FrameInfo:
    cache = db_cache(db)
    info = cache.get("frame_info")
    if info is None:
        frames = db.num_frames
        index = np.full(frames, -1, dtype=np.int64)
        for r, (start, stop) in enumerate(np.asarray(db.ranges, dtype=np.int64)):
            if not (0 <= start <= stop <= frames):
                raise SearchError(f"database range {r} = [{start}, {stop}) lies outside its {frames} frames")
            if np.any(index[start:stop] >= 0):
                raise SearchError(f"database range {r} = [{start}, {stop}) overlaps another range")
            index[start:stop] = r
        if np.any(index < 0):
            first = int(np.flatnonzero(index < 0)[0])
            raise SearchError(
                f"frame {first} belongs to no database range", hint="ranges must cover every frame exactly once"
            )
        ranges = np.asarray(db.ranges, dtype=np.int64).reshape(-1, 2)
        info = FrameInfo(index, ranges[index, 0].copy(), ranges[index, 1].copy())
        cache["frame_info"] = info
    return info


def range_end_frames(settings: SearchSettings, fps: float) -> float:
    """Frames whose remaining playable time `(stop - 1 - f) / fps` is below the margin are not candidates."""
    return settings.range_end_margin_s * fps - _FRAME_EPS


def jump_window_frames(settings: SearchSettings, fps: float) -> int:
    """Half-width W of the jump window: same-range frames with |f - current| <= W are not candidates."""
    return int(math.floor(settings.jump_threshold_s * fps + _FRAME_EPS))


@dataclass(frozen=True, eq=False)
class Candidates:
    """The frames that survive the static rules for one (subset, range-end margin).

    frames: (N,) sorted frame indices; mask: (F,) bool of the same; prefix: (F + 1,) running count of
    `mask` so any frame interval's candidate count is one subtraction; static_discarded: counts for
    the static reasons; structures: per-backend acceleration data built lazily and cached here.
    """

    subset: Subset
    frames: npt.NDArray[np.int64]
    mask: npt.NDArray[np.bool_]
    prefix: npt.NDArray[np.int64]
    static_discarded: dict[str, int]
    structures: dict[Any, Any] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return int(len(self.frames))


def resolve_subset(db: MotionDatabase, tags: Any) -> tuple[Any, Subset]:
    """(cache key, Subset) for a request's `tags`: None, tag query string, Subset, bool mask or indices."""
    if tags is None or isinstance(tags, str):
        if isinstance(tags, str) and not tags.strip():
            tags = None
        cache = db_cache(db)
        key = ("query", tags)
        hit = cache.get(key)
        if hit is None:
            try:
                subset = db.subset(tags)
            except StatematchError:
                raise
            except AttributeError:
                raise SearchError(
                    "this database cannot compile tag queries", hint="pass an explicit frame mask or index array"
                ) from None
            hit = (key, subset)
            cache[key] = hit
        return hit
    explicit: OrderedDict = db_cache(db)["explicit"]
    if isinstance(tags, Subset):
        key = ("subset", id(tags))
        hit = explicit.get(key)
        if hit is not None and hit[1] is tags:
            explicit.move_to_end(key)
            return hit[0], tags
        _check_mask(db, tags.mask)
        _remember(explicit, key, (key, tags))
        return key, tags
    arr = np.asarray(tags)
    if arr.dtype == np.bool_:
        _check_mask(db, arr)
        mask = arr
    elif np.issubdtype(arr.dtype, np.integer) and arr.ndim == 1:
        if arr.size and (arr.min() < 0 or arr.max() >= db.num_frames):
            raise SearchError(
                f"subset frame indices must lie in [0, {db.num_frames}), got [{int(arr.min())}, {int(arr.max())}]"
            )
        mask = np.zeros(db.num_frames, dtype=bool)
        mask[arr] = True
    else:
        raise SearchError(
            f"tags must be None, a tag query string, a Subset, a (F,) bool mask or frame indices; got {type(tags).__name__}"
            f" of dtype {arr.dtype}"
        )
    key = ("mask", hash(np.packbits(mask).tobytes()))
    hit = explicit.get(key)
    if hit is not None and np.array_equal(hit[1].mask, mask):
        explicit.move_to_end(key)
        return hit
    mask = mask.copy()
    mask.setflags(write=False)
    indices = np.flatnonzero(mask).astype(np.int64)
    indices.setflags(write=False)
    subset = Subset(query=None, mask=mask, indices=indices)
    _remember(explicit, key, (key, subset))
    return key, subset


def _check_mask(db: MotionDatabase, mask: npt.NDArray[np.bool_]) -> None:
    if mask.shape != (db.num_frames,):
        raise SearchError(f"subset mask has shape {mask.shape}; this database has {db.num_frames} frames")


def _remember(explicit: OrderedDict, key: Any, value: Any) -> None:
    explicit[key] = value
    while len(explicit) > _MAX_EXPLICIT_SUBSETS:
        explicit.popitem(last=False)


def candidates(db: MotionDatabase, tags: Any, settings: SearchSettings) -> Candidates:
    """The cached static candidates for a request's subset and range-end margin."""
    subset_key, subset = resolve_subset(db, tags)
    margin = range_end_frames(settings, db.fps)
    key = ("candidates", subset_key, margin)
    cache = db_cache(db)
    found = cache.get(key)
    if found is not None and found.subset is subset:
        return found
    info = frame_info(db)
    in_subset = np.asarray(subset.mask, dtype=bool)
    excluded = in_subset & np.asarray(db.excluded, dtype=bool)
    rest = in_subset & ~excluded
    blocked = rest & np.asarray(db.block_transition_in, dtype=bool)
    rest &= ~blocked
    remaining = info.range_stop - 1 - np.arange(db.num_frames)
    near_end = rest & (remaining < margin)
    rest &= ~near_end
    rest.setflags(write=False)
    prefix = np.zeros(db.num_frames + 1, dtype=np.int64)
    np.cumsum(rest, out=prefix[1:])
    frames = np.flatnonzero(rest).astype(np.int64)
    frames.setflags(write=False)
    static = {
        "outside_subset": int(db.num_frames - in_subset.sum()),
        "excluded": int(excluded.sum()),
        "block_transition_in": int(blocked.sum()),
        "range_end": int(near_end.sum()),
    }
    found = Candidates(subset, frames, rest, prefix, static)
    if subset_key[0] != "query":
        # Bound the memory held for explicit subsets: drop the oldest records beyond the limit.
        explicit_keys = [k for k in cache if isinstance(k, tuple) and k[0] == "candidates" and k[1][0] != "query"]
        while len(explicit_keys) >= _MAX_EXPLICIT_SUBSETS:
            cache.pop(explicit_keys.pop(0), None)
    cache[key] = found
    return found


@dataclass(frozen=True)
class Dynamic:
    """The per-request rules: jump window `[window_lo, window_hi]` (empty when lo > hi) and history frames."""

    window_lo: int
    window_hi: int
    history: npt.NDArray[np.int64]
    jump_discarded: int
    history_discarded: int


_NO_HISTORY = np.zeros(0, dtype=np.int64)
_NO_HISTORY.setflags(write=False)


def dynamic_rules(db: MotionDatabase, cand: Candidates, current: int | None, history: tuple, settings: SearchSettings) -> Dynamic:
    """Resolve the jump window and the reselect history against the static candidates."""
    lo, hi, jump = 1, 0, 0
    if current is not None:
        info = frame_info(db)
        w = jump_window_frames(settings, db.fps)
        lo = max(current - w, int(info.range_start[current]))
        hi = min(current + w, int(info.range_stop[current]) - 1)
        jump = int(cand.prefix[hi + 1] - cand.prefix[lo])
    hist = _NO_HISTORY
    if history:
        limit = settings.reselect_history_s
        picked = []
        for frame, seconds in history:
            if not 0 <= frame < db.num_frames:
                raise SearchError(f"history frame {frame} is outside the database's {db.num_frames} frames")
            if seconds < limit and cand.mask[frame] and not (lo <= frame <= hi):
                picked.append(frame)
        if picked:
            hist = np.unique(np.asarray(picked, dtype=np.int64))
    return Dynamic(lo, hi, hist, jump, int(len(hist)))


def channel_weight_vector(db: MotionDatabase, settings: SearchSettings) -> npt.NDArray[np.float64]:
    """(D,) float64 per-dimension multipliers from `settings.channel_weights` (1 where unlisted)."""
    cache = db_cache(db)
    key = ("weights", tuple(sorted(settings.channel_weights.items())))
    w = cache.get(key)
    if w is None:
        w = np.ones(db.num_features, dtype=np.float64)
        names = db.feature_layout.names()
        for name, factor in settings.channel_weights.items():
            if name not in names:
                raise SearchError(
                    f"channel_weights names unknown channel {name!r}",
                    hint=f"channels are: {', '.join(names)}",
                )
            channel = db.feature_layout.channel(name)
            w[channel.start : channel.stop] = factor
        w.setflags(write=False)
        cache[key] = w
    return w


def favour_multipliers(db: MotionDatabase, settings: SearchSettings) -> npt.NDArray[np.float64] | None:
    """(F,) float64 cost multiplier per frame: product of `favour_tags` factors of its tags, times the
    `truncated_future_cost` factor of frames whose future window runs past their clip's end (None: all 1)."""
    truncated = settings.truncated_future_cost
    if not settings.favour_tags and truncated <= 0.0:
        return None
    cache = db_cache(db)
    key = ("favour", tuple(sorted(settings.favour_tags.items())), truncated)
    m = cache.get(key)
    if m is None:
        m = np.ones(db.num_frames, dtype=np.float64)
        bits = np.asarray(db.tag_bits, dtype=np.uint64)
        for tag, factor in sorted(settings.favour_tags.items()):
            if tag not in db.tag_names:
                raise SearchError(
                    f"favour_tags names unknown tag {tag!r}",
                    hint=f"tags are: {', '.join(db.tag_names) or '(none)'}",
                )
            bit = np.uint64(1) << np.uint64(db.tag_names.index(tag))
            has = (bits & bit) != 0
            m[has] *= factor
        if truncated > 0.0:
            m *= 1.0 + truncated * truncated_share(db)
        m.setflags(write=False)
        cache[key] = m
    return m


def truncated_share(db: MotionDatabase) -> npt.NDArray[np.float64]:
    """(F,) share of each frame's future window (0 to the furthest future trajectory sample) that lies past its
    clip's last frame, where a clamp build holds the trajectory samples at that frame: 0 for a frame a horizon or
    more from its end, rising linearly to 1 at the last frame (0 everywhere without future samples, and for a
    database built with `trajectory_past_end: extrapolate`, whose samples past the end do not stop)."""
    if db.header.get("trajectory_past_end") == "extrapolate":
        return np.zeros(db.num_frames, dtype=np.float64)
    return end_ramp(db.ranges, db.fps, future_horizon(db.feature_layout))


def cost_bias_vector(db: MotionDatabase) -> npt.NDArray[np.float64]:
    """(F,) float64 copy of the database's `cost_bias` marks."""
    cache = db_cache(db)
    b = cache.get("cost_bias")
    if b is None:
        b = np.asarray(db.cost_bias, dtype=np.float64).copy()
        b.setflags(write=False)
        cache["cost_bias"] = b
    return b


@dataclass(frozen=True, eq=False)
class DynamicBatch:
    """The per-request rules of n requests as arrays: windows lo/hi (n,) (empty when lo > hi), the
    history frames of request i `history[offsets[i]:offsets[i+1]]` (sorted, unique), and the counts."""

    window_lo: npt.NDArray[np.int64]
    window_hi: npt.NDArray[np.int64]
    history: npt.NDArray[np.int64]
    offsets: npt.NDArray[np.int64]
    jump_discarded: npt.NDArray[np.int64]
    history_discarded: npt.NDArray[np.int64]

    @classmethod
    def of(cls, d: Dynamic) -> "DynamicBatch":
        return cls(np.array([d.window_lo], dtype=np.int64), np.array([d.window_hi], dtype=np.int64), d.history,
                   np.array([0, len(d.history)], dtype=np.int64), np.array([d.jump_discarded], dtype=np.int64),
                   np.array([d.history_discarded], dtype=np.int64))


def dynamic_rules_batch(db: MotionDatabase, cand: Candidates, current: npt.NDArray[np.int64], requests: list) -> DynamicBatch:
    """`dynamic_rules` for many requests at once (current: (n,) frame or -1); same results, vectorised."""
    n = len(requests)
    fps = db.fps
    has = current >= 0
    at = np.where(has, current, 0)
    info = frame_info(db)
    windows: dict[int, int] = {}  # per settings object: requests share a few
    half_l = []
    for r in requests:
        h = windows.get(id(r.settings))
        if h is None:
            h = windows[id(r.settings)] = jump_window_frames(r.settings, fps)
        half_l.append(h)
    half = np.array(half_l, dtype=np.int64)
    lo = np.where(has, np.maximum(at - half, info.range_start[at]), 1)
    hi = np.where(has, np.minimum(at + half, info.range_stop[at] - 1), 0)
    jump = np.where(has, cand.prefix[np.maximum(hi + 1, 0)] - cand.prefix[np.minimum(lo, db.num_frames)], 0)
    with_history = [i for i, r in enumerate(requests) if r.history]
    offsets = np.zeros(n + 1, dtype=np.int64)
    if not with_history:
        return DynamicBatch(lo, hi, _NO_HISTORY, offsets, jump, np.zeros(n, dtype=np.int64))
    counts = [len(requests[i].history) for i in with_history]
    req_a = np.repeat(np.asarray(with_history, dtype=np.int64), counts)
    fr = np.array([f for i in with_history for f, _ in requests[i].history], dtype=np.int64)
    seconds = np.array([t for i in with_history for _, t in requests[i].history], dtype=np.float64)
    limit = np.repeat(np.array([requests[i].settings.reselect_history_s for i in with_history], dtype=np.float64),
                      counts)
    bad = (fr < 0) | (fr >= db.num_frames)
    if bad.any():
        frame = int(fr[np.flatnonzero(bad)[0]])
        raise SearchError(f"history frame {frame} is outside the database's {db.num_frames} frames")
    keep = (seconds < limit) & cand.mask[fr] & ~((fr >= lo[req_a]) & (fr <= hi[req_a]))
    key = np.unique(req_a[keep] * db.num_frames + fr[keep])
    owner = key // db.num_frames
    offsets[:] = np.searchsorted(owner, np.arange(n + 1))
    return DynamicBatch(lo, hi, (key % db.num_frames).astype(np.int64), offsets, jump, np.diff(offsets))
