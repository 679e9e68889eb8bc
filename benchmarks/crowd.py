"""Crowd cost per character: `engine.spawn_crowd(n).update(dt, inputs)` for n = 1 … 10,000 graph characters
on the real database, against one graph character of the same run.

    python benchmarks/crowd.py [--graph graphs/character.yaml] [--sizes 1,100,1000,10000]
                               [--lod-sizes 1000] [--character-updates 20000] [--columns] [--clock cpu]
                               [--json OUT]

Every character gets its own input: the random-stick scenario at its own time offset (seeded), so the
characters walk, run, stop and turn on different frames. Each crowd size runs `--character-updates / n`
frames (at least 5) after one frame timed apart (`first_update_ms`, the first update after `spawn_crowd`:
everyone searches; `spawn_crowd_s` is the spawn, which loads the crowd's compiled kernels) and
`--warmup-frames` untimed ones (the frames just after the start, when every machine still ticks in full
and the characters leave their first clips together, are not a crowd's steady cost; their largest is
`warmup_max_frame_ms`); the figure
is the wall time of `crowd.update(dt, inputs)` (what a game calls per frame: n input mappings in, the
crowd's outputs back — a CrowdOutputs whose FrameOutputs are made on first read, its `.frame` the arrays)
divided by n (`p99_frame_ms` / `max_frame_ms`: over the timed frames — no hitch is a first update and a
largest update under 5x that p99); reading every FrameOutput of a frame is timed apart (`frame_outputs_us`, per character);
`parked_fraction`: the share of character-frames that ended parked (steady, no Python per character:
`engine.runtime.crowd_park`).
The single graph character runs character 0's input: 600 frames first, then 300 just before and 300 just
after each crowd size, and each size's ratio is against those two (load drifting on a shared machine
skews it less); where a crowd frame's time goes (`breakdown_us`, per character: the compiled `pre_search`
and `post_search` kernels, the batched search, the machine ticks (Python per character, quiet or full:
`engine.graph.batch_tick`; also `machine_tick_us`) and the rest of `crowd.update`'s Python) is timed on
further frames, each stage with a wrapper. One process, one core (numba's threads are not used: crowd
groups stay below the parallel threshold of `search_batch`). Goal (issue 14): per character at 1,000
≥ 20x cheaper than one graph character. `--json OUT` writes `{"per_character_us": {"1": …, …}, "single_graph_character_us": …}`.

The headline (`per_character_us`, `vs single`) is full quality: the level of detail off (importance 1, the
motion exactly N separate characters'). Each of `--lod-sizes` is run again with the level of detail on
(`lod_per_character_us`, `lod_single_over_per_character`): importance 1 for every 10th character, 0.5 for
three in ten and 0.25 for the rest (a crowd seen from one camera: few near, most far) — searches 1x / 2x /
4x less often on the regular interval and the pose evaluated every 1st / 2nd / 4th frame
(`engine.runtime.crowd`'s module docstring), timed after the headline run of its size. A garbage collection
runs before each timed run, so no crowd's freed objects are collected inside another run's timing.

`--columns` gives the crowd its inputs as columns (`{"stick": (n, 2) array, "gait": [n names]}`, the same
values) instead of n mappings; `--clock cpu` times with the process's CPU time instead of the wall clock
(for a shared machine, where other processes' load skews wall times; both the crowd and the single
character are timed with the same clock). The JSON records `input_form` and `clock`.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def crowd_inputs(script, n: int, frame: int, fps: float, shifts: np.ndarray) -> list[dict]:
    """Character i's input at crowd frame `frame`: the random-stick scenario shifted by shifts[i] seconds."""
    out = []
    for i in range(n):
        now = (frame / fps + shifts[i]) % script.duration
        x = script.at(now).inputs
        out.append({"stick": x.stick, "gait": x.gait} if isinstance(x.gait, str) else {"stick": x.stick})
    return out


def as_columns(rows: list[dict]) -> dict:
    """A frame's n input mappings as columns (the same values): an (n, 2) `stick` array, a `gait` list."""
    out: dict = {"stick": np.array([r["stick"] for r in rows], dtype=np.float64)}
    if all("gait" in r for r in rows):  # (a gait for every character or none)
        out["gait"] = [r.get("gait") for r in rows]
    return out


def lod_importance(n: int) -> np.ndarray:
    """The level-of-detail run's importance: 1 for every 10th character, 0.5 for 3 in 10, else 0.25."""
    k = np.arange(n) % 10
    return np.where(k == 0, 1.0, np.where(k <= 3, 0.5, 0.25))


def _profile(crowd, dt: float, inputs: list, n: int, top: int) -> str:
    """Where a crowd frame's time goes: cProfile's top functions by own time, as µs per character update."""
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    for item in inputs:
        crowd.update(dt, item)
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    updates = len(inputs) * n
    rows = sorted(stats.items(), key=lambda kv: -kv[1][2])[:top]
    lines = [f"profile of {len(inputs)} frames of {n} characters (µs per character update, under cProfile):",
             f"{'own':>8}{'cumulative':>12}  function"]
    for (file, line, name), (_, _, own, cumulative, _) in rows:
        where = f"{Path(file).parent.name}/{Path(file).name}:{line}" if line else file
        lines.append(f"{own / updates * 1e6:>8.1f}{cumulative / updates * 1e6:>12.1f}  {name} ({where})")
    return "\n".join(lines)


STAGES = ("pre_search", "search", "post_search", "machine ticks", "rest")


def _breakdown(crowd, dt: float, inputs: list, clock) -> dict[str, float]:
    """µs per crowd frame in each stage, over further frames timed with wrappers: the compiled `pre_search`
    and `post_search` kernels (`engine.runtime.crowd_kernels`), the batched search (`search_arrays` for the
    kernels' characters, `search_batch` for those on their own path), the
    characters' machine ticks (`crowd._quiet`'s `steady_ticks` (the steady machines of a frame at once),
    `steady_tick`, `quiet_tick`, `full_tick` and `tick` where it has them: Python per character, quiet or
    full), and the rest of `crowd.update` (its Python: inputs, requests, events, parking, outputs)."""
    import engine.search as search
    import engine.search.arrays as search_arrays
    from engine.runtime import crowd_kernels as ck

    spent = dict.fromkeys(STAGES, 0.0)

    def timed(inner, key):
        def wrapper(*args, **kwargs):
            start = clock()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[key] += clock() - start
        return wrapper
    ticker = crowd._quiet
    names = [name for name in ("steady_ticks", "steady_tick", "quiet_tick", "full_tick", "tick") if hasattr(ticker, name)]
    modules = [(ck, "pre_search", "pre_search"), (ck, "post_search", "post_search"),
               (search, "search_batch", "search"), (search_arrays, "search_arrays", "search")]
    originals = [getattr(owner, name) for owner, name, _ in modules]
    for owner, name, key in modules:
        setattr(owner, name, timed(getattr(owner, name), key))
    for name in names:
        setattr(ticker, name, timed(getattr(ticker, name), "machine ticks"))
    try:
        start = clock()
        for item in inputs:
            crowd.update(dt, item)
        total = clock() - start
    finally:
        for (owner, name, _), inner in zip(modules, originals):
            setattr(owner, name, inner)
        for name in names:
            delattr(ticker, name)
    spent["rest"] = total - sum(spent.values())
    return {key: value / len(inputs) * 1e6 for key, value in spent.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", default=str(REPO / "graphs" / "character.yaml"), help="gameplay graph")
    parser.add_argument("--database", default=None,
                        help="a store (.npz) to use instead of the graph's database (skips building it)")
    parser.add_argument("--sizes", default="1,100,1000,10000", help="crowd sizes, comma separated")
    parser.add_argument("--lod-sizes", default="1000",
                        help="crowd sizes also run with the level of detail on (comma separated; empty: none)")
    parser.add_argument("--character-updates", type=int, default=20000, help="character updates timed per size")
    parser.add_argument("--fps", type=float, default=60.0, help="update rate")
    parser.add_argument("--warmup-frames", type=int, default=5,
                        help="untimed crowd frames after the first update, before the timed ones")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--columns", action="store_true",
                        help="give the crowd its inputs as columns (an (n, 2) stick array, a gait list) not n mappings")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="time with the wall clock or the process's CPU time (steadier on a shared machine)")
    parser.add_argument("--profile", type=int, default=0,
                        help="also profile the largest crowd's frames (cProfile) and print this many top costs")
    args = parser.parse_args(argv)

    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.runtime.engine import Engine

    start = time.perf_counter()
    engine = Engine.load(args.graph, database=args.database)
    load_s = time.perf_counter() - start
    script = ScriptedInput(load_scenario(REPO / "graphs" / "scenarios" / "random_60s.yaml"))
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    lod_sizes = [int(s) for s in args.lod_sizes.split(",") if s.strip() and int(s) in sizes]
    shifts = np.random.default_rng(0).uniform(0.0, script.duration, max(sizes))
    dt = 1.0 / args.fps
    clock = time.perf_counter if args.clock == "wall" else time.process_time

    hero = engine.spawn()
    single_inputs = [crowd_inputs(script, 1, k, args.fps, shifts)[0] for k in range(3600)]
    hero.update(dt, single_inputs[0])
    hero_frame = [1]

    def time_single(frames: int = 300) -> float:
        """µs per update of one graph character going on through character 0's input."""
        items = [single_inputs[(hero_frame[0] + k) % len(single_inputs)] for k in range(frames)]
        hero_frame[0] += frames
        start = clock()
        for item in items:
            hero.update(dt, item)
        return (clock() - start) / frames * 1e6

    singles: list[float] = [time_single(600)]
    per_character: dict[str, float] = {}
    ratio: dict[str, float] = {}
    searched: dict[str, float] = {}
    parked: dict[str, float] = {}
    made: dict[str, float] = {}
    ticks: dict[str, float] = {}
    breakdown: dict[str, dict[str, float]] = {}
    spawn_s: dict[str, float] = {}
    first_ms: dict[str, float] = {}
    warm_ms: dict[str, float] = {}
    p99_ms: dict[str, float] = {}
    max_ms: dict[str, float] = {}
    lod_us: dict[str, float] = {}
    lod_ratio: dict[str, float] = {}
    lod_searched: dict[str, float] = {}
    for n in sizes:
        frames = max(5, args.character_updates // n)
        warm = max(0, args.warmup_frames)
        inputs = [crowd_inputs(script, n, k, args.fps, shifts) for k in range(2 * frames + 1 + warm)]
        if args.columns:
            inputs = [as_columns(rows) for rows in inputs]
        start = clock()
        crowd = engine.spawn_crowd(n)
        spawn_s[str(n)] = clock() - start
        start = clock()
        crowd.update(dt, inputs[0])
        first_ms[str(n)] = (clock() - start) * 1e3
        warm_ms[str(n)] = 0.0
        for k in range(1, warm + 1):  # (only their largest kept: a hitch there still shows)
            t0 = clock()
            crowd.update(dt, inputs[k])
            warm_ms[str(n)] = max(warm_ms[str(n)], (clock() - t0) * 1e3)
        gc.collect()
        before = time_single()
        searches = 0
        resting = 0
        took = np.zeros(frames)
        start = clock()
        for k in range(warm + 1, warm + frames + 1):
            t0 = clock()
            outs = crowd.update(dt, inputs[k])
            took[k - warm - 1] = clock() - t0
            searches += int(outs.frame.searched.sum())
            resting += int(crowd._park.parked.sum())  # (an array read: wakes no one)
        per_character[str(n)] = (clock() - start) / (frames * n) * 1e6
        p99_ms[str(n)] = float(np.percentile(took, 99)) * 1e3
        max_ms[str(n)] = float(took.max()) * 1e3
        after = time_single()
        singles += [before, after]
        ratio[str(n)] = 0.5 * (before + after) / per_character[str(n)]
        searched[str(n)] = searches / (frames * n)
        parked[str(n)] = resting / (frames * n)
        start = clock()
        for _ in outs:
            pass
        made[str(n)] = (clock() - start) / n * 1e6
        stages = _breakdown(crowd, dt, inputs[warm + frames + 1:], clock)
        breakdown[str(n)] = {key: value / n for key, value in stages.items()}
        ticks[str(n)] = breakdown[str(n)]["machine ticks"]
        if args.profile and n == max(sizes):
            profile = _profile(crowd, dt, inputs[warm + frames + 1:], n, args.profile)
        del crowd
        gc.collect()  # (the last crowd's objects freed now, not in a collection timed in the next run)
        if n in lod_sizes:  # the level of detail on, the same inputs, timed after the headline
            crowd = engine.spawn_crowd(n, importance=lod_importance(n))
            for k in range(warm + 1):
                crowd.update(dt, inputs[k])
            gc.collect()
            before = time_single()
            searches = 0
            start = clock()
            for k in range(warm + 1, warm + frames + 1):
                searches += int(crowd.update(dt, inputs[k]).frame.searched.sum())
            lod_us[str(n)] = (clock() - start) / (frames * n) * 1e6
            after = time_single()
            singles += [before, after]
            lod_ratio[str(n)] = 0.5 * (before + after) / lod_us[str(n)]
            lod_searched[str(n)] = searches / (frames * n)
            del crowd
            gc.collect()
    single_us = float(np.mean(singles))
    print(f"crowds of graph characters ({Path(args.graph).name}) on {engine.db.num_frames} frames at {args.fps:g} Hz")
    print(f"one graph character: {single_us:.1f} µs/update (mean of {len(singles)} runs, "
          f"{min(singles):.0f}-{max(singles):.0f}; each crowd size is compared with the runs just before and after it)")
    print(f"{'n':>7}{'µs/character':>15}{'crowd frame ms':>16}{'vs single':>11}{'searching':>11}{'parked':>8}"
          f"{'+FrameOutputs µs':>18}{'of it ticks µs':>16}{'spawn s':>9}{'first ms':>10}{'p99 ms':>9}{'max ms':>9}")
    for n in sizes:
        us = per_character[str(n)]
        print(f"{n:>7}{us:>15.1f}{us * n / 1000:>16.2f}{ratio[str(n)]:>10.2f}x{searched[str(n)]:>10.0%}{parked[str(n)]:>8.0%}"
              f"{made[str(n)]:>18.1f}{ticks[str(n)]:>16.1f}{spawn_s[str(n)]:>9.2f}{first_ms[str(n)]:>10.2f}"
              f"{p99_ms[str(n)]:>9.2f}{max_ms[str(n)]:>9.2f}")
    print("where a crowd frame's time goes, µs per character (further frames, each stage timed with a wrapper):")
    print(f"{'n':>7}" + "".join(f"{key:>15}" for key in STAGES))
    for n in sizes:
        print(f"{n:>7}" + "".join(f"{breakdown[str(n)][key]:>15.2f}" for key in STAGES))
    for n in lod_sizes:
        print(f"level of detail on (importance 1 / 0.5 / 0.25 for 10 / 30 / 60 % of the crowd), n = {n}: "
              f"{lod_us[str(n)]:.1f} µs/character, {lod_ratio[str(n)]:.2f}x vs single, "
              f"{lod_searched[str(n)]:.0%} searching (full quality above: {ratio[str(n)]:.2f}x)")
    if args.profile:
        print(profile)
    if args.json:
        Path(args.json).write_text(json.dumps({
            "per_character_us": per_character, "single_graph_character_us": single_us,
            "single_runs_us": singles, "single_over_per_character": ratio,
            "searching_fraction": searched, "parked_fraction": parked, "frame_outputs_us": made, "machine_tick_us": ticks,
            "breakdown_us": breakdown,
            "spawn_crowd_s": spawn_s, "first_update_ms": first_ms, "warmup_max_frame_ms": warm_ms,
            "warmup_frames": args.warmup_frames, "p99_frame_ms": p99_ms, "max_frame_ms": max_ms,
            "load_s": load_s, "lod_per_character_us": lod_us, "lod_single_over_per_character": lod_ratio,
            "lod_searching_fraction": lod_searched,
            "frames": engine.db.num_frames, "input_form": "columns" if args.columns else "mappings",
            "clock": args.clock}, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
