"""Write a run directory (the format the viewer reads): frames.npz, events.jsonl, metrics.json."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from engine.core.atomic import atomic_open, atomic_write_text, atomic_write_with
from engine.core.errors import StatematchError


def plain(value: Any) -> Any:
    """`value` as strict JSON data: numpy scalars and arrays as numbers and lists, NaN and inf as None."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_run_dir(
    out: str | Path, arrays: Mapping[str, np.ndarray], events: Iterable[Mapping[str, Any]] = (),
    metrics: Mapping[str, Any] | None = None,
) -> Path:
    """Write `arrays` to out/frames.npz (strings as fixed-width unicode, no pickle), one JSON object per
    event line to out/events.jsonl and `metrics` to out/metrics.json; returns `out`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clean: dict[str, np.ndarray] = {}
    for name, array in arrays.items():
        array = np.asarray(array)
        if array.dtype == object:
            try:
                array = array.astype(str)
            except (TypeError, ValueError):
                raise StatematchError(f"run array {name!r} holds objects that are not strings") from None
        clean[name] = array
    atomic_write_with(out / "frames.npz", lambda handle: np.savez_compressed(handle, **clean))
    with atomic_open(out / "events.jsonl", "w", encoding="utf-8") as stream:
        for event in events:
            stream.write(json.dumps(plain(event), allow_nan=False, sort_keys=False) + "\n")
    atomic_write_text(out / "metrics.json", json.dumps(plain(metrics or {}), indent=2, allow_nan=False) + "\n")
    return out
