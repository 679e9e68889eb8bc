"""Motion-matching quality under other search settings, without editing any default (docs/quality.md, "Jumps,
sixth pass"): the `statematch eval` means of the mm and raw columns, the baseline left out.

    python benchmarks/jump_sweep.py --database stores/bandai.npz --scenarios graphs/scenarios \
        --set '{"jump_margin": 0.3}' [--set '{...}' ...] [--json OUT]

Each `--set` is a JSON object of SearchSettings fields for every search of the run (one sweep row each; an
empty object is the shipped defaults); its optional "warp" key holds WarpSettings fields for the character
(engine.runtime.warp; `max_angle_deg` in degrees), e.g. `'{"warp": {"orientation": true, "match": true}}'`.
Rows: skate (and its ratio to the raw played clips'), touchdown skid p95 (and raw's), acceleration p99 ratio,
direction compliance, jumps/s, tracking, heading and speed response.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from engine.database.store import load_database
from engine.eval.runner import compute_metrics, jittered_steps, run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario, scenario_paths
from engine.runtime.character import Character
from engine.runtime.intent import IntentSettings
from engine.runtime.settings import CharacterSettings
from engine.runtime.warp import WarpSettings
from engine.search import MatchPolicy, SearchSettings

KEYS = ("foot_skate_cm_s", "raw_foot_skate_cm_s", "touchdown_skid_m_s", "raw_touchdown_skid_m_s", "acc_p99_ratio",
        "direction_compliance", "jumps_per_s", "tracking_error_m", "heading_response_s", "speed_response_s",
        "tag_compliance")


def warp_settings(fields: dict[str, Any]) -> WarpSettings:
    """WarpSettings from a JSON object of its fields (`max_angle_deg` read in degrees)."""
    fields = dict(fields)
    if "max_angle_deg" in fields:
        fields["max_angle"] = math.radians(float(fields.pop("max_angle_deg")))
    return WarpSettings(**fields)


def means(db: Any, paths: list[Path], search: SearchSettings, seed: int | None = None,
          warp: WarpSettings | None = None, settings: CharacterSettings | None = None) -> dict[str, Any]:
    """Mean of each metric over the scenarios with every search run under `search` (and, under "scenarios",
    each scenario's own figures). seed: fixed steps (None, as `statematch eval`) or ±10 % steps of that seed;
    warp: the character's warping (None: the default, off); settings: the character's (None: the defaults
    with the database's gait speeds, as `statematch eval`)."""
    if settings is None:
        settings = CharacterSettings(intent=IntentSettings.from_database(db))
    if warp is not None:
        settings = replace(settings, warp=warp)
    policy = MatchPolicy(settings=search)
    runs = []
    for path in paths:
        scenario = load_scenario(path)
        record = run_scenario(Character(db, settings=settings), ScriptedInput(scenario),
                              steps(scenario.duration, scenario.fps) if seed is None
                              else jittered_steps(scenario.duration, scenario.fps, 0.1, seed), db,
                              policy_source=lambda *_: policy)
        runs.append(compute_metrics(record, db))
        runs[-1]["scenario"] = scenario.name
    out: dict[str, Any] = {}
    for key in KEYS:
        xs = [r[key] for r in runs if r.get(key) is not None]
        out[key] = float(np.mean(xs)) if xs else float("nan")
    out["skate_ratio"] = out["foot_skate_cm_s"] / out["raw_foot_skate_cm_s"]
    out["scenarios"] = {r["scenario"]: {k: r.get(k) for k in KEYS} for r in runs}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenarios or one file")
    parser.add_argument("--set", action="append", default=None, help="JSON object of SearchSettings fields")
    parser.add_argument("--seed", type=int, default=None, help="±10 %% jittered steps of this seed (default: fixed)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    db = load_database(args.database)
    paths = scenario_paths(args.scenarios)
    results = {}
    for text in args.set or ["{}"]:
        fields = json.loads(text)
        warp = warp_settings(fields.pop("warp")) if "warp" in fields else None
        row = means(db, paths, SearchSettings(**fields), args.seed, warp)
        results[text] = row
        print(f"{text}: skate {row['skate_ratio']:.3f}x ({row['foot_skate_cm_s']:.2f}/{row['raw_foot_skate_cm_s']:.2f})"
              f" skid {row['touchdown_skid_m_s']:.3f} (raw {row['raw_touchdown_skid_m_s']:.3f})"
              f" acc {row['acc_p99_ratio']:.3f} dir {row['direction_compliance']:.1f} jumps {row['jumps_per_s']:.2f}"
              f" track {row['tracking_error_m']:.3f} heading {row['heading_response_s']:.3f}"
              f" speed {row['speed_response_s']:.3f} tags {row['tag_compliance']:.1f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
