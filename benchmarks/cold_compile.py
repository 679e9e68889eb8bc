"""First-run compile time: seconds of each group of compiled kernels' first use with an empty numba cache.

    python benchmarks/cold_compile.py [--json OUT]

Runs a fresh subprocess with `NUMBA_CACHE_DIR` pointed at an empty temporary folder (so every kernel
compiles, as on a fresh install) on the packaged demo graph and database, and times, in this order: the
graph and database load, the search plans, the search kernels (one search per policy), the Python frame's
kernels (pose, transition, query, foot lock: a character held on the Python path), the compiled frame's
two kernels (`crowd_kernels.pre_search_row` / `post_search_row`, a character's first compiled update) and
the montage kernels. The demo database comes from the user cache as `statematch demo` reads it. Each group
is the compile time of what it adds (kernels an earlier group compiled are loaded, not recompiled).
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


def _worker(out: str) -> None:
    import numpy as np

    import engine  # noqa: F401  (configures the kernel cache folder under NUMBA_CACHE_DIR)
    from engine.data import DATA_DIR
    from engine.runtime.character import Character
    from engine.runtime.engine import Engine
    from engine.runtime.prepare import prepare_policies
    from engine.search import search
    from engine.search.request import SearchRequest

    laps: dict[str, float] = {}
    last = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        laps[name] = now - last[0]
        last[0] = now
        print(f"{name:<44}{laps[name]:8.1f} s", flush=True)

    e = Engine.load(DATA_DIR / "demo" / "graph.yaml", prepare=False)
    lap("graph + database load")
    policies = prepare_policies(e)
    lap("search plans")
    query = np.zeros(e.db.num_features, dtype=np.float32)
    for p in policies:
        search(e.db, SearchRequest(query=query, tags=p.tags, settings=p.settings, current_frame=0),
               e.settings.search_backend)
    lap("search kernels")
    c = Character(e.db, settings=e.settings)
    c._covered_for, c._compiled = c.settings, False  # held on the Python frame
    for _ in range(5):
        c.update(1 / 60, {"stick": (0.0, 1.0)})
    lap("Python frame kernels")
    Character(e.db, settings=e.settings).update(1 / 60, {"stick": (0.0, 1.0)})
    lap("compiled frame (pre/post_search_row)")
    hero = e.spawn()
    for name in e.graph.montages:
        hero.montages.play(name)
        for _ in range(5):
            hero.update(1 / 60, {})
    lap("montage kernels")
    laps["total"] = sum(laps.values())
    Path(out).write_text(json.dumps(laps, indent=2) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the seconds per group here")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        _worker(args.worker)
        return 0
    with tempfile.TemporaryDirectory(prefix="statematch-cold-") as tmp:
        out = Path(tmp) / "laps.json"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        env.pop("STATEMATCH_KERNEL_CACHE", None)
        subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(out)], check=True, env=env)
        laps = json.loads(out.read_text(encoding="utf-8"))
    print(f"{'total':<44}{laps['total']:8.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(laps, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
