"""Every tunable of the motion-matching character in one place, with reference defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from engine.core.settings_check import Rule, check_fields, choice, instance, number, point
from engine.runtime.footlock import FootLockSettings
from engine.runtime.intent import IntentSettings
from engine.runtime.trajectory import SimulationSettings
from engine.runtime.warp import WarpSettings
from engine.search.api import BACKENDS


@dataclass(frozen=True)
class CharacterSettings:
    """How a Character turns input into motion. Times in seconds, distances in metres, angles in radians."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (CHARACTER_RULES below)
        check_fields(self, CHARACTER_RULES)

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
    # s: a learned character (learned MM) whose stepper has played on this long since its last jump jumps to the
    # projector's answer at its next search (the stepper drifts); 0 = off. 1.5 s: of the limits measured, the
    # smallest worst skate against lookup's (docs/learned.md "Play-on limit"). Lookup characters ignore it.
    learned_play_on_limit_s: float = 1.5
    start_position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where the character starts (y ignored)
    start_yaw: float = 0.0  # its initial facing


# What each CharacterSettings field accepts (read off its uses in engine.runtime.character and the crowd kernels;
# conventions in engine.runtime.settings_rules, which holds the nested settings' rules).
_HALFLIFE = "s for the offset to halve; 0 snaps"
CHARACTER_RULES: dict[str, Rule] = {
    "intent": instance(IntentSettings),
    "simulation": instance(SimulationSettings),
    "foot_lock": instance(FootLockSettings),
    "warp": instance(WarpSettings),
    # the regular search grid advances by this until it is ahead of the clock: 0 would never get there
    "search_interval": number(0.0, lo_open=True, note="s between regular searches"),
    "search_backend": choice(*BACKENDS, note="the engine.search backend a character's searches use"),
    "pose_kernel": choice("auto", "numba", "numpy", note="which pose kernel runs the pose pipeline"),
    "inertialization_halflife": number(0.0, note=_HALFLIFE),
    # a spike is a falling edge through the threshold: inf never spikes (input-spike searches off)
    "velocity_change_threshold": number(0.0, lo_open=True, inf_ok=True,
                                        note="m/s² of desired-velocity change that is an input spike"),
    "rotation_change_threshold": number(0.0, lo_open=True, inf_ok=True,
                                        note="rad/s of desired-facing change that is an input spike"),
    "spike_cooldown": number(0.0, note="s between two input-spike searches"),
    # the playback rate is clamped to [1 - time_warp, 1 + time_warp]: from 1 on a clip would stop or run back
    "time_warp": number(0.0, 1.0, hi_open=True, note="fraction faster or slower a clip may play; 0 = off"),
    "time_warp_halflife": number(0.0, note=_HALFLIFE),
    "time_warp_min_speed": number(0.0, note="m/s under which a clip plays at its own rate"),
    "adjustment_position_halflife": number(0.0, note=_HALFLIFE),
    "adjustment_rotation_halflife": number(0.0, note=_HALFLIFE),
    "adjustment_turn_follow_rate": number(0.0, note="rad/s of simulated turning the character follows; 0 = off"),
    "adjustment_velocity_ratio": number(0.0, note="share of the clip's own speed the pull may add; 0 = unlimited"),
    "clamp_distance": number(0.0, inf_ok=True, note="m the character may stray from the simulation"),
    # facings differ by at most pi (they are wrapped): a larger bound is no bound
    "clamp_angle": number(0.0, math.pi, hi_text="pi", note="rad the character may turn from the simulation"),
    "learned_play_on_limit_s": number(0.0, note="s a learned character's stepper plays on before it re-projects; "
                                      "0 = off"),
    "start_position": point(3, note="where the character starts, (x, y, z) m"),
    "start_yaw": number(note="its initial facing, rad"),
}
