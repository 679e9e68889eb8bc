"""The root (simulation bone) of every frame: hips projected on the ground, facing from the body, smoothed.

Facing is found geometrically, so it does not matter which local axis of the hips a rig calls forward:
with Y up and +Z forward the character's left is +X, so `forward = cross(left, up)` where `left` is

* at the hips: `left_upper_leg - right_upper_leg` (the hip-joint centres are rigid in the pelvis), or,
  without upper-leg roles, the clip's mean `left_foot - right_foot` in the hips' frame, carried by the
  hips rotation;
* at the chest (the common ancestor of both hands): the left minus the right clavicle/shoulder joint,
  the first joints on the way to the hands that lie apart (fixed in the chest, whatever the arms do).

Measured on our data, the hips' local forward axis is +Z for CMU (cgspeed and 3ds Max), Character
Creator, Bandai and Boxing, but +Y for LaFAN1 (whose spine joints also use +Y, as do Bandai's), so no
fixed local axis would serve every rig; the geometric construction gives the right answer on all of them.

The two are projected on the ground and blended (`spine_weight`), which cancels most of the pelvis
and chest counter-rotation of a gait cycle, then smoothed with a halflife damper run forward and then
backward over the clip (zero phase, so the facing does not lag the motion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip
from engine.motion.kinematics import angular_velocities as _angular_velocities
from engine.motion.kinematics import linear_velocities
from engine.motion.roles import bone_roles, role_indices
from engine.motion.skeleton import Skeleton

Array = npt.NDArray[np.float64]

_UP = np.array([0.0, 1.0, 0.0])
_FORWARD = np.array([0.0, 0.0, 1.0])
# Ground-projected facing vectors shorter than this (body lying flat, degenerate rig) carry no heading.
_MIN_GROUND_LENGTH = 1e-4


@dataclass(frozen=True, eq=False)
class RootTrajectory:
    """Per-frame root of a clip.

    positions (F, 3) on the ground (y = 0); rotations (F, 4) yaw-only; directions (F, 3) unit facing on
    the ground, equal to `quat.rotate(rotations, +Z)`; velocities (F, 3) world, y = 0, m/s;
    angular_velocities (F,) rad/s about +Y (positive turns from +Z toward +X).
    """

    positions: Array
    rotations: Array
    directions: Array
    velocities: Array
    angular_velocities: Array

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def yaw(self) -> Array:
        """Facing angle (F,) about +Y, 0 facing +Z, +pi/2 facing +X."""
        return np.arctan2(self.directions[:, 0], self.directions[:, 2])


def _ground_forward(left: Array) -> Array:
    """Forward on the ground (F, 3), unnormalised, from a left-pointing vector (F, 3): cross(left, up)."""
    fwd = np.cross(left, _UP)
    fwd[:, 1] = 0.0
    return fwd


def _unit_or_nan(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > _MIN_GROUND_LENGTH, v / np.where(n > _MIN_GROUND_LENGTH, n, 1.0), np.nan)


def _common_ancestor(skeleton: Skeleton, a: int, b: int) -> int:
    seen = set()
    while a >= 0:
        seen.add(a)
        a = int(skeleton.parents[a])
    while b >= 0 and b not in seen:
        b = int(skeleton.parents[b])
    return b


def _shoulder_pair(skeleton: Skeleton, left_hand: int, right_hand: int, gpos: Array, hips: int) -> tuple[int, int] | None:
    """The first left/right joints below the chest (the hands' common ancestor) that lie apart.

    Those are the clavicle or shoulder roots, fixed in the chest's frame, so their difference is the
    chest's left axis in every frame. Rest offsets are not used: some rigs (Bandai) bake joint orients
    into them, so a rest-pose vector means nothing in world space.
    """
    chest = _common_ancestor(skeleton, left_hand, right_hand)
    if chest < 0 or chest == hips:
        return None

    def path(j: int) -> list[int]:
        out = []
        while j != chest:
            out.append(j)
            j = int(skeleton.parents[j])
        return out[::-1]

    left, right = path(left_hand), path(right_hand)
    for a, b in zip(left, right):
        # 2 cm apart on average: not two joints sitting on the chest's own origin.
        if np.mean(np.linalg.norm(gpos[:, a] - gpos[:, b], axis=-1)) > 0.02:
            return a, b
    return None


def zero_phase_damper(values: Array, halflife: float, fps: float) -> Array:
    """Exponential halflife damper (F, ...) run forward then backward over the frames: smoothing without lag.

    Each pass moves toward the next sample by `1 - 2^(-dt / halflife)`; a halflife of 0 returns a copy.
    """
    out = np.array(values, dtype=np.float64, copy=True)
    if halflife <= 0.0 or out.shape[0] < 2:
        return out
    alpha = 1.0 - np.exp(-np.log(2.0) / (halflife * fps))
    for i in range(1, out.shape[0]):
        out[i] = out[i - 1] + alpha * (out[i] - out[i - 1])
    for i in range(out.shape[0] - 2, -1, -1):
        out[i] = out[i + 1] + alpha * (out[i] - out[i + 1])
    return out


def _fill_gaps(directions: Array) -> Array:
    """Replace NaN rows by the nearest earlier valid row (the first valid one before it); +Z if none is valid."""
    valid = ~np.isnan(directions[:, 0])
    if not np.any(valid):
        return np.tile(_FORWARD, (directions.shape[0], 1))
    idx = np.where(valid, np.arange(len(valid)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(valid))
    return directions[idx]


def facing_directions(
    clip: Clip,
    roles: dict[str, str] | None = None,
    *,
    facing_halflife: float = 0.1,
    spine_weight: float = 0.5,
    global_transforms: tuple[Array, Array] | None = None,
) -> Array:
    """Unit facing directions on the ground (F, 3), smoothed; see the module docstring for the method."""
    skeleton = clip.skeleton
    roles = bone_roles(skeleton) if roles is None else roles
    idx = role_indices(skeleton, roles)
    for role in ("hips", "left_foot", "right_foot"):
        if role not in idx:
            raise SkeletonError(f"root extraction needs the {role!r} bone role", hint="add it to the role map")
    grot, gpos = clip.global_transforms() if global_transforms is None else global_transforms
    hips = idx["hips"]

    if "left_upper_leg" in idx and "right_upper_leg" in idx:
        hips_left = gpos[:, idx["left_upper_leg"]] - gpos[:, idx["right_upper_leg"]]
    else:
        # The feet swing front and back but are on average beside the pelvis: their mean offset in the
        # hips' frame is a pelvis-fixed lateral axis.
        feet = gpos[:, idx["left_foot"]] - gpos[:, idx["right_foot"]]
        lateral = np.mean(quat.inv_rotate(grot[:, hips], feet), axis=0)
        hips_left = quat.rotate(grot[:, hips], lateral)
    facing = _unit_or_nan(_ground_forward(hips_left))

    if spine_weight > 0.0 and "left_hand" in idx and "right_hand" in idx:
        pair = _shoulder_pair(skeleton, idx["left_hand"], idx["right_hand"], gpos, hips)
        if pair is not None:
            chest_facing = _unit_or_nan(_ground_forward(gpos[:, pair[0]] - gpos[:, pair[1]]))
            blended = (1.0 - spine_weight) * facing + spine_weight * chest_facing
            # Where one of the two has no heading, the other alone decides.
            blended = np.where(np.isnan(facing), chest_facing, np.where(np.isnan(chest_facing), facing, blended))
            facing = _unit_or_nan(blended)

    facing = _fill_gaps(facing)
    smooth = _unit_or_nan(zero_phase_damper(facing, facing_halflife, clip.fps))
    # A full reversal inside the smoothing window can cancel to zero: keep the raw facing there.
    return np.where(np.isnan(smooth), facing, smooth)


def extract_root(
    clip: Clip,
    roles: dict[str, str] | None = None,
    *,
    facing_halflife: float = 0.1,
    spine_weight: float = 0.5,
    position_halflife: float = 0.0,
    global_transforms: tuple[Array, Array] | None = None,
) -> RootTrajectory:
    """Root trajectory of a clip.

    roles: role map (auto-detected when None). facing_halflife: seconds, halflife of each pass of the
    zero-phase facing damper. spine_weight: share of the chest facing in the blend with the hips
    (0 = hips only). position_halflife: seconds, optional zero-phase smoothing of the ground position
    (0 = the hips projected exactly). global_transforms: the clip's (rotations, positions) from forward
    kinematics when the caller already has them (they are computed otherwise).
    """
    for name, value, upper in (("facing_halflife", facing_halflife, np.inf), ("spine_weight", spine_weight, 1.0),
                               ("position_halflife", position_halflife, np.inf)):
        if not 0.0 <= value <= upper:
            raise StatematchError(
                f"extract_root: {name} must be within [0, {upper}], got {value!r}", path=clip.source_path
            )
    roles = bone_roles(clip.skeleton) if roles is None else roles
    transforms = clip.global_transforms() if global_transforms is None else global_transforms
    hips = clip.skeleton.index(roles["hips"]) if "hips" in roles else None
    if hips is None:
        raise SkeletonError("root extraction needs the 'hips' bone role", hint="add it to the role map")
    directions = facing_directions(
        clip, roles, facing_halflife=facing_halflife, spine_weight=spine_weight, global_transforms=transforms
    )
    positions = transforms[1][:, hips].copy()
    positions[:, 1] = 0.0
    positions = zero_phase_damper(positions, position_halflife, clip.fps)
    rotations = quat.from_yaw(np.arctan2(directions[:, 0], directions[:, 2]))
    # Recompute from the quaternion so `directions == rotate(rotations, +Z)` holds to rounding.
    directions = quat.rotate(rotations, _FORWARD)
    directions[:, 1] = 0.0
    velocities = linear_velocities(positions, clip.fps)
    velocities[:, 1] = 0.0
    yaw_rate = _angular_velocities(rotations, clip.fps)[:, 1]
    return RootTrajectory(
        positions=positions,
        rotations=rotations,
        directions=directions,
        velocities=velocities,
        angular_velocities=yaw_rate,
    )
