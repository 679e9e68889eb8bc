"""Foot contacts per frame from height and horizontal speed, with hysteresis and a minimum run length.

Heights are measured from each foot's own ground level (a low percentile of its height over the clip),
so clips recorded on different floors, or rigs whose foot joint sits higher above the sole, work with
the same thresholds.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.motion.kinematics import linear_velocities

Array = npt.NDArray[np.float64]


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int, bool]]:
    """Maximal runs of equal values of a 1-D bool array as (start, stop, value)."""
    if mask.size == 0:
        return []
    edges = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [mask.size]])
    return [(int(a), int(b), bool(mask[a])) for a, b in zip(starts, stops)]


def _enforce_min_frames(mask: npt.NDArray[np.bool_], min_frames: int) -> npt.NDArray[np.bool_]:
    """Fill short gaps between two contacts, then drop contacts that are still shorter than `min_frames`."""
    out = mask.copy()
    if min_frames <= 1:
        return out
    runs = _runs(out)
    for i, (a, b, value) in enumerate(runs):
        if not value and 0 < i < len(runs) - 1 and b - a < min_frames:
            out[a:b] = True
    for a, b, value in _runs(out):
        if value and b - a < min_frames:
            out[a:b] = False
    return out


def ground_heights(heights: Array, fps: float, percentile: float, window: float | None) -> Array:
    """Ground level (F, K) of each foot: a low percentile of its heights (F, K) over a moving window.

    `window` is the half-width in seconds (truncated at the clip ends); None or <= 0 uses the whole clip.
    """
    frames = heights.shape[0]
    half = 0 if window is None else int(round(window * fps))
    if half <= 0 or 2 * half + 1 >= frames:
        return np.broadcast_to(np.percentile(heights, percentile, axis=0), heights.shape).copy()
    out = np.empty_like(heights)
    windows = np.lib.stride_tricks.sliding_window_view(heights, 2 * half + 1, axis=0)
    out[half:frames - half] = np.percentile(windows, percentile, axis=-1)
    # The windows at the clip ends are truncated rather than padded with repeated end values.
    for f in list(range(half)) + list(range(frames - half, frames)):
        out[f] = np.percentile(heights[max(0, f - half):f + half + 1], percentile, axis=0)
    return out


def foot_contacts(
    foot_positions: Array,
    fps: float,
    *,
    height_threshold: float = 0.05,
    speed_threshold: float = 0.5,
    hysteresis: float = 0.3,
    min_frames: int = 3,
    ground_percentile: float = 5.0,
    ground_window: float | None = 1.0,
) -> npt.NDArray[np.bool_]:
    """Contact flags (F, K) for K feet (or toes) with world positions (F, K, 3), sampled at `fps`.

    A foot enters contact when it is within `height_threshold` metres of its ground level and moves
    horizontally slower than `speed_threshold` m/s; it leaves only when it rises above
    `height_threshold * (1 + hysteresis)` or moves faster than `speed_threshold * (1 + hysteresis)`, so
    it does not flicker at the thresholds. Runs (contact or gap) shorter than `min_frames` are removed.
    `ground_percentile` (0-100) of each foot's heights within `ground_window` seconds either side of a
    frame is its ground level there (None: over the whole clip); the window follows floors that slope or
    drift, as in several CMU takes, and should span at least one step.
    """
    pos = np.asarray(foot_positions, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[-1] != 3:
        raise StatematchError(f"foot_positions must be shaped (F, K, 3), got {pos.shape}")
    if not fps > 0:
        raise StatematchError(f"fps must be positive, got {fps}")
    for name, value in (("height_threshold", height_threshold), ("speed_threshold", speed_threshold),
                        ("hysteresis", hysteresis)):
        if not value >= 0:
            raise StatematchError(f"{name} must be >= 0, got {value}")
    if not 0.0 <= ground_percentile <= 100.0:
        raise StatematchError(f"ground_percentile must be within 0-100, got {ground_percentile}")
    frames, feet = pos.shape[:2]
    if frames == 0:
        return np.zeros((0, feet), dtype=bool)

    height = pos[..., 1] - ground_heights(pos[..., 1], fps, ground_percentile, ground_window)
    velocity = linear_velocities(pos, fps)
    speed = np.hypot(velocity[..., 0], velocity[..., 2])
    enter = (height < height_threshold) & (speed < speed_threshold)
    leave = (height > height_threshold * (1.0 + hysteresis)) | (speed > speed_threshold * (1.0 + hysteresis))

    # Enter and leave never hold together (leave's thresholds are enter's, widened), so the state at a
    # frame is set by the last frame that had either: a forward fill of the last decisive event.
    decisive = enter | leave
    decisive[0] = True
    frame = np.arange(frames)[:, None]
    last = np.maximum.accumulate(np.where(decisive, frame, 0), axis=0)
    contacts = np.take_along_axis(enter, last, axis=0)
    for k in range(feet):
        contacts[:, k] = _enforce_min_frames(contacts[:, k], int(min_frames))
    return contacts
