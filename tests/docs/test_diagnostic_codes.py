"""Every diagnostic code the code can emit has a row in docs/diagnostics.md, and every row is a real code."""

from __future__ import annotations

import re
from pathlib import Path

from engine.core.diagnostics import YAML_CODES
from engine.core.pydantic_locate import STRUCTURE_CODES
from engine.database.manifest import DIAGNOSTIC_CODES
from engine.graph.codes import GRAPH_CODES
from engine.montage.validate import MONTAGE_CODES

DOC = Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md"


def _documented() -> set[str]:
    return set(re.findall(r"^\| `([A-Z]\d{3})` \|", DOC.read_text(encoding="utf-8"), flags=re.M))


def test_every_emitted_code_is_documented():
    emitted = set(GRAPH_CODES) | set(MONTAGE_CODES) | set(DIAGNOSTIC_CODES) | set(STRUCTURE_CODES) | set(YAML_CODES)
    missing = sorted(emitted - _documented())
    assert not missing, f"add rows for {missing} to docs/diagnostics.md"


def test_documented_codes_of_these_families_exist():
    emitted = set(GRAPH_CODES) | set(MONTAGE_CODES) | set(DIAGNOSTIC_CODES) | set(STRUCTURE_CODES) | set(YAML_CODES)
    stale = sorted(c for c in _documented() if c[0] in "GMDSY" and c not in emitted)
    assert not stale, f"docs/diagnostics.md documents codes nothing emits: {stale}"
