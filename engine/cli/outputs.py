"""Where a command may write: never over one of its own inputs, never over a file of another kind
(unless `--force`), never onto a folder, a device or a FIFO. Each check returns the one-line reason
(or None) so the command prints `error: ...` and exits with status 2 before doing any work.
"""

from __future__ import annotations

import json
import os
import stat
import sys
import zipfile
from pathlib import Path
from typing import Callable, Iterable

REFUSED = 2
"""Exit status of a refused output (a usage / I/O refusal, see docs/cli.md)."""

_SNIFF_BYTES = 4096


def _head(path: Path) -> bytes:
    with open(path, "rb") as handle:
        return handle.read(_SNIFF_BYTES)


def _text_head(path: Path) -> str:
    return _head(path).decode("utf-8", errors="replace").lstrip("\ufeff \t\r\n")


def _is_zip_with(path: Path, member: str | None) -> bool:
    if _head(path)[:4] != b"PK\x03\x04":
        return False
    if member is None:
        return True
    try:
        with zipfile.ZipFile(path) as archive:
            return member in archive.namelist()
    except (zipfile.BadZipFile, OSError, ValueError):
        return False


def _is_json(path: Path) -> bool:
    if path.stat().st_size > 256 << 20:
        return False
    try:
        json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError):
        return False
    return True


def _is_jsonl(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8") as handle:
            for k, line in enumerate(handle):
                if k >= 8:
                    break
                if line.strip():
                    json.loads(line)
    except (UnicodeDecodeError, ValueError):
        return False
    return True


KINDS: dict[str, tuple[str, Callable[[Path], bool]]] = {
    # kind: (what it is, in words; does an existing file look like one)
    "store": ("a database store", lambda p: _is_zip_with(p, "header.npy")),
    "npz": ("an .npz archive", lambda p: _is_zip_with(p, None)),
    "json": ("a JSON file", _is_json),
    "jsonl": ("a JSON-lines file", _is_jsonl),
    "html": ("an HTML page", lambda p: _text_head(p)[:15].lower().startswith(("<!doctype html", "<html"))),
    "bvh": ("a BVH file", lambda p: _text_head(p).startswith("HIERARCHY")),
    "glb": ("a binary glTF file", lambda p: _head(p)[:4] == b"glTF"),
    "diagram": ("a Mermaid or Graphviz diagram",
                lambda p: _text_head(p).startswith(("stateDiagram", "digraph", "%%", "flowchart"))),
}


RUN_OUTPUTS = {"frames.npz": "npz", "events.jsonl": "jsonl", "metrics.json": "json", "motion.bvh": "bvh"}
"""The files `run --out DIR` writes into DIR (name -> kind)."""

DEMO_OUTPUTS = {**RUN_OUTPUTS, "motion.glb": "glb", "index.html": "html"}
"""The files `demo --out DIR` writes into DIR (name -> kind)."""


def same_file(a: str | Path, b: str | Path) -> bool:
    """True when `a` and `b` name one file (through links, `..` and relative paths)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(os.path.abspath(a)).resolve() == Path(os.path.abspath(b)).resolve()


def output_problem(path: str | Path, kind: str, *, inputs: Iterable[str | Path] = (), force: bool = False,
                   option: str = "the output") -> str | None:
    """Why the command must not write `path` (a file of `kind`, see KINDS), or None when it may.

    inputs: every file the command reads; writing over one is refused even with `force`.
    """
    target = Path(path)
    for source in inputs:
        if source is not None and same_file(target, source):
            return (f"{option} {target} is one of this command's inputs ({source}); "
                    "write somewhere else (it would be destroyed)")
    try:
        info = os.stat(target)
    except FileNotFoundError:
        folder = target.parent if str(target.parent) else Path(".")
        if not folder.is_dir():
            what = "is not a folder" if folder.exists() else "does not exist"
            return f"cannot write {target}: its folder {folder} {what}"
        return None
    except OSError as error:
        return f"cannot write {target}: {error.strerror or error}"
    if stat.S_ISDIR(info.st_mode):
        return f"{option} {target} is a folder; give a file name (e.g. {target / ('out' + _suffix(kind))})"
    if not stat.S_ISREG(info.st_mode):
        return f"{option} {target} is not a regular file (a device, FIFO or socket); give a file name"
    what, looks_like = KINDS[kind]
    if force or info.st_size == 0:
        return None
    try:
        ok = looks_like(target)
    except OSError as error:
        return f"cannot read {target} to check what it is: {error.strerror or error}"
    if not ok:
        return f"{target} exists and is not {what}; refusing to overwrite it (pass --force to replace it)"
    return None


def folder_problem(path: str | Path, files: dict[str, str], *, inputs: Iterable[str | Path] = (),
                   force: bool = False, option: str = "--out") -> str | None:
    """Why the command must not write `files` (name -> kind) into the folder `path`, or None."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        return f"{option} {folder} is a file, not a folder; give a folder to write into"
    inputs = [p for p in inputs if p is not None]
    for name, kind in files.items():
        target = folder / name
        if not folder.exists():
            for source in inputs:
                if same_file(target, source):
                    return (f"{option} {folder} would write {name} over one of this command's inputs ({source})")
            continue
        problem = output_problem(target, kind, inputs=inputs, force=force, option=f"{option} {folder}: file")
        if problem is not None:
            return problem
    return None


def _suffix(kind: str) -> str:
    return {"store": ".npz", "npz": ".npz", "json": ".json", "jsonl": ".jsonl", "html": ".html", "bvh": ".bvh",
            "glb": ".glb", "diagram": ".mmd"}[kind]


def refuse(problem: str) -> int:
    """Print the one-line refusal and return the exit status for it."""
    print(f"error: {problem}", file=sys.stderr)
    return REFUSED


def write_failed(path: str | Path, error: OSError) -> int:
    """Print a failed write (the old file is kept: writes are atomic) and return exit status 1."""
    print(f"error: cannot write {path}: {error.strerror or error} (nothing was changed)", file=sys.stderr)
    return 1


__all__ = ["DEMO_OUTPUTS", "KINDS", "RUN_OUTPUTS", "REFUSED", "folder_problem", "output_problem", "refuse", "same_file", "write_failed"]
