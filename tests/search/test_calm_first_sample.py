"""`calm._first_sample` is worked out once per database and layout (it was a layout scan on every regular search)."""

from __future__ import annotations

import dataclasses

import pytest

from engine.search import calm


def test_first_sample_is_scanned_once_per_database_and_layout(monkeypatch: pytest.MonkeyPatch) -> None:
    from engine.viz.demo_database import demo_database

    db = dataclasses.replace(demo_database().db, _cache={})
    want = calm._scan_first_sample(db.feature_layout)
    assert want is not None and calm._first_sample(db) == want

    def no_rescan(layout):
        raise AssertionError("the layout was scanned again")

    monkeypatch.setattr(calm, "_scan_first_sample", no_rescan)
    assert calm._first_sample(db) == want  # from the database's cache
    # Another layout object (here: none of its channels is a trajectory) is scanned anew, not read from the cache.
    monkeypatch.undo()
    bare = dataclasses.replace(db.feature_layout, channels=tuple(
        dataclasses.replace(c, kind="bone_position") for c in db.feature_layout.channels))
    other = dataclasses.replace(db, feature_layout=bare, _cache=db._cache)
    assert calm._first_sample(other) is None
