"""`statematch tune`: a seeded random search over `tune_space`, scored by `objective`, run serially
here or as Ray Tune trials.

Both paths evaluate the same candidate list (the defaults first, then seeded draws), so a seed gives
the same trial table either way; Ray Tune runs the trials (one CPU each, `workers` at a time, its own
time budget), this module keeps the bookkeeping. The defaults are always measured first, in this
process: every other trial is scored against them.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from engine.core.errors import StatematchError
from engine.distributed.objective import Score, score
from engine.distributed.trials import Target, run_trial
from engine.distributed.tune_space import Param


@dataclass(frozen=True)
class Trial:
    """One finished trial: its index in the candidate list, values, metrics, score and wall seconds."""

    index: int
    candidate: dict[str, float]
    metrics: dict[str, dict[str, float | None]]
    score: Score
    seconds: float


@dataclass(frozen=True)
class TuneResult:
    """Every finished trial (index order), the defaults' trial and the best feasible one."""

    trials: tuple[Trial, ...]
    params: tuple[Param, ...]
    skipped: int = 0  # candidates not run within the budget

    @property
    def defaults(self) -> Trial:
        return self.trials[0]

    @property
    def best(self) -> Trial:
        feasible = [t for t in self.trials if t.score.feasible]
        return min(feasible, key=lambda t: (t.score.objective, t.index)) if feasible else self.defaults


def _timed(target: Target, candidate: dict[str, float]) -> tuple[dict[str, Any], float]:
    started = time.perf_counter()
    metrics = run_trial(target, candidate)
    return metrics, time.perf_counter() - started


def tune(target: Target, params: Sequence[Param], candidates: Sequence[dict[str, float]], *, budget_s: float,
         workers: int | None = None, address: str | None = None, max_tracking_m: float | None = None,
         progress: Callable[[Trial], None] | None = None) -> TuneResult:
    """Run the candidates (index 0 must be the defaults) within `budget_s` seconds of wall time.

    Serially: one after another, none started after the budget is spent. With `workers` (or `address`):
    as Ray Tune trials, the budget being Tune's `time_budget_s`."""
    if not budget_s > 0:
        raise StatematchError(f"--budget-s must be positive, got {budget_s}")
    started = time.perf_counter()
    metrics, seconds = _timed(target, candidates[0])
    reference = metrics
    first = Trial(0, dict(candidates[0]), metrics, score(metrics, reference, max_tracking_m=max_tracking_m), seconds)
    if progress:
        progress(first)
    trials = [first]
    rest = list(range(1, len(candidates)))
    left = budget_s - (time.perf_counter() - started)
    if workers is None and address is None:
        for i in rest:
            if time.perf_counter() - started >= budget_s:
                break
            metrics, seconds = _timed(target, candidates[i])
            trial = Trial(i, dict(candidates[i]), metrics, score(metrics, reference, max_tracking_m=max_tracking_m),
                          seconds)
            trials.append(trial)
            if progress:
                progress(trial)
    elif rest and left > 0:
        trials += _ray_tune(target, candidates, rest, reference, budget_s=left, workers=workers, address=address,
                            max_tracking_m=max_tracking_m, progress=progress)
    trials.sort(key=lambda t: t.index)
    return TuneResult(tuple(trials), tuple(params), skipped=len(candidates) - len(trials))


def _ray_trial(config: dict[str, Any], payload: dict[str, Any]) -> None:
    """A Ray Tune function trainable: one candidate, one report."""
    from ray import tune as ray_tune

    index = int(config["index"])
    metrics, seconds = _timed(payload["target"], payload["candidates"][index])
    result = score(metrics, payload["reference"], max_tracking_m=payload["max_tracking_m"])
    ray_tune.report({"objective": result.objective if result.feasible else 1e300, "feasible": result.feasible,
                     "index": index, "seconds": seconds, "metrics_json": json.dumps(metrics)})


def _ray_tune(target: Target, candidates: Sequence[dict[str, float]], indices: list[int], reference: Any, *,
              budget_s: float, workers: int | None, address: str | None, max_tracking_m: float | None,
              progress: Callable[[Trial], None] | None) -> list[Trial]:
    from engine.distributed.session import ray_session
    from engine.distributed.shipping import DatabaseHandle

    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # the classic reporter, which verbose=0 silences
    with ray_session(1 if workers is None else workers, address) as ray:
        from ray import tune as ray_tune

        shipped = Target(DatabaseHandle(ray, target.db()), target.graph, target.base, target.scenarios, target.fps)
        payload = {"target": shipped, "candidates": list(candidates), "reference": reference,
                   "max_tracking_m": max_tracking_m}
        trainable = ray_tune.with_resources(ray_tune.with_parameters(_ray_trial, payload=payload), {"cpu": 1})
        with tempfile.TemporaryDirectory(prefix="statematch-tune-") as storage:
            tuner = ray_tune.Tuner(
                trainable,
                param_space={"index": ray_tune.grid_search(indices)},
                tune_config=ray_tune.TuneConfig(max_concurrent_trials=workers, time_budget_s=budget_s,
                                                reuse_actors=True),  # a worker imports and loads once
                run_config=ray_tune.RunConfig(name="statematch-tune", storage_path=storage, verbose=0),
            )
            grid = tuner.fit()
            out = []
            for result in grid:
                row = result.metrics or {}
                if result.error is not None or "index" not in row:
                    continue  # stopped by the budget (or failed): counted as not run
                index = int(row["index"])
                metrics = json.loads(row["metrics_json"])
                trial = Trial(index, dict(candidates[index]), metrics,
                              score(metrics, reference, max_tracking_m=max_tracking_m), float(row["seconds"]))
                out.append(trial)
                if progress:
                    progress(trial)
    return out

