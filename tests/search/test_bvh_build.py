"""The compiled bvh build (engine.search.bvh_build) gives the numpy build's tree exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.search import bvh, bvh_build

pytestmark = pytest.mark.skipif(bvh_build._kd_order_compiled is None, reason="numba is not installed")


def _compiled(rows):
    return bvh_build._kd_order_compiled(np.ascontiguousarray(rows), bvh.LEAF)


@pytest.mark.parametrize("n", [0, 1, 16, 17, 33, 255, 1000, 4097])
def test_same_order_as_numpy_build(n):
    rng = np.random.default_rng(n)
    rows = rng.normal(size=(n, 7)).astype(np.float32)
    np.testing.assert_array_equal(_compiled(rows), bvh.kd_order(rows))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 600), dims=st.integers(1, 5), levels=st.integers(1, 4), seed=st.integers(0, 2**31))
def test_same_order_with_ties(n, dims, levels, seed):
    """Few distinct values (ties in the split dimension and equal spreads): the frame order breaks them."""
    rows = np.random.default_rng(seed).integers(0, levels, size=(n, dims)).astype(np.float32)
    rows[rows == 0] = -0.0  # signed zeros compare equal in both builds
    np.testing.assert_array_equal(_compiled(rows), bvh.kd_order(rows))


def test_hierarchy_uses_it_and_numpy_kernel_falls_back(monkeypatch):
    rows = np.random.default_rng(3).normal(size=(500, 4)).astype(np.float32)
    calls = []
    original = bvh_build._kd_order_compiled
    monkeypatch.setattr(bvh_build, "COMPILED_MIN_ROWS", 0)
    monkeypatch.setattr(bvh_build, "_kd_order_compiled", lambda r, leaf: calls.append(len(r)) or original(r, leaf))
    np.testing.assert_array_equal(bvh_build.kd_order(rows), bvh.kd_order(rows))
    assert calls == [500]
    monkeypatch.setenv("STATEMATCH_SEARCH_KERNEL", "numpy")
    np.testing.assert_array_equal(bvh_build.kd_order(rows), bvh.kd_order(rows))
    assert calls == [500]  # the numpy build ran


def test_small_sets_take_the_numpy_build(monkeypatch):
    """Below COMPILED_MIN_ROWS the kernel is not called (nor compiled on a first run)."""
    monkeypatch.setattr(bvh_build, "_kd_order_compiled", lambda r, leaf: pytest.fail("compiled build called"))
    rows = np.random.default_rng(4).normal(size=(bvh_build.COMPILED_MIN_ROWS - 1, 2)).astype(np.float32)
    np.testing.assert_array_equal(bvh_build.kd_order(rows), bvh.kd_order(rows))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 300), levels=st.integers(1, 6), seed=st.integers(0, 2**31))
def test_kth_smallest_is_the_sorted_value(n, levels, seed):
    rng = np.random.default_rng(seed)
    values = rng.integers(0, levels, size=n).astype(np.float32)
    k = int(rng.integers(0, n))
    assert bvh_build._kth_smallest(values.copy(), k) == np.sort(values)[k]
