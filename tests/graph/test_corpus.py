"""The invalid-graph corpus: one defect per file, golden JSON diagnostics with line and column.

Regenerate with `python tests/fixtures/invalid/regen.py` and review the diff.
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

from engine.core.diagnostics import YAML_CODES
from engine.core.pydantic_locate import STRUCTURE_CODES
from engine.graph.codes import GRAPH_CODES

CORPUS = Path(__file__).resolve().parents[1] / "fixtures" / "invalid"
DOCS = Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md"


def _regen():
    spec = importlib.util.spec_from_file_location("corpus_regen", CORPUS / "regen.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


REGEN = _regen()
FILES = REGEN.corpus_files()


def test_corpus_size():
    assert len(FILES) >= 30


@pytest.mark.parametrize("name", FILES)
def test_golden_diagnostics(name, monkeypatch):
    monkeypatch.chdir(CORPUS)
    expected = (CORPUS / (name[:-5] + ".expected.json")).read_text(encoding="utf-8")
    got = REGEN.expected_output(name)
    assert got == expected
    diags = json.loads(got)
    code = name.split("_")[0]
    assert diags, f"{name} reports nothing"
    # one defect: every diagnostic is the file's own code, and each has a real position
    assert {d["code"] for d in diags} == {code}
    for d in diags:
        assert d["line"] >= 1 and d["col"] >= 1 and d["message"]


def test_every_code_is_in_the_corpus_and_documented():
    in_corpus = {name.split("_")[0] for name in FILES}
    codes = set(GRAPH_CODES) | set(STRUCTURE_CODES) | (set(YAML_CODES) - {"Y005"}) | {"Y005"}
    assert codes <= in_corpus, sorted(codes - in_corpus)
    documented = set(re.findall(r"^\| `([A-Z]\d{3})` \|", DOCS.read_text(encoding="utf-8"), flags=re.M))
    assert codes | {c for c in in_corpus if c.startswith("M")} <= documented


def test_corpus_files_carry_the_schema_line():
    for name in FILES:
        raw = (CORPUS / name).read_bytes()
        if name.startswith("G021"):
            continue
        assert raw.startswith(b"# yaml-language-server: $schema=../../../schemas/graph.schema.json\n"), name
