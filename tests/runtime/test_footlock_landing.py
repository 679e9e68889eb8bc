"""Foot locks from the output's own kinematics: an early landing is caught, a heel-off rolls over the toe."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.motion.kinematics import forward_kinematics
from engine.runtime.footlock import FootLockSettings, FootLockState, Leg, lock_feet

DT = 1 / 30
PARENTS = np.array([-1, 0, 1, 2, 3])  # hips, upper leg, lower leg, foot (ankle), toe
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0], [0, -0.05, 0.12]])


def _rotations(foot_pitch: float = 0.0):
    rot = quat.identity((5,))
    rot[1] = quat.from_axis_angle([1.0, 0, 0], -0.5)
    rot[2] = quat.from_axis_angle([1.0, 0, 0], 1.0)
    rot[3] = quat.from_axis_angle([1.0, 0, 0], foot_pitch)
    return rot


def _pose(hips, foot_pitch: float = 0.0):
    offsets = OFFSETS.copy()
    offsets[0] = hips
    rot = _rotations(foot_pitch)
    _, g = forward_kinematics(PARENTS, rot, offsets)
    return rot, g


LEG = (Leg(1, 2, 3).with_below(PARENTS),)
ANKLE_Y = _pose([0.0, 0.9, 0.0])[1][3][1]  # the ankle's height with the hips at 0.9 m


def _early_landing(settings: FootLockSettings) -> tuple[float, list[bool]]:
    """The whole body glides forward and down: the foot comes within reach of the ground at 1.8 m/s and
    slows by 5 % a frame, staying above `kinematic_speed` for the whole landing, while the database's
    label has not started yet (contact False). Returns how far the shown ankle travels over the ground
    once down, and whether it was locked each frame."""
    state = FootLockState.empty(1)
    planted = np.array([ANKLE_Y])
    z, y, speed = 0.0, 1.0, 2.5
    shown, locked = [], []
    for frame in range(12):
        if frame >= 2:  # down: at the planted height from here on, still gliding
            y = 0.9
            speed = 1.8 * 0.95 ** (frame - 2)
        z += speed * DT
        rot, g = _pose([0.0, y, z])
        _, pos, state = lock_feet(state, LEG, np.array([False]), PARENTS, rot, g, DT, settings,
                                  planted=planted, ground_y=0.0)
        if frame >= 2:
            shown.append(pos[3].copy())
            locked.append(bool(state.locked[0]))
    shown = np.array(shown)
    travel = float(np.sum(np.hypot(np.diff(shown[:, 0]), np.diff(shown[:, 2]))))
    return travel, locked


def test_a_foot_that_lands_early_and_still_glides_is_caught():
    travel_on, locked_on = _early_landing(FootLockSettings(engage_halflife=0.0, engage_decel=0.0))
    travel_off, locked_off = _early_landing(FootLockSettings(kinematic_slowing=False, engage_halflife=0.0, engage_decel=0.0))
    # The animated foot glides ~0.4 m while down, never slower than kinematic_speed (0.8 m/s) and
    # without a label: only a lock that engages on "low and slowing" holds it.
    assert not any(locked_off)
    assert travel_off > 0.3
    # Coming down (0.1 m in that frame) it moves faster than engage_speed on its first low frame; from
    # the next one on it is locked and holds still.
    assert not locked_on[0] and all(locked_on[1:])
    assert travel_on < 0.08, travel_on  # one frame's glide, against the whole of it without the lock


def test_a_foot_landing_faster_than_engage_speed_is_not_stopped_dead():
    # The same landing at 1.8 m/s, but with engage_speed below it: no lock until the foot slows under 1.5.
    travel, locked = _early_landing(FootLockSettings(engage_speed=1.5))
    assert not any(locked[:3]) and all(locked[4:])
    assert travel > 0.05


def test_a_caught_foot_glides_to_rest_within_its_halflife():
    stopped, _ = _early_landing(FootLockSettings(engage_halflife=0.0, engage_decel=0.0))
    glided, locked = _early_landing(FootLockSettings(engage_halflife=0.02, engage_decel=0.0))
    assert all(locked[1:])
    # ~1.7 m/s halving every 0.02 s: about 5 cm more than stopping dead, far less than no lock (0.4 m).
    assert stopped + 0.02 < glided < stopped + 0.08, (stopped, glided)


def _heel_off(settings: FootLockSettings) -> np.ndarray:
    """A labelled contact during which the animation pitches the foot about its ankle (the heel rising
    3 cm above its planted height): returns the shown toe's positions (N, 3)."""
    state = FootLockState.empty(1)
    planted = np.array([ANKLE_Y - 0.03])  # the ankle already 3 cm up: the toe is the pivot
    toes = []
    for pitch in np.linspace(0.0, 0.5, 10):
        rot, g = _pose([0.0, 0.9, 0.0], foot_pitch=float(pitch))
        _, pos, state = lock_feet(state, LEG, np.array([True]), PARENTS, rot, g, DT, settings,
                                  planted=planted, ground_y=0.0)
        toes.append(pos[4].copy())
    return np.array(toes)


def test_a_locked_foot_rolls_over_its_toe_at_heel_off():
    on = _heel_off(FootLockSettings())
    off = _heel_off(FootLockSettings(toe_pivot=False))
    drift = lambda toes: float(np.max(np.hypot(toes[:, 0] - toes[0, 0], toes[:, 2] - toes[0, 2])))  # noqa: E731
    assert drift(off) > 0.01  # the ankle held: the pitching foot pushes its toe across the ground
    assert drift(on) < 1e-3, drift(on)


@pytest.mark.parametrize("lift", [0.0, 0.01, 0.02])
def test_the_pivot_stays_on_the_ankle_while_the_heel_is_down(lift):
    """With the ankle at (or near) its planted height the lock still holds the ankle where it landed,
    and the share moved to the toe grows with the heel's lift."""
    state = FootLockState.empty(1)
    planted = np.array([ANKLE_Y - lift])
    ankles = []
    for pitch in np.linspace(0.0, 0.3, 6):
        rot, g = _pose([0.0, 0.9, 0.0], foot_pitch=float(pitch))
        _, pos, state = lock_feet(state, LEG, np.array([True]), PARENTS, rot, g, DT, FootLockSettings(),
                                  planted=planted, ground_y=0.0)
        ankles.append(pos[3].copy())
    moved = float(np.hypot(ankles[-1][0] - ankles[0][0], ankles[-1][2] - ankles[0][2]))
    if lift == 0.0:
        assert moved < 1e-6
    else:
        assert moved > 1e-3


def test_toe_contacts_catch_a_toe_first_landing_only_when_asked():
    """A foot that comes down toes first (ankle still high) is held by a toe contact, not by the ankle's."""
    state_on, state_off = FootLockState.empty(1), FootLockState.empty(1)
    planted, toe_planted = np.array([ANKLE_Y - 0.1]), None
    on = FootLockSettings(kinematic_toe=True, engage_halflife=0.0, engage_decel=0.0)
    off = FootLockSettings(engage_halflife=0.0, engage_decel=0.0)
    locked_on, locked_off = [], []
    for frame in range(6):
        rot, g = _pose([0.0, 0.9, 0.3 * frame * DT], foot_pitch=0.3)  # pitched down, creeping 0.3 m/s
        if toe_planted is None:
            toe_planted = np.array([g[4][1]])  # the toe at its planted height, the ankle 10 cm above its own
        _, _, state_on = lock_feet(state_on, LEG, np.array([False]), PARENTS, rot, g, DT, on,
                                   planted=planted, ground_y=0.0, toe_planted=toe_planted)
        _, _, state_off = lock_feet(state_off, LEG, np.array([False]), PARENTS, rot, g, DT, off,
                                    planted=planted, ground_y=0.0, toe_planted=toe_planted)
        locked_on.append(bool(state_on.locked[0]))
        locked_off.append(bool(state_off.locked[0]))
    assert not any(locked_off)
    assert all(locked_on[1:])
