"""Search benchmark: every backend against numpy brute force and scipy's cKDTree, measured in one run.

    python benchmarks/search.py [--json OUT] [--queries 1000] [--only real,lafan1,synthetic_1m]

Databases: `real` (the Bandai locomotion manifest, mirrored), `lafan1` (the LaFAN1 manifest) — both
skipped with a message when ../shared is absent — and `synthetic_1m` (1,000,000 frames of generated
locomotion features: smooth speed/turn/gait-phase curves per range, so pruning behaves as on mocap).

Per database and backend: median µs per query on realistic queries (pose of a random current frame,
its trajectory perturbed, that frame as the current frame) and random queries (pose of one frame,
trajectory of another, noise, no current frame); mismatches against the brute-force backend (must be
0 for exact backends; recall@1 for the approximate probe); the peers `((F - q)**2 * w).sum(1).argmin()`
and `cKDTree.query` on the same weighted features of the same subset; batched queries/s for 1,000
requests over mixed subsets. Speed-ups are ratios measured in this same run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase  # noqa: E402
from engine.search import SearchRequest, numba_available, search, search_batch  # noqa: E402
from engine.search.candidates import candidates, channel_weight_vector  # noqa: E402
from engine.search.settings import DEFAULT_SETTINGS  # noqa: E402

MOCAP = Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO.parent / "shared" / "data" / "mocap"))
MANIFESTS = {"real": REPO / "graphs" / "databases" / "bandai.yaml", "lafan1": REPO / "graphs" / "databases" / "lafan1.yaml"}


# -- synthetic locomotion database ----------------------------------------------------------------


def _held_then_smoothed(rng: np.random.Generator, n: int, fps: float, lo: float, hi: float, halflife: float) -> np.ndarray:
    """Piecewise-constant random targets (held 0.5-4 s) through an exponential smoother: mocap-like curves."""
    from scipy.signal import lfilter

    holds = []
    total = 0
    while total < n:
        k = int(rng.integers(int(0.5 * fps), int(4 * fps)))
        holds.append(np.full(k, rng.uniform(lo, hi)))
        total += k
    target = np.concatenate(holds)[:n]
    alpha = 1.0 - 0.5 ** (1.0 / (halflife * fps))
    out, _ = lfilter([alpha], [1.0, alpha - 1.0], target, zi=[(1.0 - alpha) * target[0]])
    return out


def _synthetic_range(rng: np.random.Generator, n: int, fps: float) -> np.ndarray:
    """(n, 27) raw features of one range in the default schema's layout."""
    speed = _held_then_smoothed(rng, n, fps, 0.0, 4.0, 0.3)
    turn = _held_then_smoothed(rng, n, fps, -1.5, 1.5, 0.25) * (rng.random() < 0.8)
    strafe = _held_then_smoothed(rng, n, fps, -1.0, 1.0, 0.4) * (rng.random() < 0.3)
    style = rng.uniform(0.8, 1.2, size=6)
    heading = np.cumsum(turn) / fps + rng.uniform(-np.pi, np.pi)
    phase = np.cumsum(2.0 * np.pi * (0.8 + 0.35 * speed)) / fps + rng.uniform(0, 2 * np.pi)
    stride = np.sqrt(speed) * 0.35 * style[0]
    lift = 0.12 * np.minimum(speed, 1.0) * style[1]
    feet = []
    for side, offset in ((-1.0, 0.0), (1.0, np.pi)):
        p = phase + offset
        feet.append(np.stack([side * 0.1 * style[2] + 0.05 * strafe * np.sin(p), 0.05 + lift * np.maximum(np.sin(p), 0.0),
                              stride * np.sin(p)], axis=1))
    vel = [np.gradient(f, axis=0) * fps for f in feet]
    hips = np.stack([strafe + 0.05 * np.sin(phase), 0.15 * style[3] * np.cos(2 * phase) * np.minimum(speed, 1.0), speed], axis=1)
    world_v = np.stack([speed * np.sin(heading) + strafe * np.cos(heading), speed * np.cos(heading) - strafe * np.sin(heading)], 1)
    world_p = np.cumsum(world_v, axis=0) / fps
    traj_p, traj_d = [], []
    c, s = np.cos(heading), np.sin(heading)
    for dt in (1 / 3, 2 / 3, 1.0):
        j = np.minimum(np.arange(n) + int(round(dt * fps)), n - 1)
        dp = world_p[j] - world_p
        traj_p.append(np.stack([c * dp[:, 0] - s * dp[:, 1], s * dp[:, 0] + c * dp[:, 1]], axis=1))
        dh = heading[j] - heading
        traj_d.append(np.stack([np.sin(dh), np.cos(dh)], axis=1))
    raw = np.concatenate([*feet, *vel, hips, *traj_p, *traj_d], axis=1)
    return raw + rng.normal(size=raw.shape) * 0.01


SYNTH_CHANNELS = (
    ("left_foot_position", "bone_position", 3, 0.75, "foot_position"),
    ("right_foot_position", "bone_position", 3, 0.75, "foot_position"),
    ("left_foot_velocity", "bone_velocity", 3, 1.0, "foot_velocity"),
    ("right_foot_velocity", "bone_velocity", 3, 1.0, "foot_velocity"),
    ("hips_velocity", "bone_velocity", 3, 1.0, "hips_velocity"),
    ("trajectory_position", "trajectory_position", 6, 1.0, "trajectory_position"),
    ("trajectory_direction", "trajectory_direction", 6, 1.5, "trajectory_direction"),
)


def synthetic_database(frames: int = 1_000_000, *, fps: float = 30.0, seed: int = 0) -> MotionDatabase:
    """A deterministic locomotion-like database of `frames` frames, normalised per group like the builder."""
    rng = np.random.default_rng(seed)
    lengths = []
    while sum(lengths) < frames:
        lengths.append(int(rng.integers(60, 1800)))
    lengths[-1] -= sum(lengths) - frames
    if lengths[-1] <= 0:
        lengths.pop()
        lengths[-1] += frames - sum(lengths)
    raw = np.concatenate([_synthetic_range(rng, n, fps) for n in lengths]).astype(np.float64)
    channels, start = [], 0
    mean = raw.mean(0)
    scale = np.ones(raw.shape[1])
    for name, kind, size, weight, group in SYNTH_CHANNELS:
        channels.append(FeatureChannel(name, kind, start, start + size, weight, group))
        start += size
    for group in {c.group for c in channels}:
        cols = np.concatenate([np.arange(c.start, c.stop) for c in channels if c.group == group])
        weight = next(c.weight for c in channels if c.group == group)
        scale[cols] = raw[:, cols].std(0).mean() / weight
    feats = (raw - mean) / scale
    edges = np.concatenate([[0], np.cumsum(lengths)])
    ranges = np.stack([edges[:-1], edges[1:]], axis=1)
    tags = ("idle", "walk", "run")
    speed = raw[:, 14]
    bits = np.where(speed < 0.3, 1, np.where(speed < 2.0, 2, 4)).astype(np.uint64)
    return MotionDatabase.from_arrays(feats, ranges, fps=fps, tag_names=tags, tag_bits=bits,
                                      feature_layout=FeatureLayout(tuple(channels)))


# -- databases and queries ------------------------------------------------------------------------


def load_real(name: str, store: Path | None = None) -> MotionDatabase | None:
    if store is not None:
        db = MotionDatabase.load(store)
        print(f"[{name}] loaded {db.num_frames} frames from {store}")
        return db
    if not MOCAP.is_dir():
        print(f"[{name}] skipped: real mocap not found at {MOCAP} (set STATEMATCH_MOCAP_DIR)")
        return None
    manifest = MANIFESTS[name]
    if not manifest.is_file():
        print(f"[{name}] skipped: manifest {manifest} not found")
        return None
    from engine.database.build import build_database

    t0 = time.perf_counter()
    db = build_database(manifest)
    print(f"[{name}] built {db.num_frames} frames from {manifest.name} in {time.perf_counter() - t0:.1f} s")
    return db


def trajectory_columns(db: MotionDatabase) -> np.ndarray:
    cols = [np.arange(c.start, c.stop) for c in db.feature_layout.channels if c.kind.startswith("trajectory")]
    return np.concatenate(cols) if cols else np.arange(db.num_features)


def make_queries(db: MotionDatabase, count: int, seed: int, frames: np.ndarray) -> tuple[list, list]:
    """(realistic, random) requests over frames `frames` (the subset's candidates)."""
    rng = np.random.default_rng(seed)
    traj = trajectory_columns(db)
    x = db.features
    realistic, random = [], []
    for _ in range(count):
        cur = int(frames[rng.integers(len(frames))])
        other = int(frames[rng.integers(len(frames))])
        q = x[cur].astype(np.float64).copy()
        # The player's desired trajectory drifts from the clip's: blend toward another frame's, plus noise.
        q[traj] = 0.85 * q[traj] + 0.15 * x[other, traj] + rng.normal(size=len(traj)) * 0.05
        realistic.append(SearchRequest(query=q, current_frame=cur))
        r = x[int(frames[rng.integers(len(frames))])].astype(np.float64).copy()
        r[traj] = x[other, traj]
        r += rng.normal(size=len(r)) * 0.1
        random.append(SearchRequest(query=r))
    return realistic, random


def timed(fn, items, budget_s: float | None = None, minimum: int = 100) -> tuple[float, list, int]:
    """(median µs, results, count): run fn over items; with a budget, stop early once it is spent
    (after at least `minimum` items), so the slow peers do not dominate the run."""
    times, results = [], []
    spent = 0.0
    for item in items:
        t0 = time.perf_counter()
        results.append(fn(item))
        dt = time.perf_counter() - t0
        times.append(dt)
        spent += dt
        if budget_s is not None and spent > budget_s and len(times) >= minimum:
            break
    return float(np.median(times) * 1e6), results, len(times)


def mixed_requests(db: MotionDatabase, count: int, seed: int) -> list[SearchRequest]:
    rng = np.random.default_rng(seed)
    queries = [None] + [t for t in db.tag_names[:6]]
    out = []
    traj = trajectory_columns(db)
    for i in range(count):
        tags = queries[i % len(queries)]
        mask = db.frame_mask(tags)
        pool = np.flatnonzero(mask)
        if len(pool) == 0:
            pool = np.arange(db.num_frames)
        cur = int(pool[rng.integers(len(pool))])
        q = db.features[cur].astype(np.float64).copy()
        q[traj] += rng.normal(size=len(traj)) * 0.1
        hist = tuple((int(pool[rng.integers(len(pool))]), float(rng.uniform(0, 0.5))) for _ in range(3))
        out.append(SearchRequest(query=q, tags=tags, current_frame=cur, history=hist))
    return out


def bench_database(name: str, db: MotionDatabase, count: int, backends: list[tuple[str, str]], budget_s: float) -> dict:
    from scipy.spatial import cKDTree

    print(f"\n== {name}: {db.num_frames} frames, {db.num_features} features ==")
    cand = candidates(db, None, DEFAULT_SETTINGS)
    w = channel_weight_vector(db, DEFAULT_SETTINGS)
    realistic, random = make_queries(db, count, 1, cand.frames)
    out: dict = {"frames": db.num_frames, "backends": {}}

    # Peers over the same subset (all search candidates) and the same weighted features.
    sub = np.ascontiguousarray(db.features[cand.frames])
    t0 = time.perf_counter()
    tree = cKDTree(sub * np.sqrt(w).astype(np.float32))
    tree_build = time.perf_counter() - t0
    sw = np.sqrt(w)
    kinds = (("realistic", realistic), ("random", random))
    brute_us = {k: timed(lambda r: int((((sub - r.query) ** 2) * w).sum(1).argmin()), reqs, budget_s)[0] for k, reqs in kinds}
    tree_us = {k: timed(lambda r: tree.query(r.query * sw, k=1), reqs)[0] for k, reqs in kinds}
    out["numpy_brute_us"] = brute_us["realistic"]
    out["numpy_brute_us_random"] = brute_us["random"]
    out["ckdtree_us"] = tree_us["realistic"]
    out["ckdtree_us_random"] = tree_us["random"]
    out["ckdtree_build_s"] = tree_build

    reference: dict = {}
    rows = []
    for backend, kernel in backends:
        label = backend if backend == "brute" else f"{backend}/{kernel}"
        t0 = time.perf_counter()
        for reqs in (realistic[:3], random[:3]):  # build structures and compile before timing
            for r in reqs:
                search(db, r, backend, kernel=kernel)
        entry = {"build_s": time.perf_counter() - t0}
        for kind, reqs in kinds:
            # The brute backend is the reference (mismatches are counted over the queries it answered);
            # every backend stops at the budget, after at least 100 queries, except the fast ones never do.
            us, got, n = timed(lambda r: search(db, r, backend, kernel=kernel), reqs, budget_s)
            if backend == "brute":
                reference[kind] = got
            entry[f"us_{kind}"] = us
            entry[f"queries_{kind}"] = n
            bad = sum(1 for g, e in zip(got, reference[kind]) if g.frame != e.frame or abs(g.cost - e.cost) > 1e-5)
            entry[f"mismatches_{kind}"] = bad
            entry[f"checked_{kind}"] = min(len(got), len(reference[kind]))
            entry[f"evaluated_{kind}"] = float(np.median([g.evaluated for g in got]))
        entry["mismatches"] = entry["mismatches_realistic"] + entry["mismatches_random"]
        if backend == "cluster_probe":
            entry["recall_at_1"] = 1.0 - entry["mismatches"] / (entry["checked_realistic"] + entry["checked_random"])
        out["backends"][label] = entry
        rows.append((label, entry))

    # Batched: 1,000 requests over mixed subsets.
    mixed = mixed_requests(db, 1000, 2)
    best_label = None
    batched = {}
    for backend, kernel in backends:
        if backend == "brute":
            continue
        label = f"{backend}/{kernel}"
        expected_s = out["backends"][label]["us_realistic"] * len(mixed) / 1e6
        if expected_s > budget_s:
            print(f"batched {label}: skipped (≈{expected_s:.0f} s for 1,000 requests exceeds the --budget)")
            continue
        search_batch(db, mixed, backend, kernel=kernel)  # structures per subset, compile
        t0 = time.perf_counter()
        search_batch(db, mixed, backend, kernel=kernel)
        first = time.perf_counter() - t0
        repeats = 3 if first < budget_s / 3 else 1
        t0 = time.perf_counter()
        for _ in range(repeats):
            search_batch(db, mixed, backend, kernel=kernel)
        batched[label] = repeats * len(mixed) / (time.perf_counter() - t0)
    if batched:
        best_label = max(batched, key=batched.get)
        out["batched_qps"] = batched[best_label]
        out["batched_backend"] = best_label
        out["batched_qps_by_backend"] = batched
        # Exactness of the batched answers, against brute force (on as many requests as the budget allows).
        brute_s = out["backends"]["brute"]["us_realistic"] / 1e6
        check = mixed[: max(100, min(len(mixed), int(budget_s / max(brute_s, 1e-9))))]
        ref_batch = search_batch(db, check, "brute")
        b, k = best_label.split("/")
        got = search_batch(db, check, b, kernel=k)
        out["batched_mismatches"] = sum(1 for g, e in zip(got, ref_batch) if g.frame != e.frame or abs(g.cost - e.cost) > 1e-5)
        out["batched_checked"] = len(check)

    # Report.
    print(f"peers over {len(cand.frames)} candidate frames: numpy brute {brute_us['realistic']:.0f} µs "
          f"(random {brute_us['random']:.0f}), cKDTree {tree_us['realistic']:.0f} µs (random {tree_us['random']:.0f}; "
          f"build {tree_build:.2f} s)")
    print(f"{'backend':<22}{'µs real':>10}{'µs rand':>10}{'×brute':>9}{'×kdtree':>9}{'eval real':>11}{'eval rand':>11}"
          f"{'mismatch':>10}{'queries':>9}")
    for label, e in rows:
        print(f"{label:<22}{e['us_realistic']:>10.1f}{e['us_random']:>10.1f}"
              f"{brute_us['realistic'] / e['us_realistic']:>9.1f}{tree_us['realistic'] / e['us_realistic']:>9.1f}"
              f"{e['evaluated_realistic']:>11.0f}{e['evaluated_random']:>11.0f}{e['mismatches']:>10d}"
              f"{min(e['queries_realistic'], e['queries_random']):>9d}"
              + (f"   recall@1 {e['recall_at_1']:.3f}" if "recall_at_1" in e else ""))
    for label, qps in batched.items():
        print(f"batched {label:<14}{qps:>12.0f} queries/s (1,000 mixed-subset requests)")
    exact = {k: v for k, v in out["backends"].items() if not k.startswith("cluster_probe")}
    best = min(exact, key=lambda k: exact[k]["us_realistic"])
    out["best_exact"] = best
    print(f"best exact: {best}: {brute_us['realistic'] / exact[best]['us_realistic']:.1f}× numpy brute, "
          f"{tree_us['realistic'] / exact[best]['us_realistic']:.1f}× cKDTree on realistic queries")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this JSON file")
    parser.add_argument("--queries", type=int, default=1000, help="queries per kind (median over them)")
    parser.add_argument("--only", default="real,lafan1,synthetic_1m", help="comma-separated databases to run")
    parser.add_argument("--store", action="append", default=[], metavar="NAME=PATH",
                        help="use a prebuilt database store (.npz) for real/lafan1 instead of building it")
    parser.add_argument("--budget", type=float, default=30.0,
                        help="seconds one slow backend/peer may spend per query kind before its median is taken "
                             "over fewer queries (at least 100; the best backends always run them all)")
    parser.add_argument("--cluster-max-frames", type=int, default=200_000,
                        help="skip the cluster backends on databases larger than this (k-means build time)")
    parser.add_argument("--synthetic-frames", type=int, default=1_000_000, help="size of the synthetic database")
    args = parser.parse_args(argv)
    kernels = ["numpy"] + (["numba"] if numba_available() else [])
    backends = [("brute", "numpy")] + [(b, k) for b in ("aabb", "bvh", "cluster", "cluster_probe") for k in kernels]
    print(f"kernels: {', '.join(kernels)}; {os.cpu_count()} CPUs")
    stores = {}
    for item in args.store:
        key, _, path = item.partition("=")
        if key not in MANIFESTS or not path:
            parser.error(f"--store wants NAME=PATH with NAME in {', '.join(MANIFESTS)}, got {item!r}")
        stores[key] = Path(path)
    report = {}
    for name in args.only.split(","):
        name = name.strip()
        if name in MANIFESTS:
            db = load_real(name, stores.get(name))
        elif name == "synthetic_1m":
            t0 = time.perf_counter()
            db = synthetic_database(args.synthetic_frames)
            print(f"[{name}] generated {db.num_frames} frames in {time.perf_counter() - t0:.1f} s")
        else:
            parser.error(f"unknown database {name!r}")
        if db is None:
            report[name] = {"skipped": True}
            continue
        chosen = backends
        if db.num_frames > args.cluster_max_frames:
            # k-means with one cluster per 64 frames over a million frames takes far longer than the benchmark.
            chosen = [(b, k) for b, k in backends if not b.startswith("cluster")]
            print(f"[{name}] cluster backends skipped: {db.num_frames} frames > --cluster-max-frames "
                  f"{args.cluster_max_frames} (database k-means build time)")
        report[name] = bench_database(name, db, args.queries, chosen, args.budget)
        # Plain backend names at the database level carry the fastest kernel's figures (its name in "kernel");
        # "backends" keeps every backend/kernel pair.
        for label, entry in report[name]["backends"].items():
            backend, _, kernel = label.partition("/")
            best = report[name].get(backend)
            if best is None or entry["us_realistic"] < best["us_realistic"]:
                report[name][backend] = {**entry, "kernel": kernel or "numpy"}
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
