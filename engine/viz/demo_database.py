"""The demo motion database, built from the packaged manifest and cached in the user's cache folder.

The cache key is the manifest's schema hash together with a digest of the generated motion itself, so
a changed manifest, feature schema or generator builds afresh; a stale or damaged file is rebuilt.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from pathlib import Path

from engine.core.cache import user_cache_dir
from engine.core.errors import DatabaseError
from engine.data import demo_manifest_path
from engine.database.build import build_database
from engine.database.manifest import load_manifest, manifest_hash
from engine.database.model import MotionDatabase
from engine.motion.synth import generate_clip


@dataclass(frozen=True)
class DemoDatabase:
    """The database, the store file behind it (None when not cached), whether it came from the cache,
    and the seconds spent building or loading it."""

    db: MotionDatabase
    path: Path | None
    from_cache: bool
    seconds: float


def cache_root() -> Path:
    """The user cache folder (see `engine.core.cache.user_cache_dir`)."""
    return user_cache_dir()


def cache_key(manifest_path: Path) -> str:
    """16 hex digits of sha256(schema hash, generated motion): what the cached store must match."""
    manifest = load_manifest(manifest_path)
    digest = hashlib.sha256(manifest_hash(manifest).encode("ascii"))
    for entry in manifest.clips:
        if entry.generated is not None:
            clip = generate_clip(entry.generated, fps=manifest.fps)
            digest.update(entry.generated.encode("utf-8"))
            digest.update(clip.local_rotations.tobytes())
            digest.update(clip.local_positions.tobytes())
    return digest.hexdigest()[:16]


def demo_database(*, cache: bool = True, root: Path | None = None, manifest_path: Path | None = None) -> DemoDatabase:
    """The demo database: loaded from the cache when a matching store is there, else built (and
    stored, when `cache`)."""
    manifest_path = manifest_path or demo_manifest_path()
    started = time.perf_counter()
    path = None
    if cache:
        path = (root or cache_root()) / f"demo-{cache_key(manifest_path)}.npz"
        if path.is_file():
            try:
                db = MotionDatabase.load(path, manifest=manifest_path)
                return DemoDatabase(db, path, True, time.perf_counter() - started)
            except DatabaseError:
                pass  # a damaged or foreign file under our name: rebuild it below
    db = build_database(manifest_path)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        db.save(path)  # atomic: a concurrent reader never sees half a file
    return DemoDatabase(db, path, False, time.perf_counter() - started)
