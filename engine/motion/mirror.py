"""Mirroring clips across a plane through the origin, swapping left and right joints found by name.

A reflection M (negating one axis) maps a global rotation G to M G M (for quaternions: keep w and the
mirror axis' component, negate the two others) and a position p to M p. The mirrored clip keeps the
ORIGINAL skeleton: joint j's mirrored global rotation is M·G(m(j))·M · C_j, where m(j) is its partner
and C_j a constant rest correction that takes j's own child offsets onto the reflected child offsets of
its partner. Local rotations are then relative to the rig's own offsets, so a mirrored pose blends with
an original one joint by joint. (Reflecting local transforms instead keeps forward kinematics exact but,
on rigs whose offsets are not left/right symmetric in the joints' frames — e.g. Bandai's, which bake
joint orients into offsets — leaves mirrored rotations in a different convention, and blends pop.)

Local form: q'_j = C_parent⁻¹ · (M q_m(j) M) · C_j; a translating joint's position C_parent⁻¹ M p_m(j);
a joint that never translates keeps its offset. C_j: Kabsch over two or more independent child bones,
the shortest arc for one bone, twisted about it (which offsets cannot tell) to be closest to the
correction that maps the clip's own poses, turned to face along the mirror plane, onto themselves on
average; that average itself for a joint without rest bones (a leaf without End Site, or one whose
children all translate).
The corrections satisfy C_j = M C_m(j)⁻¹ M, so mirroring twice restores the clip (to rounding); the
mirrored global positions are the reflected originals with sides swapped, exactly when left and right
bone lengths match.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from engine.core import quat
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


def _kabsch(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The rotation (4,) R minimising sum |R a_i - b_i|² over vectors (K, 3)."""
    u, _, vt = np.linalg.svd(a.T @ b)
    d = 1.0 if np.linalg.det(vt.T @ u.T) >= 0.0 else -1.0
    return quat.normalize(quat.from_matrix(vt.T @ np.diag([1.0, 1.0, d]) @ u.T))


def _twist_closest(base: npt.NDArray[np.float64], axis: npt.NDArray[np.float64],
                   reference: npt.NDArray[np.float64], snap: float = math.radians(10.0)) -> npt.NDArray[np.float64]:
    """T·base with T a turn about `axis` (3,) chosen to bring it closest to `reference` (4,).

    A turn within `snap` of a quarter turn becomes that quarter turn: rigs' joint frames differ by such
    turns, and the exact value makes mirroring twice the identity to rounding.
    """
    d = quat.mul(reference, quat.inv(base))
    a = axis / np.linalg.norm(axis)
    w, s = float(d[0]), float(np.dot(d[1:], a))
    if math.hypot(w, s) < 1e-9:  # every twist is equally far: keep the shortest arc
        return base
    angle = 2.0 * math.atan2(s, w)
    quarter = round(angle / (math.pi / 2)) * (math.pi / 2)
    if abs(angle - quarter) <= snap:
        angle = quarter
    twist = np.array([math.cos(0.5 * angle), *(math.sin(0.5 * angle) * a)])
    return quat.normalize(quat.mul(twist, base))


def _mean_rotation(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Chordal mean of unit quaternions (N, 4), hemisphere-aligned to the first."""
    q = np.where((q @ q[0])[:, None] < 0.0, -q, q)
    return quat.normalize(q.mean(axis=0))


def symmetric_frames(global_rotations: npt.NDArray[np.float64], global_positions: npt.NDArray[np.float64],
                     joint_map: npt.NDArray[np.int64], axis: str = "x") -> npt.NDArray[np.float64]:
    """(J, 4) mean over frames of D_j = (M G_m(j) M)⁻¹ G_j, with every frame first turned so the body's
    left-right axis lies along the mirror axis: the correction that maps a left-right symmetric pose onto
    itself. global_rotations (F, J, 4), global_positions (F, J, 3)."""
    e = np.zeros(3)
    e[_axis_index(axis)] = 1.0
    left = np.flatnonzero(joint_map > np.arange(len(joint_map)))
    lateral = (global_positions[:, left] - global_positions[:, joint_map[left]]).sum(axis=1)
    ok = np.linalg.norm(lateral, axis=-1) > 1e-9
    align = np.tile(quat.identity(), (len(lateral), 1))
    if ok.any():
        align[ok] = quat.between(lateral[ok], np.broadcast_to(e, (int(ok.sum()), 3)))
    g = quat.mul(align[:, None], global_rotations)
    d = quat.mul(quat.inv(mirror_rotations(g[:, joint_map], axis)), g)
    return np.stack([_mean_rotation(d[:, j]) for j in range(d.shape[1])])


def rest_corrections(skeleton: Skeleton, joint_map: npt.NDArray[np.int64], symmetric: npt.NDArray[np.float64],
                     axis: str = "x", fixed: npt.NDArray[np.bool_] | None = None) -> npt.NDArray[np.float64]:
    """(J, 4) constant rotations C_j taking joint j's child offsets onto its partner's, reflected.

    Two or more independent child bones fix C_j (Kabsch); one bone fixes it up to a twist about the
    bone, taken closest to `symmetric` (J, 4) (see `symmetric_frames`, computed from the motion); a leaf's
    End Site counts as its bone; a joint with no rest bone takes `symmetric` itself. fixed (J,) marks joints that never translate (default
    all): only their offsets count as rest bones.
    """
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    joints = len(parents)
    fixed = np.ones(joints, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
    out = np.tile(quat.identity(), (joints, 1))
    for j in range(joints):
        kids = [k for k in np.flatnonzero(parents == j) if fixed[k]]
        src = offsets[kids].reshape(-1, 3)
        dst = mirror_positions(offsets[joint_map[kids]], axis).reshape(-1, 3)
        if not kids and j in skeleton.end_sites and int(joint_map[j]) in skeleton.end_sites:
            # A leaf's End Site is its rest bone.
            src = np.asarray(skeleton.end_sites[j], dtype=np.float64).reshape(1, 3)
            dst = mirror_positions(np.asarray(skeleton.end_sites[int(joint_map[j])], dtype=np.float64), axis
                                   ).reshape(1, 3)
        keep = (np.linalg.norm(src, axis=-1) > 1e-9) & (np.linalg.norm(dst, axis=-1) > 1e-9)
        src, dst = src[keep], dst[keep]
        if len(src) >= 2 and np.linalg.matrix_rank(src, tol=1e-6 * float(np.abs(src).max())) >= 2:
            out[j] = _kabsch(src, dst)
        elif len(src):
            longest = int(np.argmax(np.linalg.norm(src, axis=-1)))
            out[j] = _twist_closest(quat.between(src[longest], dst[longest]), dst[longest], symmetric[j])
        else:
            out[j] = symmetric[j]
    return out


def mirror_clip(clip: Clip, *, axis: str = "x", joint_map: npt.ArrayLike | None = None) -> Clip:
    """The clip reflected across the plane normal to `axis` ("x": the YZ plane), left and right swapped.

    joint_map: (J,) partner indices (default `mirror_joint_map(clip.skeleton)`). The result keeps the
    clip's skeleton (local rotations relative to its own offsets, see the module doc) and is named
    `<name>_mirror`; mirroring it again restores the original (to rounding).
    """
    _axis_index(axis)
    skeleton = clip.skeleton
    m = check_joint_map(skeleton, mirror_joint_map(skeleton) if joint_map is None else joint_map)
    name = clip.name[: -len("_mirror")] if clip.name.endswith("_mirror") else clip.name + "_mirror"
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    positions = np.asarray(clip.local_positions, dtype=np.float64)
    scale = max(float(np.abs(offsets).max(initial=0.0)), 1e-3)
    still = np.abs(positions - offsets).max(axis=(0, 2), initial=0.0) <= 1e-7 * scale
    # A joint counts as fixed only when its partner is too, so both sides use the same rest bones.
    fixed = still & still[m] & (parents >= 0)
    g_rot, g_pos = clip.global_transforms()
    c = rest_corrections(skeleton, m, symmetric_frames(g_rot, g_pos, m, axis), axis, fixed)
    c_parent = np.where((parents >= 0)[:, None], c[np.maximum(parents, 0)], quat.identity())
    inv_parent = quat.inv(c_parent)
    rotations = quat.mul(quat.mul(inv_parent, mirror_rotations(clip.local_rotations[:, m], axis)), c)
    moved = quat.rotate(inv_parent, mirror_positions(positions[:, m], axis))
    local_positions = np.where(fixed[None, :, None], offsets, moved)
    return Clip(
        skeleton=skeleton,
        fps=clip.fps,
        local_rotations=rotations,
        local_positions=local_positions,
        name=name,
        source_path=clip.source_path,
    )
