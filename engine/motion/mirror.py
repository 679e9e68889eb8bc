"""Mirroring clips across a plane through the origin, swapping left and right joints found by name.

A reflection S (negating one axis) maps a global transform (R, p) to (S R S, S p). Applied to every
joint's local transform with left/right partners swapped, forward kinematics of the mirrored clip gives
exactly the reflected global pose, whatever the rig's rest pose. For quaternions S R S keeps w and the
mirror axis' component and negates the two others; for positions it negates the mirror axis. Both are
sign flips, so mirroring twice restores the clip bit for bit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip
from engine.motion.roles import read_name
from engine.motion.skeleton import Skeleton

_AXES = {"x": 0, "y": 1, "z": 2}


def _side_key(name: str) -> tuple[str, tuple[str, ...]] | None:
    """(side, tokens with the side token blanked) for a sided name, None for a centre joint."""
    info = read_name(name)
    if not info.side:
        return None
    tokens = list(info.tokens)
    tokens[info.side_index] = "<side>"
    return info.side, tuple(tokens)


def mirror_joint_map(skeleton: Skeleton) -> npt.NDArray[np.int64]:
    """(J,) index of each joint's mirror partner: left/right pairs by name, the joint itself otherwise.

    Names are compared token by token with the side token (Left/Right, L/R, l/r prefixes or suffixes)
    blanked, so `LeftUpLeg`/`RightUpLeg`, `UpperLeg_L`/`UpperLeg_R`, `CC_Base_L_Thigh`/`CC_Base_R_Thigh`
    and `lhand`/`rhand` pair up. A sided joint without a partner maps to itself.
    """
    by_key: dict[tuple[str, ...], dict[str, list[int]]] = {}
    for j, name in enumerate(skeleton.names):
        key = _side_key(name)
        if key is not None:
            by_key.setdefault(key[1], {}).setdefault(key[0], []).append(j)
    out = np.arange(skeleton.num_joints, dtype=np.int64)
    for sides in by_key.values():
        # Several joints reading the same (e.g. "LeftHand" and "Left_Hand") pair up in index order.
        for left, right in zip(sides.get("L", []), sides.get("R", [])):
            out[left], out[right] = right, left
    return out


def check_joint_map(skeleton: Skeleton, joint_map: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Validate a mirror joint map: (J,) indices, an involution, and consistent with the hierarchy."""
    m = np.asarray(joint_map)
    j = skeleton.num_joints
    if m.shape != (j,) or m.dtype.kind not in "iu":
        raise SkeletonError(f"mirror joint map must be ({j},) integers, got shape {m.shape} of {m.dtype}")
    m = m.astype(np.int64)
    if np.any(m < 0) or np.any(m >= j):
        raise SkeletonError(f"mirror joint map has indices outside 0..{j - 1}")
    bad = np.flatnonzero(m[m] != np.arange(j))
    if bad.size:
        a = int(bad[0])
        raise SkeletonError(
            f"mirror joint map is not symmetric: {skeleton.names[a]!r} maps to {skeleton.names[m[a]]!r}, "
            f"which maps to {skeleton.names[m[m[a]]]!r}",
            hint="each joint's partner must map back to it",
        )
    parents = skeleton.parents
    for a in range(j):
        p, q = parents[a], parents[m[a]]
        if (p < 0) != (q < 0) or (p >= 0 and m[p] != q):
            raise SkeletonError(
                f"mirror partners {skeleton.names[a]!r} and {skeleton.names[m[a]]!r} have parents that are not "
                "partners of each other",
                hint="pass an explicit joint_map to mirror_clip",
            )
    return m


def _axis_index(axis: str) -> int:
    if axis not in _AXES:
        raise StatematchError(f"unknown mirror axis {axis!r}", hint="use 'x' (the YZ plane, default), 'y' or 'z'")
    return _AXES[axis]


def mirror_rotations(rotations: npt.ArrayLike, axis: str = "x") -> npt.NDArray[np.float64]:
    """Reflect quaternions (..., 4): keep w and the axis component, negate the other two."""
    a = _axis_index(axis)
    sign = -np.ones(4)
    sign[0] = 1.0
    sign[1 + a] = 1.0
    return np.asarray(rotations, dtype=np.float64) * sign


def mirror_positions(positions: npt.ArrayLike, axis: str = "x") -> npt.NDArray[np.float64]:
    """Reflect positions or directions (..., 3) across the plane normal to `axis`."""
    sign = np.ones(3)
    sign[_axis_index(axis)] = -1.0
    return np.asarray(positions, dtype=np.float64) * sign


def mirror_skeleton(skeleton: Skeleton, joint_map: npt.NDArray[np.int64], axis: str = "x") -> Skeleton:
    """The skeleton with each joint's rest offset (and End Site) taken from its partner, reflected."""
    sign = np.ones(3)
    sign[_axis_index(axis)] = -1.0
    end_sites = {
        int(j): tuple(float(v) for v in np.asarray(skeleton.end_sites[int(joint_map[j])]) * sign)
        for j in range(skeleton.num_joints)
        if int(joint_map[j]) in skeleton.end_sites
    }
    return Skeleton(skeleton.names, skeleton.parents, skeleton.offsets[joint_map] * sign, end_sites)


def mirror_clip(clip: Clip, *, axis: str = "x", joint_map: npt.ArrayLike | None = None) -> Clip:
    """The clip reflected across the plane normal to `axis` ("x": the YZ plane), left and right swapped.

    joint_map: (J,) partner indices (default `mirror_joint_map(clip.skeleton)`). The result is named
    `<name>_mirror`; mirroring it again restores the original exactly.
    """
    _axis_index(axis)
    m = check_joint_map(clip.skeleton, mirror_joint_map(clip.skeleton) if joint_map is None else joint_map)
    name = clip.name[: -len("_mirror")] if clip.name.endswith("_mirror") else clip.name + "_mirror"
    return Clip(
        skeleton=mirror_skeleton(clip.skeleton, m, axis),
        fps=clip.fps,
        local_rotations=mirror_rotations(clip.local_rotations[:, m], axis),
        local_positions=mirror_positions(clip.local_positions[:, m], axis),
        name=name,
        source_path=clip.source_path,
    )
