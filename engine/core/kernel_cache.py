"""Where numba caches the compiled kernels: a folder named by a digest of every kernel source file.

numba's own on-disk cache checks only the stamp of the file that defines a kernel. A kernel that calls a
compiled function from another file (the crowd kernels call the foot lock's leg loop, the pose kernel,
the springs) kept its old machine code after that other file changed, and ran the old logic: a silent
wrong result after an upgrade in place or a `git pull` in an editable install. Keying the whole cache on
the content of every file that holds kernels (and the files they import) makes any change to any of
them start a fresh cache.

Process-wide effect, on `import engine`: `NUMBA_CACHE_DIR` (environment and `numba.config`) points at that
folder, so other numba code in the same process caches there too. Cost: the package's sources are read
and hashed once per process (a few tens of milliseconds).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
from pathlib import Path

from engine.core.cache import user_cache_dir

KEEP_FOLDERS = 3
"""Digest folders kept side by side (the newest by use); older ones are removed when a new one starts."""

_PACKAGE = Path(__file__).resolve().parents[1]
_MARKERS = ("numba", "jit")  # every kernel decorator here is numba.njit, njit, jit or _jit
_FROM = re.compile(r"^\s*from\s+(engine(?:\.\w+)*)\s+import\s+\(?([\w\s,]*)", re.M)  # names may run on
_PLAIN = re.compile(r"^\s*import\s+(engine(?:\.\w+)+)", re.M)
_CONFIGURED = "STATEMATCH_KERNEL_CACHE"  # set with NUMBA_CACHE_DIR so child processes reuse the folder


def _imports(text: str, package: Path, files: dict) -> set[Path]:
    """The package's own files that `text` imports (`import engine.a.b`, `from engine.a import b, c`)."""
    stems = [m.split(".")[1:] for m in _PLAIN.findall(text)]
    for module, names in _FROM.findall(text):
        parts = module.split(".")[1:]
        stems.append(parts)
        stems.extend(parts + [n] for n in re.findall(r"\w+", names) if n != "as")
    found: set[Path] = set()
    for stem in stems:
        module = package.joinpath(*stem).with_suffix(".py") if stem else None
        for path in (module, package.joinpath(*stem, "__init__.py")):
            if path is not None and path in files:
                found.add(path)
    return found


def kernel_sources(package: Path = _PACKAGE) -> dict[Path, str]:
    """The files that hold kernels (they mention numba or a jit decorator) and the package files those
    import (path -> text): all the code a kernel can call, since a kernel calls only compiled functions
    (defined in kernel files) and plain functions it compiles from its own imports."""
    texts = {path: path.read_text(encoding="utf-8", errors="replace") for path in package.rglob("*.py")}
    kernels = [path for path, text in texts.items() if any(m in text for m in _MARKERS)]
    chosen = set(kernels)
    for path in kernels:
        chosen |= _imports(texts[path], package, texts)
    return {path: texts[path] for path in chosen}


def kernel_digest(package: Path = _PACKAGE) -> str:
    """16 hex digits over the paths and contents of `kernel_sources(package)` (path -> text)."""
    h = hashlib.sha256()
    texts = kernel_sources(package)
    for path in sorted(texts):
        data = texts[path].encode()
        h.update(str(path.relative_to(package)).encode())
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()[:16]


def _prune(parent: Path, current: Path) -> None:
    """Remove digest folders beyond the newest `KEEP_FOLDERS` (best effort: another process may race)."""
    try:
        folders = sorted((p for p in parent.iterdir() if p.is_dir() and p.name.startswith("kernels-")),
                         key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in folders[KEEP_FOLDERS:]:
        if old != current:
            shutil.rmtree(old, ignore_errors=True)


def configure() -> Path | None:
    """Point numba's cache at `<base>/kernels-<digest>`, base = `$NUMBA_CACHE_DIR` when set, else the
    statematch cache folder. Returns the folder, or None (numba's default kept) when it cannot be made."""
    inherited, given = os.environ.get(_CONFIGURED), os.environ.get("NUMBA_CACHE_DIR")
    if inherited and given == inherited:  # a child of a configured process: the same folder
        folder = Path(inherited)
    else:
        base = Path(given) if given else user_cache_dir()
        folder = base / f"kernels-{kernel_digest()}"
    try:
        fresh = not folder.is_dir()
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)
    except OSError:
        return None
    if fresh:
        _prune(folder.parent, folder)
    os.environ[_CONFIGURED] = os.environ["NUMBA_CACHE_DIR"] = str(folder)
    numba = sys.modules.get("numba")
    if numba is not None:  # already imported: its config was read; set it where the cache looks
        numba.config.CACHE_DIR = str(folder)
    return folder


__all__ = ["KEEP_FOLDERS", "configure", "kernel_digest", "kernel_sources"]
