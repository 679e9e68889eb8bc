"""Per-update cost of graph characters (the product path) on the real database, against the bare character
and the previous design, measured in the same run.

    python benchmarks/graph_character.py [--base-dir BASE | --base-ref REF | --no-base] [--rounds 2]
                                         [--database STORE.npz] [--fps 60] [--json OUT] [--profile]

Each design runs in its own subprocess (rounds interleaved: current, previous, current, previous, …):
`Engine.load` of `graphs/character.yaml` (timed: `load_s`) and of `graphs/locomotion.yaml`, then per
shipped scenario (`graphs/scenarios/*.yaml`, montage ones included; each graph runs the scenarios its
variables accept) a fresh `engine.spawn()` and, on the same frames right after it, a fresh bare
`Character` of the same engine (its database, its settings, the default policy; the inputs it
understands), both timed on every update from the very first one (nothing is excluded: a hitch on the
first update or on the first entry into a state counts). So the graph and bare rows are like for like:
the same store, the same inputs, the same process and collector state. `--database STORE.npz` makes both
designs load that store (e.g. `stores/bandai.npz`) instead of building from the graphs' manifest.
After loading, the worker calls `gc.collect(); gc.freeze()` (`--no-freeze-gc`: not), as a game does after
loading a level, so that the collector's full passes over the loaded objects do not stall updates; both
designs and both rows get the same. The previous design is the code of `--base-dir` (e.g. a worktree of
the commit before the change) or of `--base-ref`, unpacked with `git archive` into
`$TMPDIR/statematch-base-<commit>` (kept, so its compiled kernels are cached from run to run); it runs
this tree's graphs and scenarios.

Figures: mean / p99 / max µs per update over all scenarios, load time, the bare character's mean and p99,
the ratios graph / bare and current / previous, the largest first update and spawn, and the hitch check
`max_us <= 5 x p99_us` (issue 14); the same figures in this thread's CPU time (`cpu_*`), which the other
processes of a shared machine do not inflate. `--json OUT` writes `mean_us`, `p99_us`, `max_us`, `load_s`,
`bare_mean_us`, the ratios and per-design, per-scenario figures. `--profile` prints the cProfile top
functions of the current design instead.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GRAPHS = ("character.yaml", "locomotion.yaml")
DEFAULT_BASE_REF = "eb4b4bf"
HITCH_FACTOR = 5.0


# -- the worker: runs inside one design's code -----------------------------------------------------
def _scenario_inputs(script, variables, fps: float) -> list[tuple[float, dict]]:
    """(dt, inputs) per frame, as `engine.eval.runner.run_graph` builds them (kept here so that both
    designs get exactly the same inputs)."""
    import dataclasses

    frames = int(round(script.duration * fps))
    dt = 1.0 / fps
    out = []
    for k in range(frames):
        now = k * dt
        sample = script.at(now + 0.5 * dt)
        inputs = {}
        for f in dataclasses.fields(sample.inputs):
            value = getattr(sample.inputs, f.name)
            if f.name in variables and value is None:
                continue
            inputs[f.name] = value
        inputs.update(sample.variables)
        for name in script.triggers_between(now, now + dt):
            inputs[name] = True
        out.append((dt, inputs))
    return out


def _accepts(script, graph) -> bool:
    from engine.eval.scenario import check_against_graph

    try:
        check_against_graph(script.scenario, graph.variables, "graph")
    except Exception:  # a scenario for another graph (e.g. triggers this one does not declare)
        return False
    return True


def _timed(update, frames, clock, cpu_clock):
    """Wall and thread-CPU µs of `update(dt, inputs)` over the frames, from the very first one."""
    import numpy as np

    wall = np.empty(len(frames))
    cpu = np.empty(len(frames))
    for i, (dt, inputs) in enumerate(frames):
        c0 = cpu_clock()
        t0 = clock()
        update(dt, inputs)
        wall[i] = clock() - t0
        cpu[i] = cpu_clock() - c0
    return wall * 1e6, cpu * 1e-3


def _figures(wall, cpu) -> dict:
    import numpy as np

    return {"mean_us": float(wall.mean()), "p99_us": float(np.percentile(wall, 99)), "max_us": float(wall.max()),
            "cpu_mean_us": float(cpu.mean()), "cpu_p99_us": float(np.percentile(cpu, 99)),
            "cpu_max_us": float(cpu.max())}


def worker(repo_graphs: Path, fps: float, freeze_gc: bool = True, database: str | None = None) -> dict:
    """Time the graph characters and the bare character of whatever `engine` is importable.

    Like for like: per scenario a graph character and a bare `Character` (default policy, the engine's
    settings and database) run the same frames one after the other, each freshly made and timed from its
    first update, in the same process and collector state; the bare one gets the inputs it understands."""
    import dataclasses

    import numpy as np

    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.runtime.character import Character
    from engine.runtime.engine import Engine
    from engine.runtime.intent import Inputs

    clock = time.perf_counter
    cpu_clock = time.thread_time_ns  # this thread's CPU time: what the update costs, less the shared machine's stalls
    own = frozenset(f.name for f in dataclasses.fields(Inputs))
    scenarios = sorted((repo_graphs / "scenarios").glob("*.yaml"))
    per_scenario: dict[str, dict] = {}
    graph_t: list = []
    graph_c: list = []
    bare_t: list = []
    bare_c: list = []
    load_s: dict[str, float] = {}
    engines = {}
    for name in GRAPHS:
        start = clock()
        engines[name] = Engine.load(repo_graphs / name, database=database)
        load_s[name] = clock() - start
    if freeze_gc:
        # As a game does after loading a level: the loaded objects leave the cyclic collector's scans, whose
        # full passes over them otherwise stall an update now and then (30-80 ms CPU measured on Bandai).
        gc.collect()
        gc.freeze()
    firsts: list[float] = []
    for name, engine in engines.items():
        for path in scenarios:
            script = ScriptedInput(load_scenario(path))
            if not _accepts(script, engine.graph):
                continue
            frames = _scenario_inputs(script, engine.graph.variables, fps)
            bare_frames = [(dt, {k: v for k, v in inputs.items() if k in own}) for dt, inputs in frames]
            start = clock()
            hero = engine.spawn()
            spawn_us = (clock() - start) * 1e6
            wall, cpu = _timed(hero.update, frames, clock, cpu_clock)
            bare = Character(engine.db, settings=engine.settings)
            bwall, bcpu = _timed(bare.update, bare_frames, clock, cpu_clock)
            graph_t.append(wall)
            graph_c.append(cpu)
            bare_t.append(bwall)
            bare_c.append(bcpu)
            firsts.append(float(wall[0]))
            per_scenario[f"{Path(name).stem}/{path.stem}"] = {
                **_figures(wall, cpu), "argmax": int(wall.argmax()), "first_us": float(wall[0]), "first_cpu_us": float(cpu[0]),
                "spawn_us": spawn_us, "frames": len(wall), "bare_mean_us": float(bwall.mean()),
                "bare_cpu_mean_us": float(bcpu.mean())}
    graph = _figures(np.concatenate(graph_t), np.concatenate(graph_c))
    bare = _figures(np.concatenate(bare_t), np.concatenate(bare_c))
    engine = engines[GRAPHS[0]]
    import engine as _engine
    return {"engine_file": _engine.__file__, **graph, "updates": int(sum(len(t) for t in graph_t)),
            "load_s": load_s[GRAPHS[0]], "load_s_per_graph": load_s, "largest_first_us": max(firsts),
            "largest_first_cpu_us": max(s["first_cpu_us"] for s in per_scenario.values()),
            "largest_spawn_us": max(s["spawn_us"] for s in per_scenario.values()),
            **{f"bare_{k}": v for k, v in bare.items()},
            "frames": int(engine.db.num_frames), "scenarios": per_scenario}


def _run_design(code_root: Path, fps: float, freeze_gc: bool, database: str | None) -> dict:
    """One design's figures, from a fresh subprocess importing `engine` from `code_root`."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.json"
        env = dict(os.environ, PYTHONPATH=str(code_root))
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(code_root), "--out", str(out),
               "--fps", str(fps)] + ([] if freeze_gc else ["--no-freeze-gc"]) + (
                   ["--database", str(database)] if database else [])
        subprocess.run(cmd, check=True, env=env, cwd=str(code_root))
        return json.loads(out.read_text(encoding="utf-8"))


def _base_dir(args) -> Path | None:
    if args.no_base:
        return None
    if args.base_dir:
        return Path(args.base_dir)
    # A stable folder per commit, so that its numba cache (written beside its sources) lasts from run to
    # run: the previous design is timed with its kernels compiled, as a user would run it.
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", args.base_ref], check=True, capture_output=True,
                            text=True).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"statematch-base-{commit[:12]}"
    if not (folder / "engine" / "__init__.py").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(REPO), "archive", commit], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return folder


def _profile(fps: float, database: str | None) -> None:
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    worker(REPO / "graphs", fps, database=database)
    profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(30)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fps", type=float, default=60.0, help="update rate of the scenarios")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved runs per design; the lowest mean counts")
    parser.add_argument("--base-ref", default=DEFAULT_BASE_REF, help="git ref of the previous design (without --base-dir)")
    parser.add_argument("--base-dir", default=None, help="a folder holding the previous design's code instead")
    parser.add_argument("--no-base", action="store_true", help="skip the previous design")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the current design only")
    parser.add_argument("--no-freeze-gc", action="store_true", help="leave the garbage collector as it is after load")
    parser.add_argument("--database", default=None,
                        help="a store (.npz) both designs load instead of the graphs' manifest (the same store for both)")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.worker:
        sys.path.insert(0, args.worker)
        result = worker(REPO / "graphs", args.fps, not args.no_freeze_gc, args.database)
        Path(args.out).write_text(json.dumps(result), encoding="utf-8")
        return 0
    if args.profile:
        sys.path.insert(0, str(REPO))
        _profile(args.fps, args.database)
        return 0

    base = _base_dir(args)
    runs: dict[str, list[dict]] = {"current": [], "previous": []}
    for _ in range(args.rounds):
        runs["current"].append(_run_design(REPO, args.fps, not args.no_freeze_gc, args.database))
        if base is not None:
            runs["previous"].append(_run_design(base, args.fps, not args.no_freeze_gc, args.database))
    best = {k: min(v, key=lambda r: r["mean_us"]) for k, v in runs.items() if v}
    cur = best["current"]
    print(f"graph characters on {cur['frames']} frames, {cur['updates']} updates at {args.fps:g} Hz per design")
    print(f"{'design':<10}{'':>6}{'mean µs':>10}{'p99 µs':>10}{'max µs':>11}{'bare µs':>10}{'bare p99':>10}"
          f"{'graph/bare':>12}{'load s':>9}")
    for name, r in best.items():
        for clock, pre in (("wall", ""), ("CPU", "cpu_")):
            print(f"{name:<10}{clock:>6}{r[pre + 'mean_us']:>10.1f}{r[pre + 'p99_us']:>10.1f}{r[pre + 'max_us']:>11.1f}"
                  f"{r['bare_' + pre + 'mean_us']:>10.1f}{r['bare_' + pre + 'p99_us']:>10.1f}"
                  f"{r[pre + 'mean_us'] / r['bare_' + pre + 'mean_us']:>11.2f}x{r['load_s']:>9.2f}")
    out = {"mean_us": cur["mean_us"], "p99_us": cur["p99_us"], "max_us": cur["max_us"], "load_s": cur["load_s"],
           "cpu_mean_us": cur["cpu_mean_us"], "cpu_p99_us": cur["cpu_p99_us"], "cpu_max_us": cur["cpu_max_us"],
           "bare_mean_us": cur["bare_mean_us"], "graph_over_bare": cur["mean_us"] / cur["bare_mean_us"],
           "max_over_p99": cur["max_us"] / cur["p99_us"],
           "cpu_graph_over_bare": cur["cpu_mean_us"] / cur["bare_cpu_mean_us"], "bare_cpu_mean_us": cur["bare_cpu_mean_us"],
           "largest_first_us": cur["largest_first_us"], "largest_spawn_us": cur["largest_spawn_us"],
           "largest_first_cpu_us": cur["largest_first_cpu_us"],
           "cpu_hitch_ok": bool(cur["cpu_max_us"] <= HITCH_FACTOR * cur["cpu_p99_us"]),
           "hitch_ok": bool(cur["max_us"] <= HITCH_FACTOR * cur["p99_us"]), "current": cur}
    if "previous" in best:
        prev = best["previous"]
        out.update({"previous": prev, "previous_mean_us": prev["mean_us"],
                    "previous_bare_mean_us": prev["bare_mean_us"],
                    "mean_over_previous": cur["mean_us"] / prev["mean_us"],
                    "bare_over_previous_bare": cur["bare_mean_us"] / prev["bare_mean_us"],
                    "mean_over_previous_bare": cur["mean_us"] / prev["bare_mean_us"],
                    "cpu_mean_over_previous": cur["cpu_mean_us"] / prev["cpu_mean_us"],
                    "cpu_bare_over_previous_bare": cur["bare_cpu_mean_us"] / prev["bare_cpu_mean_us"]})
        print(f"current / previous: graph mean {out['mean_over_previous']:.2f}x, "
              f"bare mean {out['bare_over_previous_bare']:.2f}x")
    print(f"CPU time per update (this thread): mean {cur['cpu_mean_us']:.1f} µs, p99 {cur['cpu_p99_us']:.1f} µs, "
          f"max {cur['cpu_max_us']:.0f} µs = {cur['cpu_max_us'] / cur['cpu_p99_us']:.1f}x p99; "
          f"graph / bare {out['cpu_graph_over_bare']:.2f}x")
    if "previous" in best:
        print(f"CPU time current / previous: graph {out['cpu_mean_over_previous']:.2f}x, "
              f"bare {out['cpu_bare_over_previous_bare']:.2f}x")
    print(f"largest update {cur['max_us']:.0f} µs = {out['max_over_p99']:.1f}x p99 "
          f"({'within' if out['hitch_ok'] else 'ABOVE'} the {HITCH_FACTOR:g}x hitch limit)")
    print(f"largest first update {cur['largest_first_us']:.0f} µs wall, {cur['largest_first_cpu_us']:.0f} µs CPU; "
          f"largest spawn {cur['largest_spawn_us']:.0f} µs wall")
    for name, s in sorted(cur["scenarios"].items()):
        print(f"  {name:<32}{s['mean_us']:>9.1f}{s['p99_us']:>9.1f}{s['max_us']:>10.1f}  (max at update {s['argmax']}; "
              f"first {s['first_us']:.0f}, spawn {s['spawn_us']:.0f}; bare {s['bare_mean_us']:.1f})")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
