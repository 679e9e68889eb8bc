"""JSON Schema of gameplay graphs (committed as schemas/graph.schema.json, checked for drift)."""

from __future__ import annotations

import json
from typing import Any

from engine.core.schema_polish import polish_schema
from engine.graph.model import Graph

SCHEMA_ID = "https://statematch.dev/schemas/graph.schema.json"


def graph_json_schema() -> dict[str, Any]:
    """The graph model's JSON Schema (draft 2020-12), keys as authored (`from`, not `source`); optional
    fields as `type: [X, "null"]` and defaults in the descriptions (see engine.core.schema_polish)."""
    schema = polish_schema(Graph.model_json_schema(by_alias=True))
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = SCHEMA_ID
    schema["title"] = "statematch gameplay graph"
    return schema


def schema_text(schema: dict[str, Any]) -> str:
    """Deterministic text form of a schema (what gets committed): indented, sorted keys, final newline."""
    return json.dumps(schema, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def graph_schema_text() -> str:
    """The committed form of schemas/graph.schema.json."""
    return schema_text(graph_json_schema())
