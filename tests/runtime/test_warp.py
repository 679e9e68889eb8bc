"""Orientation and stride warping: bounded, off by default, and they bend the pose the way asked."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from engine.core import quat
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.runtime.settings import CharacterSettings
from engine.runtime.warp import WarpSettings, WarpState, apply_warp, step_warp, warp_targets

DIAGONAL = """
duration: 3.0
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.3, stick: [0.35, 0.6]}
  - {t: 3.0, stick: [0.35, 0.6]}
"""


def test_targets_are_bounded_and_off_by_default():
    on = WarpSettings(orientation=True, stride=True, max_angle=0.3, max_stride_ratio=1.2)
    angle, ratio = warp_targets((0.0, 1.0), (1.0, 0.0), on)  # 90 degrees off, same speed
    assert math.isclose(angle, 0.3) and math.isclose(ratio, 1.0)
    angle, ratio = warp_targets((0.0, 1.0), (0.0, 3.0), on)  # three times as fast
    assert angle == 0.0 and math.isclose(ratio, 1.2)
    assert warp_targets((0.0, 1.0), (0.0, 0.2), on) == (0.0, 1.0)  # below min_speed: no warp
    assert warp_targets((0.0, 1.0), (1.0, 0.0), WarpSettings()) == (0.0, 1.0)  # off by default
    eased = step_warp(WarpState(), (0.3, 1.2), on, 1 / 60)
    assert 0.0 < eased.angle < 0.3 and 1.0 < eased.ratio < 1.2


def test_orientation_turns_the_hips_and_keeps_the_upper_body():
    from engine.viz.demo_database import demo_database

    db = demo_database(cache=False).db  # a humanoid with a spine above the hips
    c = Character(db)
    out = c.update(1 / 60, {"stick": (0, 1)})
    parents = np.asarray(db.skeleton.parents)
    rot, pos = out.local_rotations.copy(), out.local_positions.copy()
    before = rot.copy()
    warped = apply_warp(WarpState(angle=0.25), parents, rot, pos, c._legs, (0.0, 1.0))
    assert warped is not None
    root = int(np.flatnonzero(parents < 0)[0])
    turned = quat.yaw(rot[root][None])[0] - quat.yaw(before[root][None])[0]
    assert math.isclose((turned + math.pi) % (2 * math.pi) - math.pi, 0.25, abs_tol=1e-3)
    from engine.motion.kinematics import forward_kinematics

    g_before, _ = forward_kinematics(parents, before[None], pos[None])
    g_after, _ = forward_kinematics(parents, rot[None], pos[None])
    spine = [int(j) for j in np.flatnonzero(parents == root) if int(j) not in {leg.upper for leg in c._legs}]
    assert spine and np.allclose(np.abs(np.sum(g_before[0, spine] * g_after[0, spine], axis=-1)), 1.0, atol=1e-6)
    assert apply_warp(WarpState(), parents, rot, pos, c._legs, (0.0, 1.0)) is None


def test_warping_is_off_able_and_changes_the_output_when_on(small_db):
    scenario = parse_scenario(DIAGONAL)
    dts = steps(scenario.duration, 60.0)
    off = run_scenario(Character(small_db), ScriptedInput(scenario), dts, small_db)
    warp = WarpSettings(orientation=True, stride=True)
    on = run_scenario(Character(small_db, settings=replace(CharacterSettings(), warp=warp)),
                      ScriptedInput(scenario), dts, small_db)
    a, b = np.asarray(off.global_positions), np.asarray(on.global_positions)
    assert a.shape == b.shape and np.all(np.isfinite(b))
    assert not np.allclose(a, b)  # the warp bent some frames
    assert np.max(np.linalg.norm(a - b, axis=-1)) < 0.6  # bounded: a bend, not a different motion
