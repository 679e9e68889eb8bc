"""Distributed tests: the demo database, two short scenarios, and one local Ray (2 CPUs) per session.

Tests that need Ray take the `ray_local` fixture and skip, with the reason, when the `distributed`
extra is not installed; the serial paths are tested without it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

SHORT_SCENARIOS = {
    "turn_short": "name: turn_short\nduration: 3.5\nfps: 30\nkeys:\n"
                  "  - {t: 0.0, stick: [0, 1], gait: walk}\n  - {t: 1.4, stick: [0, 1]}\n  - {t: 1.5, stick: [1, 0]}\n",
    "start_short": "name: start_short\nduration: 3.5\nfps: 30\nkeys:\n"
                   "  - {t: 0.0, stick: [0, 0], gait: run}\n  - {t: 0.5, stick: [0, 0]}\n  - {t: 0.6, stick: [0, 1]}\n"
                   "  - {t: 2.2, stick: [0, 1]}\n  - {t: 2.3, stick: [0, 0]}\n",
}


@pytest.fixture(scope="session")
def demo_store(tmp_path_factory) -> Path:
    """The demo database's store, built once into a private cache folder."""
    from engine.viz.demo_database import demo_database

    return demo_database(root=tmp_path_factory.mktemp("demo-cache")).path


@pytest.fixture(scope="session")
def demo_db(demo_store):
    from engine.database.model import MotionDatabase

    return MotionDatabase.load(demo_store)


@pytest.fixture(scope="session")
def short_scenarios(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("scenarios")
    paths = []
    for name, text in SHORT_SCENARIOS.items():
        path = folder / f"{name}.yaml"
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def ray_local():
    """A local Ray with 2 CPUs for the whole session (commands reuse it and leave it running)."""
    ray = pytest.importorskip("ray", reason='Ray is not installed (pip install ".[distributed]")')
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()
