"""Quality of the three runtime modes on the same scenarios: pose lookup, decompressor only, learned MM.

    OPENBLAS_NUM_THREADS=1 python benchmarks/learned_quality.py --database DB --model MODEL.npz \\
        [--scenario S.yaml ...] [--graph G.yaml --graph-scenario S.yaml] [--play-on-limit-s S] [--json OUT]

Each scenario runs a plain character (as `statematch run --database`) in each mode; with `--graph` the
graph runs too (lookup and learned), which is where tag compliance is measured. Prints output-only skate, acceleration p99 ratio, tracking, heading / speed
response, tag compliance and jumps per second, with each learned figure's ratio to lookup's.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

SHOWN = ("foot_skate_cm_s", "acc_p99_ratio", "tracking_error_m", "heading_response_s", "speed_response_s",
         "tag_compliance", "jumps_per_s")
DEFAULT_SCENARIOS = ("turns_90", "walk_run_changes", "circle")
MODES = ("lookup", "decompressor", "learned")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--model", required=True, help="learned model (.npz) trained on that database")
    parser.add_argument("--scenario", action="append", default=None,
                        help=f"scenario YAML (repeatable; default {', '.join(DEFAULT_SCENARIOS)} from graphs/scenarios)")
    parser.add_argument("--graph", default=None, help="gameplay graph to run too (lookup and learned)")
    parser.add_argument("--graph-scenario", default=None, help="the scenario the graph runs (default walk_run_changes)")
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES,
                        help="runtime modes to run (default all three; lookup is the ratios' reference)")
    parser.add_argument("--play-on-limit-s", type=float, default=None,
                        help="learned MM re-projects after this many seconds without a jump (0: never; default "
                             "CharacterSettings.learned_play_on_limit_s, 1.5)")
    parser.add_argument("--json", default=None, help="write every figure here")
    args = parser.parse_args(argv)

    from engine.cli.cmd_run import character_settings, load_database
    from engine.eval.runner import compute_metrics, graph_metrics, run_graph, run_scenario, steps
    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.learned import DecompressorOnly, load_model
    from engine.runtime.character import Character
    from engine.runtime.engine import Engine

    db = load_database(args.database)
    model = load_model(args.model)
    settings = character_settings(db)
    if args.play_on_limit_s is not None:  # (every character below, the graph's too, runs with these settings)
        settings = replace(settings, learned_play_on_limit_s=args.play_on_limit_s)
    scenarios = args.scenario or [str(REPO / "graphs" / "scenarios" / f"{n}.yaml") for n in DEFAULT_SCENARIOS]
    modes = {"lookup": None, "decompressor": DecompressorOnly(model) if "latents" in model.arrays else None,
             "learned": model}
    modes = {k: v for k, v in modes.items() if k in args.modes}
    results: dict[str, dict[str, dict]] = {}
    for path in scenarios:
        scenario = load_scenario(path)
        row = results.setdefault(scenario.name, {})
        for mode, learned in modes.items():
            if mode != "lookup" and learned is None:
                continue
            character = Character(db, settings=settings, learned=learned)
            record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, scenario.fps), db)
            row[mode] = compute_metrics(record, db)
            print(f"{scenario.name} {mode}: " + ", ".join(f"{k} {_fmt(row[mode].get(k))}" for k in SHOWN), flush=True)
    if args.graph:
        scenario = load_scenario(args.graph_scenario or REPO / "graphs" / "scenarios" / "walk_run_changes.yaml")
        row = results.setdefault(f"graph {Path(args.graph).stem} / {scenario.name}", {})
        for mode, learned in [(m, v) for m, v in (("lookup", None), ("learned", model)) if m in args.modes]:
            engine = Engine.load(args.graph, database=db, learned=learned)
            record = run_graph(Engine(engine.graph, db, settings, engine.learned), scenario, fps=scenario.fps)
            row[mode] = {**compute_metrics(record, db), **graph_metrics(record)}
            print(f"graph {mode}: " + ", ".join(f"{k} {_fmt(row[mode].get(k))}" for k in SHOWN)
                  + f", by state {row[mode]['tag_compliance_by_state']}", flush=True)
    print(f"\n{'run':<34}{'mode':<14}" + "".join(f"{k[:16]:>17}" for k in SHOWN))
    for name, row in results.items():
        for mode, figures in row.items():
            cells = []
            for k in SHOWN:
                v, base = figures.get(k), row.get("lookup", {}).get(k)
                ratio = f" ({v / base:.2f}x)" if mode != "lookup" and v is not None and base else ""
                cells.append(f"{_fmt(v) + ratio:>17}")
            print(f"{name[:33]:<34}{mode:<14}" + "".join(cells))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=float) + "\n", encoding="utf-8")
    return 0


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.3g}"


if __name__ == "__main__":
    raise SystemExit(main())
