"""Motion-matching quality under other foot-lock settings, without editing any default (docs/quality.md,
"Acceleration, seventh pass"): the `statematch eval` means of the mm and raw columns, the baseline left out.

    python benchmarks/lock_sweep.py --database stores/bandai.npz --scenarios graphs/scenarios \
        --set '{"release_accel": 25}' [--set '{...}' ...] [--json OUT]

Each `--set` is a JSON object of FootLockSettings fields (one sweep row each; an empty object is the shipped
defaults; "inf" as a string stands for infinity); `--character '{"time_warp": 0.15}'` sets other
CharacterSettings fields for every row; `--gaits '{"run": 2.65}'` sets gaits' forward speeds (m/s; their side and
back speeds scaled alike) in place of the ones `IntentSettings.from_database` reads. The foot lock only turns legs,
so every row plays the same clips. Rows as benchmarks/jump_sweep.py's: skate (÷ raw), skid p95 (raw), acceleration p99 ratio, direction,
jumps/s, tracking, heading and speed response, tags.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from jump_sweep import KEYS, means  # noqa: E402

from engine.database.store import load_database  # noqa: E402
from engine.eval.scenario import scenario_paths  # noqa: E402
from engine.runtime.footlock import FootLockSettings  # noqa: E402
from engine.runtime.intent import GaitSpeeds, IntentSettings  # noqa: E402
from engine.runtime.settings import CharacterSettings  # noqa: E402
from engine.search.settings import SearchSettings  # noqa: E402


def with_gait_speeds(intent: IntentSettings, forward: dict[str, float]) -> IntentSettings:
    """`intent` with the named gaits' forward speeds replaced (m/s), their side and back speeds scaled by the
    same ratio; a new `run` faster than a `sprint` left unnamed raises sprint to it (all of run's speeds).
    Speeds still out of order after that (walk <= run <= sprint, forward) raise SystemExit naming --gaits."""
    gaits = dict(intent.gaits)
    for name, speed in forward.items():
        if name not in gaits or not speed > 0.0:
            raise SystemExit(f"--gaits: {name!r} must be one of {sorted(gaits)} with a speed > 0 m/s (got {speed!r})")
        g = gaits[name]
        gaits[name] = GaitSpeeds(float(speed), g.side * speed / g.forward, g.back * speed / g.forward)
    raised = "run" in forward and "sprint" in gaits and "sprint" not in forward
    if raised and gaits["sprint"].forward < gaits["run"].forward:
        gaits["sprint"] = gaits["run"]
    _check_gait_order(gaits)
    return replace(intent, gaits=gaits)


def _check_gait_order(gaits: dict[str, GaitSpeeds]) -> None:
    """SystemExit naming --gaits unless the forward speeds of walk, run and sprint (those present) rise."""
    ordered = [(name, gaits[name].forward) for name in ("walk", "run", "sprint") if name in gaits]
    for (slow, a), (fast, b) in zip(ordered, ordered[1:]):
        if a > b:
            raise SystemExit(f"--gaits: {slow} ({a:g} m/s) is faster than {fast} ({b:g} m/s); "
                             "the forward speeds must keep walk <= run <= sprint")


def lock_means(db: Any, paths: list[Path], foot_lock: FootLockSettings, gaits: dict[str, float] | None = None,
               **character: Any) -> dict[str, Any]:
    """jump_sweep.means with `foot_lock` (and the CharacterSettings fields `character`, the gaits' forward
    speeds `gaits`), the search's defaults."""
    intent = with_gait_speeds(IntentSettings.from_database(db), gaits or {})
    settings = replace(CharacterSettings(intent=intent), foot_lock=foot_lock, **character)
    return means(db, paths, SearchSettings(), settings=settings)


def _settings(text: str) -> FootLockSettings:
    fields = {k: (float(v) if v in ("inf", "-inf") else v) for k, v in json.loads(text).items()}
    return replace(FootLockSettings(), **fields)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenarios or one file")
    parser.add_argument("--set", action="append", default=None, help="JSON object of FootLockSettings fields")
    parser.add_argument("--character", default="{}",
                        help="JSON object of other CharacterSettings fields for every row (e.g. time_warp)")
    parser.add_argument("--gaits", default="{}",
                        help='JSON object of gait forward speeds in m/s for every row (e.g. {"run": 2.65})')
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    db = load_database(args.database)
    paths = scenario_paths(args.scenarios)
    results = {}
    for text in args.set or ["{}"]:
        row = results[text] = lock_means(db, paths, _settings(text), json.loads(args.gaits),
                                           **json.loads(args.character))
        print(f"{text}: skate ÷ raw {row['skate_ratio']:.3f}, " + ", ".join(f"{k} {row[k]:.3f}" for k in KEYS), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
