"""A feature's `min_std`: a floor on its normalisation group's std (docs/quality.md, "Direction, ninth pass")."""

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


def _manifest(min_std: str = "") -> str:
    return CLIPS + f"  - {{kind: trajectory_direction, times: [0.333, 0.667, 1.0], weight: 1.5{min_std}}}\n"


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
