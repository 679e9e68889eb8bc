"""The compiled FK of montage frames (engine.runtime.fk_kernel) equals the numpy per-level FK."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.runtime import fk_kernel
from engine.runtime.pose import forward_kinematics_levels, kinematic_levels


def _skeleton(rng, joints):
    parents = np.array([-1] + [int(rng.integers(0, j)) for j in range(1, joints)], dtype=np.int64)
    rot = quat.normalize(rng.normal(size=(joints, 4))).astype(np.float32).astype(np.float64)  # unit to ~1e-7, as stored
    pos = rng.normal(size=(joints, 3))
    return parents, rot, pos


@pytest.mark.parametrize("seed", range(5))
def test_same_positions_as_numpy_fk(seed):
    rng = np.random.default_rng(seed)
    parents, rot, pos = _skeleton(rng, 60)
    parents[7] = -1  # a second root
    levels = kinematic_levels(parents)
    got = fk_kernel.forward_kinematics(parents, levels, rot, pos)
    np.testing.assert_allclose(got, forward_kinematics_levels(levels, rot, pos), rtol=0, atol=1e-12)


def test_numpy_fk_without_parent_order():
    parents = np.array([1, -1, 1], dtype=np.int64)  # the root after its child: the compiled loop cannot run
    assert not fk_kernel.parents_first(parents)
    rng = np.random.default_rng(9)
    rot, pos = quat.normalize(rng.normal(size=(3, 4))), rng.normal(size=(3, 3))
    levels = kinematic_levels(parents)
    np.testing.assert_array_equal(fk_kernel.forward_kinematics(None, levels, rot, pos),
                                  forward_kinematics_levels(levels, rot, pos))
