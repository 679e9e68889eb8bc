"""Per-update cost of learned motion matching against pose lookup, measured in the same run, interleaved.

    OPENBLAS_NUM_THREADS=1 python benchmarks/learned.py --database DB --model MODEL.npz [--seconds 20] [--repeats 3] \\
        [--tags QUERY] [--clock wall|cpu] [--json OUT]

Variants: `lookup` (the default character), `learned` (weights only: `Character(model, learned=model)`),
`learned+db` (also reports the nearest database frame of every output frame, as eval runs do) and
`decompressor` (the decompressor-only mode: lookup search, decompressed poses); all on the compiled
frame (`engine.runtime.compiled_frame`). `--python-lookup` adds lookup and learned MM on the Python frame.
Prints mean / p50 / p99 µs per update (best of `--repeats` rounds, the variants interleaved in each round),
the mean over the updates that searched and over the others, and the ratio to lookup. Goal (issue 15): learned mean ≤ lookup's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def measure(make, inputs, warmup: int = 120, clock=time.perf_counter) -> tuple[np.ndarray, np.ndarray]:
    """Seconds per update of a fresh `make()` character over the inputs, after `warmup` untimed frames,
    and whether each update searched."""
    from timing import timed_updates

    return timed_updates(make(), inputs, warmup, clock=clock)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True, help="database store (.npz) or manifest (.yaml)")
    parser.add_argument("--model", required=True, help="learned model (.npz) trained on that database")
    parser.add_argument("--seconds", type=float, default=20.0, help="seconds of random-stick input to time")
    parser.add_argument("--repeats", type=int, default=3, help="rounds; each variant's best round counts")
    parser.add_argument("--tags", default=None,
                        help="run every variant under this tag query (a subset the model knows: learned MM then "
                             "also checks its rollouts against the membership set)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="wall: perf_counter; cpu: the thread's CPU time (steadier on a loaded machine)")
    parser.add_argument("--python-lookup", action="store_true",
                        help="also time lookup on the Python frame loop (`lookup-python`: the compiled frame "
                             "switched off), and learned MM there too (`learned-python`), as every learned "
                             "character ran before the compiled frame covered them")
    parser.add_argument("--json", default=None, help="write the figures here")
    args = parser.parse_args(argv)
    if not args.seconds >= 1 / 60 or args.repeats < 1:
        parser.error(f"--seconds must be at least one frame (1/60) and --repeats at least 1, "
                     f"got {args.seconds:g} and {args.repeats}")

    from engine.cli.cmd_run import character_settings, load_database
    from engine.eval.scenario import ScriptedInput, load_scenario
    from engine.learned import DecompressorOnly, load_model
    from engine.runtime.character import Character
    from engine.search import MatchPolicy

    db = load_database(args.database)
    model = load_model(args.model)
    if args.tags is not None:  # a query the projector does not know: one line, not a traceback later
        from engine.core.errors import StatematchError
        from engine.learned.inference import subset_index

        try:
            subset_index(model, args.tags)
        except StatematchError as error:
            parser.error(str(error))
    settings = character_settings(db)
    script = ScriptedInput(load_scenario(REPO / "graphs" / "scenarios" / "random_60s.yaml"))
    frames = int(args.seconds * 60) + 120
    inputs = [script.at(((i + 0.5) / 60) % script.duration).inputs for i in range(frames)]
    policy = MatchPolicy(tags=args.tags)
    variants = {
        "lookup": lambda: Character(db, settings=settings, policy=policy),
        "learned": lambda: Character(model, settings=settings, learned=model, policy=policy),
        "learned+db": lambda: Character(db, settings=settings, learned=model, policy=policy),
    }
    if args.python_lookup:  # both on the Python frame loop (engine.runtime.compiled_frame switched off)
        variants["lookup-python"] = lambda: _python_frame(Character(db, settings=settings, policy=policy))
        variants["learned-python"] = lambda: _python_frame(Character(model, settings=settings, learned=model,
                                                                     policy=policy))
    if "latents" in model.arrays:  # the decompressor-only mode: lookup search, decompressed poses
        variants["decompressor"] = lambda: Character(db, settings=settings, learned=DecompressorOnly(model),
                                                     policy=policy)
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter
    best: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for _ in range(args.repeats):
        for name, make in variants.items():
            t, searched = measure(make, inputs, clock=clock)
            t = t * 1e6
            if name not in best or t.mean() < best[name][0].mean():
                best[name] = (t, searched)
    print(f"{db.num_frames} database frames, {args.seconds:g} s at 60 Hz, best of {args.repeats} interleaved rounds, "
          f"{args.clock} clock")
    print(f"{'variant':<12}{'mean µs':>10}{'p50 µs':>10}{'p99 µs':>10}{'search µs':>11}{'other µs':>10}{'vs lookup':>11}")
    results = {}
    for name, (t, searched) in best.items():
        results[name] = {"mean_us": float(t.mean()), "p50_us": float(np.percentile(t, 50)),
                         "p99_us": float(np.percentile(t, 99)), "search_frame_mean_us": float(t[searched].mean()),
                         "other_frame_mean_us": float(t[~searched].mean()), "search_share": float(searched.mean())}
        ratio = t.mean() / best["lookup"][0].mean()
        print(f"{name:<12}{t.mean():>10.1f}{np.percentile(t, 50):>10.1f}{np.percentile(t, 99):>10.1f}"
              f"{t[searched].mean():>11.1f}{t[~searched].mean():>10.1f}{ratio:>10.2f}x")
    if args.json:
        Path(args.json).write_text(json.dumps({"frames": db.num_frames, "variants": results}, indent=2) + "\n",
                                   encoding="utf-8")
    return 0


def _python_frame(character):
    """The character with its compiled frame refused (it then runs `Character._python_steps`):
    `Character.steps` asks `covers` once per settings object."""
    from engine.runtime import character as module

    real = module.covers
    module.covers = lambda c, **kw: False if c is character else real(c, **kw)
    return character


if __name__ == "__main__":
    raise SystemExit(main())
