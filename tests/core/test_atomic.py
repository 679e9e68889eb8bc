"""Atomic writes: the old file survives any failure, no temporary file is left behind."""

from __future__ import annotations

import os
import stat

import pytest

from engine.core.atomic import TEMP_PREFIX, atomic_open, atomic_write_bytes, atomic_write_text


def _leftovers(folder):
    return [p.name for p in folder.iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old", encoding="utf-8")
    atomic_write_text(target, "new text")
    assert target.read_text(encoding="utf-8") == "new text"
    assert _leftovers(tmp_path) == []


def test_an_exception_mid_write_keeps_the_old_bytes(tmp_path):
    target = tmp_path / "store.bin"
    target.write_bytes(b"good old content")
    with pytest.raises(RuntimeError, match="disk on fire"):
        with atomic_open(target, "wb") as handle:
            handle.write(b"half of the new")
            raise RuntimeError("disk on fire")
    assert target.read_bytes() == b"good old content"
    assert _leftovers(tmp_path) == []


def test_a_new_file_is_not_created_when_the_write_fails(tmp_path):
    target = tmp_path / "new.bin"
    with pytest.raises(ValueError):
        with atomic_open(target) as handle:
            handle.write(b"x")
            raise ValueError("no")
    assert not target.exists()
    assert _leftovers(tmp_path) == []


def test_writing_onto_a_folder_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(IsADirectoryError):
        atomic_write_bytes(tmp_path, b"x")
    assert _leftovers(tmp_path) == []


def test_permissions_of_the_old_file_are_kept(tmp_path):
    target = tmp_path / "script.txt"
    target.write_text("a", encoding="utf-8")
    os.chmod(target, 0o640)
    atomic_write_text(target, "b")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_a_symlink_target_is_replaced_not_written_through(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("keep me", encoding="utf-8")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    atomic_write_text(link, "new")
    assert real.read_text(encoding="utf-8") == "keep me"
    assert link.read_text(encoding="utf-8") == "new" and not link.is_symlink()
