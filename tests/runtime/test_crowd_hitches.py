"""No crowd hitches (issue 14): after `Engine.load` and `engine.spawn_crowd(n)`, no crowd update — the first
(everyone searches), each character's first entry into a state — builds a search plan or a runtime cache, or
loads or compiles a kernel. Counted, not timed (the timed figures are `benchmarks/crowd.py`'s `first_update_ms`
and `max_frame_ms` against `p99_frame_ms`). It runs in a fresh interpreter: in this one, earlier tests have
already loaded the kernels, which would hide one the crowd forgot to load."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from engine.runtime import crowd_kernels

REPO = Path(__file__).resolve().parents[2]

_SCRIPT = textwrap.dedent("""
    import json, sys
    from engine.data import DATA_DIR
    from engine.runtime.engine import Engine
    from engine.search import fast
    from engine.search.candidates import db_cache
    from numba.core.registry import CPUDispatcher

    def overloads():
        out = {}
        for name, module in list(sys.modules.items()):
            if name.startswith("engine.") and module is not None:
                for attr, value in vars(module).items():
                    if isinstance(value, CPUDispatcher):
                        out[name + "." + attr] = len(value.overloads)
        return out

    def lazy(engine):
        db = engine.db
        return (sorted(map(str, fast.plans_of(db))), sorted(map(str, (k for k in db_cache(db) if k != "explicit"))),
                sorted(map(str, db._cache)), overloads())

    sys.path.insert(0, sys.argv[2])
    from test_crowd import _crowd_inputs  # the demo scenario per character, offset in time, some own sticks

    engine = Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=sys.argv[1])
    n, dt = 6, 1.0 / 60.0
    crowd = engine.spawn_crowd(n)
    before = lazy(engine)

    states, searched = set(), 0
    for rows in _crowd_inputs(n, 600, dt, engine.graph.variables):
        out = crowd.update(dt, rows)
        searched += int(out.frame.searched.sum())
        states.update(crowd.states)
    after = lazy(engine)
    print(json.dumps({"before": before, "after": after, "states": sorted(states), "searched": searched,
                      "in_arrays": crowd.stepped_in_arrays}))
""")


@pytest.mark.slow
@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_no_crowd_update_after_spawn_loads_or_builds_anything(tmp_path):
    done = subprocess.run([sys.executable, "-c", _SCRIPT, str(tmp_path), str(Path(__file__).parent)], cwd=REPO,
                          capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-4000:]
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    before, after = seen["before"], seen["after"]
    assert len(seen["states"]) >= 4 and seen["searched"] > 0, seen["states"]
    assert after[0] == before[0], f"search plans built after spawn_crowd: {set(after[0]) - set(before[0])}"
    assert after[1] == before[1], f"search caches built after spawn_crowd: {set(after[1]) - set(before[1])}"
    assert after[2] == before[2], f"runtime caches built after spawn_crowd: {set(after[2]) - set(before[2])}"
    grew = {k: (before[3].get(k, 0), v) for k, v in after[3].items() if v != before[3].get(k, 0)}
    assert not grew, f"kernels loaded or compiled on a crowd update: {grew}"
