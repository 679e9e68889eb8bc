"""SearchSettings and MatchPolicy: defaults from DESIGN.md §6, strict validation, hashable."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from engine.search import MatchPolicy, SearchSettings


def test_defaults_match_design() -> None:
    s = SearchSettings()
    assert s.continuing_pose_bias == -0.01
    assert s.selection_threshold == 1.0  # calmer jumps (docs/quality.md)
    assert s.jump_threshold_s == 0.33
    assert s.reselect_history_s == 0.3
    assert s.range_end_margin_s == 0.33
    assert s.favour_tags == {} and s.channel_weights == {}


def test_unknown_field_and_bad_values_are_rejected() -> None:
    with pytest.raises(ValidationError):
        SearchSettings(jump_treshold_s=0.2)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        SearchSettings(range_end_margin_s=-1.0)
    with pytest.raises(ValidationError):
        SearchSettings(favour_tags={"idle": -0.5})
    with pytest.raises(ValidationError):
        SearchSettings(channel_weights={"hips_velocity": float("nan")})


def test_settings_are_frozen_and_hash_by_value() -> None:
    a = SearchSettings(favour_tags={"idle": 0.5}, channel_weights={"x": 2.0})
    b = SearchSettings(channel_weights={"x": 2.0}, favour_tags={"idle": 0.5})
    assert a == b and hash(a) == hash(b)
    assert hash(a) != hash(SearchSettings())
    with pytest.raises(ValidationError):
        a.continuing_pose_bias = 0.0  # type: ignore[misc]


def test_match_policy_defaults_and_validation() -> None:
    p = MatchPolicy()
    assert p.tags is None and p.interrupt == "on_subset_change" and p.source == ""
    assert p.settings == SearchSettings()
    q = MatchPolicy(tags="walk | run", settings=SearchSettings(jump_threshold_s=0.5), interrupt="force", source="Locomotion")
    assert hash(q) == hash(MatchPolicy(tags="walk | run", settings=SearchSettings(jump_threshold_s=0.5),
                                       interrupt="force", source="Locomotion"))
    with pytest.raises(ValidationError):
        MatchPolicy(interrupt="sometimes")  # type: ignore[arg-type]
