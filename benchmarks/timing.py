"""Timing shared by the benchmark scripts (each runs as `python benchmarks/NAME.py`, so this imports as `timing`)."""

from __future__ import annotations

import statistics
import time
from typing import Any, Callable, Sequence

import numpy as np


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    """Median wall-clock seconds of `repeats` calls of `fn`."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def timed_updates(character: Any, inputs: Sequence[Any], warmup: int = 120, dt: float = 1 / 60,
                  clock: Callable[[], float] = time.perf_counter) -> tuple[np.ndarray, np.ndarray]:
    """Seconds (by `clock`) of each `character.update(dt, item)` over `inputs`, after `warmup` untimed
    frames, and whether each of those updates searched."""
    for item in inputs[:warmup]:
        character.update(dt, item)
    times = np.empty(len(inputs) - warmup)
    searched = np.zeros(len(times), dtype=bool)
    for i, item in enumerate(inputs[warmup:]):
        start = clock()
        out = character.update(dt, item)
        times[i] = clock() - start
        searched[i] = out.searched
    return times, searched


def update_seconds(character: Any, inputs: Sequence[Any], warmup: int = 120, dt: float = 1 / 60) -> np.ndarray:
    """Seconds of each `character.update(dt, item)` over `inputs`, after `warmup` untimed frames."""
    return timed_updates(character, inputs, warmup, dt)[0]
