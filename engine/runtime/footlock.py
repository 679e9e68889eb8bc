"""Foot locking: keep a foot where it landed while the data says it is in contact, by two-bone leg IK.

Blends between clips (inertialization) and the pull toward the simulation move the whole body, so a
planted foot would slide. While a foot is in contact its world position is held (the lock); the leg's
upper and lower bones are turned so the ankle reaches it and the foot keeps its animated orientation.
When contact ends (or the lock is stretched past `unlock_distance`) the remaining offset decays with a
critically damped spring, so releasing is smooth. One function per frame, arrays in world space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core.spring import decay_spring_exact

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FootLockSettings:
    """Tunables of foot locking."""

    enabled: bool = True  # hold planted feet in place with leg IK
    unlock_distance: float = 0.2  # m: a lock stretched further than this lets go
    release_halflife: float = 0.1  # s: how fast a released foot returns to its animated position
    max_reach: float = 0.97  # a lock further from the hip than this share of the leg's length lets go
    # Hold a planted foot's heading too (ankle-to-toe direction on the ground), so blends and the turn
    # toward the simulation do not swing the toes round the locked ankle; rad of twist before it lets go.
    hold_heading: bool = True
    max_twist: float = 0.6
    # m/s: a foot that lands (or is blended) faster than this is not locked until it slows down, so the
    # lock never stops a moving foot dead in one frame (a pop right after jumps into a planted frame).
    # Lower trades pops for foot skate: on Bandai 3 m/s takes the pops mean 1.53 -> ~1.3 for +1 cm/s.
    engage_speed: float = 3.0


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


@dataclass
class FootLockState:
    """Per foot: locked?, lock position (3,), release offset and its velocity (3,), and the animated
    foot position of the previous frame (for its velocity at release; NaN before the first frame);
    the held heading (rad), the heading offset and its rate after release, the previous animated heading."""

    locked: npt.NDArray[np.bool_]
    position: FloatArray
    offset: FloatArray
    velocity: FloatArray
    previous: FloatArray
    heading: FloatArray | None = None
    heading_offset: FloatArray | None = None
    heading_velocity: FloatArray | None = None
    previous_heading: FloatArray | None = None

    def __post_init__(self) -> None:
        feet = len(self.locked)
        for name in ("heading", "heading_offset", "heading_velocity"):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros(feet))
        if self.previous_heading is None:
            self.previous_heading = np.full(feet, np.nan)

    @classmethod
    def empty(cls, feet: int = 2) -> "FootLockState":
        z = np.zeros((feet, 3))
        return cls(np.zeros(feet, dtype=bool), z.copy(), z.copy(), z.copy(), np.full((feet, 3), np.nan))


try:  # compiled when numba is installed (the `fast` extra); the same scalar code runs as Python otherwise
    import numba

    _jit = numba.njit(cache=True)
    COMPILED = True
except ImportError:  # pragma: no cover - exercised only without numba
    def _jit(function):
        return function

    COMPILED = False


# Scalar quaternion / vector helpers: the legs are two short chains, where numpy's per-call overhead
# would cost far more than the arithmetic (this runs every frame for every character).
@_jit
def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@_jit
def _qinv(q):
    return (q[0], -q[1], -q[2], -q[3])


@_jit
def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


@_jit
def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@_jit
def _sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


@_jit
def _norm(u):
    return math.sqrt(_dot(u, u))


@_jit
def _unit(u):
    n = _norm(u)
    return (u[0] / n, u[1] / n, u[2] / n) if n > 1e-12 else u


@_jit
def _qrot(q, v):
    w, u = q[0], q[1:]
    t = _cross(u, v)
    t = (2.0 * t[0], 2.0 * t[1], 2.0 * t[2])
    c = _cross(u, t)
    return (v[0] + w * t[0] + c[0], v[1] + w * t[1] + c[1], v[2] + w * t[2] + c[2])


@_jit
def _axis_angle(axis, angle):
    axis = _unit(axis)
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


@_jit
def _acos(x: float) -> float:
    return math.acos(min(max(x, -1.0), 1.0))


@_jit
def _chain_rotation(parents, local_rotations, joint):
    """Global rotation of `joint` from the local rotations of its ancestors (w, x, y, z tuple)."""
    chain = [joint]
    j = parents[joint]
    while j >= 0:
        chain.append(j)
        j = parents[j]
    g = (1.0, 0.0, 0.0, 0.0)
    for i in range(len(chain) - 1, -1, -1):
        j = chain[i]
        g = _qmul(g, (local_rotations[j, 0], local_rotations[j, 1], local_rotations[j, 2], local_rotations[j, 3]))
    return g


def two_bone_ik(a, b, c, target, a_global, b_global, hinge=None):
    """Rotations (4,) to right-multiply onto the upper (a) and lower (b) bones' local rotations so the
    end effector c reaches `target` (see `_two_bone`); hinge None bends in the leg's own plane only."""
    vec = lambda v: (float(v[0]), float(v[1]), float(v[2]))  # noqa: E731 - small converter
    q = lambda v: (float(v[0]), float(v[1]), float(v[2]), float(v[3]))  # noqa: E731
    ra, rb = _two_bone(vec(a), vec(b), vec(c), vec(target), q(a_global), q(b_global),
                       (0.0, 0.0, 0.0) if hinge is None else vec(hinge))
    return np.array(ra), np.array(rb)


@_jit
def _two_bone(a, b, c, target, a_global, b_global, hinge):
    """Rotations (w, x, y, z) to right-multiply onto the upper (a) and lower (b) bones' local rotations
    so the end effector c reaches `target`, bending in the plane the leg already bends in.

    Positions (3,) in world, a_global / b_global the bones' global rotations (4,); hinge: the knee's
    bending axis to fall back on as the leg straightens (where its own plane vanishes), e.g. the
    character's right-to-left axis.
    """
    eps = 1e-4
    lab, lcb = _norm(_sub(b, a)), _norm(_sub(b, c))
    # Never ask for a straighter leg than 98 % (or the animation's own): the knee angle changes fastest
    # near full extension and would snap.
    reach = max(0.98 * (lab + lcb), min(_norm(_sub(c, a)), lab + lcb - eps))
    lat = min(max(_norm(_sub(target, a)), eps), reach)
    ac, ab, at = _unit(_sub(c, a)), _unit(_sub(b, a)), _unit(_sub(target, a))
    ba, bc = _unit(_sub(a, b)), _unit(_sub(c, b))
    ac_ab_0, ba_bc_0, ac_at_0 = _acos(_dot(ac, ab)), _acos(_dot(ba, bc)), _acos(_dot(ac, at))
    ac_ab_1 = _acos((lcb * lcb - lab * lab - lat * lat) / (-2.0 * lab * lat))
    ba_bc_1 = _acos((lat * lat - lab * lab - lcb * lcb) / (-2.0 * lab * lcb))
    bend = _cross(_sub(c, a), _sub(b, a))
    # The hinge fades in only as the leg straightens, so the bending plane never flips.
    k = 0.02 * lab * lcb
    bend = (bend[0] + hinge[0] * k, bend[1] + hinge[1] * k, bend[2] + hinge[2] * k)
    axis0 = _unit(bend)
    turn = _cross(_sub(c, a), _sub(target, a))
    axis1 = _unit(turn) if _norm(turn) > 1e-9 else axis0
    r0 = _axis_angle(_qrot(_qinv(a_global), axis0), ac_ab_1 - ac_ab_0)
    r1 = _axis_angle(_qrot(_qinv(b_global), axis0), ba_bc_1 - ba_bc_0)
    r2 = _axis_angle(_qrot(_qinv(a_global), axis1), ac_at_0)
    return _qmul(r2, r0), r1


@_jit
def _leg_ik(parents, rotations, positions, upper, lower, foot, below, tx, ty, tz, hx, hy, hz, twist):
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
    ra, rb = _two_bone(hip, knee, ankle, (tx, ty, tz), a_global, b_global, (hx, hy, hz))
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


def _heading(positions: FloatArray, leg: Leg, previous: float) -> float:
    """The foot's heading on the ground (rad about +Y, 0 along +Z): from the ankle to its first child
    (the toe); `previous` where that bone stands upright or is missing."""
    if len(leg.below) < 2:
        return previous
    d = positions[leg.below[1]] - positions[leg.foot]
    if math.hypot(d[0], d[2]) < 1e-3:
        return previous
    return math.atan2(d[0], d[2])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def lock_feet(state: FootLockState, legs: tuple[Leg, ...], contacts: npt.NDArray[np.bool_],
              parents: npt.NDArray[np.int64], local_rotations: FloatArray, global_positions: FloatArray,
              dt: float, settings: FootLockSettings, root_yaw: float = 0.0
              ) -> tuple[FloatArray, FloatArray, FootLockState]:
    """Lock planted feet for one frame: new local rotations (J, 4), global positions (J, 3), and state.

    contacts (K,) for the K legs; local_rotations / global_positions: the pose before locking;
    root_yaw: the character's facing (its knees bend about the axis pointing to its right, -X facing +Z).
    A locked foot also keeps its heading (settings.hold_heading); released, both offsets decay.
    """
    hinge = (-math.cos(root_yaw), 0.0, math.sin(root_yaw))
    rotations = local_rotations
    positions = global_positions
    offset, velocity = decay_spring_exact(state.offset, state.velocity, settings.release_halflife, dt)
    h_offset, h_velocity = decay_spring_exact(state.heading_offset, state.heading_velocity,
                                              settings.release_halflife, dt)
    h_offset, h_velocity = np.array(h_offset, dtype=np.float64), np.array(h_velocity, dtype=np.float64)
    locked = state.locked.copy()
    lock = state.position.copy()
    held = state.heading.copy()
    headings = np.zeros(len(legs))
    copied = False
    for k, leg in enumerate(legs):
        animated = global_positions[leg.foot]
        shown = animated + offset[k]
        prev_h = float(state.previous_heading[k])
        heading = _heading(global_positions, leg, prev_h if math.isfinite(prev_h) else 0.0)
        headings[k] = heading
        prev = state.previous[k]
        moving = (animated - prev) / dt + velocity[k] if dt > 0.0 and np.isfinite(prev).all() else np.zeros(3)
        if contacts[k] and not locked[k] and float(np.linalg.norm(moving)) <= settings.engage_speed:
            locked[k], lock[k] = True, shown
            offset[k] = velocity[k] = 0.0
            held[k] = heading + h_offset[k]
            h_offset[k] = h_velocity[k] = 0.0
        twist = _wrap(held[k] - heading) if settings.hold_heading else 0.0
        hip, knee, ankle = positions[leg.upper], positions[leg.lower], positions[leg.foot]
        reach = settings.max_reach * float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))
        # A straightening leg would snap the knee: let the foot go before the lock is out of reach.
        if locked[k] and (not contacts[k] or np.linalg.norm(lock[k] - animated) > settings.unlock_distance
                          or float(np.linalg.norm(lock[k] - hip)) > reach or abs(twist) > settings.max_twist):
            locked[k] = False
            # Released from rest: the offset starts moving against the animated foot's velocity, so the
            # shown foot leaves the lock with zero velocity instead of a jolt.
            foot_velocity = (animated - prev) / dt if dt > 0.0 and np.isfinite(prev).all() else np.zeros(3)
            offset[k], velocity[k] = lock[k] - animated, -foot_velocity
            turn = _wrap(heading - prev_h) / dt if dt > 0.0 and math.isfinite(prev_h) else 0.0
            h_offset[k], h_velocity[k] = twist, -turn
        target = lock[k] if locked[k] else animated + offset[k]
        if not locked[k]:
            twist = float(h_offset[k]) if settings.hold_heading else 0.0
        if float(np.abs(target - animated).max()) < 1e-5 and abs(twist) < 1e-5:
            continue
        if not copied:
            rotations, positions, copied = local_rotations.copy(), global_positions.copy(), True
        _leg_ik(parents, rotations, positions, leg.upper, leg.lower, leg.foot, np.asarray(leg.below, dtype=np.int64),
                float(target[0]), float(target[1]), float(target[2]), hinge[0], hinge[1], hinge[2], twist)
    previous = np.array([global_positions[leg.foot] for leg in legs]).reshape(len(legs), 3)
    return rotations, positions, FootLockState(locked, lock, offset, velocity, previous, held, h_offset, h_velocity,
                                               headings)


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
