"""Built stores cached on content: a manifest's store is reused only while the manifest, every source
file it reads and the store format version are what it was built from; anything else rebuilds it.

The key is sha256 over {format version, package version, manifest hash, label -> sha256 of every
source file (generated clips by name: they are code)}; source files are hashed through the cache's
DigestMemo, so an unchanged file costs a `stat`, not a read. A stale entry is never returned: it has
another key, and a store found under the current key is checked against the digests in its own header.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from engine.core.atomic import atomic_write_text
from engine.core.cache import DigestMemo, content_key, entry_path, list_entries, remove_entry, user_cache_dir
from engine.core.errors import DatabaseError, StatematchError
from engine.database.manifest import Manifest, load_manifest, manifest_hash
from engine.database.model import MotionDatabase
from engine.database.sources import resolve


@dataclass(frozen=True)
class StoreKey:
    """What a cached store of one manifest must have been built from."""

    name: str
    key: str
    manifest_hash: str
    sources: dict[str, str]  # label -> sha256 (files) or "generated:NAME"

    def path(self, cache_dir: Path) -> Path:
        return entry_path(cache_dir, self.name, self.key)


def _key(name: str, mhash: str, sources: dict[str, str]) -> StoreKey:
    from engine import __version__
    from engine.database.store import FORMAT_VERSION

    payload = {"format_version": FORMAT_VERSION, "statematch": __version__, "manifest": mhash, "sources": sources}
    return StoreKey(name, content_key(payload), mhash, dict(sources))


def store_key(manifest: Manifest, memo: DigestMemo | None = None) -> StoreKey:
    """The content key of `manifest`'s store (resolves its files and globs; DatabaseError when one is missing)."""
    memo = memo if memo is not None else DigestMemo(None)
    sources: dict[str, str] = {}
    for ref in resolve(manifest):
        sources[ref.label] = memo.digest(ref.path) if ref.path is not None else f"generated:{ref.generated}"
    name = manifest.name or (Path(manifest.source_path).stem if manifest.source_path else "database")
    return _key(name, manifest_hash(manifest), sources)


def _built_key(db: MotionDatabase, wanted: StoreKey) -> StoreKey:
    """The key of what was actually built (a file edited while the build ran gets the digest it was read with)."""
    built = dict(db.header.get("source_files", {}))
    sources = {label: (built.get(label, value) if not value.startswith("generated:") else value)
               for label, value in wanted.sources.items()}
    return _key(wanted.name, wanted.manifest_hash, sources)


def _fresh(db: MotionDatabase, key: StoreKey) -> bool:
    stored = dict(db.header.get("source_files", {}))
    files = {label: digest for label, digest in key.sources.items() if not digest.startswith("generated:")}
    return set(stored) == set(key.sources) and all(stored.get(label) == d for label, d in files.items())


def _lookup(manifest: str | Path | Manifest, cache_dir: str | Path | None
            ) -> tuple[Manifest, Path, DigestMemo, StoreKey]:
    """(manifest, cache folder, its digest memo, the manifest's current key)."""
    model = load_manifest(manifest)
    cache = Path(cache_dir) if cache_dir is not None else user_cache_dir()
    memo = DigestMemo(cache)
    return model, cache, memo, store_key(model, memo)


def cached_store(manifest: str | Path | Manifest, *, cache_dir: str | Path | None = None) -> MotionDatabase | None:
    """The cached store of `manifest` when there is a fresh one, else None (never builds)."""
    model, cache, memo, key = _lookup(manifest, cache_dir)
    memo.save()
    return _load_fresh(key.path(cache), model, key)


def _load_fresh(store: Path, model: Manifest, key: StoreKey) -> MotionDatabase | None:
    if not store.is_file():
        return None
    try:
        db = MotionDatabase.load(store, manifest=model)
    except DatabaseError:
        return None  # damaged or foreign: rebuilt by the caller
    return db if _fresh(db, key) else None


def load_or_build_store(manifest_path: str | Path | Manifest, *, cache_dir: str | Path | None = None,
                        rebuild: bool = False, progress: Callable | None = None) -> MotionDatabase:
    """The database of a manifest: the cached store when it was built from this manifest, these source
    file contents and this store format, else a fresh build (saved to the cache for next time)."""
    from engine.database.build import build_database

    model, cache, memo, key = _lookup(manifest_path, cache_dir)
    store = key.path(cache)
    if not rebuild:
        db = _load_fresh(store, model, key)
        if db is not None:
            memo.save()
            return db
    db = build_database(model, progress=progress)
    key = _built_key(db, key)
    try:
        cache.mkdir(parents=True, exist_ok=True)
        db.save(key.path(cache))
        _write_sidecar(key, model, cache)
        _drop_older(key, model, cache)
        memo.save()
    except OSError:
        pass  # an unwritable cache only costs a rebuild next time
    return db


def _manifest_file(model: Manifest) -> str | None:
    return str(Path(model.source_path).resolve()) if model.source_path else None


def _write_sidecar(key: StoreKey, model: Manifest, cache: Path) -> None:
    import json

    info: dict[str, Any] = {"name": key.name, "key": key.key, "manifest": _manifest_file(model),
                            "manifest_hash": key.manifest_hash, "sources": key.sources, "built": time.time()}
    atomic_write_text(entry_path(cache, key.name, key.key, ".json"), json.dumps(info, indent=1, sort_keys=True) + "\n")


def _drop_older(key: StoreKey, model: Manifest, cache: Path) -> None:
    """Entries of the same manifest file under other keys are stale for good: remove them."""
    where = _manifest_file(model)
    if where is None:
        return
    for entry in list_entries(cache):
        if entry.key != key.key[:16] and entry.info.get("manifest") == where:
            remove_entry(entry.path)


def entry_status(info: dict[str, Any], memo: DigestMemo | None = None) -> str:
    """`fresh`, `stale` (its manifest or a source changed, or no longer resolves), `orphan` (the
    manifest it was built from is gone) or `unknown` (no record of what it was built from)."""
    if not info:
        return "unknown"  # no sidecar (e.g. the demo database's own cache entry)
    where = info.get("manifest")
    if not where or not Path(where).is_file():
        return "orphan"
    try:
        key = store_key(load_manifest(where), memo)
    except (StatematchError, OSError):
        return "stale"
    return "fresh" if key.key == info.get("key") else "stale"


__all__ = ["StoreKey", "cached_store", "entry_status", "load_or_build_store", "store_key"]
