"""Search entry points: one request or many, any backend, one decision rule, explainable results.

The decision (DESIGN.md §6), identical for every backend:
  * continuing is allowed when a current frame is given, lies in the subset, is not `exclude`d and is
    not the last frame of its range (there is nothing to continue into); its cost is the current frame's
    own cost plus `continuing_pose_bias`;
  * jump candidates are the subset's frames minus `exclude`, `block_transition_in`, the range-end
    margin, the same-range frames within `jump_threshold_s` of the current frame (the current frame
    itself included: it is the continuation, not a jump) and frames selected within
    `reselect_history_s`;
  * the best jump candidate (lowest cost, ties to the lower frame) is taken only when its cost is
    below `continuing cost - selection_threshold`; otherwise the player continues;
  * with neither, the result's status is "no_candidate" and its frame is the current frame (or -1),
    so the caller keeps its pose; searching never raises for that.
Backends differ only in how fast they find the best jump candidate below that bound: each answers
the same record, `engine.search.plan.SearchPlan` (one request's query, weights, frame terms, bound, jump
window and history; `SearchPlans` for a batch).
"""

from __future__ import annotations

import functools
import math
import os
import weakref
from operator import attrgetter
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError
from engine.database.model import MotionDatabase
from engine.search import aabb as aabb_mod
from engine.search import bvh as bvh_mod
from engine.search import cluster as cluster_mod
from engine.search import fast as fast_mod
from engine.search.brute import brute
from engine.search.candidates import (
    REASONS,
    Candidates,
    candidates,
    channel_weight_vector,
    cost_bias_vector,
    db_cache,
    DynamicBatch,
    dynamic_rules,
    dynamic_rules_batch,
    favour_multipliers,
    frame_info,
)
from engine.search.cost import channel_costs
from engine.search.plan import SearchPlans, plan_at
from engine.search.request import SearchRequest
from engine.search.result import CONTINUE, JUMP, NO_CANDIDATE, SearchResult

EXACT_BACKENDS = ("brute", "aabb", "bvh", "cluster")
APPROXIMATE_BACKENDS = ("cluster_probe",)
BACKENDS = EXACT_BACKENDS + APPROXIMATE_BACKENDS
KERNELS = ("auto", "numpy", "numba")
# Environment override of kernel="auto" ("numpy" or "numba"), e.g. to compare kernels without code changes.
KERNEL_ENV = "STATEMATCH_SEARCH_KERNEL"
DEFAULT_PROBE_CLUSTERS = 8
# Groups of at least this many requests use the multi-core compiled kernel (bvh backend). Thread start-up
# and contention on a busy machine cost more than they save for the few hundred requests of a typical
# group (measured on 2 shared cores: serial 60-65k queries/s steady, parallel 15-80k), so only large ones.
_PARALLEL_MIN = 4096


@functools.lru_cache(maxsize=1)
def numba_available() -> bool:
    """Whether the compiled kernels can be imported (numba is a dependency; a platform without it runs numpy)."""
    try:
        import engine.search.kernels_numba  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_kernel(kernel: str) -> str:
    """"numpy" or "numba" for a requested kernel ("auto" honours $STATEMATCH_SEARCH_KERNEL, then numba if present)."""
    if kernel not in KERNELS:
        raise SearchError(f"unknown search kernel {kernel!r}", hint=f"use one of: {', '.join(KERNELS)}")
    if kernel == "auto":
        env = os.environ.get(KERNEL_ENV, "").strip().lower()
        if env in ("numpy", "numba"):
            kernel = env
        elif env not in ("", "auto"):
            raise SearchError(f"${KERNEL_ENV}={env!r} is not a search kernel", hint="use numpy, numba or auto")
        else:
            return "numba" if numba_available() else "numpy"
    if kernel == "numba" and not numba_available():
        raise SearchError("the numba search kernel was asked for but numba is not installed",
                          hint="pip install numba (a dependency of statematch) or use kernel='numpy'")
    return kernel


def _env_reader():
    """A cheap `os.environ.get(KERNEL_ENV)`: CPython's mapping keeps encoded keys in `_data`, so the lookup
    skips the per-call key encoding (~0.7 µs, a twentieth of a search); any other mapping is read normally."""
    data = getattr(os.environ, "_data", None)
    encode = getattr(os.environ, "encodekey", None)
    if isinstance(data, dict) and callable(encode):
        key = encode(KERNEL_ENV)
        return lambda: data.get(key)
    return lambda: os.environ.get(KERNEL_ENV)


_KERNEL_ENV_VALUE = _env_reader()


def _auto_is_numba() -> bool:
    """`resolve_kernel("auto") == "numba"`, read afresh on every call (the variable may change any time)."""
    if _KERNEL_ENV_VALUE() is None:
        return numba_available()
    return resolve_kernel("auto") == "numba"


# The plan of the latest single search (weakref to its database, backend, tags, settings, plan), stored as one
# tuple so threads never see a mixed entry: a character repeats the same search, and this skips the
# per-database cache lookup (~0.35 µs). Plans never go stale (databases and settings are immutable).
_LAST_PLAN: list[Any] = [None]


def _forget_last_plan(_ref: object) -> None:
    """Drop the remembered plan once a database goes away, so its arrays are not kept alive."""
    _LAST_PLAN[0] = None


def search(
    db: MotionDatabase,
    request: SearchRequest,
    backend: str = "brute",
    *,
    kernel: str = "auto",
    probe_clusters: int = DEFAULT_PROBE_CLUSTERS,
) -> SearchResult:
    """Answer one request. backend: brute | aabb | bvh | cluster (exact) | cluster_probe (nearest clusters only)."""
    if backend in fast_mod.FAST_BACKENDS and type(request) is SearchRequest:
        tags = request.tags
        if (tags is None or type(tags) is str) and (
                _auto_is_numba() if kernel == "auto" else kernel == "numba" and resolve_kernel(kernel) == "numba"):
            settings = request.settings
            last = _LAST_PLAN[0]
            if last is not None and last[3] is settings and last[1] == backend and last[2] == tags and last[0]() is db:
                return fast_mod.search_fast(last[4], request, backend)
            found = fast_mod.plans_of(db).get((backend, tags, id(settings)))
            if found is None or found.settings is not settings:
                found = fast_mod.plan(db, backend, tags, settings, _features(db), _ones(db))
            _LAST_PLAN[0] = (weakref.ref(db, _forget_last_plan), backend, tags, settings, found)
            return fast_mod.search_fast(found, request, backend)
    return search_batch(db, [request], backend, kernel=kernel, probe_clusters=probe_clusters)[0]


def search_batch(
    db: MotionDatabase,
    requests: Sequence[SearchRequest],
    backend: str = "brute",
    *,
    kernel: str = "auto",
    probe_clusters: int = DEFAULT_PROBE_CLUSTERS,
) -> list[SearchResult]:
    """Answer many requests (each with its own subset, current frame, history and settings) in one call.

    Requests sharing a subset and weights are answered together by one kernel call; results come back
    in request order and equal what `search` returns for each.
    """
    if backend not in BACKENDS:
        raise SearchError(f"unknown search backend {backend!r}", hint=f"use one of: {', '.join(BACKENDS)}")
    kern = "numpy" if backend == "brute" else resolve_kernel(kernel)
    if backend == "cluster_probe" and probe_clusters < 1:
        raise SearchError(f"probe_clusters must be >= 1, got {probe_clusters}")
    features = _features(db)
    if backend in fast_mod.FAST_BACKENDS and kern == "numba" and requests:
        fast = _fast_batch(db, features, requests, backend)
        if fast is not None:
            return fast
    if len(requests) == 1:
        request = requests[0]
        if not isinstance(request, SearchRequest):
            raise SearchError(f"request 0 is a {type(request).__name__}, not a SearchRequest")
        cand = candidates(db, request.tags, request.settings)
        w = channel_weight_vector(db, request.settings)
        mult = favour_multipliers(db, request.settings)
        return [_run_single(db, features, cand, w, mult, request, backend, kern, probe_clusters)]
    groups: dict[tuple[int, int, int], list[int]] = {}
    keys: dict[tuple[int, int, int], tuple[Candidates, Any, Any]] = {}
    # Requests usually share a few (tags, settings) objects: resolve each pair once (the requests hold
    # their tags and settings for the whole call, so ids are stable keys here).
    resolved: dict[tuple[Any, int], tuple[int, int, int]] = {}
    for i, request in enumerate(requests):
        if not isinstance(request, SearchRequest):
            raise SearchError(f"request {i} is a {type(request).__name__}, not a SearchRequest")
        tags = request.tags
        pair = (tags if tags is None or type(tags) is str else id(tags), id(request.settings))
        key = resolved.get(pair)
        if key is None:
            cand = candidates(db, tags, request.settings)
            w = channel_weight_vector(db, request.settings)
            mult = favour_multipliers(db, request.settings)
            key = resolved[pair] = (id(cand), id(w), id(mult))
            if key not in groups:
                groups[key] = []
                keys[key] = (cand, w, mult)
        groups[key].append(i)
    results: list[SearchResult | None] = [None] * len(requests)
    for key, idx in groups.items():
        cand, w, mult = keys[key]
        batch = [requests[i] for i in idx]
        for i, result in zip(idx, _run_group(db, features, cand, w, mult, batch, backend, kern, probe_clusters)):
            results[i] = result
    return results  # type: ignore[return-value]


def _fast_batch(db: MotionDatabase, features: npt.NDArray[np.float32], requests: Sequence[SearchRequest],
                backend: str) -> list[SearchResult] | None:
    """`search_batch` through the compiled plans (`fast.search_fast_groups`): requests grouped by their plan
    (subset and settings), one compiled call per group. None when a request needs the generic path (a
    subset given as a mask, frames or a Subset, or not a SearchRequest at all)."""
    if not _ONLY_REQUESTS >= set(map(type, requests)):
        return None
    tags = list(map(_TAGS, requests))
    if not _FAST_TAGS >= set(map(type, tags)):
        return None
    settings = list(map(_SETTINGS, requests))
    ones = _ones(db)
    n = len(requests)
    if tags.count(tags[0]) == n and list(map(id, settings)).count(id(settings[0])) == n:  # one plan: as they are
        p = fast_mod.plan(db, backend, tags[0], settings[0], features, ones)
        return fast_mod.search_fast_groups([p], None, requests, backend)
    # Requests grouped by (settings object, tags object) through their ids (the requests hold both for the whole
    # call, so ids are stable keys here): one stable sort of two integer columns instead of a dict look-up per
    # request. Equal tag strings held as different objects only make more groups, answered by the same plan.
    by_settings = np.fromiter(map(id, settings), dtype=np.uint64, count=n)
    by_tags = np.fromiter(map(id, tags), dtype=np.uint64, count=n)
    order = np.lexsort((by_tags, by_settings))
    starts = np.ones(n, dtype=bool)
    s_sorted, t_sorted = by_settings[order], by_tags[order]
    starts[1:] = (s_sorted[1:] != s_sorted[:-1]) | (t_sorted[1:] != t_sorted[:-1])
    firsts = order[starts].tolist()  # each group's first request (the sort is stable)
    plans = [fast_mod.plan(db, backend, tags[i], settings[i], features, ones) for i in firsts]
    return fast_mod.search_fast_groups(plans, (order, np.flatnonzero(starts)), requests, backend)


_TAGS = attrgetter("tags")
_SETTINGS = attrgetter("settings")
# What `_fast_batch` takes: plain requests whose tags are None or a tag query string.
_ONLY_REQUESTS = frozenset({SearchRequest})
_FAST_TAGS = frozenset({type(None), str})


def _features(db: MotionDatabase) -> npt.NDArray[np.float32]:
    cache = db_cache(db)
    x = cache.get("features")
    if x is None:
        x = np.ascontiguousarray(db.features, dtype=np.float32)
        if not np.all(np.isfinite(x)):
            raise SearchError("the database's features contain NaN or infinite values", hint="rebuild the database")
        cache["features"] = x
    return x


def _ones(db: MotionDatabase) -> npt.NDArray[np.float64]:
    cache = db_cache(db)
    ones = cache.get("ones")
    if ones is None:
        ones = np.ones(db.num_frames, dtype=np.float64)
        ones.setflags(write=False)
        cache["ones"] = ones
    return ones


def _sequential_sq_distance(rows: npt.NDArray[np.float32], queries: npt.NDArray[np.float64], w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(N,) per-row sum_d w_d (rows - queries)^2, left to right in float64 (the canonical order)."""
    if rows.shape[0] == 0 or rows.shape[1] == 0:
        return np.zeros(rows.shape[0], dtype=np.float64)
    t = rows.astype(np.float64) - queries
    return np.add.accumulate(w * (t * t), axis=1)[:, -1]


def _run_single(
    db: MotionDatabase,
    features: npt.NDArray[np.float32],
    cand: Candidates,
    w: npt.NDArray[np.float64],
    mult: npt.NDArray[np.float64] | None,
    request: SearchRequest,
    backend: str,
    kernel: str,
    probe: int,
) -> SearchResult:
    """`_run_group` for one request with scalars instead of arrays (the per-frame call of one character)."""
    dims = db.num_features
    frames_total = db.num_frames
    if request.query.shape[0] != dims:
        raise SearchError(f"query has {request.query.shape[0]} values; this database's feature vectors have {dims}",
                          hint="build the query with the database's feature layout (db.normalize(raw))")
    info = frame_info(db)
    cur = request.current_frame
    if cur is not None and not 0 <= cur < frames_total:
        raise SearchError(f"current_frame {cur} is outside the database's {frames_total} frames")
    settings = request.settings
    queries = request.query.astype(np.float64)[None, :]
    d = dynamic_rules(db, cand, cur, request.history, settings)
    bias = cost_bias_vector(db)
    mult_all = _ones(db) if mult is None else mult
    eligible = (cur is not None and bool(cand.subset.mask[cur]) and not bool(db.excluded[cur])
                and cur != int(info.range_stop[cur]) - 1)
    cont_cost = math.inf
    bound = math.inf
    if eligible:
        if kernel == "numba":
            from engine.search import kernels_numba as kn

            # Same left-to-right float64 sum as the numpy line below, without four numpy calls.
            cont_raw = kn.row_cost(features, cur, queries[0], w, mult_all[cur], bias[cur])
        else:
            cont_raw = float(mult_all[cur] * _sequential_sq_distance(features[cur : cur + 1], queries, w)[0] + bias[cur])
        cont_cost = cont_raw + settings.continuing_pose_bias
        bound = cont_cost - settings.selection_threshold
    best_a, cost_a, eval_a = _run_backend(db, features, cand, w, mult, mult_all, bias, queries,
                                          np.array([bound]), DynamicBatch.of(d), backend, kernel, probe)
    best = int(best_a[0])
    discarded = {
        REASONS[0]: cand.static_discarded["outside_subset"],
        REASONS[1]: cand.static_discarded["excluded"],
        REASONS[2]: cand.static_discarded["block_transition_in"],
        REASONS[3]: cand.static_discarded["range_end"],
        REASONS[4]: d.jump_discarded,
        REASONS[5]: d.history_discarded,
    }
    n_candidates = cand.size - d.jump_discarded - d.history_discarded
    n_evaluated = int(eval_a[0]) + (1 if eligible else 0)
    if best >= 0:
        frame, status, total = best, JUMP, float(cost_a[0])
    elif eligible:
        frame, status, total = cur, CONTINUE, cont_cost
    else:
        frame = -1 if cur is None else cur
        return SearchResult(
            frame=frame, status=NO_CANDIDATE, kept_current=frame >= 0, cost=math.inf, channel_costs={}, bias={},
            continuing_cost=None, considered=frames_total, candidates=n_candidates, evaluated=n_evaluated,
            discarded=discarded, range_index=int(info.range_index[frame]) if frame >= 0 else -1,
            time=float((frame - info.range_start[frame]) / db.fps) if frame >= 0 else math.nan, backend=backend,
        )
    row = features[frame : frame + 1]
    per_channel = channel_costs(row, queries, w, db.feature_layout)[0].tolist()
    favour = 0.0 if mult is None else float((mult_all[frame] - 1.0) * _sequential_sq_distance(row, queries, w)[0])
    return SearchResult(
        frame=frame, status=status, kept_current=status == CONTINUE, cost=total,
        channel_costs=dict(zip(db.feature_layout.names(), per_channel)),
        bias={"favour_tags": favour, "cost_bias": float(bias[frame]),
              "continuing_pose_bias": settings.continuing_pose_bias if status == CONTINUE else 0.0},
        continuing_cost=cont_cost if eligible else None, considered=frames_total, candidates=n_candidates,
        evaluated=n_evaluated, discarded=discarded, range_index=int(info.range_index[frame]),
        time=float((frame - info.range_start[frame]) / db.fps), backend=backend,
    )


def _run_group(
    db: MotionDatabase,
    features: npt.NDArray[np.float32],
    cand: Candidates,
    w: npt.NDArray[np.float64],
    mult: npt.NDArray[np.float64] | None,
    requests: list[SearchRequest],
    backend: str,
    kernel: str,
    probe: int,
) -> list[SearchResult]:
    n = len(requests)
    dims = db.num_features
    frames_total = db.num_frames
    info = frame_info(db)
    for r in requests:
        if r.query.shape[0] != dims:
            raise SearchError(f"query has {r.query.shape[0]} values; this database's feature vectors have {dims}",
                              hint="build the query with the database's feature layout (db.normalize(raw))")
    current_l = [-1 if r.current_frame is None else r.current_frame for r in requests]
    current = np.array(current_l, dtype=np.int64)
    if n and (current.min() < -1 or current.max() >= frames_total):
        bad = next(c for c, r in zip(current_l, requests) if r.current_frame is not None and not 0 <= c < frames_total)
        raise SearchError(f"current_frame {bad} is outside the database's {frames_total} frames")
    queries = np.stack([r.query for r in requests]).astype(np.float64) if n else np.empty((0, dims))
    dyn = dynamic_rules_batch(db, cand, current, requests)
    bias = cost_bias_vector(db)
    mult_all = _ones(db) if mult is None else mult

    # The continuing pose: allowed in the subset, not excluded, not at its range's last frame.
    has = current >= 0
    cur = np.where(has, current, 0)
    eligible = has & cand.subset.mask[cur] & ~np.asarray(db.excluded, dtype=bool)[cur] & (cur != info.range_stop[cur] - 1)
    cont_raw = mult_all[cur] * _sequential_sq_distance(features[cur], queries, w) + bias[cur]
    cpb = np.array([r.settings.continuing_pose_bias for r in requests], dtype=np.float64)
    threshold = np.array([r.settings.selection_threshold for r in requests], dtype=np.float64)
    cont_cost = cont_raw + cpb
    bounds = np.where(eligible, cont_cost - threshold, np.inf)

    best, best_cost, evaluated = _run_backend(db, features, cand, w, mult, mult_all, bias, queries, bounds, dyn,
                                              backend, kernel, probe)

    jumped = best >= 0
    frame = np.where(jumped, best, np.where(has, current, -1))
    found = jumped | eligible
    total = np.where(jumped, best_cost, np.where(eligible, cont_cost, np.inf))
    at = np.where(frame >= 0, frame, 0)
    per_channel = channel_costs(features[at], queries, w, db.feature_layout)
    distance = _sequential_sq_distance(features[at], queries, w)
    favour_term = (mult_all[at] - 1.0) * distance
    names = db.feature_layout.names()
    static = cand.static_discarded
    range_index = info.range_index[at]
    times = (at - info.range_start[at]) / db.fps

    out: list[SearchResult] = []
    frame_l, total_l, found_l, jumped_l = frame.tolist(), total.tolist(), found.tolist(), jumped.tolist()
    eligible_l, cont_l, cpb_l = eligible.tolist(), cont_cost.tolist(), cpb.tolist()
    favour_l, bias_l, eval_l = favour_term.tolist(), bias[at].tolist(), evaluated.tolist()
    range_l, time_l, chan_l = range_index.tolist(), times.tolist(), per_channel.tolist()
    jump_l, hist_l = dyn.jump_discarded.tolist(), dyn.history_discarded.tolist()
    for i in range(n):
        discarded = {
            REASONS[0]: static["outside_subset"],
            REASONS[1]: static["excluded"],
            REASONS[2]: static["block_transition_in"],
            REASONS[3]: static["range_end"],
            REASONS[4]: jump_l[i],
            REASONS[5]: hist_l[i],
        }
        n_candidates = cand.size - jump_l[i] - hist_l[i]
        n_evaluated = eval_l[i] + (1 if eligible_l[i] else 0)
        if not found_l[i]:
            out.append(SearchResult(
                frame=frame_l[i], status=NO_CANDIDATE, kept_current=frame_l[i] >= 0, cost=math.inf,
                channel_costs={}, bias={}, continuing_cost=None, considered=frames_total,
                candidates=n_candidates, evaluated=n_evaluated, discarded=discarded,
                range_index=range_l[i] if frame_l[i] >= 0 else -1,
                time=time_l[i] if frame_l[i] >= 0 else math.nan, backend=backend,
            ))
            continue
        status = JUMP if jumped_l[i] else CONTINUE
        out.append(SearchResult(
            frame=frame_l[i], status=status, kept_current=status == CONTINUE, cost=total_l[i],
            channel_costs=dict(zip(names, chan_l[i])),
            bias={"favour_tags": favour_l[i], "cost_bias": bias_l[i],
                  "continuing_pose_bias": cpb_l[i] if status == CONTINUE else 0.0},
            continuing_cost=cont_l[i] if eligible_l[i] else None, considered=frames_total,
            candidates=n_candidates, evaluated=n_evaluated, discarded=discarded,
            range_index=range_l[i], time=time_l[i], backend=backend,
        ))
    return out


def _run_backend(db, features, cand, w, mult, mult_all, bias, queries, bounds, dyn, backend, kernel, probe):
    """(best frame (-1: none below the bound), its cost, frames evaluated) per query, each (n,).

    Every backend answers the same `SearchPlans` (one `SearchPlan` per request: query, weights, frame
    terms, bound, jump window, history); they differ only in the structure they prune with."""
    n = len(queries)
    if cand.size == 0 or n == 0:
        return np.full(n, -1, dtype=np.int64), np.full(n, np.inf), np.zeros(n, dtype=np.int64)
    favour_key = id(mult)
    plans = SearchPlans(queries, w, mult_all if kernel == "numba" else mult, bias, np.asarray(bounds, dtype=np.float64),
                        dyn.window_lo, dyn.window_hi, dyn.history, dyn.offsets)
    if backend == "aabb":
        bx = aabb_mod.boxes(features, cand)
        terms = aabb_mod.box_terms(cand, mult_all, bias, favour_key)
        if kernel == "numba":
            from engine.search import kernels_numba as kn

            return kn.aabb_batch(bx.blocks, bx.block_frames, bx.small_lo, bx.small_hi, terms.small_m, terms.small_b,
                                 bx.large_lo_t, bx.large_hi_t, terms.large_m, terms.large_b,
                                 aabb_mod.LARGE_BLOCK // aabb_mod.SMALL_BLOCK, plans)
        return _each(plans, lambda p: aabb_mod.aabb_numpy(features, cand, bx, terms, p))
    if backend == "bvh":
        if kernel == "numba":
            from engine.search import kernels_numba as kn

            # The compiled path's hierarchy: the one the single-request plans use (`fast._build`), so both count
            # the same frames evaluated.
            h, rot = bvh_mod.hierarchy_rotated(features, cand, w)
            terms = bvh_mod.hierarchy_terms(cand, h, mult_all, bias, bvh_mod.terms_key(favour_key, rot, w))
            c_lo, c_hi, starts, counts = h.packed()
            c_m, c_b = terms.packed()
            # Many queries: spread them over the cores (results do not depend on the split).
            fn = kn.bvh_batch_parallel if n >= _PARALLEL_MIN else kn.bvh_batch
            t_lo, t_hi = h.top_transposed()
            r_mean, r_scale, r_basis = bvh_mod.rotation_arrays(rot, len(w))
            return fn(h.blocks, h.block_frames, features, h.dim_order, t_lo, t_hi, terms.m[-1], terms.b[-1],
                      c_lo, c_hi, c_m, c_b, starts, counts, plans, r_mean, r_scale, r_basis)
        h = bvh_mod.hierarchy(features, cand)
        terms = bvh_mod.hierarchy_terms(cand, h, mult_all, bias, favour_key)
        return _each(plans, lambda p: bvh_mod.bvh_numpy(features, h, terms, p))
    if backend == "brute":
        return _each(plans, lambda p: brute(features, cand, p))
    # cluster / cluster_probe
    bl = cluster_mod.balls(db, cand)
    terms = cluster_mod.ball_terms(features, cand, bl, w, mult_all, bias, (id(w), favour_key))
    limit = probe if backend == "cluster_probe" else 0
    if kernel == "numba":
        from engine.search import kernels_numba as kn

        return kn.cluster_batch(features, bl.frames, bl.centroids_t, terms.radius, terms.m, terms.b, bl.offsets, limit,
                                plans)
    return _each(plans, lambda p: cluster_mod.cluster_numpy(features, bl, terms, p, probe=limit))


def _each(plans: SearchPlans, answer: Any) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """A numpy backend's answers, plan by plan: (best frame, cost, evaluated) arrays."""
    n = len(plans.queries)
    best = np.full(n, -1, dtype=np.int64)
    cost = np.full(n, np.inf)
    evaluated = np.zeros(n, dtype=np.int64)
    for i in range(n):
        best[i], cost[i], evaluated[i] = answer(plan_at(plans, i))
    return best, cost, evaluated
