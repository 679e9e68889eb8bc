"""No hitches (issue 14): `Engine.load` prepares everything a run needs, so no update after it — the first
update, the first entry into each state, a second character — builds a search plan, a subset cache or a
montage source, or compiles a kernel. Checked by counting that work (deterministic), not by timing it:
the timed figure (largest update vs 5x p99) is `benchmarks/graph_character.py`'s."""

from __future__ import annotations

import dataclasses

import pytest

from engine.data import DATA_DIR
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.engine import Engine


def _numba_overloads() -> dict[str, int]:
    """Compiled signatures per numba dispatcher of the engine's modules (0 entries without numba)."""
    import sys

    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:
        return {}
    out = {}
    for name, module in list(sys.modules.items()):
        if not name.startswith("engine.") or module is None:
            continue
        for attr, value in vars(module).items():
            if isinstance(value, CPUDispatcher):
                out[f"{name}.{attr}"] = len(value.overloads)
    return out


def _inputs(script, variables, dt, frames):
    for k in range(frames):
        now = k * dt
        sample = script.at(now + 0.5 * dt)
        inputs = {f.name: getattr(sample.inputs, f.name) for f in dataclasses.fields(sample.inputs)
                  if not (f.name in variables and getattr(sample.inputs, f.name) is None)}
        inputs.update(sample.variables)
        inputs.update({name: True for name in script.triggers_between(now, now + dt)})
        yield inputs


def _lazy_work(engine):
    from engine.search import fast
    from engine.search.candidates import db_cache

    db = engine.db
    return (set(fast.plans_of(db)), {k for k in db_cache(db) if k != "explicit"}, set(db._cache),
            engine._pose_source is not None, _numba_overloads())


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    cache = tmp_path_factory.mktemp("demo-cache")
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=cache)


def test_load_prepares_every_state_and_kernel(demo_engine):
    engine = demo_engine
    before = _lazy_work(engine)
    assert before[3], "the montage clips are loaded at load"
    script = ScriptedInput(load_scenario(DATA_DIR / "demo" / "scenario.yaml"))
    dt = 1.0 / 60.0
    frames = int(script.duration / dt)
    states: set[str] = set()
    for _ in range(2):  # a second character spawned from the same engine prepares nothing either
        hero = engine.spawn()
        for inputs in _inputs(script, engine.graph.variables, dt, frames):
            hero.update(dt, inputs)
            states.add(hero.state)
    assert len(states) >= 4, f"the demo scenario visits several states, got {sorted(states)}"
    after = _lazy_work(engine)
    assert after[0] == before[0], f"search plans built after load: {sorted(map(str, after[0] - before[0]))}"
    assert after[1] == before[1], f"search caches built after load: {sorted(map(str, after[1] - before[1]))}"
    assert after[2] == before[2], f"runtime caches built after load: {sorted(map(str, after[2] - before[2]))}"
    grew = {k: (before[4].get(k, 0), n) for k, n in after[4].items() if n != before[4].get(k, 0)}
    assert not grew, f"kernels compiled after load: {grew}"


def test_prepare_can_be_deferred(tmp_path):
    from engine.search import fast

    engine = Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path, prepare=False)
    assert not fast.plans_of(engine.db)
    engine.prepare()
    assert len(fast.plans_of(engine.db)) >= len({p.tags for p in engine.graph.policy_cache.values()}) - 1
