"""Per-update cost of graph characters (the product path) on the real database, against the bare character
and the previous design, measured in the same run.

    python benchmarks/graph_character.py [--base-ref eb4b4bf | --base-dir DIR | --no-base] [--rounds 2]
                                         [--fps 60] [--json OUT] [--profile]

Each design runs in its own subprocess (rounds interleaved: current, previous, current, previous, …):
`Engine.load` of `graphs/character.yaml` (timed: `load_s`) and of `graphs/locomotion.yaml`, then a fresh
`engine.spawn()` per shipped scenario (`graphs/scenarios/*.yaml`, montage ones included; each graph runs
the scenarios its variables accept) timed on every update from the very first one (nothing is excluded:
a hitch on the first update or on the first entry into a state counts). After loading, the worker calls
`gc.collect(); gc.freeze()` (`--no-freeze-gc`: not), as a game does after loading a level, so that the
collector's full passes over the loaded objects do not stall updates; both designs get the same. The bare `Character` of the same
process runs the random-stick scenario with the same settings (120 warm-up frames, as
`benchmarks/character.py`). The previous design is the code of `--base-ref` (default: the commit before
issue 14's work), unpacked with `git archive` into `$TMPDIR/statematch-base-<commit>` (kept, so its
compiled kernels are cached from run to run) and imported from there.

Figures: mean / p99 / max µs per update over all scenarios, load time, the bare character's mean, the
ratios graph / bare and current / previous, and the hitch check `max_us <= 5 x p99_us` (issue 14); the same
figures in this thread's CPU time (`cpu_*`), which the other processes of a shared machine do not inflate.
`--json OUT` writes `mean_us`, `p99_us`, `max_us`, `load_s`, `bare_mean_us`, the ratios and per-design,
per-scenario figures. `--profile` prints the cProfile top functions of the current design instead.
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


def worker(repo_graphs: Path, fps: float, freeze_gc: bool = True) -> dict:
    """Time the graph characters and the bare character of whatever `engine` is importable."""
    import numpy as np

    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.runtime.character import Character
    from engine.runtime.engine import Engine

    clock = time.perf_counter
    cpu_clock = time.thread_time_ns  # this thread's CPU time: what the update costs, less the shared machine's stalls
    all_cpu: list[np.ndarray] = []
    scenarios = sorted((repo_graphs / "scenarios").glob("*.yaml"))
    per_scenario: dict[str, dict] = {}
    all_times: list[np.ndarray] = []
    load_s: dict[str, float] = {}
    engines = {}
    for name in GRAPHS:
        start = clock()
        engines[name] = Engine.load(repo_graphs / name)
        load_s[name] = clock() - start
    if freeze_gc:
        # As a game does after loading a level: the loaded objects leave the cyclic collector's scans, whose
        # full passes over them otherwise stall an update now and then (30-80 ms CPU measured on Bandai).
        gc.collect()
        gc.freeze()
    for name, engine in engines.items():
        for path in scenarios:
            script = ScriptedInput(load_scenario(path))
            if not _accepts(script, engine.graph):
                continue
            frames = _scenario_inputs(script, engine.graph.variables, fps)
            hero = engine.spawn()
            times = np.empty(len(frames))
            cpu = np.empty(len(frames))
            for i, (dt, inputs) in enumerate(frames):
                c0 = cpu_clock()
                t0 = clock()
                hero.update(dt, inputs)
                times[i] = clock() - t0
                cpu[i] = cpu_clock() - c0
            times *= 1e6
            cpu *= 1e-3
            all_times.append(times)
            all_cpu.append(cpu)
            per_scenario[f"{Path(name).stem}/{path.stem}"] = {
                "mean_us": float(times.mean()), "p99_us": float(np.percentile(times, 99)),
                "max_us": float(times.max()), "argmax": int(times.argmax()), "frames": len(times)}
    t = np.concatenate(all_times)
    ct = np.concatenate(all_cpu)
    # The bare character: random stick, the same settings, as benchmarks/character.py.
    engine = engines[GRAPHS[0]]
    script = ScriptedInput(load_scenario(repo_graphs / "scenarios" / "random_60s.yaml"))
    inputs = [script.at(((i + 0.5) / fps) % script.duration).inputs for i in range(int(30 * fps) + 120)]
    bare = Character(engine.db, settings=engine.settings)
    for item in inputs[:120]:
        bare.update(1 / fps, item)
    bt = np.empty(len(inputs) - 120)
    bc = np.empty(len(inputs) - 120)
    for i, item in enumerate(inputs[120:]):
        c0 = cpu_clock()
        t0 = clock()
        bare.update(1 / fps, item)
        bt[i] = clock() - t0
        bc[i] = cpu_clock() - c0
    bt *= 1e6
    bc *= 1e-3
    import engine as _engine
    return {"engine_file": _engine.__file__, "mean_us": float(t.mean()), "p99_us": float(np.percentile(t, 99)), "max_us": float(t.max()),
            "cpu_mean_us": float(ct.mean()), "cpu_p99_us": float(np.percentile(ct, 99)), "cpu_max_us": float(ct.max()),
            "updates": int(len(t)), "load_s": load_s[GRAPHS[0]], "load_s_per_graph": load_s,
            "bare_mean_us": float(bt.mean()), "bare_cpu_mean_us": float(bc.mean()), "bare_p99_us": float(np.percentile(bt, 99)),
            "bare_max_us": float(bt.max()), "frames": int(engine.db.num_frames), "scenarios": per_scenario}


def _run_design(code_root: Path, fps: float, freeze_gc: bool) -> dict:
    """One design's figures, from a fresh subprocess importing `engine` from `code_root`."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.json"
        env = dict(os.environ, PYTHONPATH=str(code_root))
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(code_root), "--out", str(out),
               "--fps", str(fps)] + ([] if freeze_gc else ["--no-freeze-gc"])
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


def _profile(fps: float) -> None:
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    worker(REPO / "graphs", fps)
    profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(30)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fps", type=float, default=60.0, help="update rate of the scenarios")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved runs per design; the lowest mean counts")
    parser.add_argument("--base-ref", default=DEFAULT_BASE_REF, help="git ref of the previous design")
    parser.add_argument("--base-dir", default=None, help="a folder holding the previous design's code instead")
    parser.add_argument("--no-base", action="store_true", help="skip the previous design")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the current design only")
    parser.add_argument("--no-freeze-gc", action="store_true", help="leave the garbage collector as it is after load")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.worker:
        sys.path.insert(0, args.worker)
        result = worker(REPO / "graphs", args.fps, not args.no_freeze_gc)
        Path(args.out).write_text(json.dumps(result), encoding="utf-8")
        return 0
    if args.profile:
        sys.path.insert(0, str(REPO))
        _profile(args.fps)
        return 0

    base = _base_dir(args)
    runs: dict[str, list[dict]] = {"current": [], "previous": []}
    for _ in range(args.rounds):
        runs["current"].append(_run_design(REPO, args.fps, not args.no_freeze_gc))
        if base is not None:
            runs["previous"].append(_run_design(base, args.fps, not args.no_freeze_gc))
    best = {k: min(v, key=lambda r: r["mean_us"]) for k, v in runs.items() if v}
    cur = best["current"]
    print(f"graph characters on {cur['frames']} frames, {cur['updates']} updates at {args.fps:g} Hz per design")
    print(f"{'design':<10}{'mean µs':>10}{'p99 µs':>10}{'max µs':>11}{'load s':>9}{'bare µs':>10}{'graph/bare':>12}")
    for name, r in best.items():
        print(f"{name:<10}{r['mean_us']:>10.1f}{r['p99_us']:>10.1f}{r['max_us']:>11.1f}{r['load_s']:>9.2f}"
              f"{r['bare_mean_us']:>10.1f}{r['mean_us'] / r['bare_mean_us']:>11.2f}x")
    out = {"mean_us": cur["mean_us"], "p99_us": cur["p99_us"], "max_us": cur["max_us"], "load_s": cur["load_s"],
           "cpu_mean_us": cur["cpu_mean_us"], "cpu_p99_us": cur["cpu_p99_us"], "cpu_max_us": cur["cpu_max_us"],
           "bare_mean_us": cur["bare_mean_us"], "graph_over_bare": cur["mean_us"] / cur["bare_mean_us"],
           "max_over_p99": cur["max_us"] / cur["p99_us"],
           "cpu_graph_over_bare": cur["cpu_mean_us"] / cur["bare_cpu_mean_us"],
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
    for name, s in sorted(cur["scenarios"].items()):
        print(f"  {name:<32}{s['mean_us']:>9.1f}{s['p99_us']:>9.1f}{s['max_us']:>10.1f}  (max at update {s['argmax']})")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
