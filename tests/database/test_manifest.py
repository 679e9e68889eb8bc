"""The manifest model: defaults, spans, located errors (line and column), JSON Schema drift."""

from __future__ import annotations

import json
import textwrap

import pytest
from pydantic import BaseModel

from engine.core.diagnostics import render_text
from engine.core.errors import DatabaseError, YamlError
from engine.database import manifest as mf
from engine.database.manifest import Manifest, load_manifest, manifest_from_text, manifest_hash, parse_seconds


def load(text: str):
    return manifest_from_text(textwrap.dedent(text), "m.yaml")


def error_of(text: str) -> DatabaseError:
    with pytest.raises(DatabaseError) as info:
        load(text)
    return info.value


def test_defaults():
    m = load("clips:\n  - generated: idle\n")
    assert m.fps == 30.0
    assert m.clips[0].mirror == "none"
    assert m.bvh.units == "auto" and m.bvh.z_up is False
    assert [f.channel_name for f in m.features] == [
        "left_foot_position", "right_foot_position", "left_foot_velocity", "right_foot_velocity",
        "hips_velocity", "trajectory_position", "trajectory_direction",
    ]
    size = sum(3 if f.kind.startswith("bone_") else 2 * len(f.times) for f in m.features)
    assert size == 27
    assert m.auto_tags.speed.bands["fast"] == [1.6, None]
    assert m.clustering.frames_per_cluster == 256 and m.clustering.seed == 0
    assert m.source_path == "m.yaml"


def test_spans_and_marks_parse():
    m = load("""\
        clips:
          - file: "walks/*.bvh"
            range: "1s..9.5s"
            mirror: both
            tags:
              walk: all
              start: [0, 30]
              turn: "4.0s..10s"
              both: [[0, 10], "2s..3s"]
            exclude: "..0.5s"
            block_transition_in: [[0, 5], [50, 60]]
            cost_bias: [{value: 0.5, frames: "3s.."}]
        """)
    clip = m.clips[0]
    assert clip.range == "1s..9.5s"
    assert clip.tags["start"] == [0, 30]
    assert clip.cost_bias[0].value == 0.5
    assert parse_seconds("4.0s..10s") == (4.0, 10.0)
    assert parse_seconds("3s..") == (3.0, float("inf"))
    assert parse_seconds("..1.5s") == (0.0, 1.5)


@pytest.mark.parametrize(
    ("text", "line", "col", "fragment"),
    [
        ("clips:\n  - file: a.bvh\n    mirorr: both\n", 3, 5, "unknown field 'mirorr'"),
        ("clips:\n  - file: a.bvh\n    mirror: yes\n", 3, 13, "'yes'"),
        ("clips:\n  - file: a.bvh\n    tags:\n      walk: \"4.0..10\"\n", 4, 13, "not a time range"),
        ("clips:\n  - file: a.bvh\n    tags: {walk: [30, 10]}\n", 3, 18, "frame range [30, 10] is empty"),
        ("clips:\n  - file: a.bvh\n    generated: idle\n", 2, 5, "exactly one of"),
        ("fps: -5\nclips:\n  - generated: idle\n", 1, 6, "greater than 0"),
        ("clips: []\n", 1, 8, "at least 1"),
        ("clips:\n  - generated: idle\nfeatures:\n  - kind: bone_position\n", 4, 5, "needs `bone:`"),
        ("clips:\n  - generated: idle\nfeatures:\n  - {kind: bone_speed, bone: hips}\n", 4, 12, "bone_speed"),
        ("clips:\n  - generated: idle\n    tags: {exclude: all}\n", 3, 21, "is a mark, not a tag"),
        ("clips:\n  - generated: idle\nauto_tags:\n  speed:\n    bands: {idle: [1.0, 0.5]}\n", 5, 12, "is empty"),
        ("clips:\n  - generated: idle\nskeleton:\n  roles: {leftfoot: Foot_L}\n", 4, 21, "unknown bone role"),
    ],
)
def test_errors_are_located(text, line, col, fragment):
    error = error_of(text)
    assert (error.path, error.line, error.col) == ("m.yaml", line, col), error
    assert fragment in error.message
    assert error.diagnostics[0].line == line


def test_all_problems_are_reported_at_once():
    error = error_of("fps: 0\nclips:\n  - file: a.bvh\n    mirorr: x\n    tags: {a: [2, 1]}\n")
    lines = sorted(d.line for d in error.diagnostics)
    assert lines == [1, 4, 5]
    assert "2 more problems" in error.message
    text = render_text(error.diagnostics, error.sources)
    assert "m.yaml:4:5:" in text and "^" in text


def test_hints():
    assert error_of("clips:\n  - file: a.bvh\n    mirorr: both\n").hint == "did you mean 'mirror'?"
    assert error_of("clips:\n  - generated: idle\nskeleton:\n  roles: {leftfoot: X}\n").hint == "did you mean 'left_foot'?"


def test_yaml_errors_are_located(tmp_path):
    path = tmp_path / "dup.yaml"
    path.write_text("clips:\n  - generated: idle\nfps: 30\nfps: 60\n")
    with pytest.raises(YamlError) as info:
        load_manifest(path)
    assert (info.value.line, info.value.col) == (4, 1)
    with pytest.raises(YamlError):
        load_manifest(tmp_path / "absent.yaml")


def test_not_a_mapping():
    error = error_of("- just\n- a list\n")
    assert (error.line, error.col) == (1, 1)


def test_hash_follows_content_not_formatting():
    a = load("clips:\n  - generated: idle\n")
    b = load("# a comment\nclips: [{generated: idle}]\nfps: 30.0\n")
    c = load("clips:\n  - generated: idle\nfps: 60\n")
    assert manifest_hash(a) == manifest_hash(b)
    assert manifest_hash(a) != manifest_hash(c)


def iter_models(model: type[BaseModel], seen: set) -> list[type[BaseModel]]:
    if model in seen:
        return []
    seen.add(model)
    out = [model]
    for field in model.model_fields.values():
        for arg in _types(field.annotation):
            if isinstance(arg, type) and issubclass(arg, BaseModel):
                out += iter_models(arg, seen)
    return out


def _types(tp):
    yield tp
    for arg in getattr(tp, "__args__", ()) or ():
        yield from _types(arg)


def test_every_field_has_a_description_and_forbids_extras():
    models = iter_models(Manifest, set())
    assert len(models) >= 10
    for model in models:
        assert model.model_config.get("extra") == "forbid", model
        for name, field in model.model_fields.items():
            assert field.description, f"{model.__name__}.{name}"


def test_json_schema_is_committed_and_current():
    committed = mf.SCHEMA_PATH.read_text(encoding="utf-8")
    assert committed == mf.manifest_schema_text(), (
        "schemas/database.schema.json is stale; regenerate it with "
        "`python -c 'from engine.database.manifest import write_json_schema; write_json_schema()'`"
    )
    schema = json.loads(committed)
    assert schema["required"] == ["clips"]
    assert schema["additionalProperties"] is False
