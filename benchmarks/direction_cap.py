"""Direction compliance per scenario against what the database allows (docs/quality.md, "Direction, ninth pass").

    python benchmarks/direction_cap.py --database stores/bandai.npz [--scenarios graphs/scenarios] [--json OUT] \
        [--misses]

For each scenario the motion-matching run's `direction_compliance` (as `statematch eval`: fixed steps, the
default character with the database's gait speeds) beside the bounds of engine.eval.direction_cap on its
commanded directions: "any" (some moving frame of the database travels within 30° of the command), and at
segments of at least 0.5 s (the jump goal's 2 per second) and 1 s (each frame counts min(1, L / S), L the
longest such run of frames in one clip). "wrong-way" is the share of the scored frames the run missed
although the database has a right-way clip (the search's or the holds' choice, not the data's). Means over
the scenarios last. `--misses` also lists each span of missed frames: its times, the commanded and played
local direction (degrees, 0 forward, +90 toward +x, the left) and speed, and the clips played (frames each).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from engine.database.store import load_database
from engine.eval import quality
from engine.eval.direction_cap import direction_cap, longest_stretches
from engine.eval.metrics import MetricSettings
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario, scenario_paths
from engine.runtime.character import Character
from engine.runtime.intent import IntentSettings
from engine.runtime.settings import CharacterSettings

SEGMENTS = (0.5, 1.0)
COLUMNS = ("mm", "any", "segment_0.5", "segment_1", "wrong_way")


def miss_spans(db, record, commanded: np.ndarray, played: np.ndarray, missed: np.ndarray) -> list[str]:
    """One line per run of consecutive missed frames (see the module docstring)."""
    lines = []
    idx = np.flatnonzero(missed)
    if not len(idx):
        return lines
    breaks = np.flatnonzero(np.diff(idx) > 1)
    for a, b in zip(np.concatenate([[idx[0]], idx[breaks + 1]]), np.concatenate([idx[breaks], [idx[-1]]])):
        span = slice(int(a), int(b) + 1)
        clips: list[list] = []
        for r in record.range_index[span]:
            if not clips or clips[-1][0] != r:
                clips.append([r, 0])
            clips[-1][1] += 1
        cmd = np.degrees(np.arctan2(commanded[span, 0], commanded[span, 1]))
        ply = np.degrees(np.arctan2(played[span, 0], played[span, 1]))
        lines.append(f"  {record.t[a]:6.2f}-{record.t[b]:6.2f} s: asked {cmd[0]:4.0f}..{cmd[-1]:4.0f} deg at "
                     f"{np.linalg.norm(commanded[a]):.2f} m/s, played {np.median(ply):4.0f} deg at "
                     f"{np.median(np.linalg.norm(played[span], axis=-1)):.2f} m/s: "
                     + ", ".join(f"{db.range_names[r]} ({n})" for r, n in clips))
    return lines


def scenario_row(db, path: Path, stretches: np.ndarray, settings: MetricSettings,
                 misses: list[str] | None = None) -> dict[str, float | None]:
    """One scenario's motion-matching compliance, its bounds and the share of wrong-way misses (%); `misses`:
    a list the miss spans' lines are appended to."""
    scenario = load_scenario(path)
    record = run_scenario(Character(db, settings=CharacterSettings(intent=IntentSettings.from_database(db))),
                          ScriptedInput(scenario), steps(scenario.duration, scenario.fps), db)
    commanded = quality.commanded_local_velocity(record.desired_velocity, record.desired_yaw)
    played = quality.played_local_velocity(db, record.db_frame, record.warp_angle, settings.direction_window_s)
    cs, ps = np.linalg.norm(commanded, axis=-1), np.linalg.norm(played, axis=-1)
    scored = (cs >= settings.moving_speed) & (ps >= settings.clip_moving_speed)
    row: dict[str, float | None] = dict(direction_cap(commanded, stretches, SEGMENTS, settings))
    if not scored.any():
        return {**row, "mm": None, "wrong_way": None}
    cos = (commanded * played).sum(axis=-1) / np.maximum(cs * ps, 1e-12)
    missed = scored & (cos < np.cos(settings.direction_tolerance))
    degrees = np.degrees(np.arctan2(commanded[:, 0], commanded[:, 1]))
    allowed = stretches[(np.round(degrees).astype(np.int64) + 180) % len(stretches)] > 0.0
    row["mm"] = float(100.0 - np.mean(missed[scored]) * 100.0)
    row["wrong_way"] = float(np.mean((missed & allowed)[scored]) * 100.0)
    if misses is not None:
        misses.extend(miss_spans(db, record, commanded, played, missed))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenarios or one file")
    parser.add_argument("--json", default=None)
    parser.add_argument("--misses", action="store_true", help="list each span of missed frames under its scenario")
    args = parser.parse_args()
    db = load_database(args.database)
    paths = scenario_paths(args.scenarios)
    settings = MetricSettings()
    stretches = longest_stretches(db, ~np.asarray(db.excluded, dtype=bool), settings)
    rows = {}
    print(f"{'scenario':22s} " + " ".join(f"{c:>11s}" for c in COLUMNS), flush=True)
    for path in paths:
        name = load_scenario(path).name
        misses: list[str] | None = [] if args.misses else None
        rows[name] = scenario_row(db, path, stretches, settings, misses)
        print(f"{name:22s} " + " ".join("          -" if rows[name][c] is None else f"{rows[name][c]:11.1f}"
                                        for c in COLUMNS), flush=True)
        for line in misses or ():
            print(line, flush=True)
    values = {c: [r[c] for r in rows.values() if r[c] is not None] for c in COLUMNS}
    mean = {c: float(np.mean(v)) if v else None for c, v in values.items()}
    rows["(mean)"] = mean
    print(f"{'(mean)':22s} " + " ".join("          -" if mean[c] is None else f"{mean[c]:11.1f}" for c in COLUMNS))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
