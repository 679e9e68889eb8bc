"""Shared fixtures: the real mocap folder beside the checkout, skipped cleanly when absent."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]

try:  # CI runs property tests derandomized (the same examples every run, so a landing never hangs on a
    # lucky draw); locally hypothesis explores afresh each run. `.ci/run` selects the profile.
    from hypothesis import settings as _hypothesis_settings

    _hypothesis_settings.register_profile("ci", derandomize=True, print_blob=True)
    _hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
except ImportError:  # pragma: no cover - hypothesis is a test extra
    pass


def mocap_root() -> Path:
    """`$STATEMATCH_MOCAP_DIR`, else `../shared/data/mocap` beside the repository."""
    return Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO_ROOT.parent / "shared" / "data" / "mocap"))


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    root = mocap_root()
    if not root.is_dir():
        pytest.skip(f"real mocap not found at {root} (set STATEMATCH_MOCAP_DIR or place ../shared beside the repo)")
    return root


@pytest.fixture(scope="session")
def bandai_store(mocap_dir, tmp_path_factory) -> Path:
    """The Bandai locomotion store (graphs/databases/bandai.yaml), built once per test session."""
    from engine.runtime.engine import load_or_build_store

    cache = tmp_path_factory.mktemp("bandai-cache")
    load_or_build_store(REPO_ROOT / "graphs" / "databases" / "bandai.yaml", cache_dir=cache)
    (store,) = cache.glob("bandai-*.npz")
    return store


@pytest.fixture(scope="session")
def bandai_db(bandai_store):
    """The Bandai database of `bandai_store`, shared by every real-data test that only reads it."""
    from engine.database.model import MotionDatabase

    return MotionDatabase.load(bandai_store)


@pytest.fixture(scope="session")
def benchmark_script():
    """Loads a script of benchmarks/ as a module (they are scripts, not a package): `benchmark_script("lock_sweep")`."""
    loaded: dict = {}

    def load(name: str):
        if name not in loaded:
            spec = importlib.util.spec_from_file_location(f"benchmark_{name}", REPO_ROOT / "benchmarks" / f"{name}.py")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            loaded[name] = module
        return loaded[name]

    return load
