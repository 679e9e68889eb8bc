"""Warping where the data runs out (as UE's orientation and stride warping): the shown pose is bent
toward what the simulation does when no clip does exactly that.

Orientation warping turns the hips (and with them the legs) about +Y toward the commanded direction of
travel, at most `max_angle`, and turns the spine back by the same angle so the upper body keeps its
facing: a clip that travels a little off the commanded direction steps along it. Stride warping
lengthens or shortens each foot's offset from the hips along the direction of travel (at most
`max_stride_ratio` either way) toward the simulation's speed over the clip's, by leg IK: a speed
between two clips does not skate. Both run after the pose is sampled and before foot locking, which
then holds planted feet where they land. Both are off by default.

Warp-aware matching (`match`, with `orientation`): a search sees the predicted travel (positions and
velocities, not the facings) turned back by the angle the warp would give the clip now playing, so a clip
that travels within `max_angle` of the prediction costs what one travelling along it would
(`Character._warp_turned`).

`apply_warp` is the numpy reference; `apply_warp_compiled` computes the same in one compiled pass (the
scalar helpers of engine.runtime.scalar and the leg IK of engine.runtime.footlock, numba when installed),
so a warped frame costs about what an unwarped one does. A Character uses the compiled one with the
numba pose kernel and the reference with `pose_kernel="numpy"`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.settings_check import check_fields as _check_fields
from engine.core.spring import damper_alpha
from engine.motion.kinematics import forward_kinematics
from engine.runtime import settings_rules as _rules
from engine.runtime.footlock import _chain_rotation, _leg_arrays, _two_bone
from engine.runtime.scalar import jit, qinv, qmul, qrot

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class WarpSettings:
    """Tunables of orientation and stride warping (angles in rad, speeds in m/s, times in s)."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.runtime.settings_rules)
        _check_fields(self, _rules.WARP)

    orientation: bool = False  # turn the lower body toward the commanded direction of travel
    max_angle: float = math.radians(30.0)  # the most the hips turn away from the clip's own direction
    stride: bool = False  # scale stride length toward the simulated speed
    max_stride_ratio: float = 1.25  # strides scale within [1 / this, this]
    min_speed: float = 0.4  # below this clip or simulated speed nothing is warped (standing, turning on the spot)
    halflife: float = 0.1  # s: the warp follows its target with this halflife (no pops when it changes)
    match: bool = False  # with orientation: searches see the predicted travel turned back by the warp the clip would take


@dataclass
class WarpState:
    """The warp now shown: hips yaw offset (rad) and stride ratio."""

    angle: float = 0.0
    ratio: float = 1.0


def warp_targets(clip_velocity: tuple[float, float], sim_velocity: tuple[float, float],
                 settings: WarpSettings) -> tuple[float, float]:
    """(angle, ratio) the warp heads for: the signed yaw from the clip's world travel direction to the
    simulation's (bounded by max_angle), and sim speed over clip speed (bounded by max_stride_ratio);
    (0, 1) below min_speed or when a warp is off."""
    cx, cz = clip_velocity
    sx, sz = sim_velocity
    clip_speed, sim_speed = math.hypot(cx, cz), math.hypot(sx, sz)
    if clip_speed < settings.min_speed or sim_speed < settings.min_speed:
        return 0.0, 1.0
    angle = 0.0
    if settings.orientation:
        diff = math.atan2(sx, sz) - math.atan2(cx, cz)
        diff = (diff + math.pi) % (2.0 * math.pi) - math.pi
        angle = min(max(diff, -settings.max_angle), settings.max_angle)
    ratio = 1.0
    if settings.stride:
        top = max(settings.max_stride_ratio, 1.0)
        ratio = min(max(sim_speed / clip_speed, 1.0 / top), top)
    return angle, ratio


def step_warp(state: WarpState, target: tuple[float, float], settings: WarpSettings, dt: float) -> WarpState:
    """The warp eased toward `target` over dt (a damper with settings.halflife)."""
    a = damper_alpha(settings.halflife, dt) if dt > 0.0 else 0.0
    return WarpState(state.angle + (target[0] - state.angle) * a, state.ratio + (target[1] - state.ratio) * a)


def apply_warp(state: WarpState, parents: npt.NDArray[np.int64], local_rotations: FloatArray,
               local_positions: FloatArray, legs: tuple, travel: tuple[float, float]) -> FloatArray | None:
    """Warp the pose in place (local_rotations (J, 4) changed) and return its new global positions (J, 3),
    or None when the warp is (nearly) zero and the pose is left alone.

    The hips (the legs' parent joint; the root where the rig has no legs) turn by state.angle about the
    world's +Y; their children other than the legs turn back so the upper body keeps its world
    orientation. (Turning the skeleton's root instead would do nothing on a rig whose hips hang under a
    ground-level root joint, as Bandai's do: the turn-back would cancel it.) With a stride ratio, each leg's ankle target is moved
    along `travel` (the commanded world direction, unit x, z) by (ratio - 1) x its offset from the hips
    and reached by the legs' two-bone IK.
    """
    if abs(state.angle) < 1e-4 and abs(state.ratio - 1.0) < 1e-4:
        return None
    root = _hips(parents, legs)
    if abs(state.angle) >= 1e-4:
        turn = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array(state.angle))
        above = np.array([1.0, 0.0, 0.0, 0.0])  # the hips' parent's world rotation
        j = int(parents[root])
        while j >= 0:
            above = quat.mul(local_rotations[j], above)
            j = int(parents[j])
        hips = local_rotations[root].copy()
        # The world turn as a local one: parent^-1 * turn * parent * hips.
        local_rotations[root] = quat.mul(quat.inv(above), quat.mul(turn, quat.mul(above, hips)))
        # back = new_hips^-1 * old_hips: children keep their old world rotation.
        back = quat.mul(quat.inv(local_rotations[root]), hips)
        uppers = {leg.upper for leg in legs}
        for j in np.flatnonzero(parents == root):
            if int(j) not in uppers:
                local_rotations[j] = quat.mul(back, local_rotations[j])
    global_rotations, global_positions = forward_kinematics(parents, local_rotations[None], local_positions[None])
    global_positions = np.ascontiguousarray(global_positions[0])
    if abs(state.ratio - 1.0) >= 1e-4 and legs:
        from engine.runtime.footlock import two_bone_ik

        tx, tz = travel
        hip = global_positions[root]
        for leg in legs:
            ankle = global_positions[leg.foot]
            along = (ankle[0] - hip[0]) * tx + (ankle[2] - hip[2]) * tz
            shift = (state.ratio - 1.0) * along
            target = ankle + np.array([shift * tx, 0.0, shift * tz])
            ra, rb = two_bone_ik(global_positions[leg.upper], global_positions[leg.lower], ankle, target,
                                 global_rotations[0, leg.upper], global_rotations[0, leg.lower])
            local_rotations[leg.upper] = quat.mul(local_rotations[leg.upper], ra)
            local_rotations[leg.lower] = quat.mul(local_rotations[leg.lower], rb)
        global_rotations, global_positions = forward_kinematics(parents, local_rotations[None], local_positions[None])
        global_positions = np.ascontiguousarray(global_positions[0])
    return global_positions


def _hips(parents: npt.NDArray[np.int64], legs: tuple) -> int:
    """The joint orientation warping turns: the legs' parent, or the root without legs."""
    return int(parents[legs[0].upper]) if legs else int(np.flatnonzero(np.asarray(parents) < 0)[0])


@jit
def _forward(parents, rotations, positions, g_rot, g_pos):
    """Forward kinematics of one pose (parents[j] < j) into g_rot (J, 4) / g_pos (J, 3)."""
    for j in range(len(parents)):
        p = parents[j]
        r = (rotations[j, 0], rotations[j, 1], rotations[j, 2], rotations[j, 3])
        if p < 0:
            for i in range(4):
                g_rot[j, i] = r[i]
            for i in range(3):
                g_pos[j, i] = positions[j, i]
            continue
        parent = (g_rot[p, 0], g_rot[p, 1], g_rot[p, 2], g_rot[p, 3])
        g = qmul(parent, r)
        v = qrot(parent, (positions[j, 0], positions[j, 1], positions[j, 2]))
        for i in range(4):
            g_rot[j, i] = g[i]
        for i in range(3):
            g_pos[j, i] = g_pos[p, i] + v[i]


@jit
def _warp_kernel(parents, root, is_upper, rotations, positions, upper, lower, foot, angle, ratio, tx, tz,
                 g_rot, g_pos):
    """`apply_warp` in one pass (root: the hips joint it turns): rotations (J, 4) changed in place, g_rot /
    g_pos filled with the result."""
    if abs(angle) >= 1e-4:
        turn = (math.cos(0.5 * angle), 0.0, math.sin(0.5 * angle), 0.0)
        above = (1.0, 0.0, 0.0, 0.0)  # the hips' parent's world rotation
        if parents[root] >= 0:
            above = _chain_rotation(parents, rotations, parents[root])
        hips = (rotations[root, 0], rotations[root, 1], rotations[root, 2], rotations[root, 3])
        turned = qmul(qinv(above), qmul(turn, qmul(above, hips)))
        back = qmul(qinv(turned), hips)  # children other than the legs keep their world rotation
        for i in range(4):
            rotations[root, i] = turned[i]
        for j in range(len(parents)):
            if parents[j] == root and not is_upper[j]:
                r = qmul(back, (rotations[j, 0], rotations[j, 1], rotations[j, 2], rotations[j, 3]))
                for i in range(4):
                    rotations[j, i] = r[i]
    _forward(parents, rotations, positions, g_rot, g_pos)
    if abs(ratio - 1.0) < 1e-4 or len(upper) == 0:
        return
    hx, hz = g_pos[root, 0], g_pos[root, 2]
    for k in range(len(upper)):
        u, lo, f = upper[k], lower[k], foot[k]
        a = (g_pos[u, 0], g_pos[u, 1], g_pos[u, 2])
        b = (g_pos[lo, 0], g_pos[lo, 1], g_pos[lo, 2])
        c = (g_pos[f, 0], g_pos[f, 1], g_pos[f, 2])
        shift = (ratio - 1.0) * ((c[0] - hx) * tx + (c[2] - hz) * tz)
        target = (c[0] + shift * tx, c[1], c[2] + shift * tz)
        ag = (g_rot[u, 0], g_rot[u, 1], g_rot[u, 2], g_rot[u, 3])
        bg = (g_rot[lo, 0], g_rot[lo, 1], g_rot[lo, 2], g_rot[lo, 3])
        ra, rb = _two_bone(a, b, c, target, ag, bg, (0.0, 0.0, 0.0), 0.93)
        nu = qmul((rotations[u, 0], rotations[u, 1], rotations[u, 2], rotations[u, 3]), ra)
        nl = qmul((rotations[lo, 0], rotations[lo, 1], rotations[lo, 2], rotations[lo, 3]), rb)
        for i in range(4):
            rotations[u, i] = nu[i]
            rotations[lo, i] = nl[i]
    _forward(parents, rotations, positions, g_rot, g_pos)


_UPPERS: dict = {}


def apply_warp_compiled(state: WarpState, parents: npt.NDArray[np.int64], local_rotations: FloatArray,
                        local_positions: FloatArray, legs: tuple, travel: tuple[float, float]) -> FloatArray | None:
    """`apply_warp` as one compiled kernel (same arguments, same results to rounding); local_rotations
    must be a float64 C-contiguous array (it is changed in place)."""
    if abs(state.angle) < 1e-4 and abs(state.ratio - 1.0) < 1e-4:
        return None
    parents = np.asarray(parents, dtype=np.int64)
    key = (parents.tobytes(), legs)  # the hips depend on the whole hierarchy, not its size alone
    cached = _UPPERS.get(key)
    if cached is None:
        is_upper = np.zeros(len(parents), dtype=np.bool_)
        for leg in legs:
            is_upper[leg.upper] = True
        root = _hips(parents, legs)
        if legs:
            upper, lower, foot = _leg_arrays(tuple(legs))[:3]
        else:
            upper = lower = foot = np.zeros(0, dtype=np.int64)
        cached = _UPPERS[key] = (root, is_upper, upper, lower, foot)
    root, is_upper, upper, lower, foot = cached
    g_rot = np.empty((len(parents), 4))
    g_pos = np.empty((len(parents), 3))
    _warp_kernel(parents, root, is_upper, local_rotations, np.asarray(local_positions, dtype=np.float64),
                 upper, lower, foot, float(state.angle), float(state.ratio), float(travel[0]), float(travel[1]),
                 g_rot, g_pos)
    return g_pos
