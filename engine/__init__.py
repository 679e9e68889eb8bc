"""statematch: a YAML gameplay state machine joined with exact, explainable motion matching.

The public surface is re-exported here and imported lazily, so `import engine` stays cheap and each
layer loads only when used. Everything not listed here is internal and may move.
"""

from __future__ import annotations

import importlib
from typing import Any

from engine.core.kernel_cache import configure as _configure_kernel_cache

_configure_kernel_cache()  # before any kernel is compiled: see engine.core.kernel_cache

__version__ = "0.1.0"

_EXPORTS = {
    "StatematchError": "engine.core.errors",
    "BvhError": "engine.core.errors",
    "SkeletonError": "engine.core.errors",
    "YamlError": "engine.core.errors",
    "DatabaseError": "engine.core.errors",
    "SearchError": "engine.core.errors",
    "GraphError": "engine.core.errors",
    "MontageError": "engine.core.errors",
    "Skeleton": "engine.motion.skeleton",
    "Clip": "engine.motion.clip",
    "load_bvh": "engine.motion.bvh",
    "save_bvh": "engine.motion.bvh",
    "bone_roles": "engine.motion.roles",
    "MotionDatabase": "engine.database.model",
    "build_database": "engine.database.build",
    "SearchRequest": "engine.search",
    "SearchResult": "engine.search",
    "SearchSettings": "engine.search",
    "MatchPolicy": "engine.search",
    "search": "engine.search",
    "search_batch": "engine.search",
    "load_graph": "engine.graph",
    "validate_graph": "engine.graph",
    "StateMachine": "engine.graph",
    "Character": "engine.runtime.character",
    "Engine": "engine.runtime.engine",
    "Recorder": "engine.viz.recorder",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'engine' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
