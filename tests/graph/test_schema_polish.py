"""The committed graph schema reads well in editors: optional fields are `type: [X, "null"]` (no anyOf, whose
branches the YAML language server titles twice) and defaults appear in the descriptions."""

from __future__ import annotations

from engine.core.schema_polish import polish_schema
from engine.graph.schema import graph_json_schema


def _properties(node):
    if isinstance(node, dict):
        for name, prop in (node.get("properties") or {}).items():
            yield name, prop
        for value in node.values():
            yield from _properties(value)
    elif isinstance(node, list):
        for value in node:
            yield from _properties(value)


def test_no_simple_nullable_any_of_left():
    schema = graph_json_schema()
    for name, prop in _properties(schema):
        branches = prop.get("anyOf") or []
        simple = [b for b in branches if isinstance(b.get("type"), str) and b.get("type") != "null" and "$ref" not in b
                  and "enum" not in b]
        assert not ({"type": "null"} in branches and len(branches) == 2 and simple), name
    bias = schema["$defs"]["SearchOverrides"]["properties"]["continuing_pose_bias"]
    assert bias["type"] == ["number", "null"] and "anyOf" not in bias


def test_defaults_are_in_descriptions():
    schema = graph_json_schema()
    time = schema["$defs"]["BlendSpec"]["properties"]["time"]
    assert time["description"].endswith("Default: `0.25`.")
    # A description that already explains its default is left alone; a null default is not shown.
    assert "Default: `" not in schema["$defs"]["MontagePlay"]["properties"]["slot"]["description"]


def test_polish_keeps_refs_and_constraints():
    schema = {"properties": {
        "a": {"anyOf": [{"type": "number", "minimum": 0}, {"type": "null"}], "default": None, "title": "A"},
        "b": {"anyOf": [{"$ref": "#/$defs/X"}, {"type": "null"}], "default": None},
        "c": {"type": "integer", "default": 3, "description": "Count."},
    }}
    polish_schema(schema)
    assert schema["properties"]["a"] == {"type": ["number", "null"], "minimum": 0, "default": None, "title": "A"}
    assert "anyOf" in schema["properties"]["b"]
    assert schema["properties"]["c"]["description"] == "Count. Default: `3`."
