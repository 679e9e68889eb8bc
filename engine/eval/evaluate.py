"""Run the standard scenarios with motion matching and the baseline, next to the raw data's metrics.

`evaluate` returns `{scenario: {"raw" | "baseline" | "mm": {metric: value}}}` (docs/quality.md), and
`format_table` prints it as one table: scenario × metric × {raw, baseline, mm}, output-only metrics first.
The "raw" column is like for like: the raw clips the motion-matching run of that scenario played, scored
by the same output-only functions (`raw_column`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from engine.database.model import MotionDatabase
from engine.eval.baseline import BaselineController, BaselineSettings
from engine.eval.metrics import EXTRA_METRIC_NAMES, METRIC_NAMES
from engine.eval.runner import compute_metrics, run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.character import Character
from engine.runtime.intent import IntentSettings
from engine.runtime.settings import CharacterSettings

Table = dict[str, dict[str, dict[str, float | None]]]
COLUMNS = ("raw", "baseline", "mm")


def evaluate(db: MotionDatabase, scenarios: Sequence[str | Path], *, compare_baseline: bool = True,
             settings: CharacterSettings | None = None, fps: float | None = None,
             progress: Callable[[str], None] | None = None) -> Table:
    """Metrics of every scenario for the raw data, the baseline (optional) and motion matching."""
    if settings is None:
        settings = CharacterSettings(intent=IntentSettings.from_database(db))
    table: Table = {}
    for path in scenarios:
        scenario = load_scenario(path)
        script = ScriptedInput(scenario)
        dts = steps(scenario.duration, fps or scenario.fps)
        if progress:
            progress(scenario.name)
        mm = compute_metrics(run_scenario(Character(db, settings=settings), script, dts, db), db)
        row: dict[str, dict[str, float | None]] = {"raw": raw_column(mm)}
        if compare_baseline:
            baseline = BaselineController(db, BaselineSettings(intent=settings.intent, simulation=settings.simulation))
            row["baseline"] = compute_metrics(run_scenario(baseline, script, dts, db), db)
        row["mm"] = mm
        table[scenario.name] = row
    return table


def raw_column(run: dict[str, float | None]) -> dict[str, float | None]:
    """The raw played clips' metrics, from a run's `raw_*` figures (control metrics do not apply: None)."""
    raw: dict[str, float | None] = {name: None for name in METRIC_NAMES + EXTRA_METRIC_NAMES}
    raw.update({
        "foot_skate_cm_s": run["raw_foot_skate_cm_s"], "touchdown_skid_m_s": run["raw_touchdown_skid_m_s"],
        "locked_skate_cm_s": run["raw_locked_skate_cm_s"], "acc_p99_m_s2": run["raw_acc_p99_m_s2"],
        "acc_max_m_s2": run["raw_acc_max_m_s2"], "acc_p99_ratio": 1.0, "acc_peak_ratio": 1.0,
        "tag_compliance": 100.0, "jumps_per_s": 0.0, "metric_fps": run["metric_fps"],
    })
    for name in EXTRA_METRIC_NAMES:
        if name.startswith("raw_"):
            raw[name] = run[name]
    return raw


# The printed table's rows (the JSON has every metric): output-only first, then the absolute accelerations.
TABLE_METRICS = METRIC_NAMES + ("acc_p99_m_s2", "acc_max_m_s2", "acc_peak_ratio", "mean_segment_s")


def _fmt(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.3f}" if abs(value) < 100 else f"{value:.1f}"


def summary_row(table: Table) -> dict[str, dict[str, float | None]]:
    """Mean of each metric over the scenarios (ignoring those where it does not apply)."""
    out: dict[str, dict[str, float | None]] = {}
    for column in COLUMNS:
        values: dict[str, float | None] = {}
        for metric in METRIC_NAMES + EXTRA_METRIC_NAMES:
            xs = [row[column].get(metric) for row in table.values() if column in row]
            xs = [x for x in xs if x is not None]
            values[metric] = float(np.mean(xs)) if xs else None
        out[column] = values
    return out


def format_table(table: Table) -> str:
    """The comparison as aligned text: one line per scenario and metric, columns raw / baseline / mm."""
    columns = [c for c in COLUMNS if any(c in row for row in table.values())]
    head = f"{'scenario':<20} {'metric':<22}" + "".join(f"{c:>10}" for c in columns)
    lines = [head, "-" * len(head)]
    rows = dict(table)
    if table:
        rows["(mean)"] = summary_row(table)
    for name, row in rows.items():
        for metric in TABLE_METRICS:
            cells = "".join(f"{_fmt(row.get(c, {}).get(metric)):>10}" for c in columns)
            lines.append(f"{name:<20} {metric:<22}{cells}")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
