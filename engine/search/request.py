"""A search request: the query vector, which frames may answer it, where the player is, and the rules.

`tags` restricts the search to a subset of frames: None (every frame), a tag query string compiled by
the database (`db.subset(query)`), a `Subset`, a (F,) bool mask, or an array of frame indices.
`current_frame` is the frame the player would show next if it simply continued (its continuation
candidate); `history` lists recently selected frames as `(frame, seconds_since_selected)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
import numpy.typing as npt

from engine.core.errors import SearchError
from engine.database.model import Subset
from engine.search.settings import DEFAULT_SETTINGS, SearchSettings

TagsLike = Union[None, str, Subset, npt.NDArray[Any]]


@dataclass(frozen=True, eq=False)
class SearchRequest:
    """One motion-matching query.

    query: (D,) feature vector in the database's normalised space (`db.normalize(raw)` converts);
    tags: subset restriction (see module docstring); current_frame: continuation candidate or None;
    settings: the rules; history: ((frame, seconds_since_selected), ...) of recent selections.
    """

    query: npt.NDArray[np.float32]
    tags: TagsLike = None
    current_frame: int | None = None
    settings: SearchSettings = DEFAULT_SETTINGS
    history: tuple[tuple[int, float], ...] = field(default=())

    def __post_init__(self) -> None:
        q = np.asarray(self.query)
        if q.ndim != 1 or q.size == 0:
            raise SearchError(
                f"query must be a non-empty 1-D feature vector, got shape {q.shape}",
                hint="pass one (D,) vector per request; use search_batch for many",
            )
        if not np.issubdtype(q.dtype, np.number):
            raise SearchError(f"query must be numeric, got dtype {q.dtype}")
        q = np.ascontiguousarray(q, dtype=np.float32)
        if not np.all(np.isfinite(q)):
            raise SearchError("query contains NaN or infinite values", hint="check the trajectory prediction / normalisation")
        object.__setattr__(self, "query", q)
        if self.current_frame is not None:
            if isinstance(self.current_frame, (bool, np.bool_)) or not isinstance(self.current_frame, (int, np.integer)):
                raise SearchError(f"current_frame must be an int or None, got {self.current_frame!r}")
            object.__setattr__(self, "current_frame", int(self.current_frame))
        if not isinstance(self.settings, SearchSettings):
            raise SearchError(f"settings must be a SearchSettings, got {type(self.settings).__name__}")
        object.__setattr__(self, "history", _normalise_history(self.history))
        if isinstance(self.tags, (list, tuple)):
            object.__setattr__(self, "tags", np.asarray(self.tags))


def _normalise_history(history: Any) -> tuple[tuple[int, float], ...]:
    out: list[tuple[int, float]] = []
    try:
        items = list(history)
    except TypeError:
        raise SearchError(f"history must be a sequence of (frame, seconds_since_selected) pairs, got {history!r}") from None
    for item in items:
        try:
            frame, seconds = item
        except (TypeError, ValueError):
            raise SearchError(f"history entry {item!r} is not a (frame, seconds_since_selected) pair") from None
        if isinstance(frame, (bool, np.bool_)) or not isinstance(frame, (int, np.integer)):
            raise SearchError(f"history frame {frame!r} is not an int")
        seconds = float(seconds)
        if math.isnan(seconds):
            raise SearchError(f"history entry for frame {frame} has NaN seconds")
        out.append((int(frame), seconds))
    return tuple(out)
