"""Diagnostics: rendering (text, JSON, GitHub), did-you-mean, and pydantic errors located in YAML."""

from __future__ import annotations

import json
from typing import Annotated, Literal, Union

import pytest
from pydantic import BaseModel, ConfigDict, Field

from engine.core.diagnostics import (
    Diagnostic,
    from_error,
    has_errors,
    render,
    render_github,
    render_json,
    render_text,
    sort_diagnostics,
    strict,
    summary,
)
from engine.core.errors import YamlError
from engine.core.pydantic_locate import describe_value, validate_model
from engine.core.suggest import did_you_mean, suggestion_hint
from engine.core.yamlio import load_yaml, load_yaml_text


def diag(**kw) -> Diagnostic:
    base = dict(file="g.yaml", line=2, col=7, severity="error", code="G101", message="unknown state 'wlak'",
                hint="did you mean 'walk'?")
    base.update(kw)
    return Diagnostic(**base)


def test_render_text_snippet_caret_and_hint():
    text = render_text([diag(end_col=11)], {"g.yaml": "a: 1\n  to: wlak\n"})
    assert text == (
        "g.yaml:2:7: error[G101] unknown state 'wlak'\n"
        "  2 |   to: wlak\n"
        "    |       ^^^^\n"
        "  hint: did you mean 'walk'?\n"
    )


def test_render_text_reads_file_when_no_source(tmp_path):
    f = tmp_path / "x.yaml"
    f.write_text("first\nsecond line\n")
    out = render_text([diag(file=str(f), line=2, col=3, hint="")])
    assert out.splitlines()[1:] == ["  2 | second line", "    |   ^"]


def test_render_text_without_source_line_and_with_chain():
    out = render_text([diag(file="/nonexistent/x.yaml", include_chain=(("main.yaml", 3, 5),))])
    lines = out.splitlines()
    assert lines[0].startswith("/nonexistent/x.yaml:2:7: error[G101]")
    assert "|" not in out
    assert lines[-1] == "  included from main.yaml:3:5"


def test_caret_clamped_to_line():
    out = render_text([diag(col=3, end_col=50, line=1)], {"g.yaml": "abcdef\n"})
    assert out.splitlines()[2] == "    |   ^^^^"


def test_render_json_fields():
    data = json.loads(render_json([diag(severity="warning")]))
    assert data == [{"file": "g.yaml", "line": 2, "col": 7, "severity": "warning", "code": "G101",
                     "message": "unknown state 'wlak'", "hint": "did you mean 'walk'?", "included_from": []}]
    assert json.loads(render_json([])) == []


def test_render_github_escapes():
    out = render_github([diag(message="a: b, c\nd 100%", hint=""), diag(severity="info", hint="")])
    first, second = out.splitlines()
    assert first == "::error file=g.yaml,line=2,col=7,title=G101::a: b, c%0Ad 100%25"
    assert second.startswith("::notice file=g.yaml")
    assert "%3A" in render_github([diag(file="C:/x,y.yaml")]).split("::")[1]


def test_render_dispatch_and_unknown_format():
    d = [diag()]
    assert render(d, "json") == render_json(d)
    assert render(d, "github") == render_github(d)
    with pytest.raises(ValueError):
        render(d, "xml")


def test_severity_checked():
    with pytest.raises(ValueError):
        diag(severity="fatal")


def test_strict_sort_summary_has_errors():
    w = diag(severity="warning", line=9)
    i = diag(severity="info", line=1)
    assert not has_errors([w, i])
    s = strict([w, i])
    assert [d.severity for d in s] == ["error", "info"] and has_errors(s)
    assert [d.line for d in sort_diagnostics([w, i, w])] == [1, 9]
    assert summary([w, i, diag(), diag(line=4)]) == "2 errors, 1 warning, 1 info"
    assert summary([]) == "no problems"


def test_from_yaml_error_keeps_code_and_chain(tmp_path):
    (tmp_path / "a.yaml").write_text("x: !include b.yaml\n")
    (tmp_path / "b.yaml").write_text("k: 1\nk: 2\n")
    with pytest.raises(YamlError) as info:
        load_yaml(tmp_path / "a.yaml")
    d = from_error(info.value)
    assert (d.code, d.line, d.col) == ("Y002", 2, 1)
    assert d.include_chain == ((str(tmp_path / "a.yaml"), 1, 4),)
    assert from_error(YamlError("plain")).file == "<input>"


def test_did_you_mean():
    assert did_you_mean("wlak", ["walk", "run"]) == "walk"
    assert did_you_mean("WALK", ["walk", "run"]) == "walk"
    assert did_you_mean("zzz", ["walk", "run"]) is None
    assert did_you_mean("walk", ["walk"]) is None
    assert did_you_mean("str", ["strafe_left", "run"]) == "strafe_left"
    assert did_you_mean("x", []) is None
    assert suggestion_hint("wlak", ["walk"]) == "did you mean 'walk'?"
    assert suggestion_hint("zzz", ["a", "b"], what="states") == "valid states: 'a', 'b'"
    assert "and 2 more" in suggestion_hint("zzz", list("abcdefghij"))
    assert suggestion_hint("zzz", [], what="tags") == "no tags are declared"


class _B(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")


class _Motion(_B):
    kind: Literal["motion"] = Field(description="state kind")
    match: str = Field(description="the tag query")
    loop: bool = Field(False, description="loop it")


class _Montage(_B):
    kind: Literal["montage"] = Field(description="state kind")
    montage: str = Field(description="montage name")


class _Transition(_B):
    to: str = Field(description="target state")
    after: float = Field(0.0, ge=0, description="minimum time")
    mode: Literal["a", "bee"] = Field("a", description="mode")


class _Graph(_B):
    states: dict[str, Annotated[Union[_Motion, _Montage], Field(discriminator="kind")]] = Field(description="s")
    transitions: list[_Transition] = Field(default_factory=list, description="t")
    value: float | str = Field(0.0, description="v")


BROKEN = """\
states:
  walk: {kind: motion, mach: walk, loop: on}
  run:
    kind: motoin
  jump:
    match: x
transitions:
  - to: walk
    after: -1
    mode: be
  - after: 2
value: [1]
"""


def test_validation_errors_located_all_at_once():
    doc = load_yaml_text(BROKEN, "g.yaml")
    model, diags = validate_model(_Graph, doc)
    assert model is None
    got = {(d.code, d.line, d.col) for d in diags}
    assert got == {
        ("S001", 2, 24),  # unknown key `mach`, at the key
        ("S002", 2, 3),  # missing `match`, at the state's key
        ("S007", 2, 42),  # `on` where a bool is expected
        ("S004", 4, 11),  # bad discriminator, at the `kind` value
        ("S002", 5, 3),  # missing `kind`
        ("S005", 9, 12),  # after < 0
        ("S004", 10, 11),  # literal mismatch
        ("S002", 11, 5),  # transition without `to`
        ("S003", 12, 8),  # list where number|string expected (two union errors merged into one)
    }
    by = {(d.code, d.line): d for d in diags}
    assert by[("S001", 2)].hint == "did you mean 'match'?"
    assert "true or false" in by[("S007", 2)].hint
    assert by[("S004", 4)].hint == "did you mean 'motion'?"
    assert by[("S004", 10)].hint == "did you mean 'bee'?"
    assert "target state" in by[("S002", 11)].hint
    assert by[("S003", 12)].message == "expected a number or a string, got a list for 'value'"
    assert "'after'" in by[("S005", 9)].message


def test_valid_model_returns_instance():
    doc = load_yaml_text("states:\n  w: {kind: motion, match: walk}\nvalue: 3\n", "g.yaml")
    model, diags = validate_model(_Graph, doc)
    assert diags == [] and model.states["w"].match == "walk" and model.value == 3.0


def test_validation_at_sub_path():
    doc = load_yaml_text("outer:\n  inner:\n    to: x\n    bad: 1\n", "g.yaml")
    model, diags = validate_model(_Transition, doc, path=("outer", "inner"))
    assert model is None and [(d.code, d.line, d.col) for d in diags] == [("S001", 4, 5)]


def test_describe_value():
    assert describe_value(None) == "null"
    assert describe_value(True) == "true"
    assert describe_value("x" * 50).endswith("...'")
    assert describe_value(3) == "the integer 3"
    assert describe_value({}) == "a mapping"


def test_long_lines_show_a_window_around_the_column():
    line = "x" * 500 + "BAD" + "y" * 500
    out = render_text([diag(line=1, col=501, end_col=504, hint="")], {"g.yaml": line + "\n"})
    _, snippet, caret = out.splitlines()
    assert len(snippet) < 140 and "BAD" in snippet and snippet.startswith("  1 | ...")
    assert snippet.index("BAD") == caret.index("^") and caret.endswith("^^^")
