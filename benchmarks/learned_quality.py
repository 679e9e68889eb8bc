"""Quality of the three runtime modes on the same scenarios: pose lookup, decompressor only, learned MM.

    OPENBLAS_NUM_THREADS=1 python benchmarks/learned_quality.py --database DB --model MODEL.npz \\
        [--scenario S.yaml ...] [--graph G.yaml --graph-scenario S.yaml] [--play-on-limit-s S] [--json OUT]

Each scenario runs a plain character (as `statematch run --database`) in each mode; with `--graph` the
graph runs too (lookup and learned), which is where tag compliance is measured. Prints output-only skate, acceleration p99 ratio, tracking, heading / speed
response, tag compliance and jumps per second, with each learned figure's ratio to lookup's.

`--jumps` also reports, for learned MM, where its jumps land and where its skate lies: each jump's squared
feature distance to the query for the projector's own answer, for the codebook state it snapped onto and
for the nearest playable frame of the same subset in the whole database (what lookup's search could land on),
as medians and the median ratio snapped / database; and the output-only skate split by the time since the
last jump (0-0.2 / 0.2-0.5 / 0.5-1 / over 1 s: the mean cm/s within each span, and the cm/s each span adds to
the run's mean: those add up to it).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from engine.learned.model import JUMP_LANDINGS  # noqa: E402  (after the path insert)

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
    parser.add_argument("--jump-landing", choices=JUMP_LANDINGS, default=None,
                        help="run learned MM with this landing rule instead of the model header's (LearnedModel."
                             "landing_on_projector; statematch learn --jump-landing)")
    parser.add_argument("--jumps", action="store_true",
                        help="also report learned MM's jump landings against the database's nearest frame, and "
                             "its skate by the time since the last jump")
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
    if args.jump_landing is not None:
        model = model.landing_on_projector(args.jump_landing == JUMP_LANDINGS[1])
    settings = character_settings(db)
    if args.play_on_limit_s is not None:  # (every character below, the graph's too, runs with these settings)
        settings = replace(settings, learned_play_on_limit_s=args.play_on_limit_s)
    scenarios = args.scenario or [str(REPO / "graphs" / "scenarios" / f"{n}.yaml") for n in DEFAULT_SCENARIOS]
    modes = {"lookup": None, "decompressor": DecompressorOnly(model) if "latents" in model.arrays else None,
             "learned": model}
    modes = {k: v for k, v in modes.items() if k in args.modes}
    results: dict[str, dict[str, dict]] = {}
    landings = _watch_jumps(db)[0] if args.jumps else None
    for path in scenarios:
        scenario = load_scenario(path)
        row = results.setdefault(scenario.name, {})
        for mode, learned in modes.items():
            if mode != "lookup" and learned is None:
                continue
            character = Character(db, settings=settings, learned=learned)
            if landings is not None:
                landings.clear()
            record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, scenario.fps), db)
            row[mode] = compute_metrics(record, db)
            if landings is not None:
                row[mode].update(_jump_figures(landings if mode == "learned" else [], record, db))
            print(f"{scenario.name} {mode}: " + ", ".join(f"{k} {_fmt(row[mode].get(k))}" for k in SHOWN), flush=True)
    if args.graph:
        scenario = load_scenario(args.graph_scenario or REPO / "graphs" / "scenarios" / "walk_run_changes.yaml")
        row = results.setdefault(f"graph {Path(args.graph).stem} / {scenario.name}", {})
        for mode, learned in [(m, v) for m, v in (("lookup", None), ("learned", model)) if m in args.modes]:
            engine = Engine.load(args.graph, database=db, learned=learned)
            if landings is not None:
                landings.clear()
            record = run_graph(Engine(engine.graph, db, settings, engine.learned), scenario, fps=scenario.fps)
            row[mode] = {**compute_metrics(record, db), **graph_metrics(record)}
            if landings is not None:
                row[mode].update(_jump_figures(landings if mode == "learned" else [], record, db))
            print(f"graph {mode}: " + ", ".join(f"{k} {_fmt(row[mode].get(k))}" for k in SHOWN)
                  + f", by state {row[mode]['tag_compliance_by_state']}", flush=True)
    if landings is not None:
        print("\njump landings (median squared feature distance to the query) and skate by time since the last jump:")
        for name, row in results.items():
            for mode, f in row.items():
                if "skate_by_jump_age" in f:
                    print(f"{name[:33]:<34}{mode:<14}{f.get('jump_landing', '')}  skate by age {f['skate_by_jump_age']}")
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


def _watch_jumps(db) -> tuple[list, Any]:
    """Wrap LearnedSource so that each jump appends (projector's, snapped, database's nearest) squared
    distances to the query to the returned list (a benchmark's instrument: the runtime's own code runs
    unchanged, its answers only read); with the function that unwraps it."""
    import math

    import numpy as np

    from engine.runtime import learned_source as source

    features, playable = np.asarray(db.features, dtype=np.float32), ~np.asarray(db.excluded, dtype=bool)
    landings: list = []
    project, jump_book, search = (source.LearnedSource._project, source.LearnedSource._jump_book,
                                  source.LearnedSource.search)

    def watched_project(self, q, slot):
        xp, zp = project(self, q, slot)
        self._watched = (np.array(q), np.array(xp))
        return xp, zp

    def watched_jump_book(self, slot, frames):
        book = jump_book(self, slot, frames)
        seen = getattr(self, "_watched", None)
        if seen is not None:  # the runtime's own snap rule (learned_source.snap_index)
            q, xp = seen
            sx, _, norms = book
            snapped = sx[source.snap_index(sx, norms, xp)]
            self._landing = (float(((xp - q) ** 2).sum()), float(((snapped - q) ** 2).sum()))
        return book

    def watched_search(self, character, request):
        self._watched = self._landing = None
        result = search(self, character, request)
        if result.status == "jump":
            q = np.asarray(request.query, dtype=np.float32)
            mask = playable & (db.frame_mask(request.tags) if request.tags else True)
            best = float(((features[mask] - q) ** 2).sum(1).min())
            projected, snapped = self._landing if self._landing is not None else (math.nan, math.nan)
            if self._landing is None and seen_projector(self):  # landed on the projector's own answer
                snapped = projected = float(((self._watched[1] - q) ** 2).sum())
            landings.append((projected, snapped, best))
        return result

    def seen_projector(self) -> bool:
        return getattr(self, "_watched", None) is not None

    def restore() -> None:
        source.LearnedSource._project, source.LearnedSource._jump_book = project, jump_book
        source.LearnedSource.search = search

    source.LearnedSource._project = watched_project
    source.LearnedSource._jump_book = watched_jump_book
    source.LearnedSource.search = watched_search
    return landings, restore


def _jump_figures(landings: list, record, db) -> dict:
    """The medians of the jumps' landing distances and the output-only skate by the time since the last jump:
    per span, `mean_cm_s` (the skate's mean over that span's near-ground foot pairs) and `adds_cm_s` (what
    that span adds to the whole run's mean skate, in cm/s: the spans' add up to it; not a share)."""
    import numpy as np

    from engine.eval import output_metrics as om
    from engine.eval.quality import feet_of, pose_positions

    figures: dict = {}
    if landings:
        a = np.asarray(landings, dtype=np.float64)
        figures["jump_landing"] = {
            "jumps": len(a), "projector": round(float(np.nanmedian(a[:, 0])), 3),
            "snapped": round(float(np.nanmedian(a[:, 1])), 3), "database": round(float(np.median(a[:, 2])), 3),
            "snapped_over_database": round(float(np.nanmedian(a[:, 1] / np.maximum(a[:, 2], 1e-9))), 3)}
    fps = float(db.fps)
    t = np.concatenate([[0.0], record.t])
    positions = pose_positions(record.local_rotations, record.local_positions, db.skeleton.parents)
    p = om.resample_positions(t, np.concatenate([positions[:1], positions]), fps)
    pair_t = np.arange(1, len(p)) / fps
    jumps = np.asarray(record.t)[np.asarray(record.jumped, dtype=bool)]
    last = np.searchsorted(jumps, pair_t, side="right") - 1
    age = np.where(last >= 0, pair_t - jumps[np.maximum(last, 0)], np.inf)
    spans = np.digitize(age, [0.2, 0.5, 1.0])  # 0: 0-0.2 s, 1: 0.2-0.5, 2: 0.5-1, 3: over 1 s
    total, count, s = np.zeros(4), np.zeros(4), om.OutputMetricSettings()
    for foot in feet_of(db):  # the output-only skate's own pairs and weights (om.skate_sums), by span
        joints = [int(j) for j in foot]
        h = om.foot_heights(p, joints, s)
        height = np.maximum(h[1:], h[:-1])
        speed = np.linalg.norm(np.diff(p[:, joints][..., [0, 2]], axis=0), axis=-1) * fps
        near = height < s.skate_height
        if len(joints) > 1:
            near[:, 0] &= near[:, 1:].all(axis=1)
        weighted = speed * (2.0 - np.power(2.0, height / s.skate_height))
        for k in range(4):
            inside = near & (spans == k)[:, None]
            total[k] += weighted[inside].sum()
            count[k] += inside.sum()
    figures["skate_by_jump_age"] = {
        span: {"mean_cm_s": round(float(100 * total[k] / count[k]), 2) if count[k] else 0.0,
               "adds_cm_s": round(float(100 * total[k] / max(count.sum(), 1)), 2)}
        for k, span in enumerate(("0-0.2s", "0.2-0.5s", "0.5-1s", ">1s"))}
    return figures


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.3g}"


if __name__ == "__main__":
    raise SystemExit(main())
