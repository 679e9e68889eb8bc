"""Montage events: their types, fields, and the order they come out of `MontageLayer.advance`.

Every event is a plain dict with
  type      one of EVENT_TYPES
  montage   montage name;  slot: the slot it plays in
  name      the notify / notify-state / section name (the montage name for montage_* events)
  time      montage seconds where it happened
  offset    seconds into the tick (0..dt) at which it happened, so callers can place it in real time
  instance  serial number of the montage instance (tells apart two plays of one montage that overlap)
plus `reason` on notify_end, `interrupted` on montage_blending_out / montage_ended, and `previous` and
`via` ("link" | "jump") on section_changed.

Order within one `advance(dt)`: by `offset` (what happened earlier in the tick comes first; a large
dt yields every crossed notify in time order, each loop pass in turn); at the same instant, causes
before consequences (a section's exit before what entering the next section fires); and then by type
in this documented order:
  notify_end, notify, notify_begin, section_changed, montage_blending_out, montage_ended.

Crossing rule (exact at any dt): playing forwards a tick moves the position from p to p'; a point at
time n fires when p < n <= p' (so it fires on the tick the position reaches it), and also when n == p
if p is an entry point (play start, section entry, jump target). A point exactly at a section's end
belongs to the section that starts there (a section covers `[start, end)`), except the montage's own
end, where the position comes to rest and fires it. Playing backwards mirrors all of this.

notify_end reasons: `ended` (the window's end was crossed), `section_changed` (a section link moved
the position out of the window), `jumped` (jump_to_section), `stopped` (stop), `interrupted` (another
montage of the slot group started), `montage_ended` (the montage finished while the window was open).
Each notify_begin gets exactly one notify_end.
"""

from __future__ import annotations

from typing import Any

NOTIFY_END = "notify_end"
NOTIFY = "notify"
NOTIFY_BEGIN = "notify_begin"
SECTION_CHANGED = "section_changed"
BLENDING_OUT = "montage_blending_out"
ENDED = "montage_ended"

EVENT_TYPES: tuple[str, ...] = (NOTIFY_END, NOTIFY, NOTIFY_BEGIN, SECTION_CHANGED, BLENDING_OUT, ENDED)
RANK = {t: i for i, t in enumerate(EVENT_TYPES)}

END_REASONS: tuple[str, ...] = ("ended", "section_changed", "jumped", "stopped", "interrupted", "montage_ended")


def make_event(kind: str, montage: str, slot: str, name: str, time: float, offset: float, **extra: Any) -> dict[str, Any]:
    """One event dict with the common fields first (see the module docstring)."""
    event: dict[str, Any] = {
        "type": kind,
        "montage": montage,
        "slot": slot,
        "name": name,
        "time": float(time),
        "offset": float(offset),
    }
    event.update(extra)
    return event
