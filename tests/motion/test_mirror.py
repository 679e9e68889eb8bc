"""Mirroring: partner maps by name, involution, reflected global pose with sides swapped, real rigs (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip
from engine.motion.mirror import mirror_clip, mirror_joint_map, mirror_positions, mirror_rotations
from engine.motion.root import extract_root
from engine.motion.skeleton import Skeleton

SPEC = [
    ("joint_Root", None), ("Hips", "joint_Root"), ("Spine", "Hips"), ("Head", "Spine"),
    ("UpperLeg_L", "Hips"), ("LowerLeg_L", "UpperLeg_L"), ("Foot_L", "LowerLeg_L"), ("Toes_L", "Foot_L"),
    ("UpperLeg_R", "Hips"), ("LowerLeg_R", "UpperLeg_R"), ("Foot_R", "LowerLeg_R"), ("Toes_R", "Foot_R"),
    ("LeftCollar", "Spine"), ("LeftWrist", "LeftCollar"), ("lhand", "LeftWrist"),
    ("RightCollar", "Spine"), ("RightWrist", "RightCollar"), ("rhand", "RightWrist"),
    ("CC_Base_L_Eye", "Head"), ("CC_Base_R_Eye", "Head"),
]
NAMES = [n for n, _ in SPEC]


def random_clip(frames=40, seed=0, asymmetric_rest=True) -> Clip:
    """Random motion on an (optionally asymmetric) rig; every joint translates, like Bandai's 6 channels."""
    rng = np.random.default_rng(seed)
    parents = [NAMES.index(p) if p else -1 for _, p in SPEC]
    offsets = rng.normal(0.0, 0.2, (len(NAMES), 3)) if asymmetric_rest else np.zeros((len(NAMES), 3))
    skeleton = Skeleton(NAMES, parents, offsets, end_sites={7: (0.0, -0.02, 0.1), 11: (0.01, -0.02, 0.1)})
    rot = quat.normalize(rng.normal(size=(frames, len(NAMES), 4)))
    pos = offsets + rng.normal(0.0, 0.05, (frames, len(NAMES), 3))
    return Clip(skeleton, 30.0, rot, pos, name="take", source_path="take.bvh")


def test_joint_map_pairs_left_and_right_by_name():
    skeleton = random_clip().skeleton
    m = mirror_joint_map(skeleton)
    pairs = {NAMES[a]: NAMES[b] for a, b in enumerate(m)}
    assert pairs["UpperLeg_L"] == "UpperLeg_R" and pairs["Toes_R"] == "Toes_L"
    assert pairs["LeftWrist"] == "RightWrist" and pairs["lhand"] == "rhand"
    assert pairs["CC_Base_L_Eye"] == "CC_Base_R_Eye"
    for centre in ("joint_Root", "Hips", "Spine", "Head"):
        assert pairs[centre] == centre
    assert np.array_equal(m[m], np.arange(len(NAMES)))


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_mirroring_twice_is_identity(axis):
    clip = random_clip()
    twice = mirror_clip(mirror_clip(clip, axis=axis), axis=axis)
    assert np.abs(twice.local_rotations - clip.local_rotations).max() < 1e-9
    assert np.abs(twice.local_positions - clip.local_positions).max() < 1e-9
    assert np.abs(twice.skeleton.offsets - clip.skeleton.offsets).max() < 1e-9
    assert twice.skeleton.end_sites == clip.skeleton.end_sites
    assert twice.name == clip.name


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_mirrored_global_pose_is_the_reflection_with_sides_swapped(axis):
    clip = random_clip(asymmetric_rest=True)
    mirrored = mirror_clip(clip, axis=axis)
    assert mirrored.name == "take_mirror" and mirrored.source_path == "take.bvh"
    m = mirror_joint_map(clip.skeleton)
    grot, gpos = clip.global_transforms()
    mrot, mpos = mirrored.global_transforms()
    assert np.allclose(mpos, mirror_positions(gpos[:, m], axis), atol=1e-12)
    # Rotations: the reflected partner's rotation times one constant rest correction per joint.
    correction = quat.mul(quat.inv(mirror_rotations(grot[:, m], axis)), mrot)
    aligned = np.where((correction * correction[:1]).sum(-1, keepdims=True) < 0, -correction, correction)
    assert np.abs(aligned - aligned[:1]).max() < 1e-9
    # The mirrored clip keeps the original rig.
    assert mirrored.skeleton is clip.skeleton


def _orient(clip: Clip, frames: np.ndarray) -> Clip:
    """The same motion on a rig whose joint frames are turned by `frames` (J, 4) (joint orients baked into
    the offsets, as Bandai's rig does): global frames G_j F_j, offsets F_parent⁻¹ o, forward kinematics
    unchanged."""
    sk = clip.skeleton
    parents = np.asarray(sk.parents)
    f_parent = np.where((parents >= 0)[:, None], frames[np.maximum(parents, 0)], quat.identity())
    offsets = quat.rotate(quat.inv(f_parent), sk.offsets)
    ends = {j: tuple(quat.rotate(quat.inv(frames[j]), np.asarray(v))) for j, v in sk.end_sites.items()}
    rot = quat.mul(quat.mul(quat.inv(f_parent), clip.local_rotations), frames)
    pos = quat.rotate(quat.inv(f_parent), clip.local_positions)
    return Clip(Skeleton(sk.names, sk.parents, offsets, ends), clip.fps, rot, pos, name=clip.name)


def test_mirroring_on_an_oriented_rig_gives_rotations_in_the_rigs_own_convention():
    from engine.motion.synth import generate_clip

    plain = generate_clip("walk_forward")
    m = mirror_joint_map(plain.skeleton)
    # Joint frames turned by quarter turns, mirrored between sides the way rigging tools do it (right =
    # left reflected, then turned half a turn about its bone), so the rest offsets are not symmetric.
    rng = np.random.default_rng(3)
    axes = np.eye(3)[rng.integers(0, 3, plain.skeleton.num_joints)]
    frames = quat.from_axis_angle(axes, rng.integers(0, 4, plain.skeleton.num_joints) * (np.pi / 2))
    left = [j for j in range(len(m)) if m[j] > j]
    frames[m[left]] = mirror_rotations(frames[left])
    oriented = _orient(plain, frames)
    assert not np.allclose(oriented.skeleton.offsets, mirror_positions(oriented.skeleton.offsets[m]), atol=1e-3)
    mirrored = mirror_clip(oriented)
    # Global pose: the reflection with sides swapped (the synthetic rig's bones are symmetric: exact).
    assert np.allclose(mirrored.global_positions(), mirror_positions(oriented.global_positions()[:, m]), atol=1e-9)
    # Local rotations: those of the plain mirror, re-expressed in the oriented rig's frames, so mirrored and
    # original poses blend joint by joint.
    want = _orient(mirror_clip(plain), frames)
    assert np.abs(quat.angle_between(mirrored.local_rotations, want.local_rotations)).max() < 1e-6
    twice = mirror_clip(mirrored)
    assert np.abs(twice.local_rotations - oriented.local_rotations).max() < 1e-9
    assert np.abs(twice.local_positions - oriented.local_positions).max() < 1e-9


def test_default_axis_is_x():
    clip = random_clip()
    assert np.array_equal(mirror_clip(clip).local_positions, mirror_clip(clip, axis="x").local_positions)
    assert not np.array_equal(mirror_clip(clip).local_positions, mirror_clip(clip, axis="z").local_positions)


def test_explicit_joint_map_is_used_and_checked():
    clip = random_clip()
    identity = np.arange(len(NAMES))
    # With the identity map nothing is swapped: a plain reflection.
    plain = mirror_clip(clip, joint_map=identity)
    assert np.allclose(plain.global_positions(), mirror_positions(clip.global_positions()), atol=1e-12)
    broken = identity.copy()
    broken[NAMES.index("Foot_L")] = NAMES.index("Foot_R")  # not symmetric
    with pytest.raises(SkeletonError, match="not symmetric"):
        mirror_clip(clip, joint_map=broken)
    wrong_parents = identity.copy()
    a, b = NAMES.index("Foot_L"), NAMES.index("LeftWrist")
    wrong_parents[a], wrong_parents[b] = b, a
    with pytest.raises(SkeletonError, match="parents"):
        mirror_clip(clip, joint_map=wrong_parents)
    with pytest.raises(SkeletonError, match="integers"):
        mirror_clip(clip, joint_map=np.zeros(3))


def test_unknown_axis_is_a_clear_error():
    with pytest.raises(StatematchError) as err:
        mirror_clip(random_clip(), axis="w")
    assert "'w'" in str(err.value) and "'x'" in err.value.hint


# (take, how far mirrored joints may sit from the reflected originals: the rig's left/right bone length
# differences, whether mirroring twice restores the local rotations to 1e-4 (rigs whose single-bone joints'
# frames differ between sides by quarter turns, see engine.motion.mirror))
REAL = [
    ("bandai-namco-nc/dataset-2/dataset-2_walk-turn-left_normal_001.bvh", 2e-5, True),
    ("cmu-iclone/002_01.bvh", 3e-3, False),
    ("cmu-bvh11/131_01.bvh", 4e-2, False),
    ("lafan1-bvhtools-nc/test2.bvh", 2e-5, True),
]


@pytest.mark.slow
@pytest.mark.parametrize("rel,tolerance,exact_twice", REAL)
def test_real_clips_mirror_exactly(mocap_dir, rel, tolerance, exact_twice):
    from engine.motion.bvh import load_bvh
    from engine.motion.roles import bone_roles

    clip = load_bvh(mocap_dir / rel)
    if clip.num_frames > 600:
        clip = clip.with_motion(clip.local_rotations[:600], clip.local_positions[:600])
    m = mirror_joint_map(clip.skeleton)
    roles = bone_roles(clip.skeleton)
    names = clip.skeleton.names
    for part in ("foot", "toe", "hand", "upper_leg", "lower_leg"):
        assert names[m[names.index(roles["left_" + part])]] == roles["right_" + part]
    mirrored = mirror_clip(clip)
    # The mirror keeps the rig's own bones, so left/right length differences show in the global pose.
    assert mirrored.skeleton is clip.skeleton
    assert np.allclose(mirrored.global_positions(), mirror_positions(clip.global_positions()[:, m]), atol=tolerance)
    twice = mirror_clip(mirrored)
    assert np.allclose(twice.global_positions(), clip.global_positions(), atol=2 * tolerance)
    if exact_twice:
        # Up to rounding but for micrometre bone differences, which turn the mirrored take's facing ~1e-5 rad.
        assert np.abs(twice.local_rotations - clip.local_rotations).max() < 1e-4
        assert np.abs(twice.local_positions - clip.local_positions).max() < 1e-4
    # Local rotations follow the rig's own convention: on average over the take each joint's mirrored
    # rotation is near its original one (reflecting local transforms instead differs by ~180° on Bandai).
    def mean(q):
        q = np.where((q @ q[0])[:, None] < 0, -q, q)
        return quat.normalize(q.mean(axis=0))

    parents = clip.skeleton.parents
    body = [j for j in range(clip.skeleton.num_joints) if parents[j] >= 0 and parents[parents[j]] >= 0]
    gap = [float(quat.angle_between(mean(clip.local_rotations[:, j]), mean(mirrored.local_rotations[:, j])))
           for j in body]  # (the top two joints carry the take's own turning, left or right)
    if exact_twice:  # (the CMU rigs' spread finger chains have no single convention to follow)
        assert max(gap) < np.radians(35.0)
    # The mirrored take faces and travels the reflected way.
    root, mroot = extract_root(clip), extract_root(mirrored)
    assert np.allclose(mroot.directions, mirror_positions(root.directions), atol=max(1e-5, tolerance))
    assert np.allclose(mroot.angular_velocities, -root.angular_velocities, atol=max(1e-6, tolerance))
