"""Where montage poses come from: a small protocol, and an implementation over in-memory Clips.

A PoseSource answers two questions about a segment's `clip` name: how long is it and at what frame
rate (`info`), and what is the local pose at a clip second (`sample`, interpolated: continuous time).
Database ranges can implement the same protocol later without the montage layer changing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from engine.core.errors import MontageError
from engine.core.suggest import suggestion_hint
from engine.montage.slerp import slerp_rows
from engine.motion.clip import Clip

if TYPE_CHECKING:
    from engine.montage.model import MontageSpec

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


def _clamped(x: float, top: int) -> float:
    """`float(np.clip(x, 0.0, top))` for a float x, without numpy's per-call cost (a NaN stays NaN)."""
    x = float(x)
    if x != x:
        return x
    return min(max(x, 0.0), float(top))


def sample_clip(clip: Clip, time: float) -> Pose:
    """Interpolated local pose of `clip` at `time` seconds: slerp/lerp between the two nearest frames.

    Times outside the clip clamp to its first/last frame. Returns rotations (J, 4), positions (J, 3).
    """
    n = clip.num_frames
    x = _clamped(time * clip.fps, n - 1)
    i = min(math.floor(x), n - 1)
    a = x - i
    if a == 0.0 or i == n - 1:
        # On a frame exactly: return the stored frame bit for bit (no interpolation round-off).
        return clip.local_rotations[i].copy(), clip.local_positions[i].copy()
    rot = slerp_rows(clip.local_rotations[i], clip.local_rotations[i + 1], a)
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


class DatabasePoseSource:
    """A PoseSource over the named ranges of a motion database (`MotionDatabase.range_names`).

    Poses are the database's stored float32 local poses, interpolated in float64 within the range.
    """

    def __init__(self, db) -> None:  # noqa: ANN001 - any object with the MotionDatabase pose fields
        self.db = db
        self._index = {name: k for k, name in enumerate(db.range_names)}
        self._ranges: dict[str, tuple[int, int]] = {}  # clip -> (start, stop), filled as clips are sampled

    def _range(self, clip: str) -> tuple[int, int]:
        k = self._index.get(clip)
        if k is None:
            raise MontageError(f"the motion database has no range named {clip!r}",
                               hint=suggestion_hint(clip, self._index, what="ranges"))
        start, stop = (int(x) for x in self.db.ranges[k])
        return start, stop

    def info(self, clip: str) -> ClipInfo | None:
        if clip not in self._index:
            return None
        start, stop = self._range(clip)
        return ClipInfo(duration=max(stop - start - 1, 0) / float(self.db.fps), fps=float(self.db.fps))

    def sample(self, clip: str, time: float) -> Pose:
        found = self._ranges.get(clip)
        if found is None:
            found = self._ranges[clip] = self._range(clip)
        start, stop = found
        x = _clamped(time * float(self.db.fps), stop - start - 1)
        i = min(math.floor(x), stop - start - 1)
        a = x - i
        r0 = np.asarray(self.db.local_rotations[start + i], dtype=np.float64)
        p0 = np.asarray(self.db.local_positions[start + i], dtype=np.float64)
        if a == 0.0 or i == stop - start - 1:
            return r0.copy(), p0.copy()
        r1 = np.asarray(self.db.local_rotations[start + i + 1], dtype=np.float64)
        p1 = np.asarray(self.db.local_positions[start + i + 1], dtype=np.float64)
        return slerp_rows(r0, r1, a), p0 * (1.0 - a) + p1 * a


class ChainedPoseSource:
    """Several PoseSources in priority order: a clip comes from the first source that knows it."""

    def __init__(self, *sources: PoseSource) -> None:
        self.sources = sources
        self._found: dict[str, PoseSource] = {}  # clip -> the source that has it (sources do not change)

    def _find(self, clip: str) -> PoseSource | None:
        found = self._found.get(clip)
        if found is not None:
            return found
        for s in self.sources:
            if s.info(clip) is not None:
                self._found[clip] = s
                return s
        return None

    def info(self, clip: str) -> ClipInfo | None:
        s = self._find(clip)
        return None if s is None else s.info(clip)

    def sample(self, clip: str, time: float) -> Pose:
        s = self._find(clip)
        if s is None:
            raise MontageError(f"no pose source has a clip named {clip!r}")
        return s.sample(clip, time)


def build_pose_source(
    montages: Mapping[str, "MontageSpec"],
    *,
    base_dir: str | Path = ".",
    db=None,  # noqa: ANN001 - a MotionDatabase (its named ranges), optional
    skeleton=None,  # noqa: ANN001 - the character's Skeleton: loaded clips must match it
    loader: Callable[[str | Path], Clip] | None = None,
) -> PoseSource:
    """A PoseSource for every segment clip of `montages`.

    A clip name that is a range of `db` samples the database; any other name is a file path
    (relative to `base_dir`, typically the graph's folder) loaded once with `loader` (default
    `load_bvh`). A missing file or a clip whose hierarchy differs from `skeleton` is a MontageError.
    """
    ranges = set(getattr(db, "range_names", ()) or ())
    files: dict[str, Clip] = {}
    for name, spec in montages.items():
        for k, seg in enumerate(spec.segments):
            if seg.clip in ranges or seg.clip in files:
                continue
            path = Path(seg.clip)
            if not path.is_absolute():
                path = Path(base_dir) / path
            if not path.is_file():
                hint = (f"it is neither a file nor one of the database's {len(ranges)} ranges"
                        if db is not None else "the path is relative to the graph file")
                raise MontageError(f"montage {name!r} segment {k}: clip {seg.clip!r} not found at {path}", hint=hint)
            if loader is None:
                from engine.motion.bvh import load_bvh

                loader = load_bvh
            clip = loader(path)
            if skeleton is not None:
                differs = skeleton.same_hierarchy(clip.skeleton)
                if differs is not None:
                    raise MontageError(
                        f"montage {name!r}: clip {seg.clip!r} has another skeleton than the character "
                        f"(first difference at joint {differs!r})",
                        path=path, hint="montage clips must use the character's joint names and hierarchy")
            files[seg.clip] = clip
    sources: list[PoseSource] = [ClipPoseSource(files)]
    if db is not None:
        sources.insert(0, DatabasePoseSource(db))
    return sources[0] if len(sources) == 1 else ChainedPoseSource(*sources)


def clip_infos(montages: Mapping[str, "MontageSpec"], source: PoseSource) -> dict[str, ClipInfo]:
    """name -> ClipInfo of every segment clip `source` knows (for `validate_montage(clips=...)`)."""
    out: dict[str, ClipInfo] = {}
    for spec in montages.values():
        for seg in spec.segments:
            info = source.info(seg.clip)
            if info is not None:
                out[seg.clip] = info
    return out
