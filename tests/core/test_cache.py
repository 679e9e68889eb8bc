"""The cache folder's bookkeeping: content digests with a stat pre-check, entries confined to the folder,
`clear` deleting only statematch's own files."""

from __future__ import annotations

import json
import os

from engine.core.cache import (DIGESTS_FILE, RACY_WINDOW_NS, DigestMemo, clear_cache, entry_path, list_entries,
                               sha256_file)


def _age(path, seconds=10):
    """Make `path` look modified `seconds` ago (so a digest taken now is trusted on its stat)."""
    past = path.stat().st_mtime_ns - int(seconds * 1e9)
    os.utime(path, ns=(past, past))


def test_unchanged_files_are_not_hashed_again(tmp_path):
    source = tmp_path / "clip.bvh"
    source.write_text("HIERARCHY a", encoding="utf-8")
    _age(source)
    memo = DigestMemo(tmp_path / "cache")
    assert memo.digest(source) == sha256_file(source) and memo.hashed == 1
    memo.save()
    again = DigestMemo(tmp_path / "cache")  # a later process reads the memo back
    assert again.digest(source) == sha256_file(source) and again.hashed == 0


def test_an_edit_that_keeps_size_and_mtime_is_still_seen(tmp_path):
    source = tmp_path / "clip.bvh"
    source.write_text("HIERARCHY a", encoding="utf-8")
    _age(source)
    memo = DigestMemo(tmp_path / "cache")
    old = memo.digest(source)
    stamp = source.stat()
    source.write_text("HIERARCHY b", encoding="utf-8")  # same size...
    os.utime(source, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))  # ...and the old mtime put back
    new = memo.digest(source)  # the ctime moved on
    assert new != old and new == sha256_file(source) and memo.hashed == 2


def test_a_digest_taken_right_after_an_edit_is_not_trusted(tmp_path):
    source = tmp_path / "clip.bvh"
    source.write_text("fresh", encoding="utf-8")  # modified just now: inside the racy window
    memo = DigestMemo(tmp_path / "cache")
    memo.digest(source)
    record = memo.records[str(source.resolve())]
    assert record["checked_ns"] - source.stat().st_mtime_ns <= RACY_WINDOW_NS
    memo.digest(source)
    assert memo.hashed == 2  # hashed again rather than trusted on a stat from the same clock tick


def test_a_damaged_memo_costs_only_a_rehash(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / DIGESTS_FILE).write_text("{not json", encoding="utf-8")
    source = tmp_path / "a.bvh"
    source.write_text("x", encoding="utf-8")
    memo = DigestMemo(cache)
    assert memo.digest(source) == sha256_file(source)
    memo.save()
    assert isinstance(json.loads((cache / DIGESTS_FILE).read_text(encoding="utf-8")), dict)


def test_entry_paths_stay_inside_the_cache_folder(tmp_path):
    for name in ("../../x", "/etc/passwd", "a/b", "..", "", "\x00", "name with spaces"):
        path = entry_path(tmp_path, name, "0123456789abcdef" * 4)
        assert path.parent == tmp_path and "/" not in path.name and not path.name.startswith(".")


def test_clear_removes_only_statematch_files(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    ours = [entry_path(cache, "db", "ab" * 32), entry_path(cache, "db", "ab" * 32, ".json"), cache / DIGESTS_FILE]
    for p in ours:
        p.write_text("x", encoding="utf-8")
    theirs = [cache / "notes.txt", cache / "db.npz", cache / "keep-me.json"]
    for p in theirs:
        p.write_text("mine", encoding="utf-8")
    (cache / "sub").mkdir()
    assert [e.name for e in list_entries(cache)] == ["db"]
    assert clear_cache(cache) == (3, 3)
    assert all(not p.exists() for p in ours) and all(p.read_text(encoding="utf-8") == "mine" for p in theirs)
    assert (cache / "sub").is_dir() and cache.is_dir()
