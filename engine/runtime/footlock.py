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

from engine.core import quat
from engine.core.spring import decay_spring_exact

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FootLockSettings:
    """Tunables of foot locking."""

    enabled: bool = True  # hold planted feet in place with leg IK
    unlock_distance: float = 0.2  # m: a lock stretched further than this lets go
    release_halflife: float = 0.1  # s: how fast a released foot returns to its animated position
    max_reach: float = 0.97  # a lock further from the hip than this share of the leg's length lets go


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg: upper leg (hip joint), lower leg (knee), foot (ankle)."""

    upper: int
    lower: int
    foot: int


@dataclass
class FootLockState:
    """Per foot: locked?, lock position (3,), release offset and its velocity (3,), and the animated
    foot position of the previous frame (for its velocity at release; NaN before the first frame)."""

    locked: npt.NDArray[np.bool_]
    position: FloatArray
    offset: FloatArray
    velocity: FloatArray
    previous: FloatArray

    @classmethod
    def empty(cls, feet: int = 2) -> "FootLockState":
        z = np.zeros((feet, 3))
        return cls(np.zeros(feet, dtype=bool), z.copy(), z.copy(), z.copy(), np.full((feet, 3), np.nan))


def _chain_rotation(parents: npt.NDArray[np.int64], local_rotations: FloatArray, joint: int) -> FloatArray:
    """Global rotation (4,) of `joint` from the local rotations of its ancestors."""
    chain = []
    j = joint
    while j >= 0:
        chain.append(j)
        j = int(parents[j])
    g = quat.identity()
    for j in reversed(chain):
        g = quat.mul(g, local_rotations[j])
    return g


def _unit(v: FloatArray) -> FloatArray:
    n = math.sqrt(float(v @ v))
    return v / n if n > 1e-9 else v


def two_bone_ik(a: FloatArray, b: FloatArray, c: FloatArray, target: FloatArray,
                a_global: FloatArray, b_global: FloatArray, hinge: FloatArray | None = None
                ) -> tuple[FloatArray, FloatArray]:
    """Rotations to right-multiply onto the upper (a) and lower (b) bones' local rotations so the end
    effector c reaches `target`, bending in the plane the leg already bends in. Positions (3,) in world,
    a_global / b_global the bones' global rotations (4,); hinge: the knee's bending axis to fall back on
    as the leg straightens (where its own plane vanishes), e.g. the character's right-to-left axis."""
    eps = 1e-4
    lab = float(np.linalg.norm(b - a))
    lcb = float(np.linalg.norm(b - c))
    # Never ask for a straighter leg than 98 % (or the animation's own): the knee angle changes fastest
    # near full extension and would snap.
    reach = max(0.98 * (lab + lcb), min(float(np.linalg.norm(c - a)), lab + lcb - eps))
    lat = float(np.clip(np.linalg.norm(target - a), eps, reach))
    ac, ab, at = _unit(c - a), _unit(b - a), _unit(target - a)
    ba, bc = _unit(a - b), _unit(c - b)
    ac_ab_0 = math.acos(float(np.clip(ac @ ab, -1.0, 1.0)))
    ba_bc_0 = math.acos(float(np.clip(ba @ bc, -1.0, 1.0)))
    ac_at_0 = math.acos(float(np.clip(ac @ at, -1.0, 1.0)))
    ac_ab_1 = math.acos(float(np.clip((lcb * lcb - lab * lab - lat * lat) / (-2.0 * lab * lat), -1.0, 1.0)))
    ba_bc_1 = math.acos(float(np.clip((lat * lat - lab * lab - lcb * lcb) / (-2.0 * lab * lcb), -1.0, 1.0)))
    bend = np.cross(c - a, b - a)
    if hinge is not None:
        # Fades in only as the leg straightens, so the bending plane never flips.
        bend = bend + hinge * (0.02 * lab * lcb)
    axis0 = _unit(bend)
    axis1 = _unit(np.cross(c - a, target - a)) if np.linalg.norm(np.cross(c - a, target - a)) > 1e-9 else axis0
    r0 = quat.from_axis_angle(quat.inv_rotate(a_global, axis0), ac_ab_1 - ac_ab_0)
    r1 = quat.from_axis_angle(quat.inv_rotate(b_global, axis0), ba_bc_1 - ba_bc_0)
    r2 = quat.from_axis_angle(quat.inv_rotate(a_global, axis1), ac_at_0)
    return quat.mul(r2, r0), r1


def lock_feet(state: FootLockState, legs: tuple[Leg, ...], contacts: npt.NDArray[np.bool_],
              parents: npt.NDArray[np.int64], local_rotations: FloatArray, global_positions: FloatArray,
              dt: float, settings: FootLockSettings, root_yaw: float = 0.0
              ) -> tuple[FloatArray, FloatArray, FootLockState]:
    """Lock planted feet for one frame: new local rotations (J, 4), global positions (J, 3), and state.

    contacts (K,) for the K legs; local_rotations / global_positions: the pose before locking;
    root_yaw: the character's facing (its knees bend about the axis pointing to its right, -X facing +Z).
    """
    hinge = np.array([-math.cos(root_yaw), 0.0, math.sin(root_yaw)])
    rotations = local_rotations.copy()
    positions = global_positions.copy()
    offset, velocity = decay_spring_exact(state.offset, state.velocity, settings.release_halflife, dt)
    locked = state.locked.copy()
    lock = state.position.copy()
    for k, leg in enumerate(legs):
        animated = global_positions[leg.foot]
        shown = animated + offset[k]
        if contacts[k] and not locked[k]:
            locked[k], lock[k] = True, shown
            offset[k] = velocity[k] = 0.0
        reach = settings.max_reach * float(np.linalg.norm(positions[leg.lower] - positions[leg.upper])
                                           + np.linalg.norm(positions[leg.foot] - positions[leg.lower]))
        # A straightening leg would snap the knee: let the foot go before the lock is out of reach.
        if locked[k] and (not contacts[k] or np.linalg.norm(lock[k] - animated) > settings.unlock_distance
                          or np.linalg.norm(lock[k] - positions[leg.upper]) > reach):
            locked[k] = False
            # Released from rest: the offset starts moving against the animated foot's velocity, so the
            # shown foot leaves the lock with zero velocity instead of a jolt.
            prev = state.previous[k]
            foot_velocity = (animated - prev) / dt if dt > 0.0 and np.isfinite(prev).all() else np.zeros(3)
            offset[k], velocity[k] = lock[k] - animated, -foot_velocity
        target = lock[k] if locked[k] else animated + offset[k]
        if float(np.abs(target - animated).max()) < 1e-5:
            continue
        a_global = _chain_rotation(parents, rotations, leg.upper)
        b_global = quat.mul(a_global, rotations[leg.lower])
        foot_global = quat.mul(b_global, rotations[leg.foot])
        ra, rb = two_bone_ik(positions[leg.upper], positions[leg.lower], positions[leg.foot], target,
                             a_global, b_global, hinge)
        rotations[leg.upper] = quat.mul(rotations[leg.upper], ra)
        rotations[leg.lower] = quat.mul(rotations[leg.lower], rb)
        new_a = quat.mul(_chain_rotation(parents, rotations, int(parents[leg.upper])), rotations[leg.upper])
        new_b = quat.mul(new_a, rotations[leg.lower])
        # The foot keeps its animated world orientation.
        rotations[leg.foot] = quat.mul(quat.inv(new_b), foot_global)
        knee = positions[leg.upper] + quat.rotate(new_a, quat.inv_rotate(a_global, positions[leg.lower] - positions[leg.upper]))
        ankle = knee + quat.rotate(new_b, quat.inv_rotate(b_global, positions[leg.foot] - positions[leg.lower]))
        moved = ankle - positions[leg.foot]
        positions[leg.lower] = knee
        # The ankle and everything below it move rigidly (their world orientation is unchanged).
        below = _descendants(parents, leg.foot)
        positions[below] += moved
    previous = np.array([global_positions[leg.foot] for leg in legs]).reshape(len(legs), 3)
    return rotations, positions, FootLockState(locked, lock, offset, velocity, previous)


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
        legs.append(Leg(upper, lower, foot))
    return tuple(legs)


def _descendants(parents: npt.NDArray[np.int64], joint: int) -> list[int]:
    out = [joint]
    for j in range(joint + 1, len(parents)):
        if int(parents[j]) in out:
            out.append(j)
    return out
