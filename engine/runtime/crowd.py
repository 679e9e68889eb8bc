"""Crowds: `engine.spawn_crowd(n)` steps N graph characters of one engine with one batched search per frame.

`crowd.update(dt, inputs)` takes the frame's inputs per character — a list of n mappings (as
`GraphCharacter.update` takes), a mapping of input name to n per-character values (a column: an (n, 2)
array for a vec2 like `stick`, a list of strings for an enum), or None — and returns the n FrameOutputs.
Each character keeps its own state machine, montages, events and motion-matching state; the crowd runs
every character's frame up to its search (`GraphCharacter.steps`), answers all the frame's requests with
one `search_batch` call (grouped by subset and settings, one compiled call per group) and finishes the
frames. The motion equals N separate characters' (`tests/runtime/test_crowd.py`).

Level of detail: `importance` (n,) in [0, 1] per character (default 1) stretches a character's regular
search interval by `1 / max(importance, lod_floor)`; forced searches (a policy change, a range or subset
end, an input spike) still happen on time. At importance 1 the motion is exactly a single character's.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.runtime.character import FrameOutput
from engine.runtime.settings import CharacterSettings

# The lowest importance the level of detail honours (a character searches at least every 1/LOD_FLOOR intervals).
LOD_FLOOR = 0.1


class Crowd:
    """N graph characters of one engine, stepped together (see the module docstring)."""

    def __init__(self, engine: Any, n: int, settings: CharacterSettings | Sequence[CharacterSettings] | None = None,
                 importance: npt.ArrayLike | None = None) -> None:
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
            raise StatematchError(f"a crowd needs a whole number of characters >= 0, got {n!r}")
        n = int(n)
        if settings is None or isinstance(settings, CharacterSettings):
            per = [settings] * n
        else:
            per = list(settings)
            if len(per) != n:
                raise StatematchError(f"{len(per)} settings given for a crowd of {n} characters",
                                      hint="pass one CharacterSettings, or exactly one per character")
        self.engine = engine
        self.characters = [engine.spawn(s) for s in per]
        self._base_interval = [c.character.settings.search_interval for c in self.characters]
        self.importance = np.ones(n)
        if importance is not None:
            self.set_importance(importance)

    def __len__(self) -> int:
        return len(self.characters)

    def set_importance(self, importance: npt.ArrayLike) -> None:
        """Per-character importance in [0, 1] (level of detail, see the module docstring)."""
        values = np.asarray(importance, dtype=np.float64).reshape(-1)
        if values.shape[0] != len(self) or not np.all(np.isfinite(values)) or np.any(values < 0) or np.any(values > 1):
            raise StatematchError(f"importance needs {len(self)} values in [0, 1]",
                                  hint="one float per character, 1 = full detail")
        self.importance = values
        for c, base, imp in zip(self.characters, self._base_interval, values.tolist()):
            interval = base / max(imp, LOD_FLOOR)
            if c.character.settings.search_interval != interval:
                c.character.settings = replace(c.character.settings, search_interval=interval)

    @property
    def states(self) -> list[str]:
        """Each character's active leaf state."""
        return [c.state for c in self.characters]

    def update(self, dt: float, inputs: Sequence[Mapping[str, Any]] | Mapping[str, Any] | None = None
               ) -> list[FrameOutput]:
        """Advance every character by `dt` seconds; returns their FrameOutputs in order."""
        from engine.search import search_batch

        rows = self._rows(inputs)
        characters = self.characters
        outputs: list[Any] = [None] * len(characters)
        steps = [c.steps(dt, row) for c, row in zip(characters, rows)]
        pending: list[tuple[int, Any]] = []
        for i, frame in enumerate(steps):
            try:
                pending.append((i, next(frame)))
            except StopIteration as done:
                outputs[i] = done.value
        db = self.engine.db
        while pending:  # one round per frame in practice (a frame searches at most once)
            by_backend: dict[str, list[int]] = {}
            for k, (i, _) in enumerate(pending):
                by_backend.setdefault(characters[i].character.settings.search_backend, []).append(k)
            results: list[Any] = [None] * len(pending)
            for backend, ks in by_backend.items():
                for k, result in zip(ks, search_batch(db, [pending[k][1] for k in ks], backend)):
                    results[k] = result
            following: list[tuple[int, Any]] = []
            for (i, _), result in zip(pending, results):
                try:
                    following.append((i, steps[i].send(result)))
                except StopIteration as done:
                    outputs[i] = done.value
            pending = following
        return outputs

    def _rows(self, inputs: Any) -> list[Mapping[str, Any] | None]:
        n = len(self.characters)
        if inputs is None:
            return [None] * n
        if isinstance(inputs, Mapping):
            columns = {}
            for name, values in inputs.items():
                column = values.tolist() if isinstance(values, np.ndarray) else list(values)
                if len(column) != n:
                    raise StatematchError(f"input {name!r} has {len(column)} values for a crowd of {n} characters",
                                          hint="give one value per character (e.g. an (n, 2) array for `stick`)")
                columns[name] = column
            return [{name: column[i] for name, column in columns.items()} for i in range(n)]
        rows = list(inputs)
        if len(rows) != n:
            raise StatematchError(f"{len(rows)} input mappings for a crowd of {n} characters",
                                  hint="pass one mapping per character (or None), or a mapping of per-character columns")
        return rows


__all__ = ["Crowd", "LOD_FLOOR"]
