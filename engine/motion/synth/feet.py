"""Foot plans: where each foot is planted for every step, and its ankle target and rotation per frame.

Step k of a foot is planted while its phase u = phase - offset - k lies in [0, duty); it swings to
plant k+1 over [duty, 1). A plant sits beside where the root is a third into the stance (walking forward), so the
root passes over it.
During a stance the ball of the foot never moves (heel-off rotates about it), which is what keeps the
feet from sliding: the legs are then solved with IK to reach these targets exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.motion.synth.gait import RootPath, smoothstep
from engine.motion.synth.skeleton import ANKLE_HEIGHT, TOE_OFFSET

Array = npt.NDArray[np.float64]

TOE_OUT = 0.08
"""Outward yaw of each planted foot (rad)."""
HEEL_OFF = 0.45
"""Share of the stance after which the heel starts to rise."""
SWING_LIFT = 0.07
"""Share of the swing spent rising before the foot moves forward."""
SWING_LAND = 0.10
"""Share of the swing spent descending after the foot has reached its next plant horizontally."""
TOE_UP = 0.25
"""Toe-up pitch of the foot late in the swing (rad)."""


@dataclass(frozen=True)
class FootMotion:
    """Per-frame targets of one foot: ankle positions (F, 3), foot global rotations (F, 4), toe local
    rotations (F, 4) and stance flags (F,) bool."""

    ankle: Array
    rotation: Array
    toe: Array
    stance: Array


def _rot_x(angle: Array) -> Array:
    return quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), angle)


def foot_motion(path: RootPath, frame_times: Array, side: float, offset: float) -> FootMotion:
    """Targets of the foot on `side` (+1 left, -1 right) whose stride phase is shifted by `offset`."""
    p = path.params
    psi = path.at(frame_times, path.phase) - offset
    steps = np.arange(int(np.floor(psi.min())) - 1, int(np.floor(psi.max())) + 2)

    # Per step: duty (at the speed of the step) and plant time (a third into the stance).
    duty_grid = p["duty"] + p["duty1"] * path.speed
    start_t = path.time_of_phase(steps + offset)
    duty = path.at(path.time_of_phase(steps + offset + 0.3), duty_grid)
    plant_t = path.time_of_phase(steps + offset + path.at(start_t, p["plant_centre"]) * duty)
    # A foot standing at the start stays where it stands (at the end, plants past the last phase
    # clamp to the final root, which leaves the natural staggered stance of a stop).
    first = path.phase[0]
    holds = (steps + offset <= first + 1e-12) & (first < steps + offset + duty)
    plant_t = np.where(holds, path.t[0], plant_t)
    plant_root = path.at(plant_t, path.positions)
    plant_yaw = path.at(plant_t, path.yaw) + side * TOE_OUT
    width = path.at(plant_t, p["width"])
    yaw_q = quat.from_yaw(plant_yaw)
    lateral = np.stack([side * width, np.zeros_like(width), np.zeros_like(width)], -1)
    plant = plant_root + quat.rotate(quat.from_yaw(path.at(plant_t, path.yaw)), lateral)
    plant[:, 1] = ANKLE_HEIGHT
    toe_off = np.asarray(TOE_OFFSET)
    ball = plant + quat.rotate(yaw_q, toe_off)
    # Heel-off amplitude grows with speed so standing and slow steps keep the feet flat.
    lift_t = path.time_of_phase(steps + offset + duty)
    roll_at_lift = path.at(lift_t, p["toe_roll"]) * np.clip(path.at(lift_t, path.speed), 0.0, 1.0)
    lift_height = path.at(lift_t, p["lift"])

    k = np.floor(psi).astype(np.int64)
    i = k - steps[0]
    u = psi - k
    d = duty[i]
    stance = u < d

    # Stance: pitch about the planted ball of the foot, ending at the pitch the swing starts from.
    heel = smoothstep((u - HEEL_OFF * d) / ((1.0 - HEEL_OFF) * d))
    stance_pitch = heel * roll_at_lift[i]
    stance_rot = quat.mul(yaw_q[i], _rot_x(stance_pitch))
    stance_ankle = ball[i] - quat.rotate(stance_rot, toe_off)

    # Swing: from the lift-off ankle position to the next plant along an arc.
    w = np.clip((u - d) / (1.0 - d), 0.0, 1.0)
    # The foot leaves the ground vertically and comes down vertically: no sliding near the ground.
    ease = smoothstep((w - SWING_LIFT) / (1.0 - SWING_LIFT - SWING_LAND))
    lift_rot = quat.mul(yaw_q[i], _rot_x(roll_at_lift[i]))
    start = ball[i] - quat.rotate(lift_rot, toe_off)
    end = plant[i + 1]
    swing_ankle = start + (end - start) * ease[:, None]
    swing_ankle[:, 1] = start[:, 1] + (end[:, 1] - start[:, 1]) * ease + lift_height[i] * np.sin(np.pi * w)
    # The heel-off pitch is held while the foot rises (so the ball lifts straight up), then relaxes.
    swing_pitch = roll_at_lift[i] * (1.0 - smoothstep((w - SWING_LIFT) / 0.5)) - TOE_UP * np.sin(np.pi * w) ** 2 * w
    swing_yaw = plant_yaw[i] + (plant_yaw[i + 1] - plant_yaw[i]) * ease
    swing_rot = quat.mul(quat.from_yaw(swing_yaw), _rot_x(swing_pitch))

    ankle = np.where(stance[:, None], stance_ankle, swing_ankle)
    rotation = np.where(stance[:, None], stance_rot, swing_rot)
    # The toes stay flat on the ground during heel-off and relax early in the swing.
    toe_pitch = np.where(stance, -stance_pitch, -roll_at_lift[i] * (1.0 - smoothstep((w - SWING_LIFT) / 0.4)))
    return FootMotion(ankle, rotation, _rot_x(toe_pitch), stance)
