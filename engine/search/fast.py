"""The single-request fast path: one cached plan per (database, backend, subset, settings), one compiled call.

A character searches a few times a second with the same subset and settings objects, so everything
derivable from them — candidate masks with the range-end margin, the continuation mask, the
hierarchy and its per-box terms, the channel weights and favour multipliers — is resolved once into
a `Plan`. A search is then a few checks, one compiled call (`kernels_numba.bvh_search`, which also
applies the jump window and reselect history as an interval and a short array) and the result
record. Results are identical to the generic path in `engine.search.api` (same sums, same order).

`Plan` is the subset-and-settings half of a search, packed once; inside the compiled call each request
becomes the same `engine.search.plan.SearchPlan` record every backend answers (`kernels_numba._search_core`),
and `search_fast_groups` (what `search_batch` and a crowd's one search per frame use: one compiled call per plan of a
batch, `kernels_numba.bvh_search_rows`) loops over it.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from itertools import chain
from operator import attrgetter
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError
from engine.database.model import MotionDatabase
from engine.search import bvh as bvh_mod
from engine.search.candidates import (
    REASONS,
    candidates,
    channel_weight_vector,
    cost_bias_vector,
    db_cache,
    favour_multipliers,
    frame_info,
    jump_window_frames,
)
from engine.search.cost import channel_costs
from engine.search.request import SearchRequest
from engine.search.result import (
    _NEW,
    CONTINUE,
    JUMP,
    NO_CANDIDATE,
    PENDING,
    PENDING_INDEX,
    SearchResult,
    make_result,
)

# Backends with a compiled single-request path.
FAST_BACKENDS = ("bvh",)
# Plans kept per database (each holds references to cached arrays only, so they are small). Every settings
# object with a selection threshold has a forced copy (`forced_search_settings`) with plans of its own.
_MAX_PLANS = 256
_R0, _R1, _R2, _R3, _R4, _R5 = REASONS
# The compiled kernel, imported on first use (numba is optional).
_KERNEL: list[Any] = [None]
_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_F = np.zeros(0, dtype=np.float64)
# The compiled status codes' names.
_STATUS = (JUMP, CONTINUE, NO_CANDIDATE)


@dataclass(frozen=True, slots=True, eq=False)
class Plan:
    """What one (backend, subset, settings) search needs, resolved once: kernel arguments and counts."""

    settings: Any
    args: tuple[Any, ...]
    params: npt.NDArray[np.float64]
    names: tuple[str, ...]
    # Channel sums the compiled kernel cannot reproduce bit for bit (a channel of more than 8 values is summed
    # pairwise by numpy) are taken from `cost.channel_costs` instead.
    numpy_channels: bool
    weights: npt.NDArray[np.float64]
    static: tuple[int, int, int, int]
    size: int
    dims: int
    frames: int
    features: npt.NDArray[np.float32]
    layout: Any
    cpb: float
    channels: int


def plan(db: MotionDatabase, backend: str, tags: str | None, settings: Any, features: npt.NDArray[np.float32],
         ones: npt.NDArray[np.float64]) -> Plan:
    """The cached plan for a request's backend, tag query (None or a string) and settings object."""
    plans = plans_of(db)
    key = (backend, tags, id(settings))
    found = plans.get(key)
    if found is not None and found.settings is settings:
        return found
    found = _build(db, backend, tags, settings, features, ones)
    plans[key] = found  # the plan holds `settings`, so its id cannot be reused while the entry lives
    while len(plans) > _MAX_PLANS:
        plans.popitem(last=False)
    return found


def plans_of(db: MotionDatabase) -> OrderedDict:
    """The database's plan cache, keyed (backend, tags, id(settings))."""
    cache = db_cache(db)
    plans = cache.get("plans")
    if plans is None:
        plans = cache["plans"] = OrderedDict()
    return plans


def _build(db: MotionDatabase, backend: str, tags: str | None, settings: Any, features: npt.NDArray[np.float32],
           ones: npt.NDArray[np.float64]) -> Plan:
    cand = candidates(db, tags, settings)
    w = channel_weight_vector(db, settings)
    mult = favour_multipliers(db, settings)
    mult_all = ones if mult is None else mult
    bias = cost_bias_vector(db)
    info = frame_info(db)
    frames = db.num_frames
    # The continuing pose: in the subset, not excluded, not its range's last frame.
    cont_ok = (np.asarray(cand.subset.mask, dtype=bool) & ~np.asarray(db.excluded, dtype=bool)
               & (np.arange(frames) != info.range_stop - 1))
    # Boxes in the principal axes of the weighted candidates: far tighter than in the features' own axes.
    h, rot = bvh_mod.hierarchy_rotated(features, cand, w)
    terms = bvh_mod.hierarchy_terms(cand, h, mult_all, bias, bvh_mod.terms_key(id(mult), rot, w))
    c_lo, c_hi, starts, counts = h.packed()
    c_m, c_b = terms.packed()
    top = len(h.lo) - 1
    layout = db.feature_layout
    chan_start = np.array([c.start for c in layout.channels], dtype=np.int64)
    chan_stop = np.array([c.stop for c in layout.channels], dtype=np.int64)
    sizes = chan_stop - chan_start
    tiles = bool(len(sizes)) and int(chan_start[0]) == 0 and bool(np.all(chan_start[1:] == chan_stop[:-1])) \
        and int(chan_stop[-1]) == db.num_features and bool(np.all(sizes > 0))
    params = np.array([settings.continuing_pose_bias, settings.selection_threshold,
                       float(jump_window_frames(settings, db.fps)), settings.reselect_history_s, db.fps])
    # Packed into three flat buffers so the compiled call unboxes few arrays (layout: `kernels_numba.bvh_search`).
    n_par = len(c_lo)
    i64 = np.concatenate([
        np.array([len(counts), len(chan_start), len(h.lo[top]), n_par, bvh_mod.FANOUT, rot is not None], dtype=np.int64),
        info.range_index, info.range_start, info.range_stop, cand.prefix, h.block_frames.ravel(),
        h.dim_order, starts, counts, chan_start, chan_stop]).astype(np.int64)
    dims = db.num_features
    if rot is None:  # no rotation: the boxes bound the query itself, with the channel weights
        r_mean, r_scale, r_basis, box_w = np.zeros(dims), np.ones(dims), np.eye(dims), w
    else:
        r_mean, r_scale, r_basis, box_w = rot.mean, rot.scale, rot.basis, np.ones(dims)
    f64 = np.concatenate([mult_all, bias, terms.m[top], terms.b[top], c_m.ravel(), c_b.ravel(), w, r_mean, r_scale,
                          r_basis.ravel(), box_w, params])
    f32 = np.concatenate([h.lo[top].T.ravel(), h.hi[top].T.ravel(), c_lo.ravel(), c_hi.ravel()]).astype(np.float32)
    args = (features, h.blocks, np.ascontiguousarray(np.stack([cont_ok, np.asarray(cand.mask, dtype=bool)])),
            f32, np.ascontiguousarray(f64, dtype=np.float64), i64)
    s = cand.static_discarded
    return Plan(settings, args, params, tuple(layout.names()),
                not tiles or bool(np.any(sizes > 8)), w,
                (s["outside_subset"], s["excluded"], s["block_transition_in"], s["range_end"]),
                cand.size, db.num_features, frames, features, layout, settings.continuing_pose_bias, len(chan_start))


def search_fast(p: Plan, request: SearchRequest, backend: str) -> SearchResult:
    """Answer one request with its plan (see the module docstring)."""
    q = request.query
    if q.shape[0] != p.dims:
        raise SearchError(f"query has {q.shape[0]} values; this database's feature vectors have {p.dims}",
                          hint="build the query with the database's feature layout (db.normalize(raw))")
    cur = request.current_frame
    if cur is None:
        cur = -1
    elif not 0 <= cur < p.frames:
        raise SearchError(f"current_frame {cur} is outside the database's {p.frames} frames")
    history = request.history
    if history:
        hist_f = np.array([f for f, _ in history], dtype=np.int64)
        bad = (hist_f < 0) | (hist_f >= p.frames)
        if bad.any():
            raise SearchError(f"history frame {int(hist_f[bad][0])} is outside the database's {p.frames} frames")
        hist_s = np.array([s for _, s in history], dtype=np.float64)
    else:
        hist_f, hist_s = _EMPTY_I, _EMPTY_F
    kernel = _KERNEL[0]
    if kernel is None:
        from engine.search import kernels_numba

        kernel = _KERNEL[0] = kernels_numba.bvh_search
    chans = np.zeros(p.channels, dtype=np.float64)
    (frame, status, total, cont_cost, eligible, evaluated, jump, n_hist, favour, cb, ri,
     time) = kernel(*p.args, q, cur, hist_f, hist_s, chans)
    return _result(p, backend, q, frame, status, total, cont_cost, eligible, evaluated, jump, n_hist, favour, cb, ri,
                   time, chans)


def _result(p: Plan, backend: str, q: Any, frame: int, status: int, total: float, cont_cost: float, eligible: bool,
            evaluated: int, jump: int, n_hist: int, favour: float, cb: float, ri: int, time: float,
            chans: Any) -> SearchResult:
    """The SearchResult of one compiled answer (status 0 jump, 1 continue, 2 none)."""
    per_channel, bias, discarded = _dict_fields(p, q, frame, status, jump, n_hist, favour, cb, chans)
    if status == 2:
        return make_result(frame, NO_CANDIDATE, frame >= 0, math.inf, per_channel, bias, None, p.frames,
                           p.size - jump - n_hist, evaluated, discarded, ri, time, backend)
    if status == 1:
        return make_result(frame, CONTINUE, True, total, per_channel, bias, cont_cost, p.frames, p.size - jump - n_hist,
                           evaluated, discarded, ri, time, backend)
    return make_result(frame, JUMP, False, total, per_channel, bias, cont_cost if eligible else None, p.frames,
                       p.size - jump - n_hist, evaluated, discarded, ri, time, backend)


def _dict_fields(p: Plan, q: Any, frame: int, status: int, jump: int, n_hist: int, favour: float, cb: float,
                 chans: Any) -> tuple[dict[str, float], dict[str, float], dict[str, int]]:
    """(channel_costs, bias, discarded) of one compiled answer: a single search's and a batch's alike."""
    s = p.static
    discarded = {_R0: s[0], _R1: s[1], _R2: s[2], _R3: s[3], _R4: jump, _R5: n_hist}
    if status == 2:
        return {}, {}, discarded
    if p.numpy_channels:
        per_channel = channel_costs(p.features[frame : frame + 1], q.astype(np.float64)[None, :], p.weights,
                                    p.layout)[0].tolist()
    else:
        per_channel = chans.tolist()
    bias = {"favour_tags": favour, "cost_bias": cb, "continuing_pose_bias": p.cpb if status == 1 else 0.0}
    return dict(zip(p.names, per_channel)), bias, discarded


def search_fast_batch(p: Plan, requests: list[SearchRequest], backend: str) -> list[SearchResult]:
    """`search_fast` for many requests of one plan in one compiled call; the results equal `search_fast`'s."""
    return search_fast_groups([p], None, requests, backend)


def search_fast_groups(plans: list[Plan], groups: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]] | None,
                       requests: list[SearchRequest], backend: str) -> list[SearchResult]:
    """`search_fast` for many requests, one compiled call per plan (`kernels_numba.bvh_search_rows`, one set of
    scratch buffers, every call writing into the same result arrays); the results, in request order, equal
    `search_fast`'s. groups None: every request is plans[0]'s; else (order, starts): the requests of plan g are
    order[starts[g]:starts[g + 1]] (order lists every request once, grouped by plan).

    The requests are unpacked column by column and the results built in one loop over them all: at a few µs
    of compiled work per query, per-request Python is what a batch saves."""
    n = len(requests)
    if not n:  # (no requests: no results, rather than a failed look for the first misfit query below)
        return []
    p0 = plans[0]
    dims, frames = p0.dims, p0.frames
    queries = list(map(_QUERY, requests))
    # Every query is a 1-D float32 vector (`SearchRequest` makes it so): one array of them all, or the first misfit.
    if set(map(len, queries)) != {dims}:
        i = next(i for i, q in enumerate(queries) if q.shape[0] != dims)
        raise SearchError(f"request {i}: query has {queries[i].shape[0]} values; this database's feature vectors have "
                          f"{dims}", hint="build the query with the database's feature layout (db.normalize(raw))")
    # When every query is C-contiguous float32 (what `SearchRequest` makes), their bytes joined are the (n, D) array
    # (a third of `np.concatenate`'s time: no per-array dtype and shape handling); any other query (only a request
    # changed behind `SearchRequest`'s back) sends the whole batch by value through `np.concatenate`.
    if set(map(_DTYPE, queries)) == _F32_ONLY and all(map(_C_CONTIGUOUS, queries)):
        q32 = np.frombuffer(bytearray().join(queries), dtype=np.float32).reshape(n, dims)
    else:
        q32 = np.concatenate(queries).astype(np.float32).reshape(n, dims)
    given = list(map(_CURRENT, requests))
    if None in given:
        curs = np.array([-1 if c is None else c for c in given], dtype=np.int64)
    else:
        curs = np.array(given, dtype=np.int64)
    if int(curs.max()) >= frames or int(curs.min()) < -1 or (-1 in given):
        for i, c in enumerate(given):
            if c is not None and not 0 <= c < frames:
                raise SearchError(f"request {i}: current_frame {c} is outside the database's {frames} frames")
    histories = list(map(_HISTORY, requests))
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(list(map(len, histories)), out=offsets[1:])
    if offsets[-1]:
        # (frame, seconds) pairs flattened into one float64 array (frames are ints, exact in float64).
        flat = np.fromiter(chain.from_iterable(chain.from_iterable(histories)), dtype=np.float64,
                           count=2 * int(offsets[-1]))
        hist_f = flat[0::2].astype(np.int64)
        hist_s = np.ascontiguousarray(flat[1::2])
        bad = (hist_f < 0) | (hist_f >= frames)
        if bad.any():
            k = int(np.argmax(bad))
            i = int(np.searchsorted(offsets, k, side="right")) - 1
            raise SearchError(f"request {i}: history frame {int(hist_f[k])} is outside the database's {frames} frames")
    else:
        hist_f, hist_s = _EMPTY_I, _EMPTY_F
    kernel = _ROWS_KERNEL[0]
    if kernel is None:
        from engine.search import kernels_numba

        kernel = _ROWS_KERNEL[0] = kernels_numba.bvh_search_rows
    ints = np.empty((n, 8), dtype=np.int64)
    floats = np.empty((n, 5), dtype=np.float64)
    chans = np.zeros((n, p0.channels), dtype=np.float64)
    if groups is None:
        kernel(*p0.args, q32, curs, hist_f, hist_s, offsets, np.arange(n, dtype=np.int64), ints, floats, chans)
        group = None
    else:
        order, starts = groups
        group = np.empty(n, dtype=np.int64)  # each request's plan, for `_BatchExplain`
        bounds = starts.tolist() + [n]
        for g, p in enumerate(plans):
            rows = order[bounds[g]:bounds[g + 1]]
            group[rows] = g
            kernel(*p.args, q32, curs, hist_f, hist_s, offsets, rows, ints, floats, chans)
    source = _BatchExplain(plans, group, ints, floats, chans, q32, backend)
    # The kernel wrote each result's fields (`kernels_numba.bvh_search_rows`); a record holds the decision fields
    # (`result.DECISION_FIELDS`), boxed here column by column (status names through a C-level map, NaN continuing
    # costs made None only where they are NaN), so the loop only makes the records; the diagnostic scalars and the
    # dicts are read from `source` on first read (`result.PENDING`). The pending source and index are two entries:
    # every object a result allocates counts toward the collector's next pass, and a per-row list or tuple made
    # the batch's collections cost as much as a third of its time (Bandai, 2,000 requests).
    codes = ints[:, 1]
    statuses = list(map(_STATUS.__getitem__, (codes >> 1).tolist()))
    kept = (codes & 1).astype(bool).tolist()
    cont = floats[:, 1]
    cont_costs = cont.tolist()
    for k in np.flatnonzero(cont != cont).tolist():
        cont_costs[k] = None
    out = []
    append = out.append
    new, set_dict = _NEW, object.__setattr__
    for frame, status, kept_current, cost, cont_cost, i in zip(ints[:, 0].tolist(), statuses, kept,
                                                                floats[:, 0].tolist(), cont_costs, range(n)):
        r = new(SearchResult)
        set_dict(r, "__dict__", {"frame": frame, "status": status, "kept_current": kept_current, "cost": cost,
                                 "continuing_cost": cont_cost, PENDING: source, PENDING_INDEX: i})
        append(r)
    return out


_QUERY = attrgetter("query")
_CURRENT = attrgetter("current_frame")
_HISTORY = attrgetter("history")
_DTYPE = attrgetter("dtype")
_C_CONTIGUOUS = attrgetter("flags.c_contiguous")
_F32_ONLY = {np.dtype(np.float32)}
# The compiled batch kernel, imported on first use.
_ROWS_KERNEL: list[Any] = [None]



class _BatchExplain:
    """The fields a `search_fast_groups`'s results leave pending, built from the batch's arrays when one is read:
    the diagnostic scalars (`scalars`) and the dict fields (`explain`, the values `_result` builds for a single
    search)."""

    __slots__ = ("plans", "group", "ints", "floats", "chans", "q32", "backend")

    def __init__(self, plans: list[Plan], group: Any, ints: Any, floats: Any, chans: Any, q32: Any,
                 backend: str) -> None:
        self.plans, self.group, self.ints, self.floats, self.chans, self.q32 = plans, group, ints, floats, chans, q32
        self.backend = backend

    def _plan(self, i: int) -> Plan:
        """Row `i`'s own plan (its group's database)."""
        return self.plans[0 if self.group is None else int(self.group[i])]

    def scalars(self, i: int) -> dict[str, Any]:
        _, _, left, evaluated, ri = self.ints[i, :5].tolist()
        return {"considered": self._plan(i).frames, "candidates": left, "evaluated": evaluated, "range_index": ri,
                "time": self.floats[i, 2].item(), "backend": self.backend}

    def explain(self, i: int) -> dict[str, Any]:
        """Every field a result leaves pending: the dict fields and the diagnostic scalars, in one read."""
        frame, _, left, evaluated, ri, status, jump, n_hist = self.ints[i].tolist()
        time, favour, cb = self.floats[i, 2:].tolist()
        p = self._plan(i)
        per_channel, bias, discarded = _dict_fields(p, self.q32[i], frame, status, jump, n_hist, favour, cb,
                                                    self.chans[i])
        return {"channel_costs": per_channel, "bias": bias, "discarded": discarded, "considered": p.frames,
                "candidates": left, "evaluated": evaluated, "range_index": ri, "time": time, "backend": self.backend}
