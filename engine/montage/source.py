"""Where montage poses come from: a small protocol, and an implementation over in-memory Clips.

A PoseSource answers two questions about a segment's `clip` name: how long is it and at what frame
rate (`info`), and what is the local pose at a clip second (`sample`, interpolated: continuous time).
Database ranges can implement the same protocol later without the montage layer changing.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import MontageError
from engine.core.suggest import suggestion_hint
from engine.motion.clip import Clip

Pose = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]


@dataclass(frozen=True)
class ClipInfo:
    """Length of a clip in seconds (first to last frame) and its frame rate."""

    duration: float
    fps: float


@runtime_checkable
class PoseSource(Protocol):
    """Anything that can sample local poses of named clips."""

    def info(self, clip: str) -> ClipInfo | None:
        """Duration and fps of `clip`, or None when the source has no such clip."""

    def sample(self, clip: str, time: float) -> Pose:
        """Local rotations (J, 4) and positions (J, 3) of `clip` at `time` seconds (clamped to the clip)."""


def sample_clip(clip: Clip, time: float) -> Pose:
    """Interpolated local pose of `clip` at `time` seconds: slerp/lerp between the two nearest frames.

    Times outside the clip clamp to its first/last frame. Returns rotations (J, 4), positions (J, 3).
    """
    n = clip.num_frames
    x = float(np.clip(time * clip.fps, 0.0, n - 1))
    i = min(int(np.floor(x)), n - 1)
    a = x - i
    if a == 0.0 or i == n - 1:
        # On a frame exactly: return the stored frame bit for bit (no interpolation round-off).
        return clip.local_rotations[i].copy(), clip.local_positions[i].copy()
    rot = quat.slerp(clip.local_rotations[i], clip.local_rotations[i + 1], a)
    pos = clip.local_positions[i] * (1.0 - a) + clip.local_positions[i + 1] * a
    return rot, pos


class ClipPoseSource:
    """A PoseSource over named Clips (all on the same skeleton as the character)."""

    def __init__(self, clips: Mapping[str, Clip]) -> None:
        self._clips = dict(clips)

    @classmethod
    def from_files(
        cls, paths: Mapping[str, str | Path], loader: Callable[[str | Path], Clip] | None = None
    ) -> "ClipPoseSource":
        """Load each `name -> path` with `loader` (default: `engine.motion.bvh.load_bvh`)."""
        if loader is None:
            from engine.motion.bvh import load_bvh

            loader = load_bvh
        return cls({name: loader(path) for name, path in paths.items()})

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._clips)

    def clip(self, name: str) -> Clip:
        try:
            return self._clips[name]
        except KeyError:
            raise MontageError(
                f"no clip named {name!r} in the montage pose source",
                hint=suggestion_hint(name, self._clips, what="clips"),
            ) from None

    def info(self, clip: str) -> ClipInfo | None:
        c = self._clips.get(clip)
        return None if c is None else ClipInfo(duration=c.duration, fps=c.fps)

    def sample(self, clip: str, time: float) -> Pose:
        return sample_clip(self.clip(clip), time)


def segment_index(starts: npt.NDArray[np.float64], time: float) -> int:
    """Index of the segment whose `[start, next start)` holds `time` (the last one holds the end)."""
    return max(0, min(bisect.bisect_right(starts.tolist(), time) - 1, len(starts) - 1))
