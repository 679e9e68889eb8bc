"""What each field of the runtime's settings accepts, read off what the code does with it.

The settings classes (`IntentSettings`, `GaitSpeeds`, `SimulationSettings`, `WarpSettings`, `FootLockSettings`;
`CharacterSettings` keeps its own block in engine.runtime.settings) call `check_fields(self, RULES)` in their
`__post_init__`, so a bad value fails when the settings are made, with the field named, never frames later
as a NaN pose or a hang. Conventions behind the ranges:

- a halflife is >= 0 and finite (0 snaps: engine.core.spring keeps it finite; a negative one makes a spring
  grow without bound);
- a threshold where "never" makes sense may be +inf; NaN is never accepted (every comparison with it is false,
  which silently switches a feature off);
- "0 = off" fields say so in their note.
"""

from __future__ import annotations

import math

from engine.core.settings_check import Rule, custom, flag, number

_HALFLIFE = "s for the offset to halve; 0 snaps"

GAIT_SPEEDS: dict[str, Rule] = {
    "forward": number(0.0, note="top speed moving forward, m/s"),
    "side": number(0.0, note="top speed moving sideways, m/s"),
    "back": number(0.0, note="top speed moving backward, m/s"),
}


def _gaits(value: object) -> str | None:
    from engine.runtime.intent import GAITS, GaitSpeeds

    expected = f"a mapping of gait names to GaitSpeeds with at least {', '.join(GAITS)}"
    if not hasattr(value, "keys") or not hasattr(value, "__getitem__"):
        return expected
    names = list(value.keys())
    if any(not isinstance(n, str) for n in names) or any(g not in names for g in GAITS):
        return expected  # a gait number (0..2) blends walk, run and sprint: all three must be there
    if any(not isinstance(value[n], GaitSpeeds) for n in names):
        return expected
    return None


INTENT: dict[str, Rule] = {
    # stick_magnitude divides by 1 - dead_zone: 1 would divide by zero, more would turn the stick round
    "dead_zone": number(0.0, 1.0, hi_open=True, note="stick magnitudes below this count as zero"),
    "magnitude_exponent": number(0.0, lo_open=True, note="response curve m ** exponent, 1 = linear"),
    "gaits": custom(_gaits, "a mapping of gait names to GaitSpeeds with at least walk, run, sprint",
                    note="speeds per gait name"),
    # checked against `gaits` in IntentSettings.__post_init__ (it depends on another field)
    "default_gait": custom(lambda v: None if isinstance(v, str) else "a gait name (a string)",
                           "a gait name (a string)", note="the gait used when the input names none"),
    "waypoint_radius": number(0.0, note="m: an AI path advances to its next waypoint inside this distance"),
    "arrival_radius": number(0.0, note="m: the AI slows down inside this distance of its last waypoint"),
    "arrival_stop": number(0.0, note="m: the AI stops this close to its last waypoint"),
}

SIMULATION: dict[str, Rule] = {
    "velocity_halflife": number(0.0, note=_HALFLIFE),
    "rotation_halflife": number(0.0, note=_HALFLIFE),
    # past trajectory samples reach back this far; 0 keeps only the newest samples
    "history_seconds": number(0.0, note="s of past simulation kept for past trajectory samples"),
}

WARP: dict[str, Rule] = {
    "orientation": flag(),
    # the hips turn at most this far; past pi the bound no longer bounds anything (angles wrap)
    "max_angle": number(0.0, math.pi, hi_text="pi", note="rad the hips may turn from the clip's direction"),
    # strides scale within [1 / ratio, ratio]: below 1 the bounds cross (warp_targets used max(ratio, 1))
    "max_stride_ratio": number(1.0, note="strides scale within [1 / this, this]; 1 = no stride change"),
    "stride": flag(),
    "min_speed": number(0.0, note="m/s below which nothing is warped"),
    "halflife": number(0.0, note=_HALFLIFE),
    "match": flag(),
}

FOOT_LOCK: dict[str, Rule] = {
    "enabled": flag(),
    # a lock this far (m) from the animated foot lets go; 0 would let every lock go at once; inf never
    "unlock_distance": number(0.0, lo_open=True, inf_ok=True, note="m a lock may trail before it lets go"),
    "release_halflife": number(0.0, note=_HALFLIFE),
    # the share of the leg's length where the soft IK starts; 1 = no soft reach (more is the same as 1)
    "soft_reach": number(0.0, 1.0, lo_open=True, note="share of the leg's length where soft IK starts"),
    "hold_heading": flag(),
    # twist past pi cannot happen (the twist is wrapped), so larger bounds mean nothing
    "max_twist": number(0.0, math.pi, hi_text="pi", note="rad a held heading may lag the animated one"),
    "engage_speed": number(0.0, inf_ok=True, note="m/s under which a landing foot locks (inf: any speed)"),
    "engage_halflife": number(0.0, note="s of a moving lock's glide to rest; 0 stops it at once"),
    "engage_decel": number(0.0, note="m/s² of a moving lock's glide to rest; 0 = use engage_halflife"),
    "release_accel": number(0.0, note="m/s² bound on a release's start; 0 = off"),
    "relock_distance": number(0.0, lo_open=True, inf_ok=True,
                              note="m a foot let go for distance must come back within before it locks again"),
    "release_moving": flag(),
    "follow_height": flag(),
    "kinematic_contact": flag(),
    "kinematic_height": number(0.0, note="m above its planted height a foot still counts as planted"),
    "kinematic_speed": number(0.0, inf_ok=True, note="m/s under which a low foot counts as planted"),
    "toe_pivot": flag(),
    "pivot_lift": number(0.0, note="m of ankle lift over which the pivot passes to the toe; 0 = ankle only"),
    "kinematic_toe": flag(),
    "kinematic_slowing": flag(),
    "swing_lift_halflife": number(0.0, note="s for a swing foot's height offsets to halve; 0 = off"),
}

__all__ = ["FOOT_LOCK", "GAIT_SPEEDS", "INTENT", "SIMULATION", "WARP"]
