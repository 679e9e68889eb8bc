"""The montage layer's compiled row-wise slerp agrees with `engine.core.quat.slerp`."""

from __future__ import annotations

import numpy as np

from engine.core import quat
from engine.montage import slerp as slerp_mod
from engine.montage.slerp import slerp_rows


def _pairs(n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    a = quat.normalize(rng.normal(size=(n, 4)))
    b = quat.normalize(rng.normal(size=(n, 4)))
    b[:20] = a[:20]  # parallel: the lerp branch
    b[20:40] = -a[20:40]  # the opposite sign of the same rotation: the shorter arc flips b
    b[40:60] = quat.normalize(a[40:60] + 1e-9)  # nearly parallel
    return a, b


def test_slerp_rows_matches_numpy_slerp_per_row_and_shared_weights() -> None:
    a, b = _pairs()
    t = np.random.default_rng(4).uniform(-0.2, 1.2, size=len(a))
    assert np.allclose(slerp_rows(a, b, t), quat.slerp(a, b, t), rtol=0.0, atol=1e-12)
    for u in (0.0, 0.25, 1.0):
        assert np.allclose(slerp_rows(a, b, u), quat.slerp(a, b, u), rtol=0.0, atol=1e-12)


def test_slerp_rows_degenerate_rows_and_other_shapes() -> None:
    zero = np.zeros((2, 4))
    assert np.array_equal(slerp_rows(zero, zero, 0.5), quat.slerp(zero, zero, 0.5))  # identity, not NaN
    a, b = _pairs(6)
    single = slerp_rows(a[0], b[0], 0.3)  # one quaternion: the numpy path
    assert single.shape == (4,) and np.allclose(single, quat.slerp(a[0], b[0], 0.3), atol=1e-12)
    f32 = slerp_rows(a.astype(np.float32), b.astype(np.float32), 0.5)
    assert f32.dtype == np.float64 and np.allclose(f32, quat.slerp(a.astype(np.float32), b.astype(np.float32), 0.5),
                                                   atol=1e-12)


def test_without_numba_it_is_numpy_slerp(monkeypatch) -> None:
    monkeypatch.setattr(slerp_mod, "COMPILED", False)
    a, b = _pairs(50)
    assert np.array_equal(slerp_rows(a, b, 0.4), quat.slerp(a, b, 0.4))
