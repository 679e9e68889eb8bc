"""Input → intent: dead zone, curve, camera-relative stick, strafe, gaits and AI paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.runtime.intent import (
    GaitSpeeds, Inputs, IntentSettings, compute_intent, path_velocity, stick_magnitude, wrap_angle,
)

S = IntentSettings()


def intent(inputs: Inputs, position=(0.0, 0.0, 0.0), yaw=0.0, waypoint=0, settings=S):
    return compute_intent(inputs, np.asarray(position, float), yaw, waypoint, settings)


def test_dead_zone_and_curve():
    assert stick_magnitude((0.1, 0.1), S)[2] == 0.0
    assert stick_magnitude((0.0, 1.0), S)[2] == pytest.approx(1.0)
    assert stick_magnitude((0.0, 0.6), S)[2] == pytest.approx(0.5)
    curved = IntentSettings(magnitude_exponent=2.0)
    assert stick_magnitude((0.0, 0.6), curved)[2] == pytest.approx(0.25)
    # Over-long sticks (corners of a square gate) are capped at full speed.
    assert stick_magnitude((1.0, 1.0), S)[2] == pytest.approx(1.0)


def test_stick_forward_and_camera_relative():
    v = intent(Inputs(stick=(0.0, 1.0))).velocity
    np.testing.assert_allclose(v, [0.0, 0.0, 4.0], atol=1e-12)
    # Camera turned to face +X: forward on the stick moves along +X.
    i = intent(Inputs(stick=(0.0, 1.0), camera_yaw=math.pi / 2))
    np.testing.assert_allclose(i.velocity, [4.0, 0.0, 0.0], atol=1e-12)
    assert i.facing_yaw == pytest.approx(math.pi / 2)
    # Stick right with the camera along +Z: right of +Z is -X.
    np.testing.assert_allclose(intent(Inputs(stick=(1.0, 0.0))).velocity, [-4.0, 0.0, 0.0], atol=1e-12)


def test_no_input_keeps_facing():
    i = intent(Inputs(), yaw=1.0)
    assert np.all(i.velocity == 0.0) and i.facing_yaw == pytest.approx(1.0)


def test_gaits_and_blend():
    assert intent(Inputs(stick=(0, 1), gait="walk")).velocity[2] == pytest.approx(1.75)
    assert intent(Inputs(stick=(0, 1), gait="sprint")).velocity[2] == pytest.approx(5.5)
    assert intent(Inputs(stick=(0, 1), gait=0.5)).velocity[2] == pytest.approx((1.75 + 4.0) / 2)
    with pytest.raises(StatematchError, match="unknown gait"):
        intent(Inputs(stick=(0, 1), gait="jog"))


def test_strafe_decouples_facing_and_uses_side_and_back_speeds():
    side = intent(Inputs(stick=(1.0, 0.0), strafe=True))
    assert side.facing_yaw == pytest.approx(0.0)
    np.testing.assert_allclose(side.velocity, [-3.0, 0.0, 0.0], atol=1e-12)
    back = intent(Inputs(stick=(0.0, -1.0), strafe=True, facing_yaw=0.0))
    np.testing.assert_allclose(back.velocity, [0.0, 0.0, -2.5], atol=1e-12)
    # Non-strafing backwards input turns around and runs forward at full speed.
    turn = intent(Inputs(stick=(0.0, -1.0)))
    assert abs(turn.facing_yaw) == pytest.approx(math.pi)
    assert np.linalg.norm(turn.velocity) == pytest.approx(4.0)


def test_desired_velocity_overrides_stick():
    i = intent(Inputs(stick=(0, 1), desired_velocity=(1.0, 5.0, 2.0)))
    np.testing.assert_allclose(i.velocity, [1.0, 0.0, 2.0])
    assert i.facing_yaw == pytest.approx(math.atan2(1.0, 2.0))


def test_path_advances_waypoints_and_slows_on_arrival():
    path = ((0.0, 0.0, 0.1), (0.0, 0.0, 5.0), (5.0, 0.0, 5.0))
    v, k = path_velocity((0, 0, 0), path, 0, 4.0, S)
    assert k == 1 and v[2] == pytest.approx(4.0)
    v, k = path_velocity((0.1, 0, 5.0), path, 1, 4.0, S)
    assert k == 2 and v[0] == pytest.approx(4.0)
    v, k = path_velocity((4.0, 0, 5.0), path, 2, 4.0, S)
    assert v[0] == pytest.approx(4.0 * 1.0 / S.arrival_radius)
    v, k = path_velocity((5.0, 0, 5.0), path, 2, 4.0, S)
    assert np.all(v == 0.0)
    i = intent(Inputs(path=path), position=(0, 0, 0))
    assert i.waypoint == 1


def test_coerce_from_mapping():
    assert Inputs.coerce({"stick": (0, 1)}).stick == (0, 1)
    assert Inputs.coerce(None) == Inputs()
    with pytest.raises(StatematchError, match="bad character inputs"):
        Inputs.coerce({"stik": (0, 1)})


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


def test_custom_gait_speeds():
    s = IntentSettings(gaits={"walk": GaitSpeeds(1, 1, 1), "run": GaitSpeeds(2, 2, 2), "sprint": GaitSpeeds(3, 3, 3)})
    assert intent(Inputs(stick=(0, 1), gait="run"), settings=s).velocity[2] == pytest.approx(2.0)


def test_gait_speeds_measured_from_a_database():
    import locomotion_db

    db = locomotion_db.build()
    s = IntentSettings.from_database(db)
    # The procedural clips walk at 1.5 m/s and run at 4 m/s.
    assert s.gaits["walk"].forward == pytest.approx(1.5, abs=0.1)
    assert s.gaits["run"].forward == pytest.approx(4.0, abs=0.1)
    assert s.gaits["sprint"].forward >= s.gaits["run"].forward
    assert s.gaits["walk"].side <= s.gaits["walk"].forward
