"""Every tunable of the motion-matching character in one place, with reference defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from engine.runtime.footlock import FootLockSettings
from engine.runtime.intent import IntentSettings
from engine.runtime.trajectory import SimulationSettings
from engine.runtime.warp import WarpSettings


@dataclass(frozen=True)
class CharacterSettings:
    """How a Character turns input into motion. Times in seconds, distances in metres, angles in radians."""

    intent: IntentSettings = field(default_factory=IntentSettings)  # stick, gait speeds, AI path
    simulation: SimulationSettings = field(default_factory=SimulationSettings)  # trajectory springs
    foot_lock: FootLockSettings = field(default_factory=FootLockSettings)  # planted feet held by leg IK
    warp: WarpSettings = field(default_factory=WarpSettings)  # orientation / stride warping (off by default)
    search_interval: float = 0.1  # s between regular searches
    search_backend: str = "bvh"  # engine.search backend: "bvh" is the fastest exact one, "brute" the reference
    pose_kernel: str = "auto"  # pose pipeline: "numba" (compiled), "numpy" (reference), "auto" = numba if installed
    # s for a jump's pose offset (and the root's velocity offset) to halve. 0.1 s is the usual reference; on
    # the Bandai data 0.15 s keeps the largest joint acceleration after a jump lowest (0.1 s and 0.2 s: higher).
    inertialization_halflife: float = 0.15
    velocity_change_threshold: float = 50.0  # m/s² of desired-velocity change that counts as an input spike
    rotation_change_threshold: float = 50.0  # rad/s of desired-facing change that counts as an input spike
    spike_cooldown: float = 0.1  # s: at most one input-spike search per this interval
    # Time warping: the clip plays up to this fraction faster or slower so its own root motion catches up
    # with the simulation along its direction of travel (feet stay planted; 0 disables).
    time_warp: float = 0.3
    time_warp_halflife: float = 0.2  # s for the along-track gap to halve through the playback rate
    time_warp_min_speed: float = 0.3  # m/s: slower clips (idles, turns on the spot) play at their own rate
    adjustment_position_halflife: float = 0.1  # s: character position pulled toward the simulation
    adjustment_rotation_halflife: float = 0.1  # s: character facing pulled toward the simulation's
    # rad/s: while the simulated facing turns faster than this and the character lags it, the character turns at
    # least at the simulation's rate (the share its clip lacks added, never past the simulation's facing;
    # docs/quality.md "Heading and direction, sixth pass"); 0 = off
    adjustment_turn_follow_rate: float = 1.0
    adjustment_velocity_ratio: float = 0.5  # pull at most this fraction of the character's own speed (0 = unlimited)
    clamp_distance: float = 0.15  # m: the character never strays further than this from the simulation
    clamp_angle: float = math.pi / 2  # rad: nor turns further than this from its facing
    start_position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where the character starts (y ignored)
    start_yaw: float = 0.0  # its initial facing
