"""The foot lock's packed per-leg state and the cached arguments of its compiled loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, lock_feet

PARENTS = np.array([-1, 0, 1, 2, 3])  # hips, upper, lower, foot, toe
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])
LEGS = (Leg(1, 2, 3).with_below(PARENTS),)


def _pose(forward: float):
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    pos = OFFSETS.copy()
    pos[0] = OFFSETS[0] + np.array([0.0, 0.0, forward])
    return rot, forward_kinematics(PARENTS, rot, pos)[1]


def test_empty_state_starts_unlocked_and_unknown_and_its_fields_are_views():
    state = FootLockState.empty(2)
    assert not state.locked.any()
    assert np.isnan(state.previous).all() and np.isnan(state.previous_heading).all()
    assert np.isnan(state.previous_toe).all() and np.isinf(state.previous_speed).all()
    assert not state.position.any() and not state.glide.any() and not state.toe.any()
    state.position[1, 2] = 4.0  # a named field writes through to the packed array the loop reads
    assert state.data[1, 1 + 2] == 4.0
    copy = state.copy()
    copy.position[1, 2] = 5.0
    assert state.position[1, 2] == 4.0


def test_each_settings_object_gets_its_own_parameters_when_calls_alternate():
    # A foot that lands at 3 m/s: with engage_speed 5 it locks at once, with the default 2.5 it does not.
    # Two states run side by side with two settings objects (same legs, same dt): the cached arguments
    # of the compiled loop must follow the settings passed in each call.
    eager, default = replace(FootLockSettings(), engage_speed=5.0), FootLockSettings()
    states = {"eager": FootLockState.empty(1), "default": FootLockState.empty(1)}
    settings = {"eager": eager, "default": default}
    for step, contact in ((0, False), (1, True)):
        rot, g = _pose(0.05 * step)
        for name in ("eager", "default"):
            _, _, states[name] = lock_feet(states[name], LEGS, np.array([contact]), PARENTS, rot, g, 1 / 60,
                                           settings[name])
    assert states["eager"].locked[0]
    assert not states["default"].locked[0]
