"""What `statematch tune` searches: the database's channel weights and the runtime's key settings.

A *candidate* is a flat `{parameter: value}`; parameter names say where a value goes:
`search.<field>` (engine.search.SearchSettings: continuing-pose bias, selection threshold, range-end
margin), `weights.<channel>` (a per-channel cost multiplier, as a graph state's `weights:`),
`character.<field>` (CharacterSettings: inertialization halflife, search interval, time-warp bound)
and `simulation.<field>` (the trajectory springs' halflives). Candidate 0 is always the defaults.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from engine.database.model import MotionDatabase
from engine.runtime.settings import CharacterSettings
from engine.search.settings import SearchSettings


@dataclass(frozen=True)
class Param:
    """One tuned value: its name, bounds (sampled log-uniformly when `log`) and default."""

    name: str
    low: float
    high: float
    default: float
    log: bool = False

    def sample(self, rng: np.random.Generator) -> float:
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))


# (field, low, high, log): bounds around the reference defaults, wide enough to matter, narrow enough to stay sane.
_SEARCH = (("continuing_pose_bias", -0.1, 0.0, False), ("selection_threshold", 0.0, 2.0, False),
           ("range_end_margin_s", 0.1, 0.5, False))
_CHARACTER = (("inertialization_halflife", 0.05, 0.3, True), ("search_interval", 0.05, 0.2, True),
              ("time_warp", 0.0, 0.5, False))
_SIMULATION = (("velocity_halflife", 0.02, 0.3, True), ("rotation_halflife", 0.05, 0.3, True))
WEIGHT_BOUNDS = (0.5, 2.0)  # multipliers of each channel's cost, sampled log-uniformly


def parameters(db: MotionDatabase, base: CharacterSettings, search: SearchSettings = SearchSettings()) -> list[Param]:
    """The tuned parameters for `db`, with their defaults taken from `base` and `search`."""
    out = [Param(f"search.{f}", lo, hi, float(getattr(search, f)), log) for f, lo, hi, log in _SEARCH]
    out += [Param(f"weights.{name}", *WEIGHT_BOUNDS, float(search.channel_weights.get(name, 1.0)), True)
            for name in db.feature_layout.names()]
    out += [Param(f"character.{f}", lo, hi, float(getattr(base, f)), log) for f, lo, hi, log in _CHARACTER]
    out += [Param(f"simulation.{f}", lo, hi, float(getattr(base.simulation, f)), log) for f, lo, hi, log in _SIMULATION]
    return out


def candidates(params: Sequence[Param], count: int, seed: int) -> list[dict[str, float]]:
    """`count` candidates: the defaults, then seeded uniform draws (same seed, same list)."""
    rng = np.random.default_rng(seed)
    out = [{p.name: p.default for p in params}]
    for _ in range(max(count, 1) - 1):
        out.append({p.name: round(p.sample(rng), 6) for p in params})
    return out


def split(candidate: dict[str, float]) -> dict[str, dict[str, float]]:
    """`{"search": {...}, "weights": {...}, "character": {...}, "simulation": {...}}` of a candidate."""
    out: dict[str, dict[str, float]] = {"search": {}, "weights": {}, "character": {}, "simulation": {}}
    for name, value in candidate.items():
        group, _, field = name.partition(".")
        out[group][field] = float(value)
    return out


def apply(candidate: dict[str, float], base: CharacterSettings,
          search: SearchSettings = SearchSettings()) -> tuple[CharacterSettings, SearchSettings]:
    """The CharacterSettings and SearchSettings a candidate stands for (unnamed fields from the bases)."""
    parts = split(candidate)
    simulation = dataclasses.replace(base.simulation, **parts["simulation"])
    character = dataclasses.replace(base, simulation=simulation, **parts["character"])
    weights = {**search.channel_weights, **parts["weights"]}
    settings = search.model_copy(update={**parts["search"], "channel_weights": weights})
    return character, SearchSettings.model_validate(settings.model_dump())


def describe(params: Sequence[Param]) -> list[dict[str, Any]]:
    """The space as rows (name, low, high, default, log) for the trial table's header."""
    return [dataclasses.asdict(p) for p in params]
