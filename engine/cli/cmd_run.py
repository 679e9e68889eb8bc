"""`statematch run --database DB --scenario S --out DIR`: one character through one scenario, headless.

Writes DIR/motion.bvh, DIR/frames.npz, DIR/events.jsonl and DIR/metrics.json (CONTRACTS.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from engine.core.errors import DatabaseError, ScenarioError


def load_database(path: str | Path):
    """A MotionDatabase from a `.npz` store, or built on the fly from a manifest `.yaml`."""
    from engine.database.model import MotionDatabase

    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        from engine.database.build import build_database

        return build_database(path)
    if path.suffix.lower() == ".npz":
        if not path.is_file():
            raise DatabaseError(f"no database store at {path}", path=str(path),
                                hint="build one with `statematch build MANIFEST -o DB.npz` or pass the manifest .yaml")
        return MotionDatabase.load(path)
    raise DatabaseError(f"cannot tell what {path} is", path=str(path),
                        hint="pass a database store (.npz) or a database manifest (.yaml)")


def character_settings(db, *, reference_speeds: bool = False):
    """The CharacterSettings the CLI runs with: gait speeds measured from `db` unless asked otherwise."""
    from engine.runtime.intent import IntentSettings
    from engine.runtime.settings import CharacterSettings

    if reference_speeds:
        return CharacterSettings()
    return CharacterSettings(intent=IntentSettings.from_database(db))


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="run one motion-matched character through an input scenario")
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--scenario", required=True, help="scenario YAML (see graphs/scenarios/)")
    parser.add_argument("--out", required=True, help="output folder for motion.bvh, frames.npz, events.jsonl, metrics.json")
    parser.add_argument("--fps", type=float, default=None, help="frame rate to step at (default: the scenario's)")
    parser.add_argument("--backend", default=None, help="search backend (default: the character settings')")
    parser.add_argument("--reference-speeds", action="store_true",
                        help="use the reference gait speeds instead of speeds measured from the database")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from engine.eval.runner import compute_metrics, run_scenario, steps, write_run
    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.runtime.character import Character

    scenario = load_scenario(args.scenario)
    fps = float(args.fps) if args.fps is not None else scenario.fps
    if not fps > 0:
        raise ScenarioError(f"--fps must be positive, got {args.fps}")
    db = load_database(args.database)
    settings = character_settings(db, reference_speeds=args.reference_speeds)
    if args.backend:
        settings = replace(settings, search_backend=args.backend)
    character = Character(db, settings=settings)
    record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, fps), db,
                          policy_source=None)
    metrics = compute_metrics(record, db)
    out = write_run(record, db, args.out, fps, metrics)
    print(f"run: {scenario.name}, {len(record.t)} frames at {fps:g} Hz -> {out}")
    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in metrics.items()}))
    return 0
