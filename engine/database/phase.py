"""Per-foot contact and phase feature columns, from the database's own foot-contact labels.

`foot_contact`: (F, 2) the left and right contact labels as 0/1. Matched like any feature, a candidate
whose planted feet disagree with the current frame's pays weight² per foot (in normalised units): a
contact-disagreement transition cost that flows through every search kernel unchanged.

`foot_phase`: (F, 4) each foot's gait phase on the unit circle, (cos, sin) for the left foot then the
right. The phase runs from 0 to pi over each contact and from pi to 2 pi over each flight, linearly in
time inside the segment (the seed's "phase" at the feature level: two frames at the same point of the
same foot's step cycle lie close whatever their pose). A segment longer than `max_segment_s` (a stand,
a held pose) is not a step: the phase holds at the segment's middle (pi/2 in contact, 3 pi/2 in flight)
there, so standing frames match each other and not a random point of a step. Segments cut by a range's
first or last frame take the visible part as the whole (clips start and end mid-step; a few frames).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

MAX_SEGMENT_S = 1.0
"""Longest contact or flight (s) that still counts as part of a step (longer: a stand; its phase holds)."""


def foot_contact_columns(contacts: npt.NDArray[np.bool_]) -> FloatArray:
    """(F, 2) the contact labels (F, 2) as floats: 1 planted, 0 not."""
    return np.asarray(contacts, dtype=np.float64).reshape(len(contacts), 2)


def foot_phases(contacts: npt.NDArray[np.bool_], ranges: npt.NDArray[np.int64], fps: float,
                max_segment_s: float = MAX_SEGMENT_S) -> FloatArray:
    """(F, 2) phase in [0, 2 pi) of each foot at every frame (see the module docstring), per range."""
    flags = np.asarray(contacts, dtype=bool).reshape(len(contacts), -1)
    out = np.zeros(flags.shape, dtype=np.float64)
    longest = max_segment_s * fps
    for start, stop in np.asarray(ranges, dtype=np.int64):
        for foot in range(flags.shape[1]):
            c = flags[start:stop, foot]
            if not len(c):
                continue
            edges = np.flatnonzero(np.diff(c.astype(np.int8))) + 1
            bounds = np.concatenate([[0], edges, [len(c)]])
            for a, b in zip(bounds[:-1], bounds[1:]):
                base = 0.0 if c[a] else math.pi
                n = b - a
                if n > longest:
                    out[start + a:start + b, foot] = base + 0.5 * math.pi
                else:
                    out[start + a:start + b, foot] = base + math.pi * (np.arange(n) + 0.5) / n
    return out


def foot_phase_columns(contacts: npt.NDArray[np.bool_], ranges: npt.NDArray[np.int64], fps: float,
                       max_segment_s: float = MAX_SEGMENT_S) -> FloatArray:
    """(F, 4): (cos, sin) of the left foot's phase, then the right's."""
    phase = foot_phases(contacts, ranges, fps, max_segment_s)
    out = np.empty((len(phase), 2 * phase.shape[1]))
    out[:, 0::2] = np.cos(phase)
    out[:, 1::2] = np.sin(phase)
    return out
