"""Many searches as arrays: queries as one (n, D) array and a plan index per row in, the answers as columns out.

`search_batch` takes `SearchRequest`s and returns `SearchResult`s; a caller that already holds its queries as
arrays (a crowd: one row per character) pays for building n requests and reading n results back. `search_arrays`
answers the same searches from the arrays themselves:

    answers = search_arrays(db, queries, current, [(tags, settings), ...], group, history=(frames, seconds, offsets))

row i searches with `plans[group[i]]`'s subset and settings, current frame `current[i]` (-1: none) and the
history pairs `frames[offsets[i]:offsets[i + 1]]` / `seconds[...]`. The answers (`BatchAnswers`) are exactly the
`SearchResult` fields of `search_batch` for the same requests (frame, status code, kept_current, cost, continuing
cost (nan: none), candidates, evaluated, range index, time). With the bvh backend and the compiled kernels it is
one compiled call per plan (`kernels_numba.bvh_search_rows`, the kernel `search_batch` runs); any other backend
or kernel goes through `search_batch` (same answers, request objects built inside).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError
from engine.database.model import MotionDatabase
from engine.search import fast as fast_mod
from engine.search.request import SearchRequest
from engine.search.result import CONTINUE, JUMP, NO_CANDIDATE

# BatchAnswers.status codes, in order.
STATUS_NAMES = (JUMP, CONTINUE, NO_CANDIDATE)


class BatchAnswers(NamedTuple):
    """`search_arrays`'s answers, one row per query (the `SearchResult` fields of the same search)."""

    frame: npt.NDArray[np.int64]
    status: npt.NDArray[np.int64]  # 0 jump, 1 continue, 2 no candidate (`STATUS_NAMES`)
    kept_current: npt.NDArray[np.bool_]
    cost: npt.NDArray[np.float64]  # inf: no candidate
    continuing_cost: npt.NDArray[np.float64]  # nan: continuing was not allowed
    candidates: npt.NDArray[np.int64]
    evaluated: npt.NDArray[np.int64]
    range_index: npt.NDArray[np.int64]  # -1 where frame is -1
    time: npt.NDArray[np.float64]  # nan where frame is -1


def search_arrays(db: MotionDatabase, queries: Any, current: Any, plans: Sequence[tuple[Any, Any]],
                  group: Any = None, *, history: tuple[Any, Any, Any] | None = None, backend: str = "bvh",
                  kernel: str = "auto") -> BatchAnswers:
    """Answer row i of `queries` (n, D) with plans[group[i]] = (tags, settings) (group None: every row plans[0]),
    current frame current[i] (-1: none) and history (frames, seconds, offsets (n + 1,)) rows
    offsets[i]:offsets[i + 1]; see the module docstring."""
    from engine.search.api import BACKENDS, _features, _ones, resolve_kernel

    q = np.asarray(queries)
    if q.ndim != 2 or not np.issubdtype(q.dtype, np.number):
        raise SearchError(f"queries must be a numeric (n, D) array, got shape {q.shape} of {q.dtype}",
                          hint="stack one (D,) feature vector per row")
    n, dims = q.shape
    if dims != db.num_features:
        raise SearchError(f"queries have {dims} columns; this database's feature vectors have {db.num_features}",
                          hint="build the queries with the database's feature layout (db.normalize(raw))")
    q32 = np.ascontiguousarray(q, dtype=np.float32)
    if not np.all(np.isfinite(q32)):
        row = int(np.flatnonzero(~np.all(np.isfinite(q32), axis=1))[0])
        raise SearchError(f"query row {row} contains NaN or infinite values",
                          hint="check the trajectory prediction / normalisation")
    curs = _int_column(current, n, "current")
    frames = db.num_frames
    bad = (curs < -1) | (curs >= frames)
    if bad.any():
        row = int(np.argmax(bad))
        raise SearchError(f"current[{row}] = {int(curs[row])} is outside the database's {frames} frames",
                          hint="-1 means no current frame")
    if not plans:
        raise SearchError("search_arrays needs at least one (tags, settings) plan")
    groups = np.zeros(n, dtype=np.int64) if group is None else _int_column(group, n, "group")
    if n and (int(groups.min()) < 0 or int(groups.max()) >= len(plans)):
        row = int(np.argmax((groups < 0) | (groups >= len(plans))))
        raise SearchError(f"group[{row}] = {int(groups[row])} names no plan (there are {len(plans)})")
    hist_f, hist_s, offsets = _history(history, n, frames)
    if backend not in BACKENDS:
        raise SearchError(f"unknown search backend {backend!r}", hint=f"use one of: {', '.join(BACKENDS)}")
    pairs = [_plan_pair(p, k) for k, p in enumerate(plans)]
    if backend in fast_mod.FAST_BACKENDS and resolve_kernel(kernel) == "numba" and all(
            t is None or type(t) is str for t, _ in pairs):
        return _compiled(db, q32, curs, groups, pairs, hist_f, hist_s, offsets, backend, _features(db), _ones(db))
    return _through_requests(db, q32, curs, groups, pairs, hist_f, hist_s, offsets, backend, kernel)


def _int_column(values: Any, n: int, name: str) -> npt.NDArray[np.int64]:
    a = np.asarray(values)
    if a.shape != (n,) or not (np.issubdtype(a.dtype, np.integer) or a.size == 0):
        raise SearchError(f"{name} must be an (n,) = ({n},) integer array, got shape {a.shape} of {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.int64)


def _history(history: Any, n: int, frames: int):
    if history is None:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.float64), np.zeros(n + 1, dtype=np.int64)
    try:
        hist_f, hist_s, offsets = history
    except (TypeError, ValueError):
        raise SearchError("history must be (frames, seconds, offsets) arrays") from None
    offsets = np.asarray(offsets)
    hist_f, hist_s = np.asarray(hist_f), np.asarray(hist_s, dtype=np.float64)
    if offsets.shape != (n + 1,) or not np.issubdtype(offsets.dtype, np.integer) or int(offsets[0]) != 0 \
            or np.any(np.diff(offsets) < 0):
        raise SearchError(f"history offsets must be ({n + 1},) non-decreasing integers from 0, "
                          f"got shape {offsets.shape}")
    total = int(offsets[-1])
    if hist_f.shape != (total,) or hist_s.shape != (total,) or (total and not np.issubdtype(hist_f.dtype, np.integer)):
        raise SearchError(f"history frames and seconds must be ({total},) arrays (offsets[-1]), got {hist_f.shape} "
                          f"and {hist_s.shape}")
    if total and (int(hist_f.min()) < 0 or int(hist_f.max()) >= frames):
        k = int(np.argmax((hist_f < 0) | (hist_f >= frames)))
        raise SearchError(f"history frame {int(hist_f[k])} is outside the database's {frames} frames")
    if np.any(np.isnan(hist_s)):
        raise SearchError("history seconds contain NaN")
    return (np.ascontiguousarray(hist_f, dtype=np.int64), np.ascontiguousarray(hist_s),
            np.ascontiguousarray(offsets, dtype=np.int64))


def _plan_pair(pair: Any, k: int) -> tuple[Any, Any]:
    from engine.search.settings import SearchSettings

    try:
        tags, settings = pair
    except (TypeError, ValueError):
        raise SearchError(f"plan {k} must be a (tags, settings) pair, got {pair!r}") from None
    if not isinstance(settings, SearchSettings):
        raise SearchError(f"plan {k}: settings must be a SearchSettings, got {type(settings).__name__}")
    return tags, settings


def _compiled(db, q32, curs, groups, pairs, hist_f, hist_s, offsets, backend, features, ones) -> BatchAnswers:
    from engine.search import kernels_numba

    n = len(q32)
    compiled = [fast_mod.plan(db, backend, tags, settings, features, ones) for tags, settings in pairs]
    ints = np.empty((n, 8), dtype=np.int64)
    floats = np.empty((n, 5), dtype=np.float64)
    chans = np.zeros((n, compiled[0].channels), dtype=np.float64)
    if len(compiled) == 1:
        kernels_numba.bvh_search_rows(*compiled[0].args, q32, curs, hist_f, hist_s, offsets,
                                      np.arange(n, dtype=np.int64), ints, floats, chans)
    else:
        order = np.argsort(groups, kind="stable")
        ends = np.cumsum(np.bincount(groups, minlength=len(compiled))).tolist()
        start = 0
        for p, end in zip(compiled, ends):
            if end > start:
                kernels_numba.bvh_search_rows(*p.args, q32, curs, hist_f, hist_s, offsets, order[start:end], ints,
                                              floats, chans)
            start = end
    code = ints[:, 1]
    return BatchAnswers(ints[:, 0].copy(), ints[:, 5].copy(), (code & 1).astype(bool), floats[:, 0].copy(),
                        floats[:, 1].copy(), ints[:, 2].copy(), ints[:, 3].copy(), ints[:, 4].copy(),
                        floats[:, 2].copy())


def _through_requests(db, q32, curs, groups, pairs, hist_f, hist_s, offsets, backend, kernel) -> BatchAnswers:
    from engine.search.api import search_batch

    requests = []
    for i in range(len(q32)):
        tags, settings = pairs[int(groups[i])]
        a, b = int(offsets[i]), int(offsets[i + 1])
        history = tuple(zip(hist_f[a:b].tolist(), hist_s[a:b].tolist()))
        cur = int(curs[i])
        requests.append(SearchRequest(query=q32[i], tags=tags, current_frame=None if cur < 0 else cur,
                                      settings=settings, history=history))
    results = search_batch(db, requests, backend, kernel=kernel)
    codes = {name: k for k, name in enumerate(STATUS_NAMES)}
    return BatchAnswers(
        np.array([r.frame for r in results], dtype=np.int64),
        np.array([codes[r.status] for r in results], dtype=np.int64),
        np.array([r.kept_current for r in results], dtype=bool),
        np.array([r.cost for r in results], dtype=np.float64),
        np.array([np.nan if r.continuing_cost is None else r.continuing_cost for r in results], dtype=np.float64),
        np.array([r.candidates for r in results], dtype=np.int64),
        np.array([r.evaluated for r in results], dtype=np.int64),
        np.array([r.range_index for r in results], dtype=np.int64),
        np.array([r.time for r in results], dtype=np.float64),
    )
