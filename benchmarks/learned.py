"""Per-update cost of learned motion matching against pose lookup, measured in the same run, interleaved.

    OPENBLAS_NUM_THREADS=1 python benchmarks/learned.py --database DB --model MODEL.npz [--seconds 20] [--repeats 3] \\
        [--tags QUERY] [--graph GRAPH.yaml] [--clock wall|cpu] [--base-dir DIR] [--json OUT]

Variants: `lookup` (the default character), `learned` (weights only: `Character(model, learned=model)`),
`learned+db` (also reports the nearest database frame of every output frame, as eval runs do) and
`decompressor` (the decompressor-only mode: lookup search, decompressed poses); all on the compiled
frame (`engine.runtime.compiled_frame`). `--python-lookup` adds lookup and learned MM on the Python frame.
`--graph GRAPH` runs every variant as a character of that gameplay graph instead (`Engine.load(GRAPH,
database=DB, learned=...).spawn()`: each state's tag query restricts the search, learned MM's rollouts are
cut where they leave the state's subset), on the same random-stick input (`learned` there is `learned+db`:
a graph character always has the database). `--base-dir DIR` also times the code of DIR (e.g. a worktree
of the commit before a change): each round runs this tree's and DIR's code in fresh subprocesses, one after
the other, and the table gains DIR's rows and the ratio current / base.
Prints mean / p50 / p99 µs per update (best of `--repeats` rounds, the variants interleaved in each round),
the mean over the updates that searched and over the others, and the ratio to lookup. Goal (issue 15): learned mean ≤ lookup's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
# A worker (`--worker ROOT`, run by `--base-dir`) imports `engine` from ROOT, this script's own tree otherwise.
_ROOT = Path(sys.argv[sys.argv.index("--worker") + 1]) if "--worker" in sys.argv[:-1] else REPO
sys.path.insert(0, str(_ROOT))


def measure(make, inputs, warmup: int = 120, clock=time.perf_counter) -> tuple[np.ndarray, np.ndarray]:
    """Seconds per update of a fresh `make()` character over the inputs, after `warmup` untimed frames,
    and whether each update searched."""
    from timing import timed_updates

    return timed_updates(make(), inputs, warmup, clock=clock)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--model", required=True, help="learned model (.npz) trained on that database")
    parser.add_argument("--seconds", type=float, default=20.0, help="seconds of random-stick input to time")
    parser.add_argument("--repeats", type=int, default=3, help="rounds; each variant's best round counts")
    parser.add_argument("--tags", default=None,
                        help="run every variant under this tag query (a subset the model knows: learned MM then "
                             "also checks its rollouts against the membership set)")
    parser.add_argument("--graph", default=None,
                        help="run every variant as a character of this gameplay graph (its states' tag queries "
                             "restrict the search; the model must know their subsets)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="wall: perf_counter; cpu: the thread's CPU time (steadier on a loaded machine)")
    parser.add_argument("--python-lookup", action="store_true",
                        help="also time lookup on the Python frame loop (`lookup-python`: the compiled frame "
                             "switched off), and learned MM there too (`learned-python`), as every learned "
                             "character ran before the compiled frame covered them")
    parser.add_argument("--base-dir", default=None,
                        help="also time the code of this folder (a worktree of the previous commit), round by "
                             "round interleaved with this tree's, each in a fresh subprocess")
    parser.add_argument("--json", default=None, help="write the figures here")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)  # ROOT: one round of ROOT's code
    parser.add_argument("--out", default=None, help=argparse.SUPPRESS)  # the worker's .npz of times
    return parser


def _graph_inputs(script, variables, frames: int) -> list[dict]:
    """Per frame, the scenario's inputs as a graph character takes them (`graph_character`'s, looped)."""
    from graph_character import _scenario_inputs

    loop = [item for _, item in _scenario_inputs(script, variables, 60.0)]
    return [loop[i % len(loop)] for i in range(frames)]


class _ReadsReport:
    """A character whose every update also reads the frame's `db_frame` (what tag compliance, the viewer and
    the recorder read): a learned character with a database reports it only when read (character.ReportedOnRead)."""

    def __init__(self, character) -> None:
        self.character = character

    def update(self, dt, inputs):
        out = self.character.update(dt, inputs)
        out.db_frame
        return out


def one_round(args) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """µs per update and whether it searched, per variant, over one round of the importable code."""
    from engine.cli.cmd_run import character_settings, load_database
    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.learned import DecompressorOnly, load_model
    from engine.runtime.character import Character
    from engine.search import MatchPolicy

    db = load_database(args.database)
    model = load_model(args.model)
    settings = character_settings(db)
    script = ScriptedInput(load_scenario(REPO / "graphs" / "scenarios" / "random_60s.yaml"))
    frames = int(args.seconds * 60) + 120
    has_latents = "latents" in model.arrays
    if args.graph is not None:
        from engine.runtime.engine import Engine

        engines = {"lookup": Engine.load(args.graph, database=db),
                   "learned": Engine.load(args.graph, database=db, learned=model)}
        if has_latents:
            engines["decompressor"] = Engine.load(args.graph, database=db, learned=DecompressorOnly(model))
        inputs = _graph_inputs(script, engines["lookup"].graph.variables, frames)
        variants = {name: (lambda e=e: e.spawn()) for name, e in engines.items()}
        variants["learned, report read"] = lambda: _ReadsReport(engines["learned"].spawn())
        if args.python_lookup:
            variants["lookup-python"] = lambda: _python_frame(engines["lookup"].spawn())
            variants["learned-python"] = lambda: _python_frame(engines["learned"].spawn())
    else:
        inputs = [script.at(((i + 0.5) / 60) % script.duration).inputs for i in range(frames)]
        policy = MatchPolicy(tags=args.tags)
        variants = {
            "lookup": lambda: Character(db, settings=settings, policy=policy),
            "learned": lambda: Character(model, settings=settings, learned=model, policy=policy),
            "learned+db": lambda: Character(db, settings=settings, learned=model, policy=policy),
            "learned+db, report read": lambda: _ReadsReport(Character(db, settings=settings, learned=model,
                                                                      policy=policy)),
        }
        if args.python_lookup:  # both on the Python frame loop (engine.runtime.compiled_frame switched off)
            variants["lookup-python"] = lambda: _python_frame(Character(db, settings=settings, policy=policy))
            variants["learned-python"] = lambda: _python_frame(Character(model, settings=settings, learned=model,
                                                                         policy=policy))
        if has_latents:  # the decompressor-only mode: lookup search, decompressed poses
            variants["decompressor"] = lambda: Character(db, settings=settings, learned=DecompressorOnly(model),
                                                         policy=policy)
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter
    out = {}
    for name, make in variants.items():
        t, searched = measure(make, inputs, clock=clock)
        out[name] = (t * 1e6, searched)
    return out


def _worker_round(args, root: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """One round of ROOT's code, in a fresh subprocess (this script with `--worker ROOT`)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "round.npz"
        argv = [sys.executable, str(Path(__file__).resolve()), "--worker", str(root), "--out", str(path),
                "--database", args.database, "--model", args.model, "--seconds", str(args.seconds),
                "--clock", args.clock] + (["--tags", args.tags] if args.tags is not None else []) + (
                   ["--graph", args.graph] if args.graph is not None else []) + (
                   ["--python-lookup"] if args.python_lookup else [])
        env = dict(os.environ, PYTHONPATH=str(root))
        subprocess.run(argv, check=True, env=env)
        with np.load(path) as data:
            names = [str(n) for n in data["names"]]
            return {n: (data[f"t_{i}"], data[f"s_{i}"]) for i, n in enumerate(names)}


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not args.seconds >= 1 / 60 or args.repeats < 1:
        parser.error(f"--seconds must be at least one frame (1/60) and --repeats at least 1, "
                     f"got {args.seconds:g} and {args.repeats}")
    if args.worker is not None:
        found = one_round(args)
        names = list(found)
        np.savez(args.out, names=np.array(names), **{f"t_{i}": found[n][0] for i, n in enumerate(names)},
                 **{f"s_{i}": found[n][1] for i, n in enumerate(names)})
        return 0
    if args.base_dir is not None and not (Path(args.base_dir) / "engine" / "__init__.py").is_file():
        parser.error(f"--base-dir {args.base_dir}: no engine/ there (expected a statematch checkout)")
    from engine.cli.cmd_run import load_database
    from engine.learned import load_model

    model = load_model(args.model)
    queries = [args.tags] if args.tags is not None else []
    if args.graph is not None:  # every state's query must be one the projector knows (Engine.load checks)
        queries = []
    for query in queries:  # a query the projector does not know: one line, not a traceback later
        from engine.core.errors import StatematchError
        from engine.learned.inference import subset_index

        try:
            subset_index(model, query)
        except StatematchError as error:
            parser.error(str(error))
    designs = {"": None} if args.base_dir is None else {"": REPO, "base ": Path(args.base_dir)}
    best: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for _ in range(args.repeats):
        for prefix, root in designs.items():
            found = one_round(args) if root is None else _worker_round(args, root)
            for name, (t, searched) in found.items():
                key = prefix + name
                if key not in best or t.mean() < best[key][0].mean():
                    best[key] = (t, searched)
    frames = load_database(args.database).num_frames
    print(f"{frames} database frames, {args.seconds:g} s at 60 Hz, best of {args.repeats} interleaved rounds, "
          f"{args.clock} clock" + (f", graph {args.graph}" if args.graph else "")
          + (f", tags {args.tags!r}" if args.tags else ""))
    print(f"{'variant':<32}{'mean µs':>10}{'p50 µs':>10}{'p99 µs':>10}{'search µs':>11}{'other µs':>10}"
          f"{'searched':>10}{'vs lookup':>11}" + (f"{'vs base':>9}" if args.base_dir else ""))
    results = {}
    for key, (t, searched) in best.items():
        prefix = "base " if key.startswith("base ") else ""
        name = key[len(prefix):]
        results[key] = {"mean_us": float(t.mean()), "p50_us": float(np.percentile(t, 50)),
                        "p99_us": float(np.percentile(t, 99)), "search_frame_mean_us": float(t[searched].mean()),
                        "other_frame_mean_us": float(t[~searched].mean()), "search_share": float(searched.mean())}
        ratio = t.mean() / best[prefix + "lookup"][0].mean()
        results[key]["vs_lookup"] = float(ratio)
        line = (f"{key:<32}{t.mean():>10.1f}{np.percentile(t, 50):>10.1f}{np.percentile(t, 99):>10.1f}"
                f"{t[searched].mean():>11.1f}{t[~searched].mean():>10.1f}{searched.mean():>10.2f}{ratio:>10.2f}x")
        if args.base_dir and not prefix and "base " + name in best:
            vs = t.mean() / best["base " + name][0].mean()
            results[key]["vs_base"] = float(vs)
            line += f"{vs:>8.2f}x"
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps({"frames": frames, "graph": args.graph, "tags": args.tags,
                                               "variants": results}, indent=2) + "\n", encoding="utf-8")
    return 0


def _python_frame(character):
    """The character (or a graph character's) with its compiled frame refused (it then runs
    `Character._python_steps`): `Character.steps` asks `covers` once per settings object."""
    from engine.runtime import character as module

    core = getattr(character, "character", character)
    real = module.covers
    module.covers = lambda c, **kw: False if c is core else real(c, **kw)
    return character


if __name__ == "__main__":
    raise SystemExit(main())
