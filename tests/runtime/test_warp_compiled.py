"""The compiled warp agrees with the numpy reference, keeps to its bounds, and off means untouched."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from engine.eval.runner import steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.runtime.settings import CharacterSettings
from engine.runtime.warp import WarpSettings, WarpState, apply_warp, apply_warp_compiled

FLICKS = """
duration: 4.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.3, stick: [0, 1]}
  - {t: 1.2, stick: [0.9, 0.4]}
  - {t: 2.0, stick: [-0.8, 0.6]}
  - {t: 2.8, stick: [0, 0.3]}
  - {t: 4.0, stick: [0, 0.3]}
"""


@pytest.fixture(scope="module")
def demo_pose():
    from engine.viz.demo_database import demo_database

    db = demo_database(cache=False).db
    c = Character(db)
    for _ in range(40):
        out = c.update(1 / 60, {"stick": (0.3, 1.0)})
    return np.asarray(db.skeleton.parents), out, c._legs


@pytest.mark.parametrize("angle, ratio", [(0.25, 1.0), (0.0, 1.2), (-0.5, 0.8), (0.3, 1.25), (1e-5, 1.0 + 1e-5)])
def test_compiled_warp_matches_the_numpy_reference(demo_pose, angle, ratio):
    parents, out, legs = demo_pose
    state = WarpState(angle=angle, ratio=ratio)
    ref_rot, fast_rot = out.local_rotations.copy(), out.local_rotations.copy()
    ref = apply_warp(state, parents, ref_rot, out.local_positions, legs, (0.6, 0.8))
    fast = apply_warp_compiled(state, parents, fast_rot, out.local_positions, legs, (0.6, 0.8))
    if ref is None:
        assert fast is None
        np.testing.assert_array_equal(fast_rot, out.local_rotations)  # a (near) zero warp leaves the pose alone
        return
    np.testing.assert_allclose(fast, ref, atol=1e-9)
    np.testing.assert_allclose(fast_rot, ref_rot, atol=1e-9)
    assert np.max(np.abs(fast - out.global_positions)) > 1e-3  # and it did bend the pose


def _run(db, settings, kernel="auto"):
    scenario = parse_scenario(FLICKS)
    c = Character(db, settings=replace(settings, pose_kernel=kernel))
    states = []
    script = ScriptedInput(scenario)
    now = 0.0
    frames = []
    for dt in steps(scenario.duration, 60.0):
        out = c.update(float(dt), script.at(now + 0.5 * dt).inputs)
        now += dt
        states.append((c._warp.angle, c._warp.ratio))
        frames.append(out.global_positions)
    return np.array(frames), np.array(states)


def test_warp_bounds_hold_through_stick_flicks(small_db):
    warp = WarpSettings(orientation=True, stride=True, max_angle=math.radians(20.0), max_stride_ratio=1.15)
    _, states = _run(small_db, replace(CharacterSettings(), warp=warp))
    assert np.all(np.abs(states[:, 0]) <= warp.max_angle + 1e-12)
    assert np.all((states[:, 1] >= 1 / warp.max_stride_ratio - 1e-12) & (states[:, 1] <= warp.max_stride_ratio + 1e-12))
    assert np.max(np.abs(states[:, 0])) > 0.5 * warp.max_angle  # the flicks did ask for a bend


def test_warp_off_is_bit_identical_to_no_warping(small_db):
    plain, _ = _run(small_db, CharacterSettings())
    # Every other warp knob moved, both warps off: nothing may change.
    knobs = WarpSettings(orientation=False, stride=False, max_angle=1.0, max_stride_ratio=2.0, min_speed=0.0)
    off, states = _run(small_db, replace(CharacterSettings(), warp=knobs))
    np.testing.assert_array_equal(off, plain)
    assert np.all(states == (0.0, 1.0))


def test_the_numpy_pose_kernel_warps_alike(small_db):
    warp = WarpSettings(orientation=True, stride=True)
    settings = replace(CharacterSettings(), warp=warp)
    fast, _ = _run(small_db, settings, "auto")
    ref, _ = _run(small_db, settings, "numpy")
    np.testing.assert_allclose(fast, ref, atol=1e-6)


@pytest.mark.parametrize("warp", [apply_warp, apply_warp_compiled])
def test_orientation_turns_hips_that_hang_under_a_ground_root(warp):
    """Bandai's rig: a ground-level root joint with the hips as its child. The hips (the legs' parent)
    turn, the spine keeps its world rotation; turning the root instead would cancel out."""
    from engine.core import quat
    from engine.motion.kinematics import forward_kinematics
    from engine.runtime.footlock import Leg

    parents = np.array([-1, 0, 1, 1, 3, 4, 1, 6, 7])  # root, hips, spine, left leg x3, right leg x3
    offsets = np.array([[0, 0, 0], [0, 0.9, 0], [0, 0.2, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0],
                        [-0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0]], dtype=np.float64)
    rot = quat.identity((9,))
    rot[0] = quat.from_yaw(np.array(0.7))  # the character's facing sits on the root
    rot[1] = quat.from_axis_angle([1.0, 0, 0], 0.1)
    legs = (Leg(3, 4, 5).with_below(parents), Leg(6, 7, 8).with_below(parents))
    before = rot.copy()
    g_before, p_before = forward_kinematics(parents, before, offsets)
    warped = warp(WarpState(angle=0.3), parents, rot, offsets, legs, (0.0, 1.0))
    g_after, p_after = forward_kinematics(parents, rot, offsets)
    np.testing.assert_allclose(warped, p_after, atol=1e-9)
    turn = quat.mul(g_after[1], quat.inv(g_before[1]))  # the hips' world change: 0.3 rad about +Y
    np.testing.assert_allclose(np.abs(quat.dot(turn, quat.from_yaw(np.array(0.3)))), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.abs(quat.dot(g_after[2], g_before[2])), 1.0, atol=1e-9)  # spine kept
    assert np.linalg.norm(p_after[5] - p_before[5]) > 0.02  # the feet swing round with the hips
