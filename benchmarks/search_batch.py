"""Batched vs looped search on realistic character queries: µs per query of `search_batch(db, requests)`
against a loop of `search(db, request)` over the same requests, measured in the same run.

    python benchmarks/search_batch.py [--graph graphs/character.yaml] [--requests 2000] [--repeats 5] [--json OUT]
                                      [--clock wall|cpu] [--base-dir BASE --rounds 2]

The requests are the ones graph characters really make: `Engine.load(graph)`'s characters run the
shipped scenarios (each its own character) and every search request of their frames is recorded (query,
state subset and settings, current frame, reselect history), in frame order, up to `--requests`. Both
sides answer with the character's backend (`bvh`, compiled kernel); the figures are the medians of
`--repeats` timings. The answers are compared too (every field must be identical). A batch's results build
their dict fields (`channel_costs`, `bias`, `discarded`) on first read (`engine.search.result.PENDING`), so
"batched + read" also times reading every result's fields once, the cost a debugger or eval pays; "batched +
decide" reads only the fields a caller acts on (frame, status, kept_current, cost, continuing_cost: a result holds
them at once, its diagnostic scalars and dicts are made on first read), what a character's search costs end to end.
`--clock cpu` times with `time.process_time` (steadier than wall time on a shared machine). `--base-dir DIR`
also times the previous code (a worktree of an earlier commit, run with DIR/.venv/bin/python when it exists):
this script answers the same way in alternating subprocesses, one per design and round (`--rounds`), and
prints each design's best round.
LaFAN1 has other tags than the shipped graphs match: `--graph benchmarks/graphs/lafan1_locomotion.yaml
--database lafan1.npz` replays the same scenarios over its subsets. "arrays" also times
`engine.search.arrays.search_arrays` on the same requests given as arrays (queries, current frames, a plan per row,
histories; the answers as columns, no result objects: what a caller holding its queries as arrays pays).
"kernel" times the batch's compiled calls alone on the same requests, unpacked beforehand (batched minus kernel:
the batch's Python).
Goal (issue 14): batched ≥ 3x faster per query than looped.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# The code under test: this checkout, or the previous design's folder when `--base-dir` runs this script on it.
CODE_ENV = "STATEMATCH_BENCH_CODE"
sys.path.insert(0, os.environ.get(CODE_ENV, str(REPO)))


def record_requests(engine, limit: int) -> list:
    """Search requests of graph characters running the shipped scenarios (answered as they go)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    from graph_character import _accepts, _scenario_inputs

    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.search import search

    requests = []
    backend = engine.settings.search_backend
    for path in sorted((REPO / "graphs" / "scenarios").glob("*.yaml")):
        script = ScriptedInput(load_scenario(path))
        if not _accepts(script, engine.graph):
            continue
        hero = engine.spawn()
        for dt, inputs in _scenario_inputs(script, engine.graph.variables, 60.0):
            steps = hero.steps(dt, inputs)
            try:
                request = next(steps)
                while True:
                    requests.append(request)
                    request = steps.send(search(engine.db, request, backend))
            except StopIteration:
                pass
            if len(requests) >= limit:
                return requests[:limit]
    return requests


def _as_arrays(requests: list) -> tuple | None:
    """The requests as `search_arrays` takes them (queries, current frames, plans, plan per row, history)."""
    try:
        import engine.search.arrays  # noqa: F401
    except ImportError:
        return None
    import numpy as np

    index: dict = {}
    plans, group = [], []
    for r in requests:
        key = (r.tags, id(r.settings))
        if key not in index:
            index[key] = len(plans)
            plans.append((r.tags, r.settings))
        group.append(index[key])
    lengths = [len(r.history) for r in requests]
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    pairs = [pair for r in requests for pair in r.history]
    history = (np.array([f for f, _ in pairs], dtype=np.int64), np.array([s for _, s in pairs], dtype=np.float64),
               offsets)
    current = np.array([-1 if r.current_frame is None else r.current_frame for r in requests], dtype=np.int64)
    return np.stack([r.query for r in requests]), current, plans, np.array(group, dtype=np.int64), history


def kernel_alone(db, requests: list, backend: str):
    """A function making only the batch's compiled calls (`kernels_numba.bvh_search_rows`, one per plan) on the
    requests, unpacked beforehand; None where this code has no such kernel. Batched minus this is the batch's
    Python (unpacking the requests, grouping, building the result records)."""
    try:
        import numpy as np

        from engine.search import api
        from engine.search import fast as fast_mod
        from engine.search import kernels_numba as kn
    except ImportError:
        return None
    if not hasattr(kn, "bvh_search_rows") or backend not in fast_mod.FAST_BACKENDS:
        return None
    index: dict = {}
    for i, r in enumerate(requests):
        index.setdefault((r.tags, id(r.settings)), []).append(i)
    features, ones = api._features(db), api._ones(db)
    plans = [(fast_mod.plan(db, backend, requests[rows[0]].tags, requests[rows[0]].settings, features, ones),
              np.array(rows, dtype=np.int64)) for rows in index.values()]
    n = len(requests)
    q32 = np.stack([r.query for r in requests]).astype(np.float32)
    current = np.array([-1 if r.current_frame is None else r.current_frame for r in requests], dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(r.history) for r in requests], out=offsets[1:])
    pairs = [pair for r in requests for pair in r.history]
    hist_f = np.array([f for f, _ in pairs], dtype=np.int64)
    hist_s = np.array([t for _, t in pairs], dtype=np.float64)
    ints, floats = np.empty((n, 8), dtype=np.int64), np.empty((n, 5), dtype=np.float64)
    chans = np.zeros((n, plans[0][0].channels), dtype=np.float64)

    def run():
        for p, rows in plans:
            kn.bvh_search_rows(*p.args, q32, current, hist_f, hist_s, offsets, rows, ints, floats, chans)

    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", default=str(REPO / "graphs" / "character.yaml"), help="gameplay graph")
    parser.add_argument("--database", default=None,
                        help="a store (.npz) to use instead of the graph's database (skips building it)")
    parser.add_argument("--requests", type=int, default=2000, help="recorded requests to answer")
    parser.add_argument("--repeats", type=int, default=5, help="timings per side; the median counts")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="wall: time.perf_counter; cpu: time.process_time (steadier on a shared machine)")
    parser.add_argument("--base-dir", default=None,
                        help="also time the previous code in this folder, in alternating subprocesses")
    parser.add_argument("--rounds", type=int, default=2, help="subprocess runs per design with --base-dir")
    args = parser.parse_args(argv)
    if args.base_dir:
        return _compare(args)

    from engine.runtime.engine import Engine
    from engine.search import search, search_batch

    engine = Engine.load(args.graph, database=args.database)
    db, backend = engine.db, engine.settings.search_backend
    requests = record_requests(engine, args.requests)
    subsets = len({(r.tags, id(r.settings)) for r in requests})

    def looped():
        return [search(db, r, backend) for r in requests]

    def batched():
        return search_batch(db, requests, backend)

    def batched_read():
        out = search_batch(db, requests, backend)
        for r in out:
            r.discarded  # noqa: B018 (fills the dict fields)
        return out

    def batched_decide():
        out = search_batch(db, requests, backend)
        for r in out:
            r.frame, r.status, r.kept_current, r.cost, r.continuing_cost  # noqa: B018 (what a caller acts on)
        return out

    arrays = _as_arrays(requests)  # None where this code has no `search_arrays` (a previous design)

    def as_arrays():
        from engine.search.arrays import search_arrays

        queries, current, plans, group, history = arrays
        return search_arrays(db, queries, current, plans, group, history=history, backend=backend)

    expected, got = looped(), batched()
    mismatches = sum(1 for a, b in zip(expected, got) if a != b)
    if arrays is not None:
        answers = as_arrays()
        mismatches += sum(1 for k, r in enumerate(expected) if (int(answers.frame[k]), float(answers.cost[k]),
                                                                 int(answers.evaluated[k])) != (r.frame, r.cost,
                                                                                                r.evaluated))
    kernel = kernel_alone(db, requests, backend)  # None where this code has no batch kernel
    times = {"looped": [], "batched": [], "batched_decide": [], "batched_read": [], "arrays": [], "kernel": []}
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    for _ in range(args.repeats):  # interleaved
        for name, fn in (("looped", looped), ("batched", batched), ("batched_decide", batched_decide),
                         ("batched_read", batched_read),
                         ("arrays", as_arrays if arrays is not None else None), ("kernel", kernel)):
            if fn is None:
                continue
            start = clock()
            fn()
            times[name].append(clock() - start)
    per_query = {k: statistics.median(v) / len(requests) * 1e6 for k, v in times.items() if v}
    speedup = per_query["looped"] / per_query["batched"]
    print(f"{len(requests)} character requests over {subsets} (subset, settings) groups, {db.num_frames} frames, "
          f"backend {backend}")
    print(f"looped  {per_query['looped']:>8.2f} µs/query")
    print(f"batched {per_query['batched']:>8.2f} µs/query   {speedup:.2f}x faster per query; "
          f"{mismatches} answers differ")
    print(f"batched + decide {per_query['batched_decide']:>8.2f} µs/query   "
          f"{per_query['looped'] / per_query['batched_decide']:.2f}x faster per query (reading each result's frame, "
          f"status, kept_current, cost and continuing_cost)")
    print(f"batched + read {per_query['batched_read']:>8.2f} µs/query   "
          f"{per_query['looped'] / per_query['batched_read']:.2f}x faster per query")
    if "arrays" in per_query:
        ratio = per_query["looped"] / per_query["arrays"]
        print(f"arrays  {per_query['arrays']:>8.2f} µs/query   {ratio:.2f}x faster per query (`search_arrays` on the "
              f"same requests as arrays: results as columns, no result objects)")
    if "kernel" in per_query:
        print(f"kernel  {per_query['kernel']:>8.2f} µs/query   (the batch's compiled calls alone; the batch's Python: "
              f"{per_query['batched'] - per_query['kernel']:.2f})")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "arrays_us_per_query": per_query.get("arrays"), "kernel_us_per_query": per_query.get("kernel"),
            "looped_us_per_query": per_query["looped"], "batched_us_per_query": per_query["batched"],
            "batched_read_us_per_query": per_query["batched_read"],
            "batched_decide_us_per_query": per_query["batched_decide"],
            "speedup": speedup, "requests": len(requests), "groups": subsets, "mismatches": mismatches,
            "frames": db.num_frames}, indent=2) + "\n", encoding="utf-8")
    return 0


def _compare(args) -> int:
    """This checkout against `--base-dir`, each measured by this script in its own subprocess, alternating."""
    base = Path(args.base_dir).resolve()
    python = {"current": sys.executable,
              "base": str(base / ".venv" / "bin" / "python") if (base / ".venv" / "bin" / "python").exists()
              else sys.executable}
    common = ["--graph", str(Path(args.graph).resolve()), "--requests", str(args.requests), "--repeats",
              str(args.repeats), "--clock", args.clock] + (["--database", str(Path(args.database).resolve())]
                                                           if args.database else [])
    runs: dict[str, list[dict]] = {"current": [], "base": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for name, root in (("current", REPO), ("base", base)):
                out = Path(tmp) / f"{name}-{r}.json"
                env = dict(os.environ, **{CODE_ENV: str(root)}, PYTHONPATH=str(root))
                subprocess.run([python[name], str(Path(__file__).resolve()), *common, "--json", str(out)], check=True,
                               env=env, cwd=root, stdout=subprocess.DEVNULL)
                runs[name].append(json.loads(out.read_text(encoding="utf-8")))
    summary = {}
    for name, found in runs.items():
        best = {k: min(x[k] for x in found) for k in ("looped_us_per_query", "batched_us_per_query",
                                                       "batched_decide_us_per_query", "batched_read_us_per_query")}
        best["speedup"] = best["looped_us_per_query"] / best["batched_us_per_query"]
        best["mismatches"] = max(x["mismatches"] for x in found)
        summary[name] = best
        print(f"{name:8s} looped {best['looped_us_per_query']:8.2f}  batched {best['batched_us_per_query']:8.2f}  "
              f"batched + decide {best['batched_decide_us_per_query']:8.2f}  "
              f"batched + read {best['batched_read_us_per_query']:8.2f} µs/query   {best['speedup']:.2f}x "
              f"({best['looped_us_per_query'] / best['batched_decide_us_per_query']:.2f}x deciding); "
              f"{best['mismatches']} answers differ")
    kernel = [x.get("kernel_us_per_query") for x in runs["current"]]
    if all(v is not None for v in kernel):
        print(f"current  kernel {min(kernel):8.2f} µs/query (the batch's compiled calls alone)")
    found = [x.get("arrays_us_per_query") for x in runs["current"]]
    if all(v is not None for v in found):
        ratio = summary["current"]["looped_us_per_query"] / min(found)
        print(f"current  arrays {min(found):8.2f} µs/query ({ratio:.2f}x the loop: `search_arrays`, "
              "results as columns)")
    cur, old = summary["current"], summary["base"]
    print(f"current / base: looped {cur['looped_us_per_query'] / old['looped_us_per_query']:.2f}, "
          f"batched {cur['batched_us_per_query'] / old['batched_us_per_query']:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"runs": runs, "best": summary}, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
