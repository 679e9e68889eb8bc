"""The character's per-frame bookkeeping (query, matched trajectory) is bit-identical to the plain
formulas it replaces: `db.denormalize` -> trajectory columns turned into the root's frame one kind at a
time -> `db.normalize`, and the array form of the matched samples (issue 14 made them cheaper)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.runtime.character import Character


@pytest.fixture(scope="module")
def walked():
    from engine.viz.demo_database import demo_database

    c = Character(demo_database(cache=False).db)
    for k in range(90):
        c.update(1 / 60, {"stick": (math.sin(k / 9), 1.0)})
    return c


def _reference_query(c, frame, positions, directions, velocities):
    raw = c.db.denormalize(c.db.features[frame])
    co, s = math.cos(c.root_yaw), math.sin(c.root_yaw)
    rel = positions - c.root_position
    local = {
        "trajectory_position": (rel[:, 0] * co - rel[:, 2] * s, rel[:, 0] * s + rel[:, 2] * co),
        "trajectory_direction": (directions[:, 0] * co - directions[:, 2] * s, directions[:, 0] * s + directions[:, 2] * co),
        "trajectory_velocity": (velocities[:, 0] * co - velocities[:, 2] * s, velocities[:, 0] * s + velocities[:, 2] * co),
    }
    for kind, start, idx in c._channels:
        x, z = local[kind]
        raw[start:start + 2 * len(idx):2] = x[idx]
        raw[start + 1:start + 2 * len(idx):2] = z[idx]
    return c.db.normalize(raw)


def _reference_matched(c, frame):
    ch = c._matched_channel
    cols = slice(ch.start, ch.stop)
    local = (c.db.features[:, cols].astype(np.float64) * c.db.feature_scale[cols] + c.db.feature_mean[cols])
    local = local.reshape(len(local), -1, 2)
    x, z = local[frame, :, 0], local[frame, :, 1]
    co, s = math.cos(c.root_yaw), math.sin(c.root_yaw)
    out = np.zeros((len(x), 3))
    out[:, 0] = c.root_position[0] + x * co + z * s
    out[:, 2] = c.root_position[2] - x * s + z * co
    return out


def test_query_is_bit_identical_to_the_plain_formula(walked):
    rng = np.random.default_rng(0)
    n = len(walked._times)
    assert walked._channels, "the demo database has trajectory channels"
    for frame in rng.integers(0, walked.db.num_frames, 20):
        p, d, v = (rng.normal(size=(n, 3)) * 3 for _ in range(3))
        got = walked._query(int(frame), p, d, v)
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got, _reference_query(walked, int(frame), p, d, v))


def test_matched_trajectory_is_bit_identical_to_the_array_form(walked):
    assert walked._matched_channel is not None
    for frame in (0, 7, walked.db.num_frames - 1):
        np.testing.assert_array_equal(walked._matched(frame), _reference_matched(walked, frame))


def test_frame_outputs_and_coerced_inputs_are_whole_records() -> None:
    """The per-frame fast constructions (`Character.steps`' FrameOutput, `Inputs.coerce` of a dict) give
    the same records as the dataclasses' own constructors: every field set, frozen, equal."""
    import dataclasses

    import locomotion_db

    from engine.core.errors import StatematchError
    from engine.runtime.character import FrameOutput
    from engine.runtime.intent import Inputs

    out = Character(locomotion_db.build()).update(1 / 60, {"stick": (0.0, 1.0)})
    assert type(out) is FrameOutput
    assert set(vars(out)) == {f.name for f in dataclasses.fields(FrameOutput)}
    assert out.curves == {} and dataclasses.replace(out, curves={"a": 1.0}).curves == {"a": 1.0}
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.time = 1.0  # type: ignore[misc]
    given = {"stick": (0.5, 0.5), "gait": "run", "strafe": True, "facing_yaw": 0.25}
    made = Inputs.coerce(given)
    assert made == Inputs(**given) and vars(made) == vars(Inputs(**given))
    with pytest.raises(StatematchError, match="bad character input"):
        Inputs.coerce({"stick": (float("nan"), 0.0)})
    with pytest.raises(StatematchError, match="fields are"):
        Inputs.coerce({"stik": (0.0, 1.0)})
