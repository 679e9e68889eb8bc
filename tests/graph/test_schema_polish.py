"""The committed schemas read well in editors: optional fields are `type: [X, "null"]` (no anyOf, whose
branches the YAML language server titles twice) and defaults appear in the descriptions — the graph's,
the manifest's and the scenario's alike."""

from __future__ import annotations

import json

import pytest

from engine.cli.cmd_schema import render_schemas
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


def _simple(branch):
    return isinstance(branch.get("type"), str) and branch["type"] != "null" and "$ref" not in branch


@pytest.mark.parametrize("name", sorted(render_schemas()))
def test_every_schema_has_no_mergeable_any_of_and_shows_defaults(name):
    schema = json.loads(render_schemas()[name])
    for prop_name, prop in _properties(schema):
        branches = prop.get("anyOf") or []
        nulls = [b for b in branches if b == {"type": "null"}]
        others = [b for b in branches if b not in nulls]
        assert not (nulls and len(others) == 1 and _simple(others[0]) and "anyOf" not in others[0]
                    and not set(others[0]) - {"type", "enum", "minimum", "maximum", "items", "prefixItems",
                                              "minItems", "maxItems", "exclusiveMinimum", "pattern"}), (name, prop_name)
        assert not (len(others) > 1 and all(set(b) == {"type"} for b in others)), (name, prop_name)
        default = prop.get("default")
        if default not in (None, [], {}, "") and "description" in prop:
            assert "default" in prop["description"].lower(), (name, prop_name)


def test_manifest_and_scenario_defaults_and_nullable_enums():
    manifest = json.loads(render_schemas()["database.schema.json"])
    fps = manifest["properties"]["fps"]
    assert "Default: `" in fps["description"] or "default" in fps["description"].lower()
    scenario = json.loads(render_schemas()["scenario.schema.json"])
    gait = scenario["$defs"]["Key"]["properties"]["gait"]
    assert "anyOf" not in gait and "null" in gait["type"]
    stick = scenario["$defs"]["Key"]["properties"]["stick"]
    assert stick["type"] == ["array", "null"] and "prefixItems" in stick


def test_enum_or_null_gains_null_in_the_enum():
    schema = {"properties": {"i": {"anyOf": [{"enum": ["a", "b"], "type": "string"}, {"type": "null"}], "title": "I"},
                             "u": {"anyOf": [{"type": "string"}, {"type": "boolean"}, {"type": "null"}]},
                             "r": {"anyOf": [{"enum": ["cm"], "type": "string"}, {"type": "number", "maximum": 1}]}}}
    polish_schema(schema)
    assert schema["properties"]["i"] == {"enum": ["a", "b", None], "type": ["string", "null"], "title": "I"}
    assert schema["properties"]["u"] == {"type": ["string", "boolean", "null"]}
    assert "anyOf" in schema["properties"]["r"]  # differing constraints per type stay a union
