"""`statematch eval --workers N`: the serial eval's own function run on one scenario per Ray task.

`parallel(evaluate)` wraps the serial `engine.eval.evaluate.evaluate` (or any function with its
signature, `fn(db, scenarios, **options) -> {scenario: row}`): each (database, scenario) pair is one
task that calls `fn(db, [scenario], **options)` in a worker, and the rows are gathered in the serial
order, so the table is the serial one, bit for bit. The database travels once through the object store
(`shipping`); scenario files travel as text (a cluster's nodes need not share this file system).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from engine.database.model import MotionDatabase
from engine.distributed import require_ray
from engine.distributed.session import check_workers, ray_session
from engine.distributed.shipping import DatabaseHandle
from engine.eval.scenario import load_scenario

EvaluateFn = Callable[..., dict[str, Any]]


def _run_one(fn: EvaluateFn, handle: DatabaseHandle, file_name: str, text: str,
             options: dict[str, Any]) -> dict[str, Any]:
    """In a worker: the scenario written back under its own file name (its name defaults to the stem),
    then the serial function on it alone."""
    with tempfile.TemporaryDirectory(prefix="statematch-scenario-") as folder:
        path = Path(folder) / file_name
        path.write_text(text, encoding="utf-8")
        return fn(handle.get(), [path], **options)


def evaluate_many(fn: EvaluateFn, databases: Mapping[str, MotionDatabase], scenarios: Sequence[str | Path], *,
                  workers: int, address: str | None = None,
                  progress: Callable[[str], None] | None = None, **options: Any) -> dict[str, dict[str, Any]]:
    """`{label: fn(db, scenarios, **options)}` for every database, computed as one Ray task per
    (database, scenario) pair over `workers` processes (or the cluster at `address`).

    progress: called on this process with `label: scenario` (or the scenario alone for one database) as
    each task finishes."""
    files = [Path(p) for p in scenarios]
    for path in files:
        load_scenario(path)  # bad input is reported here, located, not from inside a worker
    texts = [(p.name, p.read_text(encoding="utf-8")) for p in files]
    with ray_session(workers, address) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(_run_one)
        futures: dict[Any, tuple[str, int]] = {}
        for label, db in databases.items():
            handle = DatabaseHandle(ray, db)
            for i, (name, text) in enumerate(texts):
                futures[task.remote(fn, handle, name, text, dict(options))] = (label, i)
        parts: dict[tuple[str, int], dict[str, Any]] = {}
        pending = list(futures)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                key = futures[ref]
                parts[key] = ray.get(ref)
                if progress is not None:
                    name = next(iter(parts[key]), Path(texts[key[1]][0]).stem)  # the scenario's own name
                    progress(name if len(databases) == 1 else f"{key[0]}: {name}")
    out: dict[str, dict[str, Any]] = {}
    for label in databases:
        table: dict[str, Any] = {}
        for i in range(len(texts)):
            table.update(parts[(label, i)])
        out[label] = table
    return out


def parallel(fn: EvaluateFn, *, workers: int, address: str | None = None) -> EvaluateFn:
    """`fn` with the same signature, `fn(db, scenarios, **options)`, run over Ray workers (checked
    here: a bad worker count or a missing Ray fails before any work)."""
    require_ray()
    check_workers(workers)

    def run(db: MotionDatabase, scenarios: Sequence[str | Path], *, progress: Callable[[str], None] | None = None,
            **options: Any) -> dict[str, Any]:
        return evaluate_many(fn, {"db": db}, scenarios, workers=workers, address=address, progress=progress,
                             **options)["db"]

    run.__doc__ = f"{getattr(fn, '__name__', 'evaluate')} over {workers} Ray worker(s)"
    return run

