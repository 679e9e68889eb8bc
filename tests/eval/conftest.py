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


REPO = Path(__file__).resolve().parents[2]
# Every scenario of graphs/scenarios (the shipped ten and issue 12's four).
ALL_SCENARIOS = sorted(p.stem for p in (REPO / "graphs" / "scenarios").glob("*.yaml"))


@pytest.fixture(scope="session")
def corpus_db(request):
    """`corpus_db(name)`: the database of graphs/databases/NAME.yaml, built once per session (the Bandai
    one is the shared `bandai_db`); skips when ../shared is absent."""
    built = {}

    def get(name: str):
        if name not in built:
            if name == "bandai":
                built[name] = request.getfixturevalue("bandai_db")
            else:
                request.getfixturevalue("mocap_dir")  # skips without the real mocap
                from engine.database.build import build_database

                built[name] = build_database(REPO / "graphs" / "databases" / f"{name}.yaml")
        return built[name]

    return get


@pytest.fixture(scope="session")
def corpus_table(corpus_db):
    """`corpus_table(name)`: `statematch eval`'s table (raw / baseline / mm) of every scenario on a corpus,
    computed once per session."""
    tables = {}

    def get(name: str):
        if name not in tables:
            from engine.eval.evaluate import evaluate

            tables[name] = evaluate(corpus_db(name),
                                    [REPO / "graphs" / "scenarios" / f"{s}.yaml" for s in ALL_SCENARIOS])
        return tables[name]

    return get
