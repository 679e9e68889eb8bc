"""Moving a motion database to Ray workers once: its store bytes go into the object store, and each
worker process loads them with the store's own reader (no pickle) once, then reuses the database."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any

from engine.database.model import MotionDatabase

_LOADED: dict[str, MotionDatabase] = {}  # per worker process: digest -> database


def store_bytes(db: MotionDatabase) -> bytes:
    """The `.npz` store of `db`, as bytes (what `MotionDatabase.save` writes)."""
    with tempfile.TemporaryDirectory(prefix="statematch-ship-") as folder:
        path = Path(folder) / "db.npz"
        db.save(path)
        return path.read_bytes()


def database_from_bytes(data: bytes) -> MotionDatabase:
    """A database from store bytes (through a private temporary file and `MotionDatabase.load`)."""
    handle, name = tempfile.mkstemp(prefix="statematch-db-", suffix=".npz")
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(data)
        return MotionDatabase.load(name)
    finally:
        os.unlink(name)


class DatabaseHandle:
    """What a task receives instead of a database: the digest and an object-store reference to its
    bytes. Held in a list so Ray does not resolve the reference for every task."""

    def __init__(self, ray: Any, db: MotionDatabase) -> None:
        data = store_bytes(db)
        self.digest = hashlib.sha256(data).hexdigest()[:16]
        self.refs = [ray.put(data)]

    def get(self) -> MotionDatabase:
        """The database in this worker process (loaded on the first call, then reused)."""
        db = _LOADED.get(self.digest)
        if db is None:
            import ray

            db = database_from_bytes(ray.get(self.refs[0]))
            _LOADED[self.digest] = db
        return db
