"""A graph character's frame as the JSON message the live page reads (`type: frame`).

Fields: t (seconds since the session started), positions (J*3 world joint positions, flat), root, sim
(3 each), yaw (the root's facing, radians), desired / matched (S*3 trajectory samples, flat),
desired_dirs (S*3: the facing asked for at each desired sample), db_frame,
range_index, clip (the database range's name), state, searched, jumped, events, curves, and `search`
when the frame searched: its reason, status, chosen clip and time, total cost, cost per channel,
biases, the frames discarded by each rule, and the best few candidates and near misses
(engine.search.explain) with their clip names, times and costs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.viz.search_info import candidate_fields, clip_name, ghost_pose, plain, search_summary as summary_of


def _flat(array: Any, digits: int = 4) -> list[float]:
    return [round(float(v), digits) for v in np.asarray(array, dtype=np.float64).reshape(-1)]


def search_summary(result: Any, db: Any, reason: str | None) -> dict[str, Any]:
    """What the page shows of one SearchResult (engine.viz.search_info), with the search's reason."""
    return {"reason": reason, **summary_of(result, db)}


def frame_message(out: Any, hero: Any, t: float) -> dict[str, Any]:
    """The `frame` message of one GraphCharacter update `out` (a GraphFrame) at session time `t`."""
    db = hero.engine.db
    r = int(out.range_index)
    events = [plain(e) for e in out.events]
    msg: dict[str, Any] = {
        "type": "frame", "t": round(float(t), 6),
        "positions": _flat(out.global_positions), "root": _flat(out.root_position), "sim": _flat(out.sim_position),
        "yaw": round(float(out.root_yaw), 5), "desired": _flat(out.trajectory), "desired_dirs": _flat(out.trajectory_directions, 3), "matched": _flat(out.matched_trajectory),
        "db_frame": int(out.db_frame), "range_index": r, "clip": clip_name(db, r),
        "clip_time": round(float(out.time), 4), "state": hero.state, "searched": bool(out.searched),
        "jumped": bool(out.jumped), "events": events, "curves": plain(getattr(out, "curves", {}) or {}),
    }
    if out.searched and out.search is not None:
        reason = next((e.get("reason") for e in out.events if e.get("type") == "search"), None)
        msg["search"] = search_summary(out.search, db, reason)
        request = getattr(hero.character, "last_request", None)
        if request is not None and out.search.channel_costs:  # the ranked candidates (a learned search has none)
            msg["search"].update(candidate_fields(db, request))
        if out.search.frame >= 0:
            msg["search"]["ghost"] = ghost_pose(db, int(out.search.frame), out.root_position, out.root_rotation)
        for e in events:  # the page's search debugger reads the details off the search event
            if e.get("type") == "search":
                e.update({k: v for k, v in msg["search"].items() if k != "reason"})
    return msg


__all__ = ["frame_message", "search_summary"]
