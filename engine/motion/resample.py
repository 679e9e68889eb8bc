"""Resampling clips in continuous time (slerp rotations, lerp positions), trimming, and concatenation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip

Array = npt.NDArray[np.float64]

# Frame times are computed in floating point; this much slack keeps e.g. 272/30*60 = 544.0000000001 whole.
_TIME_EPS = 1e-9


def sample_clip(clip: Clip, times: npt.ArrayLike) -> tuple[Array, Array]:
    """Local rotations (T, J, 4) and positions (T, J, 3) at `times` (T,) seconds from the first frame.

    Rotations are slerped and positions lerped between the two nearest frames; times outside
    `[0, duration]` are clamped to the first/last frame.
    """
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    frames = clip.num_frames
    if frames == 1 or times.size == 0:
        idx = np.zeros(times.size, dtype=np.int64)
        return clip.local_rotations[idx].copy(), clip.local_positions[idx].copy()
    s = np.clip(times * clip.fps, 0.0, frames - 1.0)
    i0 = np.minimum(np.floor(s + _TIME_EPS).astype(np.int64), frames - 2)
    frac = np.clip(s - i0, 0.0, 1.0)
    # Exactly on a frame: return it untouched rather than a slerp rounding of it.
    on_frame = np.abs(frac) < _TIME_EPS
    frac = np.where(on_frame, 0.0, frac)
    a_rot, b_rot = clip.local_rotations[i0], clip.local_rotations[i0 + 1]
    a_pos, b_pos = clip.local_positions[i0], clip.local_positions[i0 + 1]
    rot = quat.slerp(a_rot, b_rot, frac[:, None])
    pos = a_pos + (b_pos - a_pos) * frac[:, None, None]
    rot[on_frame] = a_rot[on_frame]
    pos[on_frame] = a_pos[on_frame]
    return rot, pos


def resample_clip(clip: Clip, fps: float) -> Clip:
    """The clip sampled at `fps`: output frame i is the motion at t = i / fps, for every t <= duration."""
    if not (isinstance(fps, (int, float, np.floating, np.integer)) and np.isfinite(fps) and fps > 0):
        raise StatematchError(f"clip {clip.name!r}: target fps must be a positive number, got {fps!r}")
    fps = float(fps)
    if fps == clip.fps or clip.num_frames == 0:
        return clip.with_motion(clip.local_rotations.copy(), clip.local_positions.copy())
    count = int(np.floor(clip.duration * fps + _TIME_EPS)) + 1
    rot, pos = sample_clip(clip, np.arange(count) / fps)
    return clip.with_motion(rot, pos, fps=fps)


def trim_clip(clip: Clip, start: int, stop: int | None = None) -> Clip:
    """Frames `[start, stop)` of the clip (stop defaults to the end); the name and source are kept."""
    frames = clip.num_frames
    stop = frames if stop is None else stop
    if not (isinstance(start, (int, np.integer)) and isinstance(stop, (int, np.integer))):
        raise StatematchError(f"clip {clip.name!r}: trim bounds must be integers, got {start!r} and {stop!r}")
    if not 0 <= start < stop <= frames:
        raise StatematchError(
            f"clip {clip.name!r}: cannot trim to frames [{start}, {stop}) of a {frames}-frame clip",
            hint=f"use 0 <= start < stop <= {frames}",
        )
    return clip.with_motion(clip.local_rotations[start:stop].copy(), clip.local_positions[start:stop].copy())


def concatenate_clips(clips: Sequence[Clip]) -> tuple[Array, Array, npt.NDArray[np.int64]]:
    """Stack clips of one skeleton and frame rate into rotations (F, J, 4), positions (F, J, 3) and
    ranges (R, 2) int64 of `[start, stop)` frame indices, one per clip in order."""
    clips = list(clips)
    if not clips:
        raise StatematchError("cannot concatenate an empty list of clips")
    first = clips[0]
    for clip in clips[1:]:
        differing = first.skeleton.same_hierarchy(clip.skeleton)
        if differing is not None:
            raise SkeletonError(
                f"clip {clip.name!r} has a different skeleton from clip {first.name!r} (first difference at "
                f"joint {differing!r})",
                path=clip.source_path,
                hint="every clip of a database must share one skeleton hierarchy",
            )
        if abs(clip.fps - first.fps) > 1e-9 * first.fps:
            raise StatematchError(
                f"clip {clip.name!r} runs at {clip.fps} fps but clip {first.name!r} at {first.fps} fps",
                path=clip.source_path,
                hint="resample_clip every clip to one frame rate first",
            )
    lengths = np.array([c.num_frames for c in clips], dtype=np.int64)
    stops = np.cumsum(lengths)
    ranges = np.stack([stops - lengths, stops], axis=1).astype(np.int64)
    rotations = np.concatenate([c.local_rotations for c in clips], axis=0)
    positions = np.concatenate([c.local_positions for c in clips], axis=0)
    return rotations, positions, ranges
