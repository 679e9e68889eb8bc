"""A montage compiled to its timeline: segments, sections and notifies as plain sorted tuples.

Montage time runs from 0 to `length` seconds. Segment k covers `[start_k, end_k)` of it and maps
montage time t to clip time `clip_start_k + (t - start_k) * rate_k`. Section i covers
`[section_starts[i], section_ends[i])`; its `next` is a section index or -1 (the montage ends there).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property

from engine.core.errors import MontageError
from engine.core.suggest import suggestion_hint
from engine.montage.model import MontageSpec, SegmentSpec
from engine.montage.source import ClipInfo, PoseSource

DEFAULT_SECTION = "Default"


@dataclass(frozen=True)
class Segment:
    """One compiled segment: clip seconds `[clip_start, clip_end]` on montage seconds `[start, end)`."""

    clip: str
    clip_start: float
    clip_end: float
    start: float
    end: float
    rate: float


@dataclass(frozen=True, eq=False)
class CompiledMontage:
    """Everything the player needs about one montage, resolved against a pose source."""

    name: str
    spec: MontageSpec
    length: float
    segments: tuple[Segment, ...]
    section_names: tuple[str, ...]
    section_starts: tuple[float, ...]
    section_ends: tuple[float, ...]
    section_next: tuple[int, ...]
    notify_names: tuple[str, ...]
    notify_times: tuple[float, ...]
    state_names: tuple[str, ...]
    state_begins: tuple[float, ...]
    state_ends: tuple[float, ...]

    @property
    def slot(self) -> str:
        return self.spec.slot

    @property
    def key_times(self) -> tuple[float, ...]:
        """Every authored time (section bounds, notifies, window bounds, curve keys), sorted, without repeats."""
        cached = self.__dict__.get("_key_times")
        if cached is None:
            curve_keys = tuple(float(k.time) for c in self.spec.curves for k in c.keys)
            cached = tuple(sorted(set(self.section_starts + self.section_ends + self.notify_times
                                      + self.state_begins + self.state_ends + curve_keys + (0.0, self.length))))
            object.__setattr__(self, "_key_times", cached)
        return cached

    def snap(self, time: float, eps: float = 1e-9) -> float:
        """`time`, or the authored time within `eps` of it: positions reached through float sums of
        ticks land exactly on the notify / boundary they were meant to reach."""
        keys = self.key_times
        i = bisect.bisect_left(keys, time)
        for k in (i - 1, i):
            if 0 <= k < len(keys) and abs(keys[k] - time) <= eps:
                return keys[k]
        return time

    def section_index(self, name: str) -> int:
        """Index of section `name`; a MontageError with a did-you-mean hint when it does not exist."""
        try:
            return self.section_names.index(name)
        except ValueError:
            raise MontageError(
                f"montage {self.name!r} has no section {name!r}",
                hint=suggestion_hint(name, self.section_names, what="sections"),
            ) from None

    def section_at(self, time: float) -> int:
        """The section whose `[start, end)` holds `time` (the last section holds the montage end)."""
        i = bisect.bisect_right(self.section_starts, time) - 1
        return max(0, min(i, len(self.section_starts) - 1))

    @cached_property
    def _segment_starts(self) -> tuple[float, ...]:
        """The segments' start seconds (a montage's segments never change: computed once)."""
        return tuple(s.start for s in self.segments)

    def clip_time(self, time: float) -> tuple[str, float]:
        """(clip name, clip second) shown at montage second `time` (clamped to the montage)."""
        t = min(max(time, 0.0), self.length)
        starts = self._segment_starts
        k = max(0, min(bisect.bisect_right(starts, t) - 1, len(self.segments) - 1))
        seg = self.segments[k]
        return seg.clip, min(seg.clip_start + (t - seg.start) * seg.rate, seg.clip_end)


def segment_bounds(seg: SegmentSpec, info: ClipInfo | None) -> tuple[float | None, float | None]:
    """Clip seconds (start, end) of a segment; None where it cannot be known without the clip."""
    fps = info.fps if info is not None else None
    if seg.start_frame is not None:
        start = seg.start_frame / fps if fps else None
    else:
        start = seg.start if seg.start is not None else 0.0
    if seg.end_frame is not None:
        end = seg.end_frame / fps if fps else None
    elif seg.end is not None:
        end = seg.end
    else:
        end = info.duration if info is not None else None
    return start, end


def compile_montage(name: str, spec: MontageSpec, source: PoseSource) -> CompiledMontage:
    """Resolve `spec` against the clips of `source`; raise MontageError on the first error found.

    The checks are those of `engine.montage.validate.validate_montage` (which reports all of them).
    """
    from engine.montage.validate import validate_montage

    problems = [d for d in validate_montage(name, spec, clips=_infos(spec, source)) if d.severity == "error"]
    if problems:
        p = problems[0]
        raise MontageError(f"[{p.code}] {p.message}", hint=p.hint or None)

    segments = []
    t = 0.0
    for seg in spec.segments:
        start, end = segment_bounds(seg, source.info(seg.clip))
        assert start is not None and end is not None  # guaranteed: validation knew every clip
        span = (end - start) / seg.play_rate
        segments.append(Segment(seg.clip, start, end, t, t + span, seg.play_rate))
        t += span
    length = t

    if spec.sections:
        names = tuple(s.name for s in spec.sections)
        starts = tuple(float(s.start) for s in spec.sections)
        nexts = tuple(names.index(s.next) if s.next is not None else -1 for s in spec.sections)
    else:
        names, starts, nexts = (DEFAULT_SECTION,), (0.0,), (-1,)
    ends = starts[1:] + (length,)

    order = sorted(range(len(spec.notifies)), key=lambda i: (spec.notifies[i].time, i))
    states = sorted(range(len(spec.notify_states)), key=lambda i: (spec.notify_states[i].begin, i))
    return CompiledMontage(
        name=name,
        spec=spec,
        length=length,
        segments=tuple(segments),
        section_names=names,
        section_starts=starts,
        section_ends=ends,
        section_next=nexts,
        notify_names=tuple(spec.notifies[i].name for i in order),
        notify_times=tuple(float(spec.notifies[i].time) for i in order),
        state_names=tuple(spec.notify_states[i].name for i in states),
        state_begins=tuple(float(spec.notify_states[i].begin) for i in states),
        state_ends=tuple(float(spec.notify_states[i].end) for i in states),
    )


def _infos(spec: MontageSpec, source: PoseSource) -> dict[str, ClipInfo]:
    out = {}
    for seg in spec.segments:
        info = source.info(seg.clip)
        if info is not None:
            out[seg.clip] = info
    return out
