"""`statematch run (--database DB | --graph GRAPH [--database DB]) --scenario S --out DIR`: one character
through one scenario, headless.

With `--database` alone, a plain motion-matched character follows the scenario's stick. With `--graph`,
the gameplay graph runs its character (state machine + motion matching + montages) against the graph's
own `database:` (or `--database`), the scenario's keys driving the graph's variables and triggers.
Writes DIR/motion.bvh, DIR/frames.npz, DIR/events.jsonl and DIR/metrics.json (CONTRACTS.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from engine.cli.options import add_reference_speeds_flag
from engine.core.errors import DatabaseError, ScenarioError


def load_database(path: str | Path, progress=None):
    """A MotionDatabase from a `.npz` store, or built on the fly from a manifest `.yaml` (`progress`:
    a `progress(done, total, label)` callback for the build, e.g. engine.cli.progress.ProgressBar)."""
    from engine.database.model import MotionDatabase

    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        from engine.database.build import build_database

        return build_database(path, progress=progress)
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
    parser.add_argument("--graph", default=None,
                        help="gameplay graph YAML to run (its `database:` unless --database is given)")
    parser.add_argument("--database", default=None,
                        help="database store (.npz) or manifest (.yaml); without --graph, runs a plain character")
    parser.add_argument("--scenario", required=True, help="scenario YAML (see graphs/scenarios/)")
    parser.add_argument("--out", required=True, help="output folder for motion.bvh, frames.npz, events.jsonl, metrics.json")
    parser.add_argument("--fps", type=float, default=None, help="frame rate to step at (default: the scenario's)")
    parser.add_argument("--force", action="store_true",
                        help="replace files in --out that are not of the kind run writes (never an input)")
    parser.add_argument("--backend", default=None, help="search backend (default: the character settings')")
    parser.add_argument("--learned", default=None,
                        help="learned motion-matching model (.npz from `statematch learn`) to run instead of pose lookup")
    parser.add_argument("--learned-mode", choices=("learned", "anchored", "decompressor"), default="learned",
                        help="with --learned: `learned` (default) runs the three networks; `anchored` also restarts "
                        "the stepper from a real frame of the subset at every search (better tag compliance, more "
                        "jumps); `decompressor` keeps the lookup search and decompresses the poses")
    add_reference_speeds_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.graph is None and args.database is None:
        import sys

        print("statematch run: error: one of --graph GRAPH or --database DB is required "
              "(--graph runs a gameplay graph on its own database; --database alone runs a plain character)",
              file=sys.stderr)
        return 2
    from engine.cli.outputs import RUN_OUTPUTS, folder_problem, refuse

    problem = folder_problem(args.out, RUN_OUTPUTS, inputs=[args.graph, args.database, args.scenario],
                             force=args.force)
    if problem is not None:
        return refuse(problem)
    if args.graph is not None:
        return run_graph_command(args)
    return run_database(args)


def run_graph_command(args: argparse.Namespace) -> int:
    """`--graph`: the graph's character through the scenario."""
    from dataclasses import replace

    from engine.eval.runner import compute_metrics, graph_metrics, run_graph, write_run
    from engine.eval.scenario import load_scenario
    from engine.runtime.engine import Engine

    scenario = load_scenario(args.scenario)
    fps = float(args.fps) if args.fps is not None else scenario.fps
    if not fps > 0:
        raise ScenarioError(f"--fps must be positive, got {args.fps}")
    learned = _learned(args.learned, args.learned_mode) if args.learned_mode != "learned" else args.learned
    engine = Engine.load(args.graph, database=args.database, learned=learned)
    settings = character_settings(engine.db, reference_speeds=args.reference_speeds)
    if args.backend:
        settings = replace(settings, search_backend=args.backend)
    record = run_graph(engine, scenario, fps=fps, settings=settings)
    metrics = {**compute_metrics(record, engine.db), **graph_metrics(record)}
    out = write_run(record, engine.db, args.out, fps, metrics)
    print(f"run: graph {engine.graph.name or args.graph}, scenario {scenario.name}, "
          f"{len(record.t)} frames at {fps:g} Hz -> {out}")
    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in metrics.items()}))
    return 0


def run_database(args: argparse.Namespace) -> int:
    """`--database` alone: a plain motion-matched character through the scenario."""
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
    character = Character(db, settings=settings, learned=_learned(args.learned, args.learned_mode))
    record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, fps), db,
                          policy_source=None)
    metrics = compute_metrics(record, db)
    out = write_run(record, db, args.out, fps, metrics)
    print(f"run: {scenario.name}, {len(record.t)} frames at {fps:g} Hz -> {out}")
    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in metrics.items()}))
    return 0


def _learned(path: str | None, mode: str = "learned"):
    """The `--learned` model (None without the option), wrapped for the decompressor-only mode or marked
    anchored."""
    if path is None:
        return None
    from engine.learned import DecompressorOnly, load_model

    model = load_model(path)
    if mode == "anchored":
        return model.anchored()
    return DecompressorOnly(model) if mode == "decompressor" else model
