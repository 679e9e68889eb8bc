"""Shared fixtures: the real mocap folder beside the checkout, skipped cleanly when absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def mocap_root() -> Path:
    """`$STATEMATCH_MOCAP_DIR`, else `../shared/data/mocap` beside the repository."""
    return Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO_ROOT.parent / "shared" / "data" / "mocap"))


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    root = mocap_root()
    if not root.is_dir():
        pytest.skip(f"real mocap not found at {root} (set STATEMATCH_MOCAP_DIR or place ../shared beside the repo)")
    return root
