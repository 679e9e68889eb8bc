"""The demo: a gameplay graph run headless through a scenario, written out with its viewer page.

By default the packaged graph (`engine/data/demo/graph.yaml`: idle / walk / run / crouch and a wave
montage) runs its packaged scenario over the cached procedural demo database. Any other graph,
database (store or manifest) and scenario go through the same path: `Engine.load` → `run_graph` →
the run directory (frames.npz, events.jsonl, metrics.json, motion.bvh) + motion.glb + index.html.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine.core.errors import ScenarioError
from engine.data import DATA_DIR

DEMO_GRAPH = DATA_DIR / "demo" / "graph.yaml"
"""The packaged demo graph."""
DEMO_SCENARIO = DATA_DIR / "demo" / "scenario.yaml"
"""The packaged scenario that drives it."""
OUTPUT_FILES = ("index.html", "motion.bvh", "motion.glb", "metrics.json", "events.jsonl", "frames.npz")
"""What a demo run writes into its output folder."""


@dataclass(frozen=True)
class DemoResult:
    """Where the run went, the files written, the metrics written to metrics.json (deterministic: same
    inputs, same file), the wall-clock timings (not written), the summary lines."""

    out: Path
    files: tuple[Path, ...]
    metrics: dict[str, Any]
    timing: dict[str, Any]
    summary: tuple[str, ...]


def _database(graph: Path, database: str | Path | None, cache: bool) -> tuple[Any, str, dict[str, Any]]:
    """The database to run against, where it came from, and whether it was cached and how long it took.

    The packaged graph without `database` gets the cached demo database; otherwise `database` (a store or
    a manifest) or, when None, the graph's own `database:` is loaded by Engine.load.
    """
    if database is None and graph.resolve() == DEMO_GRAPH.resolve():
        from engine.viz.demo_database import demo_database

        demo = demo_database(cache=cache)
        return demo.db, "packaged demo manifest", {"from_cache": demo.from_cache, "database_s": demo.seconds}
    return database, str(database) if database is not None else "the graph's database:", {}


def state_times(record: Any) -> dict[str, dict[str, float | int]]:
    """Per state, in order of first visit: seconds active and number of visits (entries)."""
    states = list(record.state)
    dt = np.diff(np.concatenate([[0.0], record.t]))
    out: dict[str, dict[str, float | int]] = {}
    previous = None
    for name, step in zip(states, dt):
        entry = out.setdefault(name, {"seconds": 0.0, "visits": 0})
        entry["seconds"] += float(step)
        if name != previous:
            entry["visits"] += 1
        previous = name
    return out


def state_path(record: Any) -> list[str]:
    """The states in the order they were active (consecutive repeats collapsed)."""
    path: list[str] = []
    for name in record.state:
        if not path or path[-1] != name:
            path.append(name)
    return path


def run_demo(out: str | Path = "demo-out", *, graph: str | Path | None = None, database: str | Path | None = None,
             scenario: str | Path | None = None, fps: float | None = None, cache: bool = True,
             title: str | None = None, learned: str | Path | None = None) -> DemoResult:
    """Run `graph` (default the packaged demo graph) through `scenario` (default the packaged one, which
    only fits the packaged graph) against `database`, and write the output folder `out`."""
    from engine.eval.runner import compute_metrics, graph_metrics, run_graph, write_run
    from engine.eval.scenario import load_scenario
    from engine.runtime.engine import Engine
    from engine.runtime.intent import IntentSettings
    from engine.runtime.settings import CharacterSettings
    from engine.viz.recorder import Recorder
    from engine.viz.viewer import write_viewer

    graph_path = Path(graph) if graph is not None else DEMO_GRAPH
    if scenario is None:
        if graph_path.resolve() != DEMO_GRAPH.resolve():
            raise ScenarioError(f"no scenario for {graph_path}: the packaged demo scenario drives the demo graph's "
                                "variables only", hint="pass --scenario, e.g. graphs/scenarios/turns_90.yaml")
        scenario = DEMO_SCENARIO
    started = time.perf_counter()
    loaded = load_scenario(scenario)
    db, source, timing = _database(graph_path, database, cache)
    db_started = time.perf_counter()
    # A store or manifest path (or None: the graph's own `database:`) is read or built by Engine.load.
    engine = Engine.load(graph_path, database=db, learned=learned)
    timing.setdefault("database_s", time.perf_counter() - db_started)
    if database is None and engine.graph.database and "from_cache" not in timing:
        source = str(Path(engine.graph.file).parent / engine.graph.database)
    db = engine.db
    # Gait speeds measured from the data (as `statematch run`): asking for speeds it never reaches
    # makes the character lag its simulation.
    settings = CharacterSettings(intent=IntentSettings.from_database(db))
    engine = Engine(engine.graph, db, settings, engine.learned)
    record = run_graph(engine, loaded, fps=fps)
    rate = float(fps) if fps is not None else float(loaded.fps)
    timing["run_s"] = time.perf_counter() - started

    metrics: dict[str, Any] = dict(compute_metrics(record, db))
    metrics.update(graph_metrics(record))
    counts = Counter(e["type"] for e in record.events)
    montages = Counter((e["montage"], e["type"]) for e in record.events if "montage" in e)
    metrics.update({
        "graph": engine.graph.name or graph_path.stem,
        "scenario": loaded.name,
        "fps": rate,
        "frames": int(len(record.t)),
        "duration_s": float(record.t[-1]) if len(record.t) else 0.0,
        "states": state_times(record),
        "state_path": state_path(record),
        "searches": int(counts.get("search", 0)),
        "jumps": int(counts.get("jump", 0)),
        "events": dict(sorted(counts.items())),
        "montages": {name: {kind: n for (m, kind), n in sorted(montages.items()) if m == name}
                     for name in sorted({m for m, _ in montages})},
        "database": {"frames": int(db.num_frames), "ranges": int(db.num_ranges), "features": int(db.num_features),
                     "source": source},
    })
    out = Path(out)
    write_run(record, db, out, rate, metrics)
    Recorder.from_arrays(db.skeleton, rate, record.local_rotations, record.local_positions,
                         name=metrics["graph"]).save_glb(out / "motion.glb")
    names = metrics["graph"] if metrics["graph"] == loaded.name else f"{metrics['graph']} / {loaded.name}"
    compare = None
    if engine.learned is not None:  # the lookup run of the same graph and input beside it (out/lookup/)
        compare = out / "lookup"
        lookup = run_graph(Engine(engine.graph, db, settings, None), loaded, fps=fps)
        write_run(lookup, db, compare, rate, {**compute_metrics(lookup, db), **graph_metrics(lookup)})
    write_viewer(out, title=title or f"statematch demo: {names}" + (" (learned, beside lookup)" if compare else ""),
                 compare=compare)
    files = tuple(out / name for name in OUTPUT_FILES)
    return DemoResult(out, files, metrics, timing, summary_lines(metrics, timing))


def _fmt(value: Any, digits: int = 2, unit: str = "") -> str:
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def summary_lines(metrics: dict[str, Any], timing: dict[str, Any]) -> tuple[str, ...]:
    """The short report `statematch demo` prints, from the metrics it writes and the timings."""
    d = metrics["database"]
    where = ("loaded from the cache" if timing["from_cache"] else "built") if "from_cache" in timing else "loaded"
    lines = [
        f"graph {metrics['graph']}, scenario {metrics['scenario']}: {metrics['frames']} frames at "
        f"{metrics['fps']:g} Hz ({metrics['duration_s']:.1f} s), run in {timing['run_s']:.2f} s",
        f"database: {d['frames']} frames in {d['ranges']} ranges, {d['features']}-D features ({d['source']}, "
        f"{where} in {timing['database_s']:.2f} s)",
        "states: " + ", ".join(f"{name} {s['seconds']:.1f} s ({s['visits']}x)" for name, s in metrics["states"].items()),
        "path: " + " -> ".join(metrics["state_path"]),
        f"searches: {metrics['searches']}, jumps: {metrics['jumps']} ({_fmt(metrics['jumps_per_s'])} per s, "
        f"mean segment {_fmt(metrics['mean_segment_s'])} s)",
    ]
    if metrics["montages"]:
        lines.append("montages: " + "; ".join(
            f"{name}: " + ", ".join(f"{kind} x{n}" for kind, n in kinds.items())
            for name, kinds in metrics["montages"].items()))
    lines.append(
        f"foot skate {_fmt(metrics['foot_skate_cm_s'], 1, ' cm/s')} (its clips {_fmt(metrics['raw_foot_skate_cm_s'], 1)}), "
        f"touchdown skid p95 {_fmt(metrics['touchdown_skid_m_s'], 2, ' m/s')} (clips "
        f"{_fmt(metrics['raw_touchdown_skid_m_s'], 2)}), joint-acc p99 {_fmt(metrics['acc_p99_ratio'])}x its clips, "
        f"direction compliance {_fmt(metrics['direction_compliance'], 1, ' %')}")
    lines.append(
        f"tag compliance {_fmt(metrics['tag_compliance'], 1, ' %')}, tracking error {_fmt(metrics['tracking_error_m'], 3, ' m')}, "
        f"speed response {_fmt(metrics['speed_response_s'], 2, ' s')}, "
        f"heading response {_fmt(metrics['heading_response_s'], 2, ' s')}, "
        f"locked skate {_fmt(metrics['locked_skate_cm_s'], 1, ' cm/s')} (on the database's contact labels)")
    return tuple(lines)


__all__ = ["DEMO_GRAPH", "DEMO_SCENARIO", "DemoResult", "OUTPUT_FILES", "run_demo", "state_path", "state_times",
           "summary_lines"]
