"""`trajectory_end_bias`: a clip's frames whose furthest future trajectory sample lies past its end cost
more, rising linearly to the value at its last frame (docs/quality.md, "Heading and direction, sixth pass")."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core.errors import DatabaseError
from engine.database.build import build_database, end_bias
from engine.database.manifest import manifest_from_text

MANIFEST = """\
name: ends
fps: 30
clips:
  - generated: walk_forward
    cost_bias: 0.25
  - generated: run_forward
"""


def test_the_last_second_of_every_clip_pays_a_rising_bias():
    off = build_database(manifest_from_text(MANIFEST, "ends.yaml"))
    on = build_database(manifest_from_text(MANIFEST + "trajectory_end_bias: 2.0\n", "ends.yaml"))
    np.testing.assert_array_equal(on.features, off.features)  # the features are untouched
    extra = on.cost_bias.astype(np.float64) - off.cost_bias.astype(np.float64)
    horizon = 1.0  # the default schema's furthest future sample
    for start, stop in on.ranges:
        ramp = extra[start:stop]
        left = (stop - 1 - np.arange(start, stop)) / on.fps
        assert np.all(ramp[left >= horizon] == 0.0)  # its whole future inside the clip: no bias
        assert ramp[-1] == pytest.approx(2.0)  # the last frame pays all of it
        inside = left < horizon
        assert np.all(np.diff(ramp[inside]) > 0.0)  # rising toward the end
        np.testing.assert_allclose(ramp[inside], 2.0 * (1.0 - left[inside] / horizon), atol=1e-6)
    assert off.cost_bias.max() == pytest.approx(0.25)  # default 0: the manifest's own biases only


def test_off_and_without_future_samples_it_adds_nothing():
    ranges = np.array([[0, 40], [40, 100]])
    assert not end_bias(ranges, 30.0, 1.0, 0.0).any()
    assert not end_bias(ranges, 30.0, 0.0, 1.0).any()
    assert end_bias(ranges, 30.0, 0.5, 1.0)[39] == pytest.approx(1.0)


def test_a_negative_bias_is_a_located_error():
    with pytest.raises(DatabaseError, match="trajectory_end_bias"):
        build_database(manifest_from_text(MANIFEST + "trajectory_end_bias: -1\n", "ends.yaml"))


def test_at_its_neutral_default_the_bias_leaves_the_manifest_hash_as_before_the_field():
    """Stores built before `trajectory_end_bias` existed (and models trained on them) keep matching their
    manifest: at 0 the field stays out of the hash; any other value changes it."""
    from engine.core.cache import content_key
    from engine.database.manifest import manifest_hash

    plain = manifest_from_text(MANIFEST, "ends.yaml")
    before_the_field = {k: v for k, v in plain.model_dump(mode="json").items() if k != "trajectory_end_bias"}
    for feature in before_the_field.get("features") or ():
        for name in ("min_std", "min_std_ratio", "min_std_group"):  # nor the later features' std floors
            feature.pop(name, None)  # (tests/database/test_min_std.py, test_min_std_ratio.py)
    assert manifest_hash(plain) == content_key(before_the_field)
    biased = manifest_from_text(MANIFEST + "trajectory_end_bias: 2.0\n", "ends.yaml")
    assert manifest_hash(biased) != manifest_hash(plain)
