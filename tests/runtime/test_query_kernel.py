"""The compiled search query (`engine.runtime.query_kernel`) equals `Character._query`'s numpy form bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import locomotion_db
from engine.runtime.character import Character
from engine.runtime.query_kernel import NUMBA
from engine.runtime.settings import CharacterSettings


@pytest.mark.skipif(not NUMBA, reason="numba is not installed")
def test_compiled_query_is_the_numpy_query_bit_for_bit() -> None:
    db = locomotion_db.build()
    compiled = Character(db, settings=CharacterSettings(pose_kernel="numba"))
    plain = Character(db, settings=CharacterSettings(pose_kernel="numpy"))
    assert compiled._compiled_query and not plain._compiled_query
    rng = np.random.default_rng(7)
    samples = len(compiled._future_times)
    for _ in range(200):
        frame = int(rng.integers(db.num_frames))
        yaw = float(rng.uniform(-4.0, 4.0))
        root = np.array([rng.normal() * 50.0, rng.normal(), rng.normal() * 50.0])
        pos, dirs, vels = (rng.normal(size=(samples, 3)) * scale for scale in (30.0, 1.0, 4.0))
        for c in (compiled, plain):
            c.root_yaw, c.root_position = yaw, root
        got = compiled._query(frame, pos, dirs, vels)
        want = plain._query(frame, pos, dirs, vels)
        assert got.dtype == want.dtype == np.float32
        assert np.array_equal(got, want)


@pytest.mark.skipif(not NUMBA, reason="numba is not installed")
def test_compiled_matched_trajectory_is_the_python_one_bit_for_bit() -> None:
    db = locomotion_db.build()
    compiled = Character(db, settings=CharacterSettings(pose_kernel="numba"))
    plain = Character(db, settings=CharacterSettings(pose_kernel="numpy"))
    rng = np.random.default_rng(8)
    for _ in range(200):
        frame = int(rng.integers(db.num_frames))
        yaw = float(rng.uniform(-4.0, 4.0))
        root = np.array([rng.normal() * 50.0, rng.normal(), rng.normal() * 50.0])
        for c in (compiled, plain):
            c.root_yaw, c.root_position = yaw, root
        got, want = compiled._matched(frame), plain._matched(frame)
        assert got.shape == want.shape and np.array_equal(got, want)
