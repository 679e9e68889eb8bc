"""Eval tests share the runtime tests' procedural locomotion database."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "runtime"))

import locomotion_db  # noqa: E402


@pytest.fixture(scope="session")
def small_db():
    return locomotion_db.build(tags={"moving": [1, 2, 3, 4, 5, 6, 9, 11, 13, 14, 15, 16], "idle": [0, 7, 8]})


@pytest.fixture(scope="session")
def small_store(small_db, tmp_path_factory):
    path = tmp_path_factory.mktemp("db") / "small.npz"
    small_db.save(path)
    return path
