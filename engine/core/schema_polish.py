"""Make pydantic's JSON Schemas read well in editors (the YAML language server's hovers).

Two fixes, applied to every property schema:
- an optional field (`X | None`) comes out of pydantic as `anyOf: [{type: X}, {type: null}]`; the YAML
  language server shows the property's title once per `anyOf` branch ("Continuing Pose Bias ||
  Continuing Pose Bias"). A simple type branch (an enum too) is merged into the property as
  `type: [X, "null"]`, and a union of bare types (`str | bool | None`) as one `type` list, which
  editors show once. Branches that are references or differ in more than their type stay an `anyOf`.
- hovers show the title and description but never `default`: the default is appended to the
  description ("Default: `0.25`.") unless the description already speaks of its default.
"""

from __future__ import annotations

import json
from typing import Any

_SIMPLE_KEYS = {"type", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "minLength", "maxLength",
                "minItems", "maxItems", "items", "prefixItems", "additionalProperties", "pattern", "enum", "const",
                "format"}


def _merge_nullable(prop: dict[str, Any]) -> None:
    """`anyOf` of simple branches as one schema: `X | None` as `type: [X, "null"]` (an enum gains `null`),
    and unions of bare types (`str | bool | None`) as one `type` list. Anything else is left as it is."""
    branches = prop.get("anyOf")
    if not isinstance(branches, list) or len(branches) < 2:
        return
    nulls = [b for b in branches if b == {"type": "null"}]
    others = [b for b in branches if b != {"type": "null"}]
    if len(nulls) > 1 or not others:
        return
    if len(others) == 1:
        other = others[0]
        if not isinstance(other.get("type"), str) or not set(other) <= _SIMPLE_KEYS or not nulls:
            return
        del prop["anyOf"]
        for key, value in other.items():
            prop[key] = value
        prop["type"] = [other["type"], "null"]
        if "enum" in other:
            prop["enum"] = [*other["enum"], None]
        return
    if not all(set(b) == {"type"} and isinstance(b["type"], str) for b in others):
        return
    types = [b["type"] for b in others]
    if len(set(types)) != len(types):
        return
    del prop["anyOf"]
    prop["type"] = types + (["null"] if nulls else [])


def _show_default(prop: dict[str, Any]) -> None:
    if "default" not in prop:
        return
    default = prop["default"]
    if default is None or default == [] or default == {} or default == "":
        return
    text = prop.get("description", "")
    if "default" in text.lower():
        return
    shown = json.dumps(default, ensure_ascii=False)
    prop["description"] = (text.rstrip() + " " if text else "") + f"Default: `{shown}`."


def polish_schema(schema: dict[str, Any]) -> dict[str, Any]:
    """`schema` with every object property polished as the module docstring says (in place; returned)."""

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            props = node.get("properties")
            if isinstance(props, dict):
                for prop in props.values():
                    if isinstance(prop, dict):
                        _merge_nullable(prop)
                        _show_default(prop)
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(schema)
    return schema


__all__ = ["polish_schema"]
