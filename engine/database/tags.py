"""Manifest spans to frame masks, tag bits, and left/right tag swapping for mirrored copies.

Spans are written against the source file's timeline (its own frames, or seconds), so they keep
their meaning when a clip is trimmed to a range or resampled to the database frame rate.
"""

from __future__ import annotations

import math
import re
from typing import Any, Iterable

import numpy as np
import numpy.typing as npt

from engine.core.errors import DatabaseError
from engine.database.manifest import parse_seconds, span_list

MAX_TAGS = 64
# Frame times are compared with this slack so a frame exactly on a span edge is not lost to rounding.
_EPS = 1e-9


def span_seconds(span: Any, source_fps: float) -> tuple[float, float]:
    """A span as [start, stop) seconds of the source: `all`, [a, b) source frames, or "4s..10s"."""
    if isinstance(span, str):
        if span == "all":
            return 0.0, math.inf
        return parse_seconds(span)
    start, stop = span
    return start / source_fps, stop / source_fps


def span_mask(
    spans: Any, *, frames: int, fps: float, source_fps: float, source_start_s: float = 0.0
) -> npt.NDArray[np.bool_]:
    """(frames,) bool: frames of a database range inside any of `spans`.

    Database frame i sits at source time `source_start_s + i / fps` (the range's first frame is at
    `source_start_s` seconds of the source file).
    """
    times = source_start_s + np.arange(frames) / fps
    mask = np.zeros(frames, dtype=bool)
    for span in span_list(spans):
        start, stop = span_seconds(span, source_fps)
        mask |= (times + _EPS >= start) & (times + _EPS < stop)
    return mask


_SIDES = {"left": "right", "right": "left", "Left": "Right", "Right": "Left", "LEFT": "RIGHT", "RIGHT": "LEFT"}
_WORDS = re.compile(r"[A-Za-z]+|[^A-Za-z]+")


def swap_sides(name: str) -> str:
    """`walk-left` -> `walk-right`, `turning_right` -> `turning_left`; other names unchanged."""
    return "".join(_SIDES.get(part, part) for part in _WORDS.findall(name))


def pack_tag_bits(
    names: Iterable[str], masks: dict[str, npt.NDArray[np.bool_]], frames: int
) -> tuple[tuple[str, ...], npt.NDArray[np.uint64]]:
    """(tag names, (F,) uint64 bits); bit i is names[i]. More than 64 tags is a DatabaseError."""
    names = tuple(dict.fromkeys(names))
    if len(names) > MAX_TAGS:
        raise DatabaseError(
            f"the database declares {len(names)} tags; at most {MAX_TAGS} fit in the per-frame tag bits",
            hint="drop or merge tags (auto-tag rules can be turned off with null), or split the database",
        )
    bits = np.zeros(frames, dtype=np.uint64)
    for i, name in enumerate(names):
        mask = masks.get(name)
        if mask is not None:
            bits |= mask.astype(np.uint64) << np.uint64(i)
    return names, bits
