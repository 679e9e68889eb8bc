"""Turn a pydantic ValidationError on data from the strict YAML loader into located Diagnostics.

All errors are reported at once: an unknown key at the key (with a did-you-mean against the model's
fields), a missing field at the mapping that lacks it, a wrong type or value at the value itself.

Structure codes (documented in docs/diagnostics.md):
S001 unknown field, S002 missing field, S003 wrong type, S004 value not one of the allowed choices,
S005 value outside a constraint (range, length), S006 invalid value (a model's own check),
S007 a YAML 1.1 boolean word (`on`, `yes`…) where a boolean is expected.
"""

from __future__ import annotations

import re
import types
import typing
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from engine.core.diagnostics import Diagnostic
from engine.core.suggest import did_you_mean, suggestion_hint
from engine.core.yamlio import KeyPath, YamlDoc

M = TypeVar("M", bound=BaseModel)

STRUCTURE_CODES = {
    "S001": "unknown field",
    "S002": "missing required field",
    "S003": "wrong type",
    "S004": "value is not one of the allowed choices",
    "S005": "value outside a constraint (range, length, pattern)",
    "S006": "invalid value (rejected by the model's own check)",
    "S007": "YAML 1.1 boolean word (on/off/yes/no/y/n) where a boolean is expected",
}

_EXPECTED = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer (no fractional part)",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "list_type": "a list",
    "tuple_type": "a list",
    "set_type": "a list",
    "frozen_set_type": "a list",
    "none_required": "null",
    "is_instance_of": "a value of another type",
}
_CONSTRAINTS = {
    "greater_than", "greater_than_equal", "less_than", "less_than_equal", "multiple_of", "finite_number",
    "too_short", "too_long", "string_too_short", "string_too_long", "string_pattern_mismatch",
}


def validate_model(model: type[M], doc: YamlDoc, *, path: KeyPath = (), context: Any = None) -> tuple[M | None, list[Diagnostic]]:
    """Validate the value at `path` of `doc` against `model`; (instance, []) or (None, diagnostics)."""
    try:
        return model.model_validate(doc.get(path), context=context), []
    except ValidationError as error:
        return None, locate_validation_error(error, doc, model, path=path)


def describe_value(value: Any) -> str:
    """A short phrase for a YAML value: `the string 'fast'`, `the integer 3`, `a mapping`…"""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {shown!r}"
    if isinstance(value, int):
        return f"the integer {value}"
    if isinstance(value, float):
        return f"the number {value!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return type(value).__name__


def locate_validation_error(error: ValidationError, doc: YamlDoc, model: type[BaseModel] | None = None,
                            *, path: KeyPath = ()) -> list[Diagnostic]:
    """Diagnostics for every error in `error`, located in `doc` (the model was validated from `path`)."""
    merged: dict[tuple, dict] = {}
    for err in error.errors(include_url=False):
        item = _one(err, doc, model, tuple(path))
        key = (item["path"], item["on_key"], item["code"]) if item["code"] == "S003" else (id(err),)
        if key in merged:
            merged[key]["expected"].extend(e for e in item["expected"] if e not in merged[key]["expected"])
        else:
            merged[key] = item
    diags = []
    for item in merged.values():
        message = item["message"]
        if item["code"] == "S003" and item["expected"]:
            message = f"expected {_join(item['expected'])}, got {describe_value(item['input'])}"
            if item["where"]:
                message += f" for {item['where']}"
        mark = doc.nearest_mark(item["path"], prefer_key=item["on_key"])
        diags.append(Diagnostic.at(mark, "error", item["code"], message, item["hint"]))
    return diags


def _join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _one(err: dict, doc: YamlDoc, model: type[BaseModel] | None, base: KeyPath) -> dict:
    loc = tuple(err.get("loc", ()))
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    value_path, parent_type, leaf_type, unmatched = _walk(loc, doc.get(base), model, base)
    value = err.get("input")
    item = {"path": value_path, "on_key": False, "code": "S006", "expected": [], "input": value,
            "where": "", "hint": None, "message": ""}
    name = value_path[-1] if len(value_path) > len(base) else None
    where = f"{name!r}" if isinstance(name, str) else ""
    if kind == "extra_forbidden":
        fields = _field_names(parent_type)
        item.update(code="S001", on_key=True, message=f"unknown field {name!r}")
        if fields is not None:
            item["hint"] = suggestion_hint(str(name), fields, what="fields")
        return item
    if kind == "missing":
        missing = unmatched[-1] if unmatched else "?"
        item.update(code="S002", on_key=True, message=f"missing required field {missing!r}")
        description = _field_description(leaf_type, missing)
        item["hint"] = f"add `{missing}:` ({description})" if description else f"add `{missing}:`"
        return item
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        # A callable discriminator is named like `kind()`: the function is named after the field.
        discriminator = str(ctx.get("discriminator", "'kind'")).strip("'").removesuffix("()")
        tags = re.findall(r"'([^']*)'", str(ctx.get("expected_tags", ""))) or _union_tags(leaf_type, discriminator)
        if kind == "union_tag_not_found":
            item.update(code="S002", on_key=True,
                        message=f"missing required field {discriminator!r} (one of {', '.join(map(repr, tags))})",
                        hint=f"add `{discriminator}: {tags[0]}`" if tags else None)
            return item
        tag = ctx.get("tag")
        if tag is None:  # a callable discriminator's custom error carries no tag: read it from the input
            tag = value.get(discriminator, "") if isinstance(value, dict) else ""
        container = doc.get(value_path)
        if isinstance(container, dict) and discriminator in container:
            item["path"] = value_path + (discriminator,)
        item.update(code="S004", message=f"{discriminator} {tag!r} is not one of {', '.join(map(repr, tags))}",
                    hint=suggestion_hint(str(tag), tags, what=f"{discriminator} values"))
        return item
    if kind in ("literal_error", "enum"):
        expected = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        shown = describe_value(value)
        item.update(code="S004", message=f"{shown} is not one of {ctx.get('expected', '')}"
                    + (f" for {where}" if where else ""))
        if isinstance(value, str) and expected:
            item["hint"] = suggestion_hint(value, expected, what="values")
        return item
    if kind in ("bool_type", "bool_parsing") and isinstance(value, str) and tuple(value_path) in doc.yaml11_booleans:
        item.update(code="S007", message=f"{value!r} is a string here, not a boolean"
                    + (f" (for {where})" if where else ""),
                    hint="only true and false are booleans (YAML 1.1's on/off/yes/no are not); write true or false")
        return item
    if kind in _EXPECTED:
        item.update(code="S003", expected=[_EXPECTED[kind]], where=where,
                    message=f"{err.get('msg', 'wrong type')}, got {describe_value(value)}")
        return item
    if kind in _CONSTRAINTS:
        text = _lower_first(str(err.get("msg", "invalid value")))
        if where and text.startswith("input "):
            text = where + text[len("input"):]
        item.update(code="S005", message=f"{text}, got {describe_value(value)}")
        return item
    message = str(err.get("msg", "invalid value"))
    for prefix in ("Value error, ", "Assertion failed, "):
        if message.startswith(prefix):
            message = message[len(prefix):]
    message, _, hint = message.partition("\nhint: ")
    item.update(code="S006", message=message, hint=hint or None)
    return item


def _lower_first(text: str) -> str:
    return text[:1].lower() + text[1:]


def _walk(loc: tuple, data: Any, model: Any, base: KeyPath) -> tuple[KeyPath, Any, Any, list]:
    """Follow a pydantic loc through the data: (deepest existing path, parent type, its type, skipped steps).

    Steps that are not keys/indices of the data are union tags, member names or missing fields; they
    select union members when they match a discriminator value and are otherwise skipped.
    """
    path = list(base)
    value = data
    tp = model
    parent = None
    unmatched: list = []
    for step in loc:
        if isinstance(value, dict) and isinstance(step, str) and step in value:
            parent, tp = tp, _child(tp, step, value)
            value = value[step]
            path.append(step)
        elif isinstance(value, list) and isinstance(step, int) and not isinstance(step, bool) and 0 <= step < len(value):
            parent, tp = tp, _child(tp, step, value)
            value = value[step]
            path.append(step)
        else:
            tp = _select(tp, step)
            unmatched.append(step)
    return tuple(path), parent, tp, unmatched


def _unwrap(tp: Any) -> Any:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _members(tp: Any) -> list:
    tp = _unwrap(tp)
    origin = typing.get_origin(tp)
    if origin is typing.Union or (hasattr(types, "UnionType") and isinstance(tp, types.UnionType)):
        out = []
        for arg in typing.get_args(tp):
            out.extend(_members(arg))
        return out
    return [tp]


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _child(tp: Any, step: Any, container: Any) -> Any:
    for member in _members(tp):
        if member is type(None):
            continue
        if _is_model(member) and isinstance(step, str):
            for name, info in member.model_fields.items():
                if step in (name, info.alias, info.validation_alias):
                    return info.annotation
            continue
        origin = typing.get_origin(member)
        args = typing.get_args(member)
        if origin in (dict, typing.Dict) and isinstance(step, str) and len(args) == 2:
            return args[1]
        if origin in (list, tuple, set, frozenset, typing.List) and isinstance(step, int) and args:
            return args[0]
    return None


def _select(tp: Any, step: Any) -> Any:
    members = [m for m in _members(tp) if m is not type(None)]
    if len(members) <= 1:
        return members[0] if members else tp
    for member in members:
        if _is_model(member):
            if member.__name__ == step:
                return member
            for info in member.model_fields.values():
                if step in typing.get_args(_unwrap(info.annotation)) and typing.get_origin(_unwrap(info.annotation)) is typing.Literal:
                    return member
    return tp


def _field_names(tp: Any) -> list[str] | None:
    models = [m for m in _members(tp) if _is_model(m)]
    if len(models) != 1:
        return None
    return [info.alias or name for name, info in models[0].model_fields.items()]


def _field_description(tp: Any, name: Any) -> str | None:
    for m in _members(tp):
        if _is_model(m) and isinstance(name, str):
            for field_name, info in m.model_fields.items():
                if name in (field_name, info.alias):
                    return info.description
    return None


def _union_tags(tp: Any, discriminator: str) -> list[str]:
    tags: list[str] = []
    for m in _members(tp):
        if _is_model(m) and discriminator in m.model_fields:
            ann = _unwrap(m.model_fields[discriminator].annotation)
            if typing.get_origin(ann) is typing.Literal:
                tags.extend(str(a) for a in typing.get_args(ann))
    return tags


__all__ = ["STRUCTURE_CODES", "describe_value", "did_you_mean", "locate_validation_error", "validate_model"]
