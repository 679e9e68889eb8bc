"""The compiled-kernel cache folder is keyed on every kernel source file (engine.core.kernel_cache)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from engine.core import kernel_cache


@pytest.fixture(autouse=True)
def _numba_cache_dir_restored(monkeypatch: pytest.MonkeyPatch) -> None:
    """configure() also sets numba.config.CACHE_DIR: put it back so later tests cache where they did."""
    numba = sys.modules.get("numba")
    if numba is not None:
        monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)


def _package(root: Path) -> Path:
    pkg = root / "pkg"
    (pkg / "runtime").mkdir(parents=True)
    (pkg / "runtime" / "caller.py").write_text("import numba\n@numba.njit(cache=True)\ndef f(x):\n    return g(x)\n")
    (pkg / "runtime" / "callee.py").write_text("from numba import njit\n@njit\ndef g(x):\n    return x + 1\n")
    (pkg / "cli.py").write_text("def main():\n    return 0\n")
    return pkg


def test_a_change_to_any_kernel_file_changes_the_digest_and_other_files_do_not(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    first = kernel_cache.kernel_digest(pkg)
    assert len(first) == 16 and kernel_cache.kernel_digest(pkg) == first
    (pkg / "cli.py").write_text("def main():\n    return 1\n")  # no kernel in it
    assert kernel_cache.kernel_digest(pkg) == first
    # The callee changes, the caller's file does not: numba's own stamp would keep the caller's code.
    (pkg / "runtime" / "callee.py").write_text("from numba import njit\n@njit\ndef g(x):\n    return x + 2\n")
    assert kernel_cache.kernel_digest(pkg) != first


def test_the_shipped_kernels_sources_hold_every_file_a_kernel_can_call() -> None:
    package = Path(kernel_cache.__file__).resolve().parents[1]
    covered = {str(p.relative_to(package)) for p in kernel_cache.kernel_sources(package)}
    # footlock's leg loop runs inside the crowd kernels; plan.plan_at is compiled in search.kernels_numba.
    assert {"runtime/crowd_kernels.py", "runtime/footlock.py", "runtime/footlift.py", "runtime/pose_kernel.py",
            "search/kernels_numba.py", "search/plan.py", "core/spring.py"} <= covered
    assert "cli/main.py" not in covered and "viz/__init__.py" not in covered


def test_an_imported_plain_function_file_is_covered(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    (pkg / "runtime" / "plain.py").write_text("def h(x):\n    return x\n")  # compiled by its importer
    (pkg / "runtime" / "caller.py").write_text("import numba\nfrom engine.runtime.plain import h\nk = numba.njit(h)\n")
    first = kernel_cache.kernel_digest(pkg)
    (pkg / "runtime" / "plain.py").write_text("def h(x):\n    return -x\n")
    assert kernel_cache.kernel_digest(pkg) != first


def test_configure_puts_the_cache_under_numba_cache_dir_and_children_reuse_it(tmp_path: Path,
                                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "base"))
    monkeypatch.delenv("STATEMATCH_KERNEL_CACHE", raising=False)
    folder = kernel_cache.configure()
    assert folder == tmp_path / "base" / f"kernels-{kernel_cache.kernel_digest()}" and folder.is_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == str(folder)
    assert kernel_cache.configure() == folder  # a child inherits both variables: no nested folder
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "other"))  # a child told to use another base
    assert kernel_cache.configure() == tmp_path / "other" / folder.name


def test_configure_keeps_the_newest_folders_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for k in range(5):
        old = tmp_path / f"kernels-{k:016x}"
        old.mkdir()
        os.utime(old, (1000 + k, 1000 + k))
    (tmp_path / "stores").mkdir()  # not a kernel folder: never touched
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("STATEMATCH_KERNEL_CACHE", raising=False)
    folder = kernel_cache.configure()
    kept = sorted(p.name for p in tmp_path.iterdir())
    assert kept == sorted([folder.name, f"kernels-{3:016x}", f"kernels-{4:016x}", "stores"])


def test_an_unwritable_base_keeps_numbas_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker))
    monkeypatch.delenv("STATEMATCH_KERNEL_CACHE", raising=False)
    assert kernel_cache.configure() is None
    assert os.environ["NUMBA_CACHE_DIR"] == str(blocker)
