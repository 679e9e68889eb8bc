"""Drive the hostile-input corpus: batches of cases in worker subprocesses, a table of outcomes per family.

    python tests/hostile/hostile_run.py [--family F ...] [--jobs 2] [--json results.json] [--show 40]

A worker that stops making progress for longer than the per-case limit (a hang inside C code that the
alarm cannot interrupt) is killed; its running case counts as a hang and the rest of its batch goes on
in a fresh worker. A worker that dies mid-case (a crash) makes that case a `crash`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from hostile_cases import FAMILIES, all_cases  # noqa: E402
from hostile_worker import TIME_LIMIT_S  # noqa: E402

OUTCOMES = ("error", "ok", "traceback", "hang", "memory", "wrong", "escape", "crash")
CLEAN = {"error", "ok"}
BATCH = 80
STALL_S = TIME_LIMIT_S + 20.0  # the alarm fires at TIME_LIMIT_S; past this the worker is stuck in C


def prepare_shared(shared: Path) -> None:
    """The good store, BVH and bomb store every case starts from (built once, in this process)."""
    from engine.database.build import build_database
    from engine.database.manifest import manifest_from_text
    from engine.motion.bvh_write import save_bvh
    from engine.motion.synth import generate_clip
    from engine.runtime.character import Character

    import hostile_npz

    shared.mkdir(parents=True, exist_ok=True)
    manifest = manifest_from_text(
        "name: base\nfps: 30\nclips:\n  - generated: idle\n    tags: {idle: all}\n"
        "  - generated: walk_forward\n    tags: {walk: all}\n  - generated: run_forward\n    tags: {run: all}\n",
        str(shared / "base.yaml"))
    db = build_database(manifest)
    db.save(shared / "base.npz")
    save_bvh(generate_clip("walk_forward", fps=30), shared / "base.bvh")
    hostile_npz.write_bomb(shared)
    character = Character(db)  # compiles (or loads) the search kernels once, outside the memory cap
    for _ in range(5):
        character.update(1 / 30, {"stick": (0.0, 1.0)})
    _warm_graph(shared)


def _warm_graph(shared: Path) -> None:
    """Run a graph with a montage through a short scenario once, so every compiled kernel a case may use
    is in numba's cache before any worker (under its memory cap) needs it."""
    from hostile_cases import MONTAGE_GRAPH, SCENARIO

    from engine.eval.runner import run_graph

    (shared / "warm").mkdir(exist_ok=True)
    graph = shared / "warm" / "g.yaml"
    graph.write_text(MONTAGE_GRAPH.replace("{SHARED}", str(shared)), encoding="utf-8")
    scenario = shared / "warm" / "s.yaml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    run_graph(graph, scenario)


def _env(work: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
                "HOME": str(work), "XDG_CACHE_HOME": str(work / "xdg"), "PYTHONDONTWRITEBYTECODE": "1"})
    return env


class _Worker:
    def __init__(self, cases: list[dict[str, Any]], work: Path, shared: Path, tag: str) -> None:
        self.cases, self.work, self.shared, self.tag = cases, work, shared, tag
        self.results: list[dict[str, Any]] = []
        self.proc: subprocess.Popen | None = None
        self.restarts = 0

    def start(self) -> None:
        done = {r["id"] for r in self.results}
        todo = [c for c in self.cases if c["id"] not in done]
        self.restarts += 1
        batch = self.work / f"{self.tag}-{self.restarts}.json"
        self.out = self.work / f"{self.tag}-{self.restarts}.jsonl"
        batch.write_text(json.dumps({"work": str(self.work / "cases"), "shared": str(self.shared), "cases": todo}))
        self.out.write_text("")
        self.offset = 0
        self.running: str | None = None
        self.last = time.monotonic()
        self.proc = subprocess.Popen([sys.executable, str(HERE / "hostile_worker.py"), str(batch), str(self.out)],
                                     env=_env(self.work), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def poll(self) -> bool:
        """Read new results; restart or finish as needed. True while there is work left."""
        assert self.proc is not None
        with open(self.out, encoding="utf-8") as f:
            f.seek(self.offset)
            chunk = f.read()
        lines = chunk.split("\n")
        complete, rest = lines[:-1], lines[-1]
        self.offset += len(chunk) - len(rest)
        for line in complete:
            record = json.loads(line)
            self.last = time.monotonic()
            if "start" in record:
                self.running = record["start"]
            else:
                self.results.append(record)
                self.running = None
        status = self.proc.poll()
        stalled = time.monotonic() - self.last > STALL_S
        if status is None and not stalled:
            return True
        if stalled and status is None:
            self.proc.kill()
            self.proc.wait()
        err = self.proc.stderr.read().decode("utf-8", "replace") if self.proc.stderr else ""
        if self.running is not None:
            case = next(c for c in self.cases if c["id"] == self.running)
            outcome = "hang" if stalled else ("memory" if "MemoryError" in err else "crash")
            self.results.append({"id": case["id"], "family": case["family"], "outcome": outcome,
                                 "detail": (err[-600:] if not stalled else f"no progress for {STALL_S:.0f} s")})
        elif status not in (0, None) and len(self.results) < len(self.cases):
            raise RuntimeError(f"worker failed outside a case (status {status}): {err[-2000:]}")
        if len(self.results) < len(self.cases):
            self.start()
            return True
        return False


def run_corpus(cases: list[dict[str, Any]], *, jobs: int = 2, work: Path | None = None) -> list[dict[str, Any]]:
    """Run `cases` and return one result per case (id, family, outcome, detail, name)."""
    owned = work is None
    tmp = tempfile.TemporaryDirectory(prefix="hostile-") if owned else None
    root = Path(tmp.name) if tmp is not None else Path(work)  # type: ignore[arg-type]
    try:
        shared = root / "shared"
        prepare_shared(shared)
        (root / "cases").mkdir(exist_ok=True)
        batches = [cases[i:i + BATCH] for i in range(0, len(cases), BATCH)]
        pending = [_Worker(b, root, shared, f"b{i}") for i, b in enumerate(batches)]
        active: list[_Worker] = []
        finished: list[_Worker] = []
        while pending or active:
            while pending and len(active) < jobs:
                w = pending.pop(0)
                w.start()
                active.append(w)
            time.sleep(0.05)
            for w in list(active):
                if not w.poll():
                    active.remove(w)
                    finished.append(w)
        by_id = {c["id"]: c for c in cases}
        results = [dict(r, name=by_id[r["id"]]["name"]) for w in finished for r in w.results]
        return sorted(results, key=lambda r: r["id"])
    finally:
        if tmp is not None:
            tmp.cleanup()


def table(results: list[dict[str, Any]]) -> str:
    counts: dict[str, Counter] = defaultdict(Counter)
    for r in results:
        counts[r["family"]][r["outcome"]] += 1
    head = f"{'family':<10}{'cases':>7}" + "".join(f"{o:>11}" for o in OUTCOMES)
    rows = [head]
    total: Counter = Counter()
    for family in FAMILIES:
        c = counts.get(family, Counter())
        total.update(c)
        rows.append(f"{family:<10}{sum(c.values()):>7}" + "".join(f"{c[o]:>11}" for o in OUTCOMES))
    rows.append(f"{'total':<10}{sum(total.values()):>7}" + "".join(f"{total[o]:>11}" for o in OUTCOMES))
    return "\n".join(rows)


def failures(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in results if r["outcome"] not in CLEAN]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", action="append", choices=FAMILIES)
    parser.add_argument("--match", default=None, help="only cases whose name contains this")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--show", type=int, default=40)
    args = parser.parse_args(argv)
    cases = [c for c in all_cases() if (not args.family or c["family"] in args.family)
             and (args.match is None or args.match in c["name"])]
    started = time.monotonic()
    results = run_corpus(cases, jobs=args.jobs)
    print(table(results))
    print(f"{len(results)} cases in {time.monotonic() - started:.0f} s")
    bad = failures(results)
    for r in bad[: args.show]:
        print(f"{r['id']} {r['outcome']:<9} {r['name'][:60]!r}: {r['detail'][-300:]!r}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
