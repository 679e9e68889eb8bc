"""What the search debugger shows of one search, as plain JSON: the recorded runs' search events and the
live page's `search` field carry the same keys.

`search_summary(result, db)`: status, chosen frame, its clip name and time, total cost, cost per channel,
biases, the continuation's cost, the frame counts and the frames discarded by each rule.
`request_fields(request)`: enough of the SearchRequest to answer it again later (query, tags, current
frame, history, the non-default settings); `request_from_fields` rebuilds it.
`ghost_pose(db, frame, root_position, root_rotation)`: the chosen frame's pose placed at the character.
`candidate_fields(db, request, top)`: the ranked candidates of `engine.search.explain` (`best`: the
cheapest jump candidates; `near_misses`: the cheapest frames a rule removed, with the rule).
"""

from __future__ import annotations

import functools
from typing import Any, Mapping

import numpy as np

from engine.search.explain import DEFAULT_TOP, explain
from engine.search.request import SearchRequest
from engine.search.settings import SearchSettings
from engine.viz.rundir import plain


def clip_name(db: Any, range_index: int) -> str | None:
    names = getattr(db, "range_names", ())
    return str(names[range_index]) if 0 <= range_index < len(names) else None


def search_summary(result: Any, db: Any) -> dict[str, Any]:
    """The debugger's fields of one SearchResult (engine.search.result)."""
    return plain({
        "status": result.status, "frame": int(result.frame), "clip": clip_name(db, int(result.range_index)),
        "clip_time": float(result.time), "cost": float(result.cost), "channel_costs": dict(result.channel_costs),
        "bias": dict(result.bias), "continuing_cost": result.continuing_cost, "considered": int(result.considered),
        "candidates": int(result.candidates), "discarded": dict(result.discarded),
    })


def request_fields(request: SearchRequest) -> dict[str, Any] | None:
    """The request as JSON (None when its subset is not a tag query: a mask or frame list is not kept)."""
    tags = request.tags
    if not (tags is None or isinstance(tags, str)):
        return None
    settings = request.settings.model_dump(mode="json", exclude_defaults=True)
    return {"query": [float(v) for v in request.query], "tags": tags, "current_frame": request.current_frame,
            "history": [[int(f), float(s)] for f, s in request.history], "settings": settings}


def request_from_fields(fields: Mapping[str, Any]) -> SearchRequest:
    """The SearchRequest `request_fields` wrote (the query back in float32, as it was)."""
    return SearchRequest(query=np.asarray(fields["query"], dtype=np.float32), tags=fields.get("tags"),
                         current_frame=fields.get("current_frame"),
                         settings=SearchSettings(**(fields.get("settings") or {})),
                         history=tuple((int(f), float(s)) for f, s in fields.get("history") or ()))


@functools.lru_cache(maxsize=8)
def _levels(parents: tuple[int, ...]) -> Any:
    from engine.runtime.pose import kinematic_levels

    return kinematic_levels(parents)


def ghost_pose(db: Any, frame: int, root_position: Any, root_rotation: Any) -> list[float]:
    """World joint positions (J*3, flat, mm-rounded) of database frame `frame`, carried from where the clip
    stands to the character's root (position and facing): the pose a search chose, drawn beside the shown one."""
    from engine.core import quat
    from engine.runtime.pose import forward_kinematics_levels

    g = forward_kinematics_levels(_levels(tuple(int(p) for p in db.skeleton.parents)), db.local_rotations[frame],
                                  db.local_positions[frame])
    rel = quat.inv_rotate(np.asarray(db.root_rotations[frame], dtype=np.float64),
                          g - np.asarray(db.root_positions[frame], dtype=np.float64))
    world = quat.rotate(np.asarray(root_rotation, dtype=np.float64), rel) + np.asarray(root_position)
    return [round(float(v), 4) for v in world.reshape(-1)]


def candidate_fields(db: Any, request: SearchRequest, top: int = DEFAULT_TOP) -> dict[str, Any]:
    """`best` and `near_misses` of the request (see the module docstring), JSON-ready."""
    ex = explain(db, request, top=top).to_dict()
    return plain({"best": ex["best"], "near_misses": ex["near_misses"]})


__all__ = ["candidate_fields", "clip_name", "ghost_pose", "plain", "request_fields", "request_from_fields", "search_summary"]
