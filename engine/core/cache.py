"""The user cache folder where built databases are kept between runs, and its bookkeeping.

An entry is `NAME-KEY.npz` (the store) plus `NAME-KEY.json` (what it was built from); KEY is a content
hash chosen by the caller (the runtime keys a store on its manifest, every source file's content and
the store format version). Source files are hashed once: `digests.json` remembers each file's sha256
with its size, mtime, ctime and inode, and a file is re-hashed only when one of those changed (or when
it was modified so shortly before it was hashed that an edit in the same clock tick could hide).
Nothing here ever writes or deletes outside the cache folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.core.atomic import TEMP_PREFIX, atomic_write_text

DIGESTS_FILE = "digests.json"
"""The content-hash memo inside the cache folder."""

RACY_WINDOW_NS = 2_000_000_000
"""A digest taken less than this long after the file's mtime is not trusted on mtime alone (coarse
file-system clocks: an edit in the same tick would keep size and mtime)."""

_ENTRY = re.compile(r"^(?P<name>[A-Za-z0-9_][A-Za-z0-9_.-]*)-(?P<key>[0-9a-f]{16})\.(?P<ext>npz|json)$")


def user_cache_dir() -> Path:
    """`$STATEMATCH_CACHE`, else `$XDG_CACHE_HOME/statematch`, else `~/.cache/statematch`."""
    explicit = os.environ.get("STATEMATCH_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "statematch"


def entry_name(name: str) -> str:
    """A file-name-safe form of a database name: letters, digits, `_`, `-`, `.`; never a path."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).lstrip(".-")[:64]
    return safe or "database"


def entry_path(cache_dir: str | Path, name: str, key: str, suffix: str = ".npz") -> Path:
    """`cache_dir/NAME-KEY16.npz` (or `.json`), always directly inside `cache_dir`."""
    folder = Path(cache_dir)
    path = folder / f"{entry_name(name)}-{key[:16]}{suffix}"
    assert path.parent == folder and _ENTRY.match(path.name), path  # entry_name cannot produce a path
    return path


def content_key(payload: Any) -> str:
    """sha256 (hex) of a JSON-able payload, key order independent."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def sha256_file(path: str | Path) -> str:
    """sha256 (hex) of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _stamp(info: os.stat_result) -> list[int]:
    return [info.st_size, info.st_mtime_ns, info.st_ctime_ns, info.st_ino]


class DigestMemo:
    """File content hashes with a cheap stat pre-check, kept in `cache_dir/digests.json` between runs."""

    def __init__(self, cache_dir: str | Path | None) -> None:
        self.path = Path(cache_dir) / DIGESTS_FILE if cache_dir is not None else None
        self.records: dict[str, dict[str, Any]] = {}
        self.hashed = 0  # how many files this memo actually read (tests and `cache list` show it)
        self._dirty = False
        if self.path is not None and self.path.is_file():
            try:
                data = json.loads(self.path.read_text(encoding="utf-8"))
                if isinstance(data, dict):
                    self.records = {k: v for k, v in data.items() if isinstance(v, dict)}
            except (OSError, UnicodeDecodeError, ValueError):
                self.records = {}  # a damaged memo only costs re-hashing

    def digest(self, path: str | Path) -> str:
        """sha256 of `path`: the remembered one while size, mtime, ctime and inode are unchanged."""
        full = str(Path(path).resolve())
        info = os.stat(full)
        record = self.records.get(full)
        stamp = _stamp(info)
        if (record is not None and record.get("stat") == stamp
                and int(record.get("checked_ns", 0)) - info.st_mtime_ns > RACY_WINDOW_NS):
            return str(record["sha256"])
        checked = time.time_ns()
        digest = sha256_file(full)
        self.hashed += 1
        self.records[full] = {"stat": stamp, "sha256": digest, "checked_ns": checked}
        self._dirty = True
        return digest

    def save(self) -> None:
        """Write the memo back (atomically) when it learned something; an unwritable cache is ignored."""
        if self.path is None or not self._dirty:
            return
        # Files that are gone are forgotten, so the memo does not grow with every file ever hashed.
        self.records = {k: v for k, v in self.records.items() if os.path.isfile(k)}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.path, json.dumps(self.records, sort_keys=True) + "\n")
            self._dirty = False
        except OSError:
            pass


@dataclass(frozen=True)
class CacheEntry:
    """One cached store: its file, size, modification time and what its sidecar says it was built from."""

    path: Path
    name: str
    key: str
    bytes: int
    modified: float
    info: dict[str, Any]


def list_entries(cache_dir: str | Path) -> list[CacheEntry]:
    """The stores in `cache_dir` (sorted by name, newest first within a name)."""
    folder = Path(cache_dir)
    if not folder.is_dir():
        return []
    out = []
    for path in folder.iterdir():
        m = _ENTRY.match(path.name)
        if m is None or m["ext"] != "npz" or not path.is_file():
            continue
        info: dict[str, Any] = {}
        sidecar = path.with_suffix(".json")
        if sidecar.is_file():
            try:
                loaded = json.loads(sidecar.read_text(encoding="utf-8"))
                info = loaded if isinstance(loaded, dict) else {}
            except (OSError, UnicodeDecodeError, ValueError):
                info = {}
        st = path.stat()
        out.append(CacheEntry(path, m["name"], m["key"], st.st_size, st.st_mtime, info))
    return sorted(out, key=lambda e: (e.name, -e.modified, e.key))


def remove_entry(path: str | Path) -> int:
    """Delete one cache entry (store and sidecar); returns the bytes freed. Only `NAME-KEY.npz|json` files."""
    freed = 0
    store = Path(path)
    for file in (store.with_suffix(".npz"), store.with_suffix(".json")):
        if not _ENTRY.match(file.name) or not (file.is_file() or file.is_symlink()):
            continue
        freed += 0 if file.is_symlink() else file.stat().st_size
        file.unlink(missing_ok=True)
    return freed


def clear_cache(cache_dir: str | Path) -> tuple[int, int]:
    """Delete every statematch file in `cache_dir` (entries, the digest memo, stray temporary files) and
    nothing else; returns (files removed, bytes freed). The folder itself is kept."""
    folder = Path(cache_dir)
    if not folder.is_dir():
        return 0, 0
    removed = freed = 0
    for path in folder.iterdir():
        ours = bool(_ENTRY.match(path.name)) or path.name == DIGESTS_FILE or path.name.startswith(TEMP_PREFIX)
        if not ours or not (path.is_file() or path.is_symlink()):
            continue
        size = 0 if path.is_symlink() else path.stat().st_size
        path.unlink(missing_ok=True)
        removed += 1
        freed += size
    return removed, freed


__all__ = ["CacheEntry", "DIGESTS_FILE", "DigestMemo", "RACY_WINDOW_NS", "clear_cache", "content_key", "entry_name",
           "entry_path", "list_entries", "remove_entry", "sha256_file", "user_cache_dir"]
