"""One tuning trial: a candidate's settings run through the scenarios, scored from the output motion.

A target is a database (a plain motion-matched character over every frame) or a gameplay graph on its
database (the tuned search settings and weights go *under* each state's own: what a state sets itself
still wins, as if each state without its own value had included the tuned `search.yaml`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

from engine.database.model import MotionDatabase
from engine.distributed.tune_space import apply
from engine.eval.scenario import Scenario
from engine.runtime.settings import CharacterSettings
from engine.search.settings import SearchSettings

_SEARCH_FIELDS = ("continuing_pose_bias", "selection_threshold", "jump_threshold_s", "reselect_history_s",
                  "range_end_margin_s")


@dataclass(frozen=True)
class Target:
    """What is tuned: a database (or a shipped handle with `.get()`), optionally a graph over it, the
    base character settings, the scenarios (JSON forms of Scenario) and the step rate."""

    database: Any
    graph: str | None
    base: CharacterSettings
    scenarios: tuple[dict[str, Any], ...]
    fps: float

    def db(self) -> MotionDatabase:
        return self.database.get() if hasattr(self.database, "get") else self.database


_ENGINES: dict[tuple[str, int], Any] = {}  # per process: the graph loaded once over a database


def _graph_engine(graph: str, db: MotionDatabase) -> Any:
    from engine.runtime.engine import Engine

    key = (graph, id(db))
    if key not in _ENGINES:
        _ENGINES[key] = Engine.load(graph, database=db)
    return _ENGINES[key]


def overlay(compiled: Any, search: SearchSettings) -> Any:
    """A compiled graph whose states take `search` (fields and channel weights) as their base."""
    base = {f: getattr(search, f) for f in _SEARCH_FIELDS}
    states = []
    for s in compiled.states:
        own = dict(s.settings)
        weights = {**search.channel_weights, **own.get("channel_weights", {})}
        states.append(dataclasses.replace(s, settings={**base, **own, "channel_weights": weights}))
    return dataclasses.replace(compiled, states=tuple(states))


def run_trial(target: Target, candidate: dict[str, float]) -> dict[str, dict[str, float | None]]:
    """`{scenario: metrics}` of one candidate (the metrics of engine.eval.runner.compute_metrics)."""
    from engine.eval.runner import compute_metrics, run_graph, run_scenario, steps
    from engine.eval.scenario import ScriptedInput
    from engine.runtime.character import Character
    from engine.runtime.engine import Engine
    from engine.search import MatchPolicy

    db = target.db()
    character, search = apply(candidate, target.base)
    out: dict[str, dict[str, float | None]] = {}
    for data in target.scenarios:
        scenario = Scenario.model_validate(data)
        if target.graph is not None:
            loaded = _graph_engine(target.graph, db)
            engine = Engine(overlay(loaded.graph, search), loaded.db, character)
            record = run_graph(engine, scenario, fps=target.fps, settings=character)
        else:
            player = Character(db, policy=MatchPolicy(settings=search), settings=character)
            record = run_scenario(player, ScriptedInput(scenario), steps(scenario.duration, target.fps), db)
        out[scenario.name] = compute_metrics(record, db)
    return out


def scenario_forms(scenarios: Sequence[Scenario]) -> tuple[dict[str, Any], ...]:
    """The JSON forms a Target carries (set fields only, so a key's tracks are what it sets)."""
    return tuple(s.model_dump(mode="json", exclude_unset=True) for s in scenarios)
