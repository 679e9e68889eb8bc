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


def update_seconds(character: Any, inputs: Sequence[Any], warmup: int = 120, dt: float = 1 / 60) -> np.ndarray:
    """Seconds of each `character.update(dt, item)` over `inputs`, after `warmup` untimed frames."""
    for item in inputs[:warmup]:
        character.update(dt, item)
    times = np.empty(len(inputs) - warmup)
    clock = time.perf_counter
    for i, item in enumerate(inputs[warmup:]):
        start = clock()
        character.update(dt, item)
        times[i] = clock() - start
    return times
