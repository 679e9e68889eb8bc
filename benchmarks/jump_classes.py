"""Where a run's jumps come from: every jump of the motion-matching runs classified (docs/quality.md, "Jumps,
sixth pass").

    python benchmarks/jump_classes.py --database stores/bandai.npz --scenarios graphs/scenarios [--json OUT] \
        [--set '{"hold_winner_deg": 0}']

Per jump: the search's reason (interval / input / range_end / policy / start), whether it lands in the same
clip (and how far from the playhead, seconds of the clip), whether it returns to the clip played two segments
ago (ping-pong), the time since the command last changed (a stick change: the desired velocity or facing moved
by more than 0.1 m/s or 5 degrees within 0.1 s), the gain over continuing (continuing cost - best cost) in cost
units and relative to the continuing cost, and the length of the segment it ends. `--set` runs every search
under those SearchSettings fields (JSON; default: the shipped settings).
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from engine.database.store import load_database
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario, scenario_paths
from engine.runtime.character import Character
from engine.runtime.intent import IntentSettings
from engine.runtime.settings import CharacterSettings
from engine.search import MatchPolicy, SearchSettings

STEER_SPEED = 0.1  # m/s of desired-velocity change within STEER_WINDOW that counts as a stick change
STEER_YAW = math.radians(5.0)
STEER_WINDOW = 0.1


def stick_change_times(t: np.ndarray, velocity: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Times at which the command moved (velocity or facing) by more than the thresholds over STEER_WINDOW."""
    lag = max(int(round(STEER_WINDOW / max(float(np.median(np.diff(t))), 1e-6))), 1)
    dv = np.linalg.norm(velocity[lag:] - velocity[:-lag], axis=1)
    dyaw = np.abs(np.angle(np.exp(1j * (yaw[lag:] - yaw[:-lag]))))
    moving = (dv > STEER_SPEED) | (dyaw > STEER_YAW)
    return t[lag:][moving]


def classify(record: Any, db: Any) -> list[dict[str, Any]]:
    """One row per jump of a run (see the module docstring)."""
    t = np.asarray(record.t)
    changes = stick_change_times(t, np.asarray(record.desired_velocity), np.asarray(record.desired_yaw))
    fps = float(db.fps)
    rows: list[dict[str, Any]] = []
    search: dict[str, Any] | None = None
    last_jump_t = 0.0
    ranges: list[int] = []
    for event in record.events:
        if event.get("type") == "search":
            search = event
            continue
        if event.get("type") != "jump" or search is None:
            continue
        now = float(event["t"])
        before = changes[changes <= now + 1e-9]
        since_change = now - float(before[-1]) if len(before) else math.inf
        cont, cost = search.get("continuing_cost"), search.get("cost")
        gain = (cont - cost) if cont is not None and cost is not None else None
        same = event["from_range"] == event["to_range"]
        rows.append({
            "t": now, "reason": search.get("reason"), "same_clip": same,
            "seek_s": (event["to_frame"] - event["from_frame"]) / fps if same else None,
            "ping_pong": len(ranges) >= 2 and ranges[-2] == event["to_range"],
            "since_change_s": since_change, "segment_s": now - last_jump_t,
            "continuing_cost": cont, "cost": cost, "gain": gain,
            "relative_gain": gain / cont if gain is not None and cont else None,
        })
        ranges.append(int(event["to_range"]))
        last_jump_t = now
    return rows


def summary(rows: list[dict[str, Any]], duration: float) -> dict[str, Any]:
    """Counts and shares of the classes (per second of run time where that reads better)."""
    n = len(rows)
    reasons = Counter(r["reason"] for r in rows)
    interval = [r for r in rows if r["reason"] == "interval"]
    gains = np.array([r["gain"] for r in interval if r["gain"] is not None])
    rel = np.array([r["relative_gain"] for r in interval if r["relative_gain"] is not None])
    cont = np.array([r["continuing_cost"] for r in interval if r["continuing_cost"] is not None])
    since = np.array([r["since_change_s"] for r in rows])
    seg = np.array([r["segment_s"] for r in rows])
    return {
        "jumps": n, "jumps_per_s": n / duration if duration else 0.0, "reasons": dict(reasons),
        "same_clip": sum(r["same_clip"] for r in rows),
        "same_clip_within_1s": sum(r["same_clip"] and abs(r["seek_s"]) <= 1.0 for r in rows),
        "ping_pong": sum(r["ping_pong"] for r in rows),
        "within_0.3s_of_stick_change": int(np.sum(since <= 0.3)),
        "next_search_after_a_jump": int(np.sum(seg <= 0.1 + 1e-6)),
        "cascade_(next_search,_continuing_over_10)": sum(
            r["segment_s"] <= 0.1 + 1e-6 and (r["continuing_cost"] or 0.0) > 10.0 for r in rows),
        "steady_input_(>1s)": int(np.sum(since > 1.0)),
        "segment_s_p25_p50": [float(np.percentile(seg, 25)), float(np.median(seg))] if n else None,
        "interval_gain_p25_p50_p75": np.percentile(gains, [25, 50, 75]).round(3).tolist() if len(gains) else None,
        "interval_relative_gain_p25_p50_p75": np.percentile(rel, [25, 50, 75]).round(3).tolist() if len(rel) else None,
        "interval_continuing_cost_p25_p50_p75": np.percentile(cont, [25, 50, 75]).round(3).tolist() if len(cont) else None,
        "interval_gain_under_2": int(np.sum(gains < 2.0)), "interval_relative_gain_under_0.3": int(np.sum(rel < 0.3)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", default="graphs/scenarios")
    parser.add_argument("--json", default=None, help="write the per-scenario summaries and rows here")
    parser.add_argument("--set", default=None, help="JSON object of SearchSettings fields for every search")
    args = parser.parse_args()
    policy = MatchPolicy(settings=SearchSettings(**json.loads(args.set))) if args.set else None
    db = load_database(args.database)
    settings = CharacterSettings(intent=IntentSettings.from_database(db))
    paths = scenario_paths(args.scenarios)
    out: dict[str, Any] = {}
    everything: list[dict[str, Any]] = []
    total = 0.0
    for path in paths:
        scenario = load_scenario(path)
        dts = steps(scenario.duration, scenario.fps)
        record = run_scenario(Character(db, settings=settings), ScriptedInput(scenario), dts, db,
                              policy_source=None if policy is None else (lambda *_: policy))
        rows = classify(record, db)
        out[scenario.name] = {"summary": summary(rows, float(np.sum(dts))), "rows": rows}
        everything += rows
        total += float(np.sum(dts))
        print(scenario.name, json.dumps(out[scenario.name]["summary"]), flush=True)
    out["(all)"] = {"summary": summary(everything, total)}
    print("(all)", json.dumps(out["(all)"]["summary"]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
