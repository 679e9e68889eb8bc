"""A feature's `min_std` and `min_std_ratio`: floors on its normalisation group's std, absolute (docs/quality.md,
"Direction, ninth pass") or relative to another group's spread ("Direction, tenth pass")."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core.errors import DatabaseError
from engine.database.build import build_database
from engine.database.manifest import manifest_from_text, manifest_hash
from engine.database.model import FeatureChannel, FeatureLayout
from engine.database.normalise import normalisation

CLIPS = """\
name: floors
fps: 30
clips:
  - generated: walk_forward
  - generated: run_forward
features:
  - {kind: bone_velocity, bone: hips}
  - {kind: trajectory_position, times: [0.333, 0.667, 1.0]}
"""


def _manifest(extra: str = "") -> str:
    return CLIPS + f"  - {{kind: trajectory_direction, times: [0.333, 0.667, 1.0], weight: 1.5{extra}}}\n"


def test_a_floor_above_the_spread_sets_the_scale_and_leaves_the_other_channels_alone():
    off = build_database(manifest_from_text(_manifest(), "floors.yaml"))
    on = build_database(manifest_from_text(_manifest(", min_std: 0.5"), "floors.yaml"))
    direction = next(c for c in on.feature_layout.channels if c.kind == "trajectory_direction")
    cols = slice(direction.start, direction.stop)
    # straight clips: the facings barely spread, so the floor decides the scale (0.5 / weight 1.5)
    assert float(off.feature_scale[cols][0]) * 1.5 < 0.5
    np.testing.assert_allclose(on.feature_scale[cols], 0.5 / 1.5, rtol=1e-6)
    others = np.r_[0:direction.start, direction.stop:on.num_features]
    np.testing.assert_array_equal(on.feature_scale[others], off.feature_scale[others])
    np.testing.assert_array_equal(on.features[:, others], off.features[:, others])
    # a facing difference costs less with the floor: (std / floor)^2 of what it cost without
    ratio = float(off.feature_scale[cols][0] / on.feature_scale[cols][0])
    np.testing.assert_allclose(on.features[:, cols], off.features[:, cols] * ratio, rtol=1e-4, atol=1e-5)


def test_a_floor_under_the_spread_changes_nothing():
    raw = np.random.default_rng(0).normal(0.0, 2.0, size=(500, 4))
    layout = FeatureLayout((FeatureChannel("a", "trajectory_direction", 0, 2, weight=2.0, group="a"),
                            FeatureChannel("b", "trajectory_position", 2, 4, group="b")))
    mean, scale = normalisation(raw, layout)
    _, floored = normalisation(raw, layout, {"a": 0.1, "b": 0.1})
    np.testing.assert_array_equal(floored, scale)
    _, raised = normalisation(raw, layout, {"a": 10.0})
    np.testing.assert_allclose(raised[:2], 10.0 / 2.0)
    np.testing.assert_array_equal(raised[2:], scale[2:])


def test_a_negative_floor_is_a_located_error():
    with pytest.raises(DatabaseError, match="min_std"):
        build_database(manifest_from_text(_manifest(", min_std: -1"), "floors.yaml"))


def test_at_zero_the_floor_leaves_the_manifest_hash_as_before_the_field():
    """Stores built before `min_std` existed keep matching their manifest; a floor changes the hash."""
    from engine.core.cache import content_key

    plain = manifest_from_text(_manifest(), "floors.yaml")
    content = {k: v for k, v in plain.model_dump(mode="json").items() if k != "trajectory_end_bias"}
    for feature in content["features"]:
        for name in ("min_std", "min_std_ratio", "min_std_group"):  # the floors added after stores existed
            del feature[name]
    assert manifest_hash(plain) == content_key(content)
    assert manifest_hash(manifest_from_text(_manifest(", min_std: 0.25"), "floors.yaml")) != manifest_hash(plain)


# Relative floors: `min_std_ratio` times the `min_std_group` group's own std.

def _build(extra: str = ""):
    return build_database(manifest_from_text(_manifest(extra), "floors.yaml"))


def _channel(db, kind: str) -> FeatureChannel:
    return next(c for c in db.feature_layout.channels if c.kind == kind)


def test_the_floor_follows_the_reference_groups_spread_and_leaves_the_other_channels_alone():
    off, on = _build(), _build(", min_std_ratio: 0.8")
    direction, position = _channel(on, "trajectory_direction"), _channel(on, "trajectory_position")
    cols = slice(direction.start, direction.stop)
    position_std = float(off.feature_scale[position.start]) * position.weight  # no floor on the positions
    # straight clips: the facings barely spread, so 0.8 x the positions' std sets the scale (then / weight 1.5)
    assert float(off.feature_scale[cols][0]) * direction.weight < 0.8 * position_std
    np.testing.assert_allclose(on.feature_scale[cols], 0.8 * position_std / direction.weight, rtol=1e-5)
    others = np.r_[0:direction.start, direction.stop:on.num_features]
    np.testing.assert_array_equal(on.feature_scale[others], off.feature_scale[others])
    np.testing.assert_array_equal(on.features[:, others], off.features[:, others])


def test_the_larger_of_the_two_floors_wins():
    ratio_only = _build(", min_std_ratio: 0.8")
    direction = _channel(ratio_only, "trajectory_direction")
    relative = float(ratio_only.feature_scale[direction.start]) * direction.weight
    above = _build(f", min_std_ratio: 0.8, min_std: {2.0 * relative:.6f}")
    below = _build(f", min_std_ratio: 0.8, min_std: {0.5 * relative:.6f}")
    assert float(above.feature_scale[direction.start]) * direction.weight == pytest.approx(2.0 * relative, rel=1e-5)
    assert float(below.feature_scale[direction.start]) == float(ratio_only.feature_scale[direction.start])


def test_a_relative_floor_scales_with_the_reference_and_not_with_units_elsewhere():
    """The same facings with positions twice as spread get twice the floor: the trade between the groups holds."""
    rng = np.random.default_rng(1)
    raw = np.concatenate([rng.normal(0.0, 0.01, size=(400, 2)), rng.normal(0.0, 0.5, size=(400, 2))], axis=1)
    layout = FeatureLayout((FeatureChannel("d", "trajectory_direction", 0, 2, weight=1.5, group="d"),
                            FeatureChannel("p", "trajectory_position", 2, 4, group="p")))
    _, scale = normalisation(raw, layout, relative_min_std={"d": ("p", 0.8)})
    wider = raw.copy()
    wider[:, 2:] *= 2.0
    _, wider_scale = normalisation(wider, layout, relative_min_std={"d": ("p", 0.8)})
    np.testing.assert_allclose(wider_scale[:2], 2.0 * scale[:2])
    np.testing.assert_allclose(scale[:2], 0.8 * raw[:, 2:].std(axis=0).mean() / 1.5)
    # under the group's own spread it changes nothing
    _, unfloored = normalisation(raw, layout)
    _, low = normalisation(raw, layout, relative_min_std={"d": ("p", 1e-3)})
    np.testing.assert_array_equal(low, unfloored)
    with pytest.raises(ValueError, match="no normalisation group 'q'"):
        normalisation(raw, layout, relative_min_std={"d": ("q", 0.8)})


TWO_REFERENCES = """\
name: relative-floors
fps: 30
clips:
  - generated: walk_forward
features:
  - {kind: bone_velocity, bone: hips, group: g, min_std_ratio: 0.5, min_std_group: trajectory_position}
  - {kind: trajectory_position, times: [0.333, 0.667, 1.0]}
  - {kind: bone_position, bone: left_foot}
  - {kind: trajectory_direction, times: [0.333, 0.667, 1.0], group: g, min_std_ratio: 0.8, min_std_group: left_foot_position}
"""


def _mark(text: str, where: tuple) -> tuple:
    """(line, col) of the value at key path `where` in the manifest text."""
    mark = manifest_from_text(text, "floors.yaml")._doc.nearest_mark(where)
    return mark.line, mark.col


@pytest.mark.parametrize(("text", "index", "match"), [
    (_manifest(", min_std_ratio: 0.8, min_std_group: feet"), 2, "min_std_group 'feet' names no normalisation group"),
    (_manifest(", min_std_ratio: 0.8, min_std_group: trajectory_direction"), 2, "the channel's own group"),
    (TWO_REFERENCES, 3, "the channels of group 'g' name two references"),
])
def test_bad_relative_floors_are_errors_at_the_min_std_group(text, index, match):
    with pytest.raises(DatabaseError, match=match) as info:
        build_database(manifest_from_text(text, "floors.yaml"))
    where = ("features", index, "min_std_group")
    assert (info.value.line, info.value.col) == _mark(text, where)
    assert (info.value.line, info.value.col) != _mark(text, ("features", index))  # the field, not its entry
    assert info.value.hint


def test_a_negative_ratio_is_an_error():
    with pytest.raises(DatabaseError, match="min_std_ratio"):
        _build(", min_std_ratio: -0.5")


def test_an_unknown_reference_names_the_group_names():
    with pytest.raises(DatabaseError) as info:
        _build(", min_std_ratio: 0.8, min_std_group: feet")
    assert "trajectory_position" in info.value.hint and "its name when it has none" in info.value.hint


def test_a_reference_without_a_ratio_is_an_error_at_the_field():
    """min_std_group alone does nothing yet would change the manifest hash: refused, at the field."""
    text = _manifest(", min_std_group: hips_velocity")
    with pytest.raises(DatabaseError, match="min_std_group has no effect without min_std_ratio") as info:
        manifest_from_text(text, "floors.yaml")
    assert "min_std_ratio" in (info.value.hint or str(info.value))
    line = text.splitlines()[info.value.line - 1]
    assert line[info.value.col - 1:].startswith("hips_velocity"), (line, info.value.col)


def test_unset_the_relative_floor_leaves_the_manifest_hash_as_before_the_field():
    """Stores built before `min_std_ratio` existed keep matching their manifest; a ratio (or another reference
    with it) changes the hash."""
    plain = manifest_from_text(_manifest(), "floors.yaml")
    explicit_default = manifest_from_text(_manifest(", min_std_ratio: 0, min_std_group: trajectory_position"),
                                          "floors.yaml")
    assert manifest_hash(explicit_default) == manifest_hash(plain)
    ratio = manifest_hash(manifest_from_text(_manifest(", min_std_ratio: 0.8"), "floors.yaml"))
    other = manifest_hash(manifest_from_text(_manifest(", min_std_ratio: 0.8, min_std_group: hips_velocity"),
                                             "floors.yaml"))
    assert len({manifest_hash(plain), ratio, other}) == 3
