"""DESIGN.md's layering: a lower layer never imports a higher one (checked on the source, statically)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ENGINE = Path(__file__).resolve().parents[1] / "engine"

LAYER = {
    "core": 0,
    "motion": 1,
    "database": 2,
    "search": 3,
    "learned": 3,
    "graph": 4,
    "montage": 4,
    "runtime": 5,
    "eval": 6,
    "viz": 6,
    "cli": 6,
    "serve": 6,
    "data": 6,
    "distributed": 6,
}


def _package(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "engine" else None


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def _sources() -> list[Path]:
    return sorted(p for p in ENGINE.rglob("*.py") if p.parent != ENGINE)


def test_every_package_has_a_layer():
    packages = {p.relative_to(ENGINE).parts[0] for p in _sources()}
    assert packages <= set(LAYER), f"add {sorted(packages - set(LAYER))} to LAYER (and DESIGN.md)"


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ENGINE)))
def test_no_upward_imports(path):
    own = path.relative_to(ENGINE).parts[0]
    upward = [
        f"line {line}: {module}"
        for line, module in _imports(path)
        if (target := _package(module)) in LAYER and LAYER[target] > LAYER[own]
    ]
    assert not upward, f"engine.{own} (layer {LAYER[own]}) imports a higher layer: {upward}"
