"""The strict YAML loader: types, marks, duplicate keys, includes, merges and located errors."""

from __future__ import annotations

import math

import pytest

from engine.core.errors import YamlError
from engine.core import yamlio
from engine.core.yamlio import iter_paths, load_yaml, load_yaml_text


def load(text: str):
    return load_yaml_text(text, "t.yaml")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("true", True), ("false", False), ("True", True), ("FALSE", False),
        ("on", "on"), ("off", "off"), ("yes", "yes"), ("no", "no"), ("y", "y"), ("n", "n"), ("Yes", "Yes"),
        ("2024-01-01", "2024-01-01"), ("2001-12-14t21:59:43.10-05:00", "2001-12-14t21:59:43.10-05:00"),
        ("1:30", "1:30"), ("12", 12), ("-3", -3), ("+4", 4), ("0x1F", 31), ("0o17", 15), ("010", 10),
        ("1.5", 1.5), ("1e-3", 0.001), ("1E5", 100000.0), ("-2.5e+2", -250.0), (".5", 0.5), ("3.", 3.0),
        ("null", None), ("~", None), ("", None), ("Null", None), ("'on'", "on"), ('"12"', "12"),
        ("!!str 12", "12"), ("1_000", "1_000"), ("0b101", "0b101"),
    ],
)
def test_scalar_resolution(text, expected):
    value = load(f"v: {text}\n").data["v"]
    assert value == expected
    assert type(value) is type(expected)


def test_special_floats():
    data = load("a: .inf\nb: -.Inf\nc: .nan\n").data
    assert data["a"] == math.inf and data["b"] == -math.inf and math.isnan(data["c"])


def test_ints_stay_ints_and_floats_floats():
    data = load("i: 3\nf: 3.0\n").data
    assert type(data["i"]) is int and type(data["f"]) is float


def test_keys_are_always_strings():
    data = load("on: 1\n1: 2\ntrue: 3\nnull: 4\n").data
    assert data == {"on": 1, "1": 2, "true": 3, "null": 4}


def test_yaml11_booleans_recorded_only_for_plain_scalars():
    doc = load("a: on\nb: 'on'\nc: [yes, no, maybe]\nd: true\n")
    assert doc.yaml11_booleans == {("a",): "on", ("c", 0): "yes", ("c", 1): "no"}


def test_marks_are_one_based_for_values_keys_and_items():
    doc = load("states:\n  walk:\n    match: walk & !crouch\n  list: [a, bb]\n")
    assert (doc.mark(("states", "walk", "match")).line, doc.mark(("states", "walk", "match")).col) == (3, 12)
    key = doc.key_mark(("states", "walk", "match"))
    assert (key.line, key.col, key.end_col) == (3, 5, 10)
    item = doc.mark(("states", "list", 1))
    assert (item.line, item.col, item.end_col) == (4, 13, 15)
    assert doc.mark(()).line == 1
    assert doc.mark(("nope",)) is None
    assert doc.nearest_mark(("states", "walk", "missing")) == doc.mark(("states", "walk"))
    assert doc.nearest_mark(("states", "walk"), prefer_key=True) == doc.key_mark(("states", "walk"))
    assert all(doc.mark(p) is not None for p in iter_paths(doc.data))


def test_get_follows_paths():
    doc = load("a: {b: [10, 20]}\n")
    assert doc.get(("a", "b", 1)) == 20
    assert doc.get(("a", "x"), "dflt") == "dflt"
    assert doc.get(("a", "b", 5)) is None


def test_duplicate_key_names_both_lines():
    with pytest.raises(YamlError) as info:
        load("states:\n  walk: 1\n  run: 2\n  walk: 3\n")
    err = info.value
    assert (err.path, err.line, err.col, err.code) == ("t.yaml", 4, 3, "Y002")
    assert "line 2" in err.message and "line 4" in err.message and "'walk'" in err.message


def test_syntax_error_is_located():
    with pytest.raises(YamlError) as info:
        load("a: 1\nb: [1, 2\nc: 3\n")
    assert info.value.code == "Y001" and info.value.line >= 2 and info.value.col >= 1
    assert "YAML syntax error" in info.value.message


def test_tab_indentation_hint():
    with pytest.raises(YamlError) as info:
        load("a:\n\tb: 1\n")
    assert info.value.line == 2 and "tabs" in (info.value.hint or "")


def test_unsupported_tags_are_errors():
    for text in ("a: !!python/object:os.system x\n", "a: !foo bar\n", "a: !!set {x}\n"):
        with pytest.raises(YamlError) as info:
            load(text)
        assert info.value.code == "Y004" and info.value.line == 1


def test_non_scalar_key_is_an_error():
    with pytest.raises(YamlError) as info:
        load("? [a, b]\n: 1\n")
    assert info.value.code == "Y004"


def test_multiple_documents_rejected():
    with pytest.raises(YamlError):
        load("a: 1\n---\nb: 2\n")


def test_empty_document_is_none():
    doc = load("# just a comment\n")
    assert doc.data is None and doc.mark(()).line == 1


def test_aliases_and_merge_keys():
    doc = load("base: &b\n  x: 1\n  y: 2\nuse:\n  <<: *b\n  y: 3\nref: *b\n")
    assert doc.data["use"] == {"x": 1, "y": 3}
    assert list(doc.data["use"]) == ["x", "y"]
    assert doc.data["ref"] == {"x": 1, "y": 2}
    assert doc.mark(("use", "x")).line == 2  # where the merged value was written
    assert doc.mark(("use", "y")).line == 6
    assert not any(p and p[0] == "<<merge" for p in doc.marks)


def test_alias_bomb_is_refused(monkeypatch):
    monkeypatch.setattr(yamlio, "MAX_NODES", 5000)
    text = "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
    for i, name in enumerate("bcdefghij"):
        prev = "abcdefghij"[i]
        text += f"{name}: &{name} [*{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}]\n"
    with pytest.raises(YamlError) as info:
        load(text)
    assert "more than" in info.value.message


def test_deep_nesting_is_an_error_not_a_crash():
    with pytest.raises(YamlError):
        load("a: " + "[" * 3000 + "]" * 3000 + "\n")
    with pytest.raises(YamlError):
        load("a: " + "[" * 150 + "]" * 150 + "\n")


def test_control_character_is_located():
    with pytest.raises(YamlError) as info:
        load("a: 1\nb: x\x07y\n")
    assert (info.value.line, info.value.col) == (2, 5)


def test_include_relative_with_chain(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "vars.yaml").write_text("speed:\n  type: float\n  default: 1e-3\nnested: !include deeper.yaml\n")
    (tmp_path / "sub" / "deeper.yaml").write_text("flag: on\n")
    main = tmp_path / "main.yaml"
    main.write_text("name: g\nvariables: !include sub/vars.yaml\n")
    doc = load_yaml(main)
    assert doc.data["variables"]["speed"]["default"] == 0.001
    assert doc.data["variables"]["nested"] == {"flag": "on"}
    m = doc.mark(("variables", "speed", "default"))
    assert m.file.endswith("sub/vars.yaml") and (m.line, m.col) == (3, 12)
    assert [(c.file, c.line, c.col) for c in m.include_chain] == [(str(main), 2, 12)]
    deep = doc.mark(("variables", "nested", "flag"))
    assert deep.file.endswith("deeper.yaml")
    assert [c.line for c in deep.include_chain] == [4, 2]
    assert deep.include_chain[0].file.endswith("vars.yaml")
    assert doc.yaml11_booleans == {("variables", "nested", "flag"): "on"}
    assert set(doc.sources) == {str(main), m.file, deep.file}


def test_include_cycle_detected(tmp_path):
    (tmp_path / "a.yaml").write_text("x: !include b.yaml\n")
    (tmp_path / "b.yaml").write_text("y: !include a.yaml\n")
    with pytest.raises(YamlError) as info:
        load_yaml(tmp_path / "a.yaml")
    err = info.value
    assert err.code == "Y003" and "cycle" in err.message
    assert err.path.endswith("b.yaml") and err.line == 1 and err.col == 4
    assert [c.file for c in err.include_chain] == [str(tmp_path / "a.yaml")]


def test_include_missing_file(tmp_path):
    (tmp_path / "a.yaml").write_text("k: 1\nx: !include nothere.yaml\n")
    with pytest.raises(YamlError) as info:
        load_yaml(tmp_path / "a.yaml")
    assert (info.value.line, info.value.col, info.value.code) == (2, 4, "Y003")


def test_error_inside_included_file_has_chain(tmp_path):
    (tmp_path / "a.yaml").write_text("x: !include b.yaml\n")
    (tmp_path / "b.yaml").write_text("p: 1\np: 2\n")
    with pytest.raises(YamlError) as info:
        load_yaml(tmp_path / "a.yaml")
    assert info.value.path.endswith("b.yaml") and info.value.line == 2
    assert [(c.line, c.col) for c in info.value.include_chain] == [(1, 4)]


def test_missing_and_non_utf8_files(tmp_path):
    with pytest.raises(YamlError) as info:
        load_yaml(tmp_path / "none.yaml")
    assert info.value.code == "Y005"
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"a: 1\nb: \xff\xfe\n")
    with pytest.raises(YamlError) as info:
        load_yaml(bad)
    assert info.value.code == "Y005" and info.value.line == 2


def test_bom_is_accepted(tmp_path):
    f = tmp_path / "bom.yaml"
    f.write_bytes("\ufeffa: 1\n".encode("utf-8"))
    assert load_yaml(f).data == {"a": 1}


def test_large_documents_parse_the_same_with_libyaml(monkeypatch):
    text = "states:\n" + "".join(f"  s{i}: {{match: walk, n: {i}, f: 1e-3, b: on, d: 2024-01-01}}\n" for i in range(200))
    slow = load(text)
    monkeypatch.setattr(yamlio, "LIBYAML_MIN_CHARS", 0)
    fast = load(text)
    assert fast.data == slow.data and fast.marks == slow.marks and fast.key_marks == slow.key_marks
    assert fast.yaml11_booleans == slow.yaml11_booleans
    for bad in ("a: 1\na: 2\n", "a: [1\n", "a: b\x07c\n"):
        with pytest.raises(YamlError):
            load(bad)
