"""Mirroring: partner maps by name, involution, reflected global pose with sides swapped, real rigs (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip
from engine.motion.mirror import mirror_clip, mirror_joint_map, mirror_positions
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
    # Rotations too: every reflected axis of a joint's frame matches the partner's reflected axis.
    for v in np.eye(3):
        got = quat.rotate(mrot, mirror_positions(v, axis))
        want = mirror_positions(quat.rotate(grot[:, m], v), axis)
        assert np.allclose(got, want, atol=1e-12)
    # The mirrored rest pose is the reflected rest pose as well.
    assert np.allclose(mirrored.skeleton.offsets, mirror_positions(clip.skeleton.offsets[m], axis))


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


REAL = [
    "bandai-namco-nc/dataset-2/dataset-2_walk-turn-left_normal_001.bvh",
    "cmu-iclone/002_01.bvh",
    "cmu-bvh11/131_01.bvh",
    "lafan1-bvhtools-nc/test2.bvh",
]


@pytest.mark.slow
@pytest.mark.parametrize("rel", REAL)
def test_real_clips_mirror_exactly(mocap_dir, rel):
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
    assert np.allclose(mirrored.global_positions(), mirror_positions(clip.global_positions()[:, m]), atol=1e-9)
    twice = mirror_clip(mirrored)
    assert np.abs(twice.local_rotations - clip.local_rotations).max() < 1e-9
    # The mirrored take faces and travels the reflected way.
    root, mroot = extract_root(clip), extract_root(mirrored)
    assert np.allclose(mroot.directions, mirror_positions(root.directions), atol=1e-6)
    assert np.allclose(mroot.angular_velocities, -root.angular_velocities, atol=1e-6)
