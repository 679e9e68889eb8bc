"""The learned runtime's cheaper per-search pieces equal what they replace: the exact nearest-frame
index (`engine.learned.nearest`) against a full scan, and a buffer's PlaybackData filled at once against
the constructor."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.learned.nearest import nearest_index


def _brute(features, x):
    d = ((features.astype(np.float64) - np.asarray(x, dtype=np.float64)) ** 2).sum(1)
    return int(np.flatnonzero(d == d.min())[0])  # ties: the lowest frame


def test_the_nearest_index_finds_the_full_scans_frame(demo_db):
    features = np.asarray(demo_db.features, dtype=np.float32)
    index = nearest_index(features, cells=16)
    rng = np.random.default_rng(3)
    picks = rng.choice(len(features), 200)
    for noise in (0.0, 0.1, 1.0, 5.0):  # on frames, near them, and far off (every cell's bound is loose)
        queries = features[picks] + rng.normal(0.0, noise, features[picks].shape).astype(np.float32)
        truth = [_brute(features, q) for q in queries]
        assert [index.nearest(q) for q in queries] == truth
        # a hint (the last answer, near or not) only shortens the scan
        assert [index.nearest(q, near=int(h)) for q, h in zip(queries, rng.integers(-1, len(features), 200))] == truth
        assert [index.nearest(q, near=t) for q, t in zip(queries, truth)] == truth


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 60), st.integers(1, 9), st.integers(0, 2 ** 31 - 1))
def test_the_nearest_index_gives_duplicate_frames_lowest_first(n, cells, seed):
    rng = np.random.default_rng(seed)
    features = rng.integers(-2, 3, (n, 3)).astype(np.float32)  # duplicate frames are common
    index = nearest_index(features, cells=cells)
    # (queries off the grid: two distinct frames at one distance are a tie only to round-off, which the
    # index's turn onto the principal axes may break either way; a duplicate frame is a tie exactly)
    for q in rng.normal(0.0, 2.0, (10, 3)).astype(np.float32):
        assert index.nearest(q) == _brute(features, q)
        assert index.nearest(q, near=int(rng.integers(-1, n + 1))) == _brute(features, q)


def test_a_buffers_playback_data_equals_the_constructors(random_model, demo_db):
    from engine.runtime.character import Character
    from engine.runtime.learned_source import buffer_playback
    from engine.runtime.player import PLAYBACK_CACHE_KEY, PlaybackData

    c = Character(demo_db, learned=random_model)
    for k in range(90):  # a few buffer swaps: two ranges after a jump
        c.update(1 / 60, {"stick": (np.sin(k / 9), np.cos(k / 9))})
    data = c.db._cache[PLAYBACK_CACHE_KEY]
    bounds = [tuple(int(v) for v in r) for r in data.ranges]
    fields = dict(rotations=data.rotations, positions=data.positions, angular_velocities=data.angular_velocities,
                  velocities=data.velocities, root_positions=data.root_positions, root_yaw=data.root_yaw,
                  ranges=data.ranges, fps=data.fps, roots=data.roots)
    made = PlaybackData(**fields)
    fast = buffer_playback(
        data.rotations, data.positions, data.angular_velocities, data.velocities, data.root_positions,
        data.root_yaw, data.ranges, bounds, data.fps, data.roots)
    assert set(vars(fast)) == set(vars(made))
    for name, value in vars(made).items():
        other = vars(fast)[name]
        if name == "_motion":
            assert all(np.array_equal(a, b) for a, b in zip(value, other))
        elif isinstance(value, np.ndarray):
            assert np.array_equal(value, other) and value.dtype == other.dtype, name
        else:
            assert value == other, name


def test_a_buffers_database_equals_the_constructors(random_model, demo_db):
    """The buffer's MotionDatabase, its dict filled at once (shared read-only zero columns), is the record the
    constructor makes, range_of_frame included."""
    from dataclasses import fields

    from engine.database.model import MotionDatabase
    from engine.runtime.character import Character

    c = Character(demo_db, learned=random_model)
    for k in range(600):  # until a jump's buffer: the continuation and the jump's range
        c.update(1 / 60, {"stick": (np.sin(k / 9), np.cos(k / 9))})
        if c.db.num_ranges == 2:
            break
    db = c.db
    assert db.num_ranges == 2
    made = MotionDatabase(**{f.name: getattr(db, f.name) for f in fields(MotionDatabase) if f.name != "_cache"})
    assert set(vars(db)) == set(vars(made))
    for f in fields(MotionDatabase):
        if f.name == "_cache":
            continue
        value, other = getattr(made, f.name), getattr(db, f.name)
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, other) and value.dtype == other.dtype, f.name
    ours = db.range_of_frame
    db._cache.pop("range_of_frame")
    assert np.array_equal(ours, db.range_of_frame) and ours.dtype == db.range_of_frame.dtype


def test_non_finite_features_are_a_clear_model_error_not_the_last_range(random_model, demo_db):
    """A NaN feature vector is nearer to no frame (the index answers -1); the report must say the model broke,
    not index the database's ranges with -1 (which would report its last range)."""
    import pytest

    from engine.learned.model import ModelError
    from engine.runtime.character import Character

    features = np.asarray(demo_db.features, dtype=np.float32)
    assert nearest_index(features, cells=8).nearest(np.full(features.shape[1], np.nan)) == -1
    c = Character(demo_db, learned=random_model)
    c.update(1 / 60, {"stick": (0.0, 1.0)})
    source = c._learned
    frame = len(source.x) - 1
    source._reported.pop(frame, None)
    source.x[frame] = np.nan
    with pytest.raises(ModelError, match="non-finite features"):
        source.report(frame)


def test_the_fused_per_search_kernels_give_the_numpy_steps_bits(random_model):
    """The decoder with its de-normalisation, the stepper states' de-normalisation and the projector's
    row, each one compiled call (`kernels.decode_rows_together`, `denormalised`, `project_row`), give the
    same bits as the numpy steps they replace (so the motion is the same: only the call count changed)."""
    from engine.learned.kernels import decode_rows_together, denormalised, mlp_rows, mlp_rows_together, project_row

    model, arrays = random_model, random_model.arrays
    d, width = model.num_features, int(model.stepper.packed[1][0, 1])
    rng = np.random.default_rng(11)
    states = rng.normal(0.0, 1.0, (5, 3, width)).astype(np.float32)
    x, z = states[0, :, :d].copy(), states[0, :, d:].copy()
    flat, meta = model.decompressor.packed
    plain = mlp_rows_together(np.ascontiguousarray(np.concatenate([x, z], 1)), flat, meta,
                              np.empty((3, int(meta[-1, 2])), np.float32)).astype(np.float64)
    plain *= arrays["y_std"]
    plain += arrays["y_mean"]
    assert np.array_equal(decode_rows_together(x, z, flat, meta, arrays["y_std"], arrays["y_mean"]), plain)
    xs, zs = denormalised(states, d, arrays["x_scale"], arrays["z_scale"], arrays["z_mean"])
    assert np.array_equal(xs, states[..., :d] * arrays["x_scale"])
    assert np.array_equal(zs, states[..., d:] * arrays["z_scale"] + arrays["z_mean"])
    flat, meta = model.projector.packed
    q = rng.normal(0.0, 1.0, d).astype(np.float32)
    row = np.zeros((1, d + len(model.subsets)), np.float32)
    row[0, d + 1] = 1.0
    before = row.copy()
    np.divide(q, arrays["x_scale"], out=before[0, :d])
    out = mlp_rows(before, flat, meta, np.empty((1, int(meta[-1, 2])), np.float32))[0]
    xp, zp = project_row(q, row, flat, meta, arrays["x_scale"], arrays["z_scale"], arrays["z_mean"])
    assert np.array_equal(row, before)
    assert np.array_equal(xp, out[:d] * arrays["x_scale"])
    assert np.array_equal(zp, out[d:] * arrays["z_scale"] + arrays["z_mean"])

