"""Foot locking: keep a foot where it landed while the data says it is in contact, by two-bone leg IK.

Blends between clips (inertialization) and the pull toward the simulation move the whole body, so a
planted foot would slide. While a foot is in contact its place on the ground is held (the lock; its
height follows the animation); the leg's upper and lower bones are turned so the ankle reaches it and
the foot keeps its animated orientation (and, optionally, its heading). A lock holds for the whole
contact: out of reach, a soft-reach IK lets the foot trail rather than snap the knee; only a lock left
`unlock_distance` behind lets go early, and returns to the animated foot before it is locked again. When
contact ends (or then) the remaining offset decays with a critically damped spring, so releasing is smooth.
One function per frame, arrays in world space."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core.settings_check import check_fields as _check_fields
from engine.core.spring import decay_spring_step, spring_rate
from engine.runtime import settings_rules as _rules
from engine.runtime.scalar import COMPILED  # noqa: F401 - re-exported: whether the kernels below are compiled
from engine.runtime.scalar import (
    acos_clamped as _acos, axis_angle as _axis_angle, cross as _cross, dot as _dot, jit as _jit, norm as _norm,
    qinv as _qinv, qmul as _qmul, qrot as _qrot, sub as _sub, unit as _unit,
)

FloatArray = npt.NDArray[np.float64]

# Above this pitch (at toe-off) a foot keeps its last heading: its ankle-to-toe vector's short ground share then
# swings by radians a frame, and a release handed that swing to the heading spring (the toes spun round the ankle).
TOE_HEADING_MAX_PITCH_DEG = 60.0
TOE_HEADING_MIN_GROUND_SHARE = 0.5  # cos(TOE_HEADING_MAX_PITCH_DEG), written exact (math.cos gives 0.5 + 1 ulp)


@dataclass(frozen=True)
class FootLockSettings:
    """Tunables of foot locking."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.runtime.settings_rules)
        _check_fields(self, _rules.FOOT_LOCK)

    enabled: bool = True  # hold planted feet in place with leg IK (off: no leg IK at all, swing lift included)
    # A planted foot holds until its contact ends: letting go mid-contact springs it back across the
    # ground, the worst skate there is. Only a lock this far (m) from the animated foot lets go (a jump
    # to another stride or a teleport), to be planted again where the animation has it.
    unlock_distance: float = 0.75
    # s: how fast a released foot returns to its animated position. Leaving at the lock's velocity
    # (release_moving), a slower return costs little skate and lowers the joint-acceleration p99: on Bandai
    # (14 scenarios, fixed steps, engage_speed 2.0) 0.1 / 0.15 / 0.2 / 0.25 s give acc p99 1.30 / 1.24 /
    # 1.22 / 1.21 x raw for skate 0.97 / 0.97 / 1.00 / 1.05 x raw (LaFAN1: 1.02 / 0.97 / 0.94 / 0.93 for
    # 0.74 / 0.70 / 0.75 / 0.86).
    release_halflife: float = 0.2
    # Share of the leg's length from which the IK eases the knee toward full extension (soft IK): a lock
    # the body has moved out of reach pulls the foot after it instead of snapping the knee straight.
    soft_reach: float = 0.93
    # Hold a planted foot's heading too (ankle-to-toe direction on the ground), so blends and the turn
    # toward the simulation do not swing the toes round the locked ankle; past max_twist rad from the
    # animated heading the held heading turns along (the foot pivots on its ankle, it is not let go). The heading
    # is read only while the foot is pitched under 60° (a toe-off's short ground vector keeps the last one).
    hold_heading: bool = True
    max_twist: float = math.pi / 4
    # m/s: a foot that lands (or is blended) faster than this is not locked until it slows down, so the
    # lock never stops a moving foot dead in one frame (a pop right after jumps into a planted frame).
    # 2.5 with release_halflife 0.2 (Bandai, 14 scenarios, fixed steps): skate 1.00 -> 0.77 x raw, skid
    # 2.57 -> 2.37 m/s, acc p99 1.22 -> 1.22 against 2.0; 3.0 skates less still but raises the acc p99 (1.26).
    engage_speed: float = 2.5
    # s: a foot locked while still moving comes to rest with this halflife (the lock glides on along the
    # foot's ground velocity) rather than stopping dead in one frame; 0 stops it at once. On Bandai (14
    # scenarios) 0.02 s lowers the joint-acceleration p99 ratio 1.34 -> 1.28 for skate 8.7 -> 12.1 cm/s
    # (raw 12.5); 0.04 s skates more than the foot lock did before kinematic catching. Used only where
    # `engage_decel` is 0.
    engage_halflife: float = 0.02
    # m/s²: a foot locked while still moving slows at this constant deceleration until it rests, instead of
    # with `engage_halflife` (0: the halflife). The exponential glide's first frames decelerate at ~35 x the
    # foot's speed (87 m/s² at 2.5 m/s, against raw clip p99s of 17-63 m/s²); a bounded deceleration keeps
    # the catch under them. Bandai / LaFAN1 (14 scenarios, fixed steps, same clips): acc p99 ratio 1.184 ->
    # 1.169 / 1.039 -> 1.009, skate 0.80 -> 0.90 / 1.08 -> 1.07 x raw, skid 2.62 -> 2.64 / 0.537 -> 0.529 m/s
    # (20: LaFAN1's skid above raw; 30: Bandai's p99 higher). docs/quality.md, fifth pass.
    engage_decel: float = 25.0
    # m/s²: a released foot's return to the animation starts at no more than this acceleration: the return
    # spring of a release whose offset (the lock left behind the animated foot, up to `unlock_distance`: a
    # median 0.2 m on Bandai, mostly after jumps during the contact) and velocity would start it faster is
    # slowed for that release (its rate lowered so y (2|v| + y|x|) <= this); small releases keep
    # `release_halflife`. With `relock_distance` 0.05, Bandai / LaFAN1 (14 scenarios, fixed steps, same clips)
    # 0 / 25 / 30 / 35 give acc p99 ratio 1.158 / 1.132 / 1.134 / 1.137 and 0.976 / 0.969 / 0.972 / -, skid p95
    # 2.81 / 2.93 / 2.83 / 2.82 and 0.548 / 0.599 (over raw, 0.554) / 0.543 / - m/s. 0: off. docs/quality.md,
    # seventh pass.
    release_accel: float = 30.0
    # m: a foot let go for being `unlock_distance` behind while its contact holds returns toward the animated
    # foot and is not locked again until its release offset is within this (then it plants where it is shown);
    # inf: locked again at once where shown, it was let go again in the same frame, every frame, and hovered
    # behind with the leg at full reach (a7db436). Bandai (release_accel 25): 0.05 / 0.2 / 0.75 give acc p99
    # 1.132 / 1.130 / 1.129, skate 11.51 / 11.52 / 11.69 cm/s; 0.75 re-plants a foot up to that far behind.
    relock_distance: float = 0.05
    # A foot lets go of its lock at the lock's own velocity (the toe pivot rolling the ankle, the followed
    # height rising at heel-off) and eases into the animation from there; off, it leaves from rest: its
    # velocity stops dead the frame it is released, then springs after the animated foot.
    release_moving: bool = True
    # A planted foot's height follows the animation (heel-off lifts the ankle while the toes stay down);
    # only its place on the ground is held. Off, the ankle's height is held too (the leg over-stretches).
    follow_height: bool = True
    # Contacts from the output's own kinematics as well as the database's labels: a foot whose shown ankle
    # is within `kinematic_height` m of its planted height (the database's median ankle height over its
    # contact frames) and moves slower than `kinematic_speed` m/s over the ground counts as planted, so a
    # foot that lands before its label starts (after a jump resets a swing) is caught. Off: labels only.
    kinematic_contact: bool = True
    kinematic_height: float = 0.03
    kinematic_speed: float = 0.8
    # A locked foot rolls onto its toes when the animation lifts its heel: the toe stays where it is and
    # the ankle moves about it (an ankle held in place would push the toes across the ground at heel-off).
    # The pivot passes from the ankle to the toe as the shown ankle rises `pivot_lift` m above its planted
    # height. Needs the planted heights (a Character has them); off: the ankle is the only pivot.
    toe_pivot: bool = True
    pivot_lift: float = 0.02
    # Kinematic contacts from the toe too (within `kinematic_height` of its planted height and slow): a foot
    # that lands on its toes is caught before its heel comes down. Off by default: on Bandai and LaFAN1 it
    # moved skate little either way and raised the joint-acceleration p99 (locks on brushing toes).
    kinematic_toe: bool = False
    # A low foot that is still slowing down (slower than last frame) counts as landing even above
    # `kinematic_speed` (it locks once under `engage_speed`): a foot that lands early, still gliding, is
    # caught instead of skidding until its label starts. A kinematic lock holds while the foot stays low.
    kinematic_slowing: bool = True
    # s: through a jump's blend each foot's ankle and toe heights also ease into the new clip's own (their
    # offsets halve this fast) and a leg the pose's blend shows lower than that is lifted to it by IK (never
    # pushed down), so a swing foot does not skim the ground between two step phases (engine.runtime.footlift).
    # Bandai / LaFAN1, 6 jittered seeds: skate 1.25 -> 1.13 / 2.24 -> 1.35 x raw, skid p95 below raw on
    # both, acceleration p99 unchanged (0.08 s: LaFAN1 skids more). 0: off, the pose's blend alone.
    swing_lift_halflife: float = 0.05


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg: upper leg (hip joint), lower leg (knee), foot (ankle), and the foot
    with every joint below it (moved rigidly with the ankle)."""

    upper: int
    lower: int
    foot: int
    below: tuple[int, ...] = ()

    def with_below(self, parents: npt.ArrayLike) -> "Leg":
        return Leg(self.upper, self.lower, self.foot, tuple(_descendants(np.asarray(parents), self.foot)))


# Columns of `FootLockState.data` (one row per leg): everything the compiled loop keeps from frame to
# frame in one array, so a frame passes one state array instead of thirteen.
_LOCKED = 0  # 1.0 while the foot is locked
_POSITION = 1  # (3) the lock position
_OFFSET = 4  # (3) the release offset
_VELOCITY = 7  # (3) its velocity
_PREVIOUS = 10  # (3) the animated ankle's position last frame (NaN before the first)
_HEADING = 13  # the held heading (rad)
_HEADING_OFFSET = 14  # the heading offset after release
_HEADING_VELOCITY = 15  # its rate
_PREVIOUS_HEADING = 16  # the animated heading last frame (NaN before the first)
_TOE = 17  # (2) the shown foot's ankle-to-toe vector on the ground last frame (x, z), for the toe pivot
_PREVIOUS_TOE = 19  # (3) the animated toe's position last frame (NaN before the first)
_PREVIOUS_SPEED = 22  # (2) the animated ankle's and toe's ground speed last frame
_GLIDE = 24  # (2) the lock's own ground velocity (x, z) while a caught foot comes to rest
_LOCK_VELOCITY = 26  # (3) the lock's own velocity last frame (toe pivot, glide, followed height)
_LOCK_LAST = 29  # (3) the lock's position last frame (NaN while not locked)
_RELEASE_RATE = 32  # the release offset's own spring rate (0: the settings' release_halflife)
_RETURNING = 33  # 1.0 while a foot let go for distance (its contact still on) returns to the animation
_STATE_WIDTH = 34


@dataclass
class FootLockState:
    """Per foot (one row of `data`, columns above): locked?, lock position, release offset and its
    velocity, the animated foot position of the previous frame (for its velocity at release); the held
    heading, the heading offset and its rate after release, the previous animated heading; the toe
    pivot's last ankle-to-toe vector; the last toe position and ground speeds (kinematic contacts); the
    glide of a lock caught while moving; the release spring's own rate (`release_accel`); whether a foot let
go for distance is still returning (`relock_distance`). The named properties are views of `data` (`locked` a copy)."""

    data: FloatArray  # (K, _STATE_WIDTH) float64

    @property
    def locked(self) -> npt.NDArray[np.bool_]:
        return self.data[:, _LOCKED] != 0.0

    position = property(lambda self: self.data[:, _POSITION:_POSITION + 3])
    offset = property(lambda self: self.data[:, _OFFSET:_OFFSET + 3])
    velocity = property(lambda self: self.data[:, _VELOCITY:_VELOCITY + 3])
    previous = property(lambda self: self.data[:, _PREVIOUS:_PREVIOUS + 3])
    heading = property(lambda self: self.data[:, _HEADING])
    heading_offset = property(lambda self: self.data[:, _HEADING_OFFSET])
    heading_velocity = property(lambda self: self.data[:, _HEADING_VELOCITY])
    previous_heading = property(lambda self: self.data[:, _PREVIOUS_HEADING])
    toe = property(lambda self: self.data[:, _TOE:_TOE + 2])
    previous_toe = property(lambda self: self.data[:, _PREVIOUS_TOE:_PREVIOUS_TOE + 3])
    previous_speed = property(lambda self: self.data[:, _PREVIOUS_SPEED:_PREVIOUS_SPEED + 2])
    glide = property(lambda self: self.data[:, _GLIDE:_GLIDE + 2])

    def copy(self) -> "FootLockState":
        """An independent copy."""
        return FootLockState(self.data.copy())

    @classmethod
    def empty(cls, feet: int = 2) -> "FootLockState":
        data = np.zeros((feet, _STATE_WIDTH))
        data[:, _PREVIOUS:_PREVIOUS + 3] = np.nan
        data[:, _PREVIOUS_HEADING] = np.nan
        data[:, _PREVIOUS_TOE:_PREVIOUS_TOE + 3] = np.nan
        data[:, _PREVIOUS_SPEED:_PREVIOUS_SPEED + 2] = np.inf
        data[:, _LOCK_LAST:_LOCK_LAST + 3] = np.nan
        return cls(data)


@_jit
def _chain_rotation(parents, local_rotations, joint):
    """Global rotation of `joint` from the local rotations of its ancestors (w, x, y, z tuple), multiplied
    from the root down; each ancestor is found by walking up from `joint` (no list: nothing allocated)."""
    depth = 0
    j = parents[joint]
    while j >= 0:
        depth += 1
        j = parents[j]
    g = (1.0, 0.0, 0.0, 0.0)
    for level in range(depth, -1, -1):
        j = joint
        for _ in range(level):
            j = parents[j]
        g = _qmul(g, (local_rotations[j, 0], local_rotations[j, 1], local_rotations[j, 2], local_rotations[j, 3]))
    return g


def two_bone_ik(a, b, c, target, a_global, b_global, hinge=None, soft_reach: float = 0.93):
    """Rotations (4,) to right-multiply onto the upper (a) and lower (b) bones' local rotations so the
    end effector c reaches `target` (see `_two_bone`); hinge None bends in the leg's own plane only;
    soft_reach: share of the leg's length past which the reach eases toward full extension (1 = hard)."""
    vec = lambda v: (float(v[0]), float(v[1]), float(v[2]))  # noqa: E731 - small converter
    q = lambda v: (float(v[0]), float(v[1]), float(v[2]), float(v[3]))  # noqa: E731
    ra, rb = _two_bone(vec(a), vec(b), vec(c), vec(target), q(a_global), q(b_global),
                       (0.0, 0.0, 0.0) if hinge is None else vec(hinge), float(soft_reach))
    return np.array(ra), np.array(rb)


@_jit
def _two_bone_pass(a, b, c, target, a_global, b_global, hinge):
    """Rotations (w, x, y, z) to right-multiply onto the upper (a) and lower (b) bones' local rotations
    so the end effector c reaches `target`, bending in the plane the leg already bends in.

    Positions (3,) in world, a_global / b_global the bones' global rotations (4,); hinge: the knee's
    bending axis to fall back on as the leg straightens (where its own plane vanishes), e.g. the
    character's right-to-left axis.
    """
    eps = 1e-4
    lab, lcb = _norm(_sub(b, a)), _norm(_sub(b, c))
    lat = min(max(_norm(_sub(target, a)), eps), lab + lcb - eps)
    ac, ab, at = _unit(_sub(c, a)), _unit(_sub(b, a)), _unit(_sub(target, a))
    ba, bc = _unit(_sub(a, b)), _unit(_sub(c, b))
    ac_ab_0, ba_bc_0, ac_at_0 = _acos(_dot(ac, ab)), _acos(_dot(ba, bc)), _acos(_dot(ac, at))
    ac_ab_1 = _acos((lcb * lcb - lab * lab - lat * lat) / (-2.0 * lab * lat))
    ba_bc_1 = _acos((lat * lat - lab * lab - lcb * lcb) / (-2.0 * lab * lcb))
    bend = _cross(_sub(c, a), _sub(b, a))
    # The bending axis: the leg's own plane, leaning on the hinge (its cross product fades as the leg
    # straightens, where the plane is ill-defined), so the knee never flips to another plane.
    k = 0.5 * lab * lcb
    bend = (bend[0] + hinge[0] * k, bend[1] + hinge[1] * k, bend[2] + hinge[2] * k)
    axis0 = _unit(bend)
    turn = _cross(_sub(c, a), _sub(target, a))
    axis1 = _unit(turn) if _norm(turn) > 1e-9 else axis0
    r0 = _axis_angle(_qrot(_qinv(a_global), axis0), ac_ab_1 - ac_ab_0)
    r1 = _axis_angle(_qrot(_qinv(b_global), axis0), ba_bc_1 - ba_bc_0)
    r2 = _axis_angle(_qrot(_qinv(a_global), axis1), ac_at_0)
    return _qmul(r2, r0), r1


@_jit
def _two_bone(a, b, c, target, a_global, b_global, hinge, soft):
    """Rotations (w, x, y, z) to right-multiply onto the upper (a) and lower (b) bones' local rotations
    so the end effector c reaches `target` (two passes of `_two_bone_pass`: the bending axis leans on
    the hinge, so one pass can miss by a little; the second, from where the first left the leg, does not)."""
    # Soft reach: past `soft_start` (`soft` of the leg's length, or the animation's own extension) the
    # distance asked for approaches full extension exponentially, with slope 1 where it starts, so the
    # knee never snaps straight (its angle changes fastest near full extension) however far the target is.
    full = _norm(_sub(b, a)) + _norm(_sub(b, c)) - 1e-4
    current = min(_norm(_sub(c, a)), full)
    soft_start = max(soft * full, current) if soft < 1.0 else full
    reach = _sub(target, a)
    distance = _norm(reach)
    span = full - soft_start
    if distance > soft_start:
        eased = soft_start + span * (1.0 - math.exp(-(distance - soft_start) / span)) if span > 1e-6 else soft_start
        k = eased / distance
        target = (a[0] + reach[0] * k, a[1] + reach[1] * k, a[2] + reach[2] * k)
    r_upper, r_lower = _two_bone_pass(a, b, c, target, a_global, b_global, hinge)
    new_a = _qmul(a_global, r_upper)
    new_b = _qmul(_qmul(new_a, _qmul(_qinv(a_global), b_global)), r_lower)
    knee = _qrot(new_a, _qrot(_qinv(a_global), _sub(b, a)))
    b2 = (a[0] + knee[0], a[1] + knee[1], a[2] + knee[2])
    tip = _qrot(new_b, _qrot(_qinv(b_global), _sub(c, b)))
    c2 = (b2[0] + tip[0], b2[1] + tip[1], b2[2] + tip[2])
    s_upper, s_lower = _two_bone_pass(a, b2, c2, target, new_a, new_b, hinge)
    return _qmul(r_upper, s_upper), _qmul(r_lower, s_lower)


@_jit
def _leg_ik(parents, rotations, positions, upper, lower, foot, below, tx, ty, tz, hx, hy, hz, twist, soft_reach):
    """Turn one leg (in place) so its ankle reaches (tx, ty, tz); the foot keeps its world orientation
    turned by `twist` rad about +Y, and it and the joints below it move rigidly with the ankle."""
    hip = (positions[upper, 0], positions[upper, 1], positions[upper, 2])
    knee = (positions[lower, 0], positions[lower, 1], positions[lower, 2])
    ankle = (positions[foot, 0], positions[foot, 1], positions[foot, 2])
    a_global = _chain_rotation(parents, rotations, upper)
    lower_local = (rotations[lower, 0], rotations[lower, 1], rotations[lower, 2], rotations[lower, 3])
    foot_local = (rotations[foot, 0], rotations[foot, 1], rotations[foot, 2], rotations[foot, 3])
    upper_local = (rotations[upper, 0], rotations[upper, 1], rotations[upper, 2], rotations[upper, 3])
    b_global = _qmul(a_global, lower_local)
    foot_global = _qmul(b_global, foot_local)
    ra, rb = _two_bone(hip, knee, ankle, (tx, ty, tz), a_global, b_global, (hx, hy, hz), soft_reach)
    new_upper = _qmul(upper_local, ra)
    new_lower = _qmul(lower_local, rb)
    new_a = _qmul(a_global, ra)
    new_b = _qmul(new_a, new_lower)
    qy = (math.cos(0.5 * twist), 0.0, math.sin(0.5 * twist), 0.0)
    new_foot = _qmul(_qinv(new_b), _qmul(qy, foot_global))
    for i in range(4):
        rotations[upper, i] = new_upper[i]
        rotations[lower, i] = new_lower[i]
        rotations[foot, i] = new_foot[i]
    k = _qrot(new_a, _qrot(_qinv(a_global), _sub(knee, hip)))
    new_knee = (hip[0] + k[0], hip[1] + k[1], hip[2] + k[2])
    f = _qrot(new_b, _qrot(_qinv(b_global), _sub(ankle, knee)))
    moved = (new_knee[0] + f[0] - ankle[0], new_knee[1] + f[1] - ankle[1], new_knee[2] + f[2] - ankle[2])
    for i in range(3):
        positions[lower, i] = new_knee[i]
    for j in below:
        r = _qrot(qy, (positions[j, 0] - ankle[0], positions[j, 1] - ankle[1], positions[j, 2] - ankle[2]))
        for i in range(3):
            positions[j, i] = ankle[i] + moved[i] + r[i]


@_jit
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


_decay = _jit(decay_spring_step)  # critically damped decay of one offset toward zero


@_jit
def _lock_legs(parents, rotations, positions, legs, contacts, state, heights, params, hx, hz, ground_y):
    """The per-leg loop of `lock_feet` (the state rows updated in place, the pose turned in place).

    legs (K, 4 + W) int64: upper, lower, foot, joints below the ankle (n), then those n joints (the
    ankle first, then the toe); state (K, _STATE_WIDTH): `FootLockState.data`; heights (K, 2): the
    planted ankle and toe heights (NaN: unknown), for kinematic contacts and the toe pivot; params: the
    settings and the frame's dt (`_params`); (hx, 0, hz): the knees' hinge axis."""
    y, dt, unlock_distance, soft_reach = params[0], params[1], params[2], params[3]
    hold_heading, max_twist, engage_speed, follow_height = params[4] != 0.0, params[5], params[6], params[7] != 0.0
    kin_contact, kin_height, kin_speed, pivot_lift = params[8] != 0.0, params[9], params[10], params[11]
    kin_toe, kin_slowing, glide_decay, release_moving = params[12] != 0.0, params[13] != 0.0, params[14], \
        params[15] != 0.0
    engage_decel, release_accel, relock_distance = params[16], params[17], params[18]
    hy = 0.0
    for k in range(legs.shape[0]):
        rate = state[k, _RELEASE_RATE] if state[k, _RELEASE_RATE] > 0.0 else y
        for i in range(3):
            state[k, _OFFSET + i], state[k, _VELOCITY + i] = _decay(state[k, _OFFSET + i], state[k, _VELOCITY + i],
                                                                    rate, dt)
        state[k, _HEADING_OFFSET], state[k, _HEADING_VELOCITY] = _decay(state[k, _HEADING_OFFSET],
                                                                        state[k, _HEADING_VELOCITY], y, dt)
        f = legs[k, 2]
        locked = state[k, _LOCKED] != 0.0
        animated = (positions[f, 0], positions[f, 1], positions[f, 2])
        prev = (state[k, _PREVIOUS], state[k, _PREVIOUS + 1], state[k, _PREVIOUS + 2])
        for i in range(3):
            state[k, _PREVIOUS + i] = animated[i]
        known = dt > 0.0 and math.isfinite(prev[0]) and math.isfinite(prev[1]) and math.isfinite(prev[2])
        prev_h = state[k, _PREVIOUS_HEADING]
        heading = prev_h if math.isfinite(prev_h) else 0.0
        if legs[k, 3] >= 2:
            t = legs[k, 5]
            dx, dz = positions[t, 0] - animated[0], positions[t, 2] - animated[2]
            ground = math.hypot(dx, dz)
            # A foot pitched more than TOE_HEADING_MAX_PITCH_DEG (at toe-off) keeps its last heading.
            if ground >= 1e-3 and ground >= TOE_HEADING_MIN_GROUND_SHARE * math.hypot(ground,
                                                                                     positions[t, 1] - animated[1]):
                heading = math.atan2(dx, dz)
        state[k, _PREVIOUS_HEADING] = heading
        foot_velocity = (0.0, 0.0, 0.0)
        if known:
            foot_velocity = ((animated[0] - prev[0]) / dt, (animated[1] - prev[1]) / dt, (animated[2] - prev[2]) / dt)
        moving = _norm((foot_velocity[0] + state[k, _VELOCITY], foot_velocity[1] + state[k, _VELOCITY + 1],
                        foot_velocity[2] + state[k, _VELOCITY + 2])) if known else 0.0
        contact = contacts[k]
        toe_speed = math.inf
        if legs[k, 3] >= 2:
            t = legs[k, 5]
            if known and math.isfinite(state[k, _PREVIOUS_TOE]):
                toe_speed = math.hypot(positions[t, 0] - state[k, _PREVIOUS_TOE],
                                       positions[t, 2] - state[k, _PREVIOUS_TOE + 2]) / dt
            for i in range(3):
                state[k, _PREVIOUS_TOE + i] = positions[t, i]
        ankle_speed = math.hypot(foot_velocity[0], foot_velocity[2]) if known else math.inf
        if not contact and kin_contact and known and math.isfinite(heights[k, 0]):
            # Kinematic contact: the shown ankle (or toe) low over the ground and slow, or still slowing
            # down (a foot landing early); a foot already locked holds while it stays low.
            low = animated[1] - ground_y < heights[k, 0] + kin_height
            slow = ankle_speed < kin_speed or (kin_slowing and ankle_speed < state[k, _PREVIOUS_SPEED])
            contact = low and (slow or (kin_slowing and locked))
            if not contact and kin_toe and legs[k, 3] >= 2 and math.isfinite(heights[k, 1]):
                low = positions[legs[k, 5], 1] - ground_y < heights[k, 1] + kin_height
                slow = toe_speed < kin_speed or (kin_slowing and toe_speed < state[k, _PREVIOUS_SPEED + 1])
                contact = low and (slow or (kin_slowing and locked))
        state[k, _PREVIOUS_SPEED], state[k, _PREVIOUS_SPEED + 1] = ankle_speed, toe_speed
        just_locked = False
        if not contact:
            state[k, _RETURNING] = 0.0
        elif state[k, _RETURNING] != 0.0 and _norm((state[k, _OFFSET], state[k, _OFFSET + 1],
                                                    state[k, _OFFSET + 2])) <= relock_distance:
            state[k, _RETURNING] = 0.0
        # A foot let go for distance returns first: locked again at once where it is shown, it would be let go
        # again in the same frame (still that far), every frame, and hover behind the animated foot.
        if contact and not locked and moving <= engage_speed and state[k, _RETURNING] == 0.0:
            state[k, _LOCKED] = 1.0
            locked = True
            just_locked = True
            for i in range(3):
                state[k, _POSITION + i] = animated[i] + state[k, _OFFSET + i]
                state[k, _OFFSET + i] = 0.0
                state[k, _VELOCITY + i] = 0.0
            state[k, _HEADING] = heading + state[k, _HEADING_OFFSET]
            state[k, _HEADING_OFFSET] = 0.0
            state[k, _HEADING_VELOCITY] = 0.0
            # Caught while moving: the lock glides on with the shown foot's ground velocity, decaying.
            state[k, _GLIDE] = foot_velocity[0] + state[k, _VELOCITY]
            state[k, _GLIDE + 1] = foot_velocity[2] + state[k, _VELOCITY + 2]
        twist = _wrap(state[k, _HEADING] - heading) if hold_heading else 0.0
        if locked and abs(twist) > max_twist:
            # Twisted as far as it may: the held heading turns along (the foot pivots on the spot)
            # rather than letting the whole foot go and spring back across the ground.
            twist = max_twist if twist > 0.0 else -max_twist
            state[k, _HEADING] = heading + twist
        u, lo = legs[k, 0], legs[k, 1]
        if locked:
            if follow_height:
                state[k, _POSITION + 1] = animated[1]
            here = (state[k, _POSITION], state[k, _POSITION + 1], state[k, _POSITION + 2])
            if not contact or _norm(_sub(here, animated)) > unlock_distance:
                state[k, _LOCKED] = 0.0
                state[k, _RETURNING] = 1.0 if contact else 0.0
                locked = False
                # The offset starts at the lock's own velocity less the animated foot's, so the shown foot
                # leaves the lock at the velocity it had (release_moving; else from rest), not with a jolt.
                for i in range(3):
                    state[k, _OFFSET + i] = here[i] - animated[i]
                    state[k, _VELOCITY + i] = (state[k, _LOCK_VELOCITY + i] if release_moving else 0.0) \
                        - foot_velocity[i]
                state[k, _HEADING_OFFSET] = twist
                state[k, _HEADING_VELOCITY] = (-(_wrap(heading - prev_h) / dt) if dt > 0.0 and math.isfinite(prev_h)
                                               else 0.0)
                state[k, _RELEASE_RATE] = 0.0
                if release_accel > 0.0:
                    # The spring's first acceleration is -y (2 v + y x): the largest y with y (2|v| + y|x|) <= the bound.
                    x = _norm((state[k, _OFFSET], state[k, _OFFSET + 1], state[k, _OFFSET + 2]))
                    v = _norm((state[k, _VELOCITY], state[k, _VELOCITY + 1], state[k, _VELOCITY + 2]))
                    bound = (release_accel / (2.0 * v) if x < 1e-9 else
                             (-v + math.sqrt(v * v + x * release_accel)) / x) if x + v > 1e-9 else y
                    if bound < y:
                        state[k, _RELEASE_RATE] = bound
        if locked and not just_locked:
            ratio = glide_decay
            if engage_decel > 0.0:  # a bounded deceleration: the glide's speed falls by engage_decel * dt
                speed = math.hypot(state[k, _GLIDE], state[k, _GLIDE + 1])
                ratio = max(speed - engage_decel * dt, 0.0) / speed if speed > 1e-9 else 0.0
            state[k, _GLIDE] *= ratio
            state[k, _GLIDE + 1] *= ratio
            state[k, _POSITION] += state[k, _GLIDE] * dt
            state[k, _POSITION + 2] += state[k, _GLIDE + 1] * dt
        if locked and legs[k, 3] >= 2:
            # Toe pivot: the lock (the ankle's place) moves by the share `w` of the change of the shown
            # ankle-to-toe vector, so the toe holds still while the heel is up and the ankle while it is down.
            t = legs[k, 5]
            r = _qrot((math.cos(0.5 * twist), 0.0, math.sin(0.5 * twist), 0.0),
                      (positions[t, 0] - animated[0], 0.0, positions[t, 2] - animated[2]))
            if pivot_lift > 0.0 and math.isfinite(heights[k, 0]) and not just_locked:
                w = min(max((animated[1] - ground_y - heights[k, 0]) / pivot_lift, 0.0), 1.0)
                state[k, _POSITION] += w * (state[k, _TOE] - r[0])
                state[k, _POSITION + 2] += w * (state[k, _TOE + 1] - r[2])
            state[k, _TOE], state[k, _TOE + 1] = r[0], r[2]
        if locked:
            target = (state[k, _POSITION], state[k, _POSITION + 1], state[k, _POSITION + 2])
            for i in range(3):  # the lock's velocity (on its first frame: the glide's, the followed height's)
                last = state[k, _LOCK_LAST + i]
                state[k, _LOCK_VELOCITY + i] = ((target[i] - last) / dt if dt > 0.0 and math.isfinite(last)
                                                else foot_velocity[1] if i == 1 else state[k, _GLIDE + i // 2])
                state[k, _LOCK_LAST + i] = target[i]
        else:
            for i in range(3):
                state[k, _LOCK_LAST + i] = math.nan
            target = (animated[0] + state[k, _OFFSET], animated[1] + state[k, _OFFSET + 1],
                      animated[2] + state[k, _OFFSET + 2])
            twist = state[k, _HEADING_OFFSET] if hold_heading else 0.0
        d = _sub(target, animated)
        if max(abs(d[0]), abs(d[1]), abs(d[2])) < 1e-5 and abs(twist) < 1e-5:
            continue
        _leg_ik(parents, rotations, positions, u, lo, f, legs[k, 4:4 + legs[k, 3]],
                target[0], target[1], target[2], hx, hy, hz, twist, soft_reach)


_LEG_ARRAYS: dict = {}


def _leg_arrays(legs: tuple[Leg, ...]):
    """Joint index arrays of the legs (upper, lower, foot, below (K, W) padded with -1, n below), cached per
    legs tuple (engine.runtime.warp's compiled kernel reads the first three)."""
    cached = _LEG_ARRAYS.get(legs)
    if cached is None:
        width = max([len(leg.below) for leg in legs] + [1])
        below = np.full((len(legs), width), -1, dtype=np.int64)
        for k, leg in enumerate(legs):
            below[k, :len(leg.below)] = leg.below
        cached = (np.array([leg.upper for leg in legs], dtype=np.int64),
                  np.array([leg.lower for leg in legs], dtype=np.int64),
                  np.array([leg.foot for leg in legs], dtype=np.int64), below,
                  np.array([len(leg.below) for leg in legs], dtype=np.int64))
        _LEG_ARRAYS[legs] = cached
    return cached


def _leg_rows(legs: tuple[Leg, ...]) -> npt.NDArray[np.int64]:
    """The legs' joints for the compiled foot-lock loop, one row per leg: upper, lower, foot, n, then
    the n joints below the ankle (the ankle first, then the toe; -1 pads)."""
    upper, lower, foot, below, nbelow = _leg_arrays(legs)
    return np.ascontiguousarray(np.concatenate([np.stack([upper, lower, foot, nbelow], axis=1), below], axis=1))


def _params(settings: FootLockSettings, dt: float) -> FloatArray:
    """The settings and dt as the compiled loop reads them (flags as 0 / 1)."""
    glide_decay = math.exp(-math.log(2.0) * dt / settings.engage_halflife) if settings.engage_halflife > 0.0 else 0.0
    return np.array([spring_rate(settings.release_halflife), dt, settings.unlock_distance, settings.soft_reach,
                     settings.hold_heading, settings.max_twist, settings.engage_speed, settings.follow_height,
                     settings.kinematic_contact, settings.kinematic_height, settings.kinematic_speed,
                     settings.pivot_lift if settings.toe_pivot else 0.0, settings.kinematic_toe,
                     settings.kinematic_slowing, glide_decay, settings.release_moving, settings.engage_decel,
                     settings.release_accel, settings.relock_distance],
                    dtype=np.float64)


def _heights(feet: int, planted: FloatArray | None, toe_planted: FloatArray | None) -> FloatArray:
    """(K, 2) the planted ankle and toe heights (NaN where None)."""
    heights = np.full((feet, 2), np.nan)
    if planted is not None:
        heights[:, 0] = planted
    if toe_planted is not None:
        heights[:, 1] = toe_planted
    return heights


# What `lock_feet_in_place` hands the compiled loop besides the pose and state, per (legs, settings, dt,
# planted heights) by identity: a character passes the same objects every frame, so a frame converts nothing.
_BOUND: dict = {}


def lock_feet(state: FootLockState, legs: tuple[Leg, ...], contacts: npt.NDArray[np.bool_],
              parents: npt.NDArray[np.int64], local_rotations: FloatArray, global_positions: FloatArray,
              dt: float, settings: FootLockSettings, root_yaw: float = 0.0,
              planted: FloatArray | None = None, ground_y: float = 0.0, toe_planted: FloatArray | None = None
              ) -> tuple[FloatArray, FloatArray, FootLockState]:
    """Lock planted feet for one frame: new local rotations (J, 4), global positions (J, 3), and state.

    contacts (K,) for the K legs; local_rotations / global_positions: the pose before locking;
    root_yaw: the character's facing (its knees bend about the axis pointing to its right, -X facing +Z).
    A foot locks when its contact starts (once it moves slower than settings.engage_speed) and also keeps
    its heading (settings.hold_heading); released, both offsets decay. planted (K,) / ground_y: the legs'
    planted ankle heights (`planted_heights`) and the ground's height, for kinematic contacts
    (settings.kinematic_contact) and the toe pivot (settings.toe_pivot); None: labels only, ankle pivot;
    toe_planted (K,): the toes' planted heights (`planted_toe_heights`), so a toe that lands first counts.
    """
    if not legs:
        return local_rotations, global_positions, state
    rotations = np.array(local_rotations, dtype=np.float64)
    positions = np.array(global_positions, dtype=np.float64)
    out = state.copy()
    lock_feet_in_place(out, legs, np.asarray(contacts, dtype=np.bool_), np.asarray(parents, dtype=np.int64),
                       rotations, positions, float(dt), settings, float(root_yaw), planted, float(ground_y),
                       toe_planted)
    return rotations, positions, out


def lock_feet_in_place(state: FootLockState, legs: tuple[Leg, ...], contacts: npt.NDArray[np.bool_],
                       parents: npt.NDArray[np.int64], rotations: FloatArray, positions: FloatArray,
                       dt: float, settings: FootLockSettings, root_yaw: float = 0.0,
                       planted: FloatArray | None = None, ground_y: float = 0.0,
                       toe_planted: FloatArray | None = None) -> None:
    """`lock_feet` updating `state` and the pose arrays (float64, C-contiguous) in place: what a
    character that owns all three calls every frame, without the copies. The planted heights are
    cached by identity: pass the same arrays every frame and do not change them in place."""
    if not legs:
        return
    key = (id(legs), id(settings), dt, id(planted), id(toe_planted))
    bound = _BOUND.get(key)
    if bound is None or bound[0] is not legs or bound[1] is not settings or bound[2] is not planted \
            or bound[3] is not toe_planted:
        if len(_BOUND) > 64:
            _BOUND.clear()
        # The objects are held with their arrays, so their ids are not reused while cached.
        bound = _BOUND[key] = (legs, settings, planted, toe_planted, _leg_rows(legs),
                               _heights(len(legs), planted, toe_planted), _params(settings, dt))
    _lock_legs(parents, rotations, positions, bound[4], contacts, state.data, bound[5], bound[6],
               -math.cos(root_yaw), math.sin(root_yaw), ground_y)


def planted_heights(db, legs: tuple[Leg, ...]) -> FloatArray | None:
    """Per leg, the median height of its ankle above the root over the database's contact frames (from
    the foot-position feature channels); None when a leg has no such channel or no contact frame."""
    names = db.skeleton.names
    heights = []
    for k, leg in enumerate(legs):
        channel = next((c for c in db.feature_layout.channels
                        if c.kind == "bone_position" and c.bone == names[leg.foot]), None)
        contact = np.asarray(db.contacts[:, k], dtype=bool) if db.contacts.ndim == 2 and k < db.contacts.shape[1] else None
        if channel is None or contact is None or not contact.any():
            return None
        col = channel.start + 1
        y = db.features[contact, col].astype(np.float64) * float(db.feature_scale[col]) + float(db.feature_mean[col])
        heights.append(float(np.median(y)))
    return np.array(heights)


def planted_toe_heights(db, legs: tuple[Leg, ...], ankles: FloatArray | None) -> FloatArray | None:
    """Per leg, its toe's planted height: the ankle's (`planted_heights`, ankles (K,)) plus the median
    toe-below-ankle drop over the database's contact frames (forward kinematics of the leg chain only);
    None without ankle heights, when a leg has no toe below its ankle or the data has no contact frame."""
    if ankles is None or any(len(leg.below) < 2 for leg in legs):
        return None
    key = ("runtime.planted_toe_heights", legs)
    cached = db._cache.get(key)
    if cached is not None:
        return cached
    from engine.core import quat

    parents = np.asarray(db.skeleton.parents)
    out = []
    for k, leg in enumerate(legs):
        frames = np.flatnonzero(np.asarray(db.contacts[:, k], dtype=bool))
        if not len(frames):  # no contact frame to take the drop from (e.g. a learned model's short buffer)
            return None
        chain = [leg.below[1]]
        while parents[chain[-1]] >= 0:
            chain.append(int(parents[chain[-1]]))
        chain.reverse()
        rot = np.asarray(db.local_rotations[frames, chain[0]], dtype=np.float64)
        pos = np.asarray(db.local_positions[frames, chain[0]], dtype=np.float64)
        ankle_y = None
        for j in chain[1:]:
            pos = pos + quat.rotate(rot, np.asarray(db.local_positions[frames, j], dtype=np.float64))
            rot = quat.mul(rot, np.asarray(db.local_rotations[frames, j], dtype=np.float64))
            if j == leg.foot:
                ankle_y = pos[:, 1].copy()
        out.append(float(ankles[k] + np.median(pos[:, 1] - ankle_y)))
    db._cache[key] = heights = np.array(out)
    return heights


def kinematic_contacts(heights: FloatArray, legs: tuple[Leg, ...], global_positions: FloatArray,
                       previous: FloatArray, ground_y: float, dt: float, settings: FootLockSettings
                       ) -> npt.NDArray[np.bool_]:
    """(K,) feet that the shown pose itself plants: ankle low (within `kinematic_height` of its planted
    height above `ground_y`) and slow over the ground (under `kinematic_speed`, from `previous`, the
    last frame's animated ankle positions; unknown speed counts as not planted). The compiled lock loop
    also counts a low foot that is still slowing down (`kinematic_slowing`) and, optionally, a low toe."""
    out = np.zeros(len(legs), dtype=bool)
    if dt <= 0.0:
        return out
    for k, leg in enumerate(legs):
        x, y, z = global_positions[leg.foot]
        px, pz = previous[k, 0], previous[k, 2]
        if not (math.isfinite(px) and math.isfinite(pz)):
            continue
        low = y - ground_y < heights[k] + settings.kinematic_height
        out[k] = low and math.hypot(x - px, z - pz) < settings.kinematic_speed * dt
    return out


def legs_of(db) -> tuple[Leg, ...]:
    """The (left, right) legs of a database's skeleton from its bone roles; () when they are unknown."""
    roles = db.header.get("roles") if isinstance(db.header, dict) else None
    if not isinstance(roles, dict):
        try:
            from engine.motion.roles import bone_roles

            roles = bone_roles(db.skeleton)
        except Exception:  # noqa: BLE001 - a rig without detectable legs simply is not foot-locked
            return ()
    names = db.skeleton.names
    legs = []
    for side in ("left", "right"):
        joints = [roles.get(f"{side}_upper_leg"), roles.get(f"{side}_lower_leg"), roles.get(f"{side}_foot")]
        if not all(j in names for j in joints):
            return ()
        upper, lower, foot = (names.index(j) for j in joints)
        parents = db.skeleton.parents
        if parents[foot] != lower or parents[lower] != upper:
            return ()
        legs.append(Leg(upper, lower, foot).with_below(parents))
    return tuple(legs)


def _descendants(parents: npt.NDArray[np.int64], joint: int) -> list[int]:
    out = [joint]
    for j in range(joint + 1, len(parents)):
        if int(parents[j]) in out:
            out.append(j)
    return out
