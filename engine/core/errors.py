"""One exception hierarchy for everything statematch raises on bad input.

Errors carry where the bad input entered (file, line, column or field) so the CLI can render them
once, as `file:line:col: error message`, without a traceback.
"""

from __future__ import annotations

from pathlib import Path


class StatematchError(Exception):
    """Base of every error statematch raises for bad input or bad state."""

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        col: int | None = None,
        hint: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.path = str(path) if path is not None else None
        self.line = line
        self.col = col
        self.hint = hint

    def location(self) -> str:
        """`file:line:col` with whatever parts are known (empty when none)."""
        parts = [p for p in (self.path, self.line, self.col) if p is not None]
        return ":".join(str(p) for p in parts)

    def __str__(self) -> str:
        where = self.location()
        text = f"{where}: {self.message}" if where else self.message
        if self.hint:
            text += f" (hint: {self.hint})"
        return text


class BvhError(StatematchError):
    """A BVH file that cannot be read or written."""


class SkeletonError(StatematchError):
    """A skeleton that lacks a required bone role or does not match another."""


class YamlError(StatematchError):
    """Authored YAML that is not well formed under the strict loader."""


class DatabaseError(StatematchError):
    """A manifest, store or database operation that cannot proceed."""


class TagQueryError(DatabaseError):
    """A tag query that does not parse or names an unknown tag."""


class SearchError(StatematchError):
    """A search request that is malformed (bad shapes, unknown backend)."""


class GraphError(StatematchError):
    """A gameplay graph that cannot be loaded or run."""


class MontageError(StatematchError):
    """A montage that cannot be played as asked."""


class ScenarioError(StatematchError):
    """An input scenario that cannot be loaded."""
