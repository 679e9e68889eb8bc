"""`statematch rollout`: motion datasets — characters × scenarios — written as shards with a manifest.

A *shard* is one character through one scenario: a folder `shards/<id>/` with the run files of
`engine.eval.runner.write_run` (`motion.bvh`, `frames.npz`, `events.jsonl`, `metrics.json`).
`manifest.json` lists every planned shard with a key (a digest of what it is made from) and whether it
is done. Writes are atomic: a shard is written into a temporary folder and renamed into place, the
manifest into a temporary file and renamed; a rerun skips shards that are done with the same key and
redoes the rest (a half-written shard is only ever a leftover temporary folder, removed and redone).
Shards are computed serially in this process, or one per Ray task with `workers`; the files are
always written here, by this process, so a cluster's nodes need not share its file system.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from engine.core.atomic import atomic_write_bytes
from engine.core.errors import StatematchError
from engine.eval.scenario import RandomStick, Scenario, load_scenario, scenario_paths

FORMAT_NAME = "statematch-rollout"
FORMAT_VERSION = 1
SHARD_FILES = ("motion.bvh", "frames.npz", "events.jsonl", "metrics.json")


@dataclass(frozen=True)
class CharacterSpec:
    """One character of the rollout: a gameplay graph (on its own or the given database) or a plain
    motion-matched character on a database, starting at `start_yaw_deg`."""

    name: str
    graph: str | None = None
    database: str | None = None
    start_yaw_deg: float = 0.0


@dataclass(frozen=True)
class ShardSpec:
    """One shard: a character, a scenario (its model's JSON form, set fields only: a scenario's tracks
    are the keys' fields it sets) and the step rate."""

    id: str
    character: CharacterSpec
    scenario: dict[str, Any]
    fps: float

    def key(self) -> str:
        """16 hex digits of sha256 of everything the shard is made from."""
        text = json.dumps({"character": asdict(self.character), "scenario": self.scenario, "fps": self.fps,
                           "format": FORMAT_VERSION}, sort_keys=True)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def random_scenarios(count: int, *, seed: int, duration: float, fps: float = 30.0,
                     strafe_probability: float = 0.1) -> list[Scenario]:
    """`count` seeded random-stick scenarios (walk and run, some standing and strafing): scenario i
    draws its own seed from `seed`, so the same seed gives the same scenarios."""
    seeds = np.random.SeedSequence(seed).generate_state(max(count, 1), dtype=np.uint32)[:count]
    return [Scenario(name=f"random_{seed}_{i:03d}", description=f"seeded random stick ({seed}, {i})",
                     duration=float(duration), fps=float(fps),
                     random=RandomStick(seed=int(s), hold=(0.8, 3.0), strafe_probability=strafe_probability))
            for i, s in enumerate(seeds)]


def characters(sources: Sequence[tuple[str, str]], *, variants: int = 1, seed: int = 0) -> list[CharacterSpec]:
    """Characters from `(kind, path)` sources (`kind` "graph" or "database"), `variants` of each: the
    first faces +Z, the others start at a seeded random facing."""
    if variants < 1:
        raise StatematchError(f"--characters must be >= 1, got {variants}")
    rng = np.random.default_rng(seed)
    out: list[CharacterSpec] = []
    used: set[str] = set()
    for kind, path in sources:
        stem = Path(path).stem
        name = stem
        n = 2
        while name in used:
            name, n = f"{stem}{n}", n + 1
        used.add(name)
        for k in range(variants):
            yaw = 0.0 if k == 0 else float(np.round(rng.uniform(-180.0, 180.0), 3))
            label = name if variants == 1 else f"{name}_{k:02d}"
            out.append(CharacterSpec(name=label, start_yaw_deg=yaw,
                                     graph=str(path) if kind == "graph" else None,
                                     database=str(path) if kind == "database" else None))
    return out


def plan(chars: Sequence[CharacterSpec], scenarios: Sequence[Scenario], *, fps: float | None = None,
         database: str | None = None) -> list[ShardSpec]:
    """Every character × scenario, in that order; `database` is given to graph characters that have none
    of their own (the graph's `database:` otherwise)."""
    shards = []
    for c in chars:
        if c.graph is not None and c.database is None and database is not None:
            c = replace(c, database=database)
        for s in scenarios:
            rate = float(fps) if fps is not None else float(s.fps)
            if not (math.isfinite(rate) and rate > 0):
                raise StatematchError(f"--fps must be a positive number, got {fps!r}")
            if not s.name:
                raise StatematchError("a scenario without a name cannot name its shard", hint="give it `name:`")
            shards.append(ShardSpec(id=f"{c.name}__{s.name}", character=c,
                                    scenario=s.model_dump(mode="json", exclude_unset=True), fps=rate))
    ids = [s.id for s in shards]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise StatematchError(f"two shards would be named {dup!r}", hint="give the scenarios distinct names")
    return shards


def scenarios_from(paths: Sequence[str | Path]) -> list[Scenario]:
    """The scenarios of files and folders (a folder: its scenario files, in name order)."""
    return [load_scenario(f) for p in paths for f in scenario_paths(p)]


# -- one shard (in this process or a Ray worker) ---------------------------------------------------

_ENGINES: dict[tuple[str, int], Any] = {}  # per process: graph engines over a shipped database, reused


def _engine(graph: str, db: Any) -> Any:
    from engine.runtime.engine import Engine

    key = (graph, id(db))
    if key not in _ENGINES:
        _ENGINES[key] = Engine.load(graph, database=db)
    return _ENGINES[key]


def load_databases(specs: Sequence[ShardSpec]) -> dict[tuple[str | None, str | None], Any]:
    """The database of every distinct character source, loaded (or built) once here: a graph's own
    `database:` through `Engine.load` (its cache), a store or manifest through `load_database`."""
    from engine.cli.cmd_run import load_database
    from engine.runtime.engine import Engine

    out: dict[tuple[str | None, str | None], Any] = {}
    for spec in specs:
        c = spec.character
        key = (c.graph, c.database)
        if key in out:
            continue
        if c.graph is not None:
            out[key] = Engine.load(c.graph, database=load_database(c.database) if c.database else None).db
        else:
            out[key] = load_database(c.database)
    return out


def run_shard(spec: ShardSpec, database: Any) -> dict[str, Any]:
    """Run one shard on `database` (a MotionDatabase, or a shipped handle with `.get()`) and return its
    files as bytes with a summary; nothing is written outside a temporary folder."""
    from engine.cli.cmd_run import character_settings
    from engine.eval.runner import compute_metrics, run_graph, run_scenario, steps, write_run
    from engine.eval.scenario import ScriptedInput
    from engine.runtime.character import Character

    scenario = Scenario.model_validate(spec.scenario)
    c = spec.character
    yaw = math.radians(c.start_yaw_deg)
    db = database.get() if hasattr(database, "get") else database
    if c.graph is not None:
        engine = _engine(c.graph, db)
        record = run_graph(engine, scenario, fps=spec.fps, settings=replace(character_settings(db), start_yaw=yaw))
    else:
        character = Character(db, settings=replace(character_settings(db), start_yaw=yaw))
        record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, spec.fps), db)
    metrics = compute_metrics(record, db)
    with tempfile.TemporaryDirectory(prefix="statematch-shard-") as folder:
        # A dataset shard keeps each search's request, not its ranked candidates (`statematch view --database`
        # ranks them when a shard is looked at): ranking costs a few ms per search on a large database.
        write_run(record, db, folder, spec.fps, metrics, candidates=0)
        files = {name: (Path(folder) / name).read_bytes() for name in SHARD_FILES}
    return {"id": spec.id, "files": files, "frames": int(len(record.t)),
            "seconds": float(record.t[-1]) if len(record.t) else 0.0, "metrics": metrics}


# -- the rollout folder ------------------------------------------------------------------------------

def read_manifest(out: Path) -> dict[str, Any] | None:
    """The rollout manifest in `out` (None when there is none or it is unreadable: all shards redone)."""
    try:
        data = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT_NAME else None


def _is_done(out: Path, spec: ShardSpec, entry: dict[str, Any] | None) -> bool:
    if not entry or entry.get("status") != "done" or entry.get("key") != spec.key():
        return False
    folder = out / "shards" / spec.id
    return all((folder / name).is_file() for name in SHARD_FILES)


def _store_shard(out: Path, result: dict[str, Any]) -> None:
    """Write a shard's files into a temporary folder, then rename it into place."""
    shards = out / "shards"
    final = shards / result["id"]
    partial = shards / f".{result['id']}.tmp-{os.getpid()}"
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    for name, data in result["files"].items():
        (partial / name).write_bytes(data)
    if final.exists():
        shutil.rmtree(final)  # a stale shard (other key, or incomplete): replaced whole
    os.replace(partial, final)


def _manifest(specs: Sequence[ShardSpec], entries: dict[str, dict[str, Any]], seed: int | None) -> dict[str, Any]:
    rows = []
    for s in specs:
        row = entries.get(s.id) or {}
        rows.append({"id": s.id, "key": s.key(), "status": row.get("status", "pending"),
                     "path": f"shards/{s.id}", "files": list(SHARD_FILES), "character": asdict(s.character),
                     "scenario": s.scenario.get("name"), "fps": s.fps,
                     "frames": row.get("frames"), "seconds": row.get("seconds"), "metrics": row.get("metrics")})
    done = sum(r["status"] == "done" for r in rows)
    return {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, "seed": seed, "shards_total": len(rows),
            "shards_done": done, "shards": rows}


@dataclass(frozen=True)
class RolloutReport:
    """What a rollout did: shards written now, shards skipped as already done, the manifest path."""

    written: tuple[str, ...]
    skipped: tuple[str, ...]
    manifest: Path


def rollout(specs: Sequence[ShardSpec], out: str | Path, *, workers: int | None = None,
            address: str | None = None, seed: int | None = None,
            progress: Callable[[str, int, int], None] | None = None) -> RolloutReport:
    """Compute the shards of `specs` not yet done in `out` (serially, or over Ray with `workers`) and
    write them; progress(shard id, done, total) is called here after each one is written."""
    out = Path(out)
    (out / "shards").mkdir(parents=True, exist_ok=True)
    for leftover in (out / "shards").glob(".*.tmp-*"):
        shutil.rmtree(leftover, ignore_errors=True)  # an interrupted write: redone below
    old = read_manifest(out) or {}
    previous = {row.get("id"): row for row in old.get("shards", []) if isinstance(row, dict)}
    entries = {s.id: previous[s.id] for s in specs if _is_done(out, s, previous.get(s.id))}
    skipped = tuple(entries)
    todo = [s for s in specs if s.id not in entries]
    manifest_path = out / "manifest.json"

    def save() -> None:
        atomic_write_bytes(manifest_path, (json.dumps(_json(_manifest(specs, entries, seed)), indent=2) + "\n").encode())

    def finished(result: dict[str, Any]) -> None:
        _store_shard(out, result)
        entries[result["id"]] = {"status": "done", "frames": result["frames"], "seconds": result["seconds"],
                                 "metrics": result["metrics"]}
        save()
        if progress is not None:
            progress(result["id"], len(entries), len(specs))

    save()
    written: list[str] = []
    databases = load_databases(todo)
    if workers is None and address is None:
        for spec in todo:
            finished(run_shard(spec, databases[(spec.character.graph, spec.character.database)]))
            written.append(spec.id)
    else:
        from engine.distributed.session import ray_session
        from engine.distributed.shipping import DatabaseHandle

        with ray_session(1 if workers is None else workers, address) as ray:
            handles = {key: DatabaseHandle(ray, db) for key, db in databases.items()}
            task = ray.remote(num_cpus=1, max_retries=0)(run_shard)
            pending = [task.remote(spec, handles[(spec.character.graph, spec.character.database)]) for spec in todo]
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    result = ray.get(ref)
                    finished(result)
                    written.append(result["id"])
    return RolloutReport(tuple(written), skipped, manifest_path)


def _json(value: Any) -> Any:
    from engine.eval.runner import _json_safe

    return _json_safe(value)
