"""The graph model: descriptions everywhere, strictness, defaults, discriminated unions."""

from __future__ import annotations

import typing

import pytest
from pydantic import BaseModel, ValidationError

from engine.graph.model import Graph, MontageState, MotionState, Transition
from engine.search.settings import SearchSettings
from engine.graph.model import SearchOverrides


def iter_models(model: type[BaseModel], seen: set) -> set:
    if model in seen:
        return seen
    seen.add(model)
    for info in model.model_fields.values():
        stack = [info.annotation]
        while stack:
            tp = stack.pop()
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                iter_models(tp, seen)
            stack.extend(typing.get_args(tp))
    return seen


def test_descriptions_and_forbid_everywhere():
    models = {m for m in iter_models(Graph, set()) if m.__module__ == "engine.graph.model"}
    assert len(models) >= 12
    for model in models:
        assert model.model_config.get("extra") == "forbid", model
        assert model.model_config.get("strict") is True, model
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name}"


def test_search_overrides_match_search_settings_names():
    own = set(SearchOverrides.model_fields)
    assert own <= set(SearchSettings.model_fields)
    assert set(SearchSettings.model_fields) - own == {"channel_weights"}  # per-state `weights:` instead


def test_kind_defaults_to_motion_and_discriminates():
    g = Graph.model_validate({"states": {"a": {}, "b": {"kind": "montage", "montage": "m"}}})
    assert isinstance(g.states["a"], MotionState) and isinstance(g.states["b"], MontageState)
    with pytest.raises(ValidationError):
        Graph.model_validate({"states": {"a": {"kind": "blend"}}})


def test_strict_no_coercion():
    for bad in ({"after": "1"}, {"after": True}, {"when": 3}):
        with pytest.raises(ValidationError):
            Transition.model_validate({"from": "a", "to": "b", **bad})
    t = Transition.model_validate({"from": ["a", "b"], "to": "c", "after": 1})
    assert t.source == ["a", "b"] and t.after == 1.0


def test_variable_checks():
    for bad in ({"type": "float", "range": [2, 1]}, {"type": "float", "range": [0]}, {"type": "enum", "values": []},
                {"type": "enum", "values": ["a", "a"]}, {"type": "vec2", "default": [1]},
                {"type": "trigger", "expires": 0}, {"type": "float", "damping": -1}, {"type": "quat"}):
        with pytest.raises(ValidationError):
            Graph.model_validate({"variables": {"v": bad}, "states": {"a": {}}})


def test_states_required_and_frozen():
    with pytest.raises(ValidationError):
        Graph.model_validate({"states": {}})
    g = Graph.model_validate({"states": {"a": {}}, "layout": {"anything": [1, 2]}})
    with pytest.raises(ValidationError):
        g.initial = "b"
