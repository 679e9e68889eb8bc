"""The catalogue of procedural clips: one frozen spec per name, in a stable order."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ClipSpec:
    """What one procedural clip does.

    gait: "idle" | "walk" | "run" | "crouch"; speed: top root speed (m/s); travel: direction of travel
    relative to the facing, radians about +Y (0 forward, +pi/2 left, -pi/2 right, pi back);
    turn_radius: signed radius of the root's arc (m; positive turns left, inf goes straight);
    profile: "constant" | "start" | "stop" speed over time; duration: seconds; wave: right-arm wave
    on top of the gait.
    """

    gait: str
    speed: float = 0.0
    travel: float = 0.0
    turn_radius: float = math.inf
    profile: str = "constant"
    duration: float = 4.0
    wave: bool = False


_LEFT, _RIGHT, _BACK = math.pi / 2, -math.pi / 2, math.pi

CLIP_SPECS: dict[str, ClipSpec] = {
    "idle": ClipSpec("idle", duration=6.0),
    "walk_forward_slow": ClipSpec("walk", 0.8),
    "walk_forward": ClipSpec("walk", 1.3),
    "walk_forward_fast": ClipSpec("walk", 1.7),
    "run_forward_slow": ClipSpec("run", 2.6),
    "run_forward": ClipSpec("run", 3.6),
    "walk_backward": ClipSpec("walk", 1.0, _BACK),
    "run_backward": ClipSpec("run", 2.2, _BACK),
    "walk_strafe_left": ClipSpec("walk", 0.9, _LEFT),
    "walk_strafe_right": ClipSpec("walk", 0.9, _RIGHT),
    "run_strafe_left": ClipSpec("run", 2.2, _LEFT),
    "run_strafe_right": ClipSpec("run", 2.2, _RIGHT),
    "walk_turn_left_tight": ClipSpec("walk", 1.1, turn_radius=1.2, duration=5.0),
    "walk_turn_right_tight": ClipSpec("walk", 1.1, turn_radius=-1.2, duration=5.0),
    "walk_turn_left_wide": ClipSpec("walk", 1.3, turn_radius=3.0, duration=5.0),
    "walk_turn_right_wide": ClipSpec("walk", 1.3, turn_radius=-3.0, duration=5.0),
    "run_turn_left_tight": ClipSpec("run", 3.0, turn_radius=3.0, duration=5.0),
    "run_turn_right_tight": ClipSpec("run", 3.0, turn_radius=-3.0, duration=5.0),
    "run_turn_left_wide": ClipSpec("run", 3.4, turn_radius=6.0, duration=5.0),
    "run_turn_right_wide": ClipSpec("run", 3.4, turn_radius=-6.0, duration=5.0),
    "walk_start": ClipSpec("walk", 1.3, profile="start", duration=4.0),
    "walk_stop": ClipSpec("walk", 1.3, profile="stop", duration=4.0),
    "run_start": ClipSpec("run", 3.4, profile="start", duration=4.0),
    "run_stop": ClipSpec("run", 3.4, profile="stop", duration=4.0),
    "crouch_idle": ClipSpec("crouch", duration=4.0),
    "crouch_walk": ClipSpec("crouch", 0.8),
    "wave": ClipSpec("idle", duration=4.0, wave=True),
}

CLIP_NAMES: tuple[str, ...] = tuple(CLIP_SPECS)
"""Every procedural clip name, in catalogue order."""
