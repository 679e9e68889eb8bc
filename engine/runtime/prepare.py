"""Load-time preparation: everything a run of an `Engine` can need, made before its first update.

A game cannot ship a hitch: a search plan built on the first search of a subset (a bounding-volume
hierarchy over its frames, 150-600 ms on the real databases), a compiled kernel loaded on its first
call, or a montage clip sampled on its first play would all stall one update. `prepare_engine` runs at
`Engine.load` (and `Engine(...)` unless told not to) and makes, for every MatchPolicy the graph can
produce (every state, interrupt override and `{enum}` value):

* the search layer's cached plan for its (subset, settings), so the search is one compiled call;
* the runtime's per-subset caches (the frame mask, the in-subset run ends);
* the calm holds' first future trajectory sample of the database's layout (`engine.search.calm`);
* one search with it, which loads the compiled search kernel (cached on disk by numba);
* with a learned model, the subset codebook entries a jump may snap onto (`LearnedSource.prepare_jumps`);

and then drives a throwaway character a few frames, with every montage played once, so every compiled
pose / trajectory / foot-lock / montage kernel is loaded. Caches are keyed by value, so preparing never
changes what a character does: it only moves the work to load time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.graph.machine import all_policies

_WARM_FRAMES = 3
_DT = 1.0 / 60.0


def prepare_policies(engine: Any) -> list[Any]:
    """Make the search plan and the runtime caches of every policy the engine's graph can produce."""
    from engine.runtime.player import cached_subset_run_ends
    from engine.search import api, calm
    from engine.search import fast as fast_mod
    from engine.search.candidates import candidates
    from engine.search.settings import forced_search_settings

    db = engine.db
    calm._first_sample(db)  # (kept in db._cache: a regular search's calm-hold check reads it)
    backend = engine.settings.search_backend
    policies = all_policies(engine.graph)
    seen: set[tuple[Any, int]] = set()
    compiled = backend in fast_mod.FAST_BACKENDS and api.resolve_kernel("auto") == "numba"
    # Each policy's settings and those its forced searches run with (no selection threshold).
    for tags, settings in [(p.tags, s) for p in policies for s in (p.settings, forced_search_settings(p.settings))]:
        key = (tags, id(settings))
        if key in seen:
            continue
        seen.add(key)
        candidates(db, tags, settings)
        if compiled and (tags is None or type(tags) is str):
            fast_mod.plan(db, backend, tags, settings, api._features(db), api._ones(db))
        if tags is not None:
            cached_subset_run_ends(db, tags)
    return policies


def warm_kernels(engine: Any, policies: list[Any]) -> None:
    """Run each policy's search once and a throwaway character (with every montage) a few frames."""
    from engine.search import search
    from engine.search.request import SearchRequest

    db = engine.db
    backend = engine.settings.search_backend
    query = np.zeros(db.num_features, dtype=np.float32)
    for policy in policies:
        search(db, SearchRequest(query=query, tags=policy.tags, settings=policy.settings, current_frame=0),
               backend)
    hero = engine.spawn()
    character = hero.character
    prepare_jumps = getattr(character._learned, "prepare_jumps", None)  # learned MM (not decompressor-only)
    if prepare_jumps is not None:  # every state's jump book, kept for all the model's characters
        prepare_jumps(character, policies)
    for policy in (policies[0], policies[-1]):
        for _ in range(_WARM_FRAMES):
            character.update(_DT, {"stick": (0.0, 1.0)}, policy=policy)
    layer = hero.montages
    if layer is not None:
        from engine.runtime.fk_kernel import forward_kinematics

        # The compiled FK of montage frames, whether or not the plays below reach a layered pose.
        forward_kinematics(hero._fk_parents, hero._levels, db.local_rotations[0], db.local_positions[0])
        for name in engine.graph.montages:
            layer.play(name)
            for _ in range(_WARM_FRAMES):
                hero.update(_DT, {})


def prepare_engine(engine: Any) -> None:
    """Everything a run can need, made now (see the module docstring)."""
    warm_kernels(engine, prepare_policies(engine))


__all__ = ["prepare_engine", "prepare_policies", "warm_kernels"]
