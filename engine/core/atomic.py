"""Atomic, non-destructive file writes: a temporary file in the target folder, flushed, fsynced, renamed.

A write that fails half-way (disk full, a file-size limit, an exception in the code producing the bytes)
leaves the old file exactly as it was and removes its temporary file; readers never see half a file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Any, Callable, Iterator

TEMP_PREFIX = ".statematch-"
"""Temporary files are named `.statematch-<target name>.<random>.tmp` in the target's folder."""


def _default_mode(target: Path) -> int:
    """The permission bits the new file gets: the old file's, else what `open()` would give (0o666 & ~umask)."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _fsync_folder(folder: Path) -> None:
    # The rename is durable only once the folder entry is on disk; best effort (not every OS allows it).
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "wb", *, encoding: str | None = None,
                newline: str | None = None) -> Iterator[IO[Any]]:
    """Open a temporary file next to `path` for writing; on a clean exit it replaces `path` atomically.

    mode: "wb" or "w" (text; give `encoding`). The target's folder must exist. IsADirectoryError when
    `path` is a folder. On any exception the temporary file is removed and `path` is untouched.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_open writes whole files: mode 'wb' or 'w', not {mode!r}")
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(21, "Is a directory", str(target))
    folder = target.parent if str(target.parent) else Path(".")
    fd, temp_name = tempfile.mkstemp(prefix=f"{TEMP_PREFIX}{target.name[:80]}.", suffix=".tmp", dir=folder)
    temp = Path(temp_name)
    try:
        handle = os.fdopen(fd, mode, encoding=encoding if mode == "w" else None,
                           newline=newline if mode == "w" else None)
    except BaseException:
        os.close(fd)
        temp.unlink(missing_ok=True)
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temp, _default_mode(target))
        os.replace(temp, target)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    _fsync_folder(folder)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically (see `atomic_open`); returns the path."""
    with atomic_open(path, "wb") as handle:
        handle.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8", newline: str | None = None) -> Path:
    """Write `text` to `path` atomically (see `atomic_open`); returns the path."""
    with atomic_open(path, "w", encoding=encoding, newline=newline) as handle:
        handle.write(text)
    return Path(path)


def atomic_write_with(path: str | Path, writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call `writer(handle)` on a binary temporary file and put it at `path` atomically (e.g. `np.savez`)."""
    with atomic_open(path, "wb") as handle:
        writer(handle)
    return Path(path)


__all__ = ["TEMP_PREFIX", "atomic_open", "atomic_write_bytes", "atomic_write_text", "atomic_write_with"]
