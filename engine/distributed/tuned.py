"""What `statematch tune` writes: the best settings as YAML a graph or a manifest includes, and the
trial table (CSV and JSON).

- `search.yaml`: search settings, a graph state's `search:` (`search: !include tuned/search.yaml`; the
  strict loader merges no included mapping with `<<`, so a state with settings of its own copies them);
- `weights.yaml`: per-channel cost multipliers, a graph state's `weights:`;
- `features.yaml`: the database's feature schema with those multipliers folded into the channel weights
  (cost scales by weight², so weight × √multiplier), a manifest's `features:` (rebuild the database);
- `character.yaml`: the runtime's settings (CharacterSettings fields; `simulation:` for the spring
  halflives). No graph or manifest field takes them yet: `load_character_settings` reads the file (a
  graph may carry it as `meta: {character_settings: !include tuned/character.yaml}` for game code).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import yaml

from engine.core.errors import StatematchError
from engine.core.suggest import suggestion_hint
from engine.database.model import MotionDatabase
from engine.distributed.objective import TERMS, mean_metric
from engine.distributed.tune import TuneResult
from engine.distributed.tune_space import split
from engine.runtime.settings import CharacterSettings

HEADER = "# Written by `statematch tune` ({what}); see docs/distributed.md.\n"


def _dump(path: Path, data: Any, what: str) -> None:
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=False)
    path.write_text(HEADER.format(what=what) + text, encoding="utf-8")


def features_yaml(db: MotionDatabase, weights: dict[str, float]) -> list[dict[str, Any]]:
    """The manifest `features:` list of `db`'s layout with `weights` (cost multipliers) folded in."""
    rows = []
    for c in db.feature_layout.channels:
        row: dict[str, Any] = {"kind": c.kind}
        if c.bone is not None:
            row["bone"] = c.bone
        if c.times:
            row["times"] = [float(t) for t in c.times]
        row["weight"] = round(float(c.weight) * math.sqrt(weights.get(c.name, 1.0)), 6)
        if c.group and c.group != c.name:
            row["group"] = c.group
        row["name"] = c.name
        rows.append(row)
    return rows


def write_best(result: TuneResult, db: MotionDatabase, folder: str | Path) -> dict[str, Path]:
    """Write the best trial's search.yaml, weights.yaml, features.yaml and character.yaml into `folder`."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    parts = split(result.best.candidate)
    paths = {name: folder / f"{name}.yaml" for name in ("search", "weights", "features", "character")}
    _dump(paths["search"], parts["search"], "search settings for a graph state's `search:`")
    _dump(paths["weights"], parts["weights"], "channel cost multipliers for a graph state's `weights:`")
    _dump(paths["features"], features_yaml(db, parts["weights"]), "a manifest's `features:`")
    _dump(paths["character"], {**parts["character"], "simulation": parts["simulation"]},
          "CharacterSettings; read with engine.distributed.tuned.load_character_settings")
    return paths


def load_character_settings(path: str | Path, base: CharacterSettings | None = None) -> CharacterSettings:
    """CharacterSettings from a `character.yaml` (fields not in it from `base`, default the defaults).

    Nested settings (`simulation:`, `foot_lock:`, `warp:`, `intent:` other than its gaits) are mappings of
    their fields. A bad value is a SettingsError at the value's file:line:col, naming the field."""
    from engine.core.settings_check import SettingsError
    from engine.core.yamlio import load_yaml

    base = base if base is not None else CharacterSettings()
    doc = load_yaml(path)
    data = doc.data
    if not isinstance(data, dict):
        raise StatematchError("character settings must be a mapping of CharacterSettings fields", path=str(path))
    data = dict(data)
    known = {f.name for f in dataclasses.fields(CharacterSettings)}
    nested: dict[str, dict] = {}
    for name in _NESTED:
        value = data.pop(name, None)
        if value is not None and not isinstance(value, dict):
            mark = doc.nearest_mark((name,))
            raise StatematchError(f"`{name}:` must be a mapping of {type(getattr(base, name)).__name__} fields",
                                  path=mark.file, line=mark.line, col=mark.col,
                                  hint=f"write `{name}: {{field: value}}`")
        nested[name] = dict(value or {})
    unknown = [(k,) for k in data if k not in known]
    for name, values in nested.items():
        fields = {f.name for f in dataclasses.fields(type(getattr(base, name)))} - _NOT_NESTED.get(name, set())
        unknown += [(name, k) for k in values if k not in fields]
    if unknown:
        key = unknown[0]
        owner = type(getattr(base, key[0])) if len(key) == 2 else CharacterSettings
        names = {f.name for f in dataclasses.fields(owner)} - _NOT_NESTED.get(key[0], set()) if len(key) == 2 \
            else known
        mark = doc.key_mark(key) or doc.nearest_mark(key)
        raise StatematchError(f"unknown character setting {'.'.join(key)!r}", path=mark.file, line=mark.line,
                              col=mark.col, hint=suggestion_hint(key[-1], sorted(names), what="fields"))
    section: tuple[str, ...] = ()
    try:
        parts = {}
        for name, values in nested.items():
            section = (name,)
            parts[name] = dataclasses.replace(getattr(base, name), **values)
        section = ()
        return dataclasses.replace(base, **parts, **data)
    except SettingsError as error:
        key = section + (error.field,)
        mark = doc.nearest_mark(key)
        located = SettingsError(error.message, owner=error.owner, field=".".join(key), hint=error.hint)
        located.path, located.line, located.col = mark.file, mark.line, mark.col
        raise located from None


# CharacterSettings fields that are settings of their own: a character.yaml gives them as mappings.
_NESTED = ("simulation", "foot_lock", "warp", "intent")
_NOT_NESTED = {"intent": {"gaits"}}  # (gait speeds come from the database: `IntentSettings.from_database`)


def trial_rows(result: TuneResult) -> list[dict[str, Any]]:
    """One row per finished trial: index, objective, feasible, violation, seconds, the term ratios, the
    mean of each metric over the scenarios, and the candidate's values."""
    rows = []
    names = sorted({m for t in result.trials for row in t.metrics.values() for m in row})
    for t in result.trials:
        row: dict[str, Any] = {"trial": t.index, "objective": t.score.objective if t.score.feasible else None,
                               "feasible": t.score.feasible, "violation": t.score.violation,
                               "seconds": round(t.seconds, 3)}
        row.update({f"ratio.{k}": t.score.ratios.get(k) for k in TERMS})
        row.update({f"mean.{m}": mean_metric(t.metrics, m) for m in names})
        row.update(t.candidate)
        rows.append(row)
    return rows


def write_trials(result: TuneResult, folder: str | Path) -> tuple[Path, Path]:
    """`trials.csv` and `trials.json` (the rows, with per-scenario metrics and the space in the JSON)."""
    from engine.eval.runner import _json_safe

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rows = trial_rows(result)
    csv_path, json_path = folder / "trials.csv", folder / "trials.json"
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    data = {"best": result.best.index, "skipped": result.skipped, "terms": {k: list(v) for k, v in TERMS.items()},
            "space": [dataclasses.asdict(p) for p in result.params], "trials": rows,
            "metrics": {str(t.index): t.metrics for t in result.trials}}
    json_path.write_text(json.dumps(_json_safe(data), indent=2) + "\n", encoding="utf-8")
    return csv_path, json_path
