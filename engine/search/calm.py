"""When the calm-jump holds give way: a clip that travels the wrong way is not held (docs/quality.md, "Jumps,
sixth pass").

The holds (`SearchSettings.min_segment_s`, `jump_margin`) keep a regular search from jumping right after a jump or
for a small relative gain. Holding a clip that travels where the character is asked to go costs nothing; holding one
that travels elsewhere (a walk-turn pivot at a run-speed flick, a turning step) costs direction compliance. So with
`hold_direction_deg` > 0 the holds apply only while the continuing frame's own travel over its first trajectory
sample lies within that many degrees of the query's (the prediction's) and covers at least half its distance, or
while the query barely moves. With `hold_winner_deg` > 0 (on by default since "Jumps, ninth pass") they give way only
to a winner that itself travels within that angle of the query's and either covers half its distance or gains at
least `WINNER_GAIN` of it over the clip playing, along the asked direction: a jump from one wrong-way clip to another
buys no direction (a run-speed flick's cascade from one slow walk-turn pivot to the next), so it is held like any
other, while a clip that sets off the asked way from a standstill (a strafe's or a reversal's start, still short of
half the asked distance over the first sample) is let in (docs/quality.md, "Jumps, seventh pass" and "ninth pass").
One function, read by the Python frame, the compiled frame and the crowd alike.
"""

from __future__ import annotations

import math
from typing import Any

from engine.database.model import MotionDatabase

# Below this speed (m/s) over the first trajectory sample the query stands: the holds apply whatever the clip does.
MOVING_SPEED = 0.3
# A winner short of half the asked distance still buys direction when its progress along the asked direction beats
# the clip playing by at least this share of the asked distance (docs/quality.md, "Jumps, ninth pass": at 0.1
# LaFAN1's strafe box and reversals keep their direction; the half-distance test alone held them in a clip
# that travels the wrong way until a winner had picked up half the speed).
WINNER_GAIN = 0.1


FIRST_SAMPLE_CACHE_KEY = "search.calm.first_sample"  # db._cache key of `_first_sample`'s answer


def _first_sample(db: MotionDatabase) -> tuple[int, float] | None:
    """(column, sample time) of the nearest *future* trajectory_position sample's x (z is the next column; sample k
    sits at columns start + 2k), or None when the layout has none. Past samples (negative times) say where the
    clip came from, not where it goes, so they are skipped. Worked out once per database and feature layout and
    kept in the database's own cache (`db._cache`): scanning the layout cost every regular search ~2.5 µs.
    A database-like object without `_cache` (tests build them from a layout alone) is scanned on each call."""
    layout = db.feature_layout
    cache = getattr(db, "_cache", None)  # (a database-like object without one scans every time)
    if cache is None:
        return _scan_first_sample(layout)
    found = cache.get(FIRST_SAMPLE_CACHE_KEY)
    if found is not None and found[0] is layout:  # (the entry holds the layout: another layout scans anew)
        return found[1]
    first = _scan_first_sample(layout)
    cache[FIRST_SAMPLE_CACHE_KEY] = (layout, first)
    return first


def _scan_first_sample(layout: Any) -> tuple[int, float] | None:
    """`_first_sample` read from a feature layout."""
    for channel in layout.channels:
        if channel.kind != "trajectory_position" or not channel.times:
            continue
        future = [(t, k) for k, t in enumerate(channel.times) if t > 0.0 and channel.start + 2 * k + 1 < channel.stop]
        if future:
            t, k = min(future)
            return channel.start + 2 * k, float(t)
    return None


def holds_lifted(db: MotionDatabase, request: Any, regular: bool, min_segment_s: float, jump_margin: float,
                 best: int = -1) -> bool:
    """Whether a search's holds are off this time: a regular search (`regular`) with a hold set whose clip
    travels the wrong way (`holds_give_way`; `best`: the search's winner, read by `hold_winner_deg`).
    The compiled frame and the crowd, which carry the holds as numbers, ask this; `Character._calm_hold` asks
    `holds_give_way` once it has a hold to lift."""
    return regular and (min_segment_s > 0.0 or jump_margin > 0.0) and holds_give_way(db, request, best)


def holds_give_way(db: MotionDatabase, request: Any, best: int = -1) -> bool:
    """Whether a regular search's holds (min segment, jump margin) are lifted for this request: its settings'
    `hold_direction_deg` is on, it has a current frame, the query moves, and the current frame's own travel over
    the first trajectory sample is more than that angle off the query's or under half its distance. With
    `hold_winner_deg` > 0 the winner `best` must itself buy direction (`_winner_buys`): a jump from one wrong-way
    clip to another buys none, so the holds stay."""
    settings = request.settings
    degrees = settings.hold_direction_deg
    current = request.current_frame
    if degrees <= 0.0 or current is None or not 0 <= current < db.num_frames:
        return False
    first = _first_sample(db)
    if first is None:
        return False
    col, t = first
    mean, scale = db.feature_mean, db.feature_scale
    mx, sx, mz, sz = float(mean[col]), float(scale[col]), float(mean[col + 1]), float(scale[col + 1])
    qx, qz = float(request.query[col]) * sx + mx, float(request.query[col + 1]) * sz + mz
    if math.hypot(qx, qz) < MOVING_SPEED * t:
        return False
    if _travels_asked(db, current, col, (qx, qz), math.cos(math.radians(degrees))):
        return False
    winner = settings.hold_winner_deg
    if winner > 0.0 and 0 <= best < db.num_frames:
        return _winner_buys(db, current, best, col, (qx, qz), math.cos(math.radians(winner)))
    return True


def _winner_buys(db: MotionDatabase, current: int, best: int, col: int, asked: tuple[float, float],
                 cos: float) -> bool:
    """Whether the winner `best` buys direction over the wrong-way clip at `current`: its own travel over the first
    trajectory sample lies within the angle whose cosine is `cos` of the asked travel, and it either covers half the
    asked distance or its progress along the asked direction exceeds the current frame's by `WINNER_GAIN` of the
    asked distance. Written as "not off and not short", so a NaN travel of the winner lifts the holds, as with
    `hold_winner_deg` off."""
    qx, qz = asked
    wx, wz = _travel(db, best, col)
    distance, own = math.hypot(qx, qz), math.hypot(wx, wz)
    if qx * wx + qz * wz < cos * distance * own:
        return False
    if not own < 0.5 * distance:
        return True
    cx, cz = _travel(db, current, col)
    return qx * (wx - cx) + qz * (wz - cz) >= WINNER_GAIN * distance * distance


def _travel(db: MotionDatabase, frame: int, col: int) -> tuple[float, float]:
    """`frame`'s own travel (x, z, metres) to the first trajectory sample (columns col, col + 1), denormalised."""
    mean, scale = db.feature_mean, db.feature_scale
    row = db.features[frame]
    return (float(row[col]) * float(scale[col]) + float(mean[col]),
            float(row[col + 1]) * float(scale[col + 1]) + float(mean[col + 1]))


def _travels_asked(db: MotionDatabase, frame: int, col: int, asked: tuple[float, float], cos: float) -> bool:
    """Whether `frame`'s own travel over the first trajectory sample (columns col, col + 1) covers half the
    asked travel and lies within the angle whose cosine is `cos` of it. Written as "not short and not off", so a
    NaN travel counts as travelling the asked way: the current frame's holds then stay, as the rule's first form
    (sixth pass) kept them."""
    ox, oz = _travel(db, frame, col)
    qx, qz = asked
    distance, own = math.hypot(qx, qz), math.hypot(ox, oz)
    return not (own < 0.5 * distance or qx * ox + qz * oz < cos * distance * own)
