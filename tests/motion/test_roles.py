"""Bone-role detection on synthetic rigs in each naming style we meet, overrides, errors; real rigs (slow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.core.errors import SkeletonError
from engine.motion.roles import ROLE_NAMES, bone_roles, read_name, tokenize
from engine.motion.skeleton import Skeleton


def make_skeleton(spec: list[tuple[str, str | None]]) -> Skeleton:
    """Skeleton from (name, parent name) pairs listed parents first; offsets are irrelevant for roles."""
    names = [n for n, _ in spec]
    parents = [names.index(p) if p is not None else -1 for _, p in spec]
    return Skeleton(names, parents, np.zeros((len(names), 3)))


def chain(*names: str, parent: str | None) -> list[tuple[str, str | None]]:
    out = []
    for n in names:
        out.append((n, parent))
        parent = n
    return out


def rig(hips, spine_chain, head, legs, arms, root=None, extra=()):
    """A humanoid from per-side name lists: legs[side] = (upper, lower, foot, toe), arms[side] = chain to hand."""
    spec = []
    if root:
        spec.append((root, None))
    spec.append((hips, root))
    for side in ("L", "R"):
        spec += chain(*legs[side], parent=hips)
    spec += chain(*spine_chain, head, parent=hips)
    for side in ("L", "R"):
        spec += chain(*arms[side], parent=spine_chain[-1])
    spec += list(extra)
    return make_skeleton(spec)


RIGS = {
    "lafan1": (
        rig("Hips", ["Spine", "Spine1", "Spine2", "Neck"], "Head",
            {"L": ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe"], "R": ["RightUpLeg", "RightLeg", "RightFoot", "RightToe"]},
            {"L": ["LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"], "R": ["RightShoulder", "RightArm", "RightForeArm", "RightHand"]}),
        {"hips": "Hips", "spine": "Spine", "head": "Head", "left_foot": "LeftFoot", "left_toe": "LeftToe",
         "left_upper_leg": "LeftUpLeg", "left_lower_leg": "LeftLeg", "left_hand": "LeftHand", "right_foot": "RightFoot"},
    ),
    "bandai": (
        rig("Hips", ["Spine", "Chest", "Neck"], "Head",
            {"L": ["UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"], "R": ["UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"]},
            {"L": ["Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L"], "R": ["Shoulder_R", "UpperArm_R", "LowerArm_R", "Hand_R"]},
            root="joint_Root"),
        {"hips": "Hips", "spine": "Spine", "left_foot": "Foot_L", "right_toe": "Toes_R", "left_upper_leg": "UpperLeg_L",
         "right_lower_leg": "LowerLeg_R", "right_hand": "Hand_R"},
    ),
    "cmu_3dsmax": (
        rig("Hips", ["lowerback", "Chest", "Chest2", "lowerneck", "Neck"], "Head",
            {"L": ["LHipJoint", "LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"],
             "R": ["RHipJoint", "RightHip", "RightKnee", "RightAnkle", "RightToe"]},
            {"L": ["LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "lhand", "LFingers"],
             "R": ["RightCollar", "RightShoulder", "RightElbow", "RightWrist", "rhand", "RFingers"]}),
        {"hips": "Hips", "spine": "lowerback", "left_upper_leg": "LeftHip", "left_lower_leg": "LeftKnee",
         "left_foot": "LeftAnkle", "left_toe": "LeftToe", "left_hand": "LeftWrist", "right_hand": "RightWrist"},
    ),
    "cmu_cgspeed": (
        rig("Hips", ["LowerBack", "Spine", "Spine1", "Neck", "Neck1"], "Head",
            {"L": ["LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"],
             "R": ["RHipJoint", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]},
            {"L": ["LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand", "LeftFingerBase"],
             "R": ["RightShoulder", "RightArm", "RightForeArm", "RightHand", "RightFingerBase"]}),
        {"spine": "LowerBack", "left_upper_leg": "LeftUpLeg", "left_lower_leg": "LeftLeg", "left_toe": "LeftToeBase",
         "right_hand": "RightHand"},
    ),
    "character_creator": (
        rig("CC_Base_Hip", ["CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02", "CC_Base_NeckTwist01"], "CC_Base_Head",
            {"L": ["CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_L_Foot", "CC_Base_L_ToeBase"],
             "R": ["CC_Base_R_Thigh", "CC_Base_R_Calf", "CC_Base_R_Foot", "CC_Base_R_ToeBase"]},
            {"L": ["CC_Base_L_Clavicle", "CC_Base_L_Upperarm", "CC_Base_L_Forearm", "CC_Base_L_Hand"],
             "R": ["CC_Base_R_Clavicle", "CC_Base_R_Upperarm", "CC_Base_R_Forearm", "CC_Base_R_Hand"]},
            root="RL_BoneRoot",
            extra=[("CC_Base_L_ToeBaseShareBone", "CC_Base_L_Foot"), ("CC_Base_L_CalfTwist01", "CC_Base_L_Calf"),
                   ("CC_Base_L_ThighTwist01", "CC_Base_L_Thigh"), ("CC_Base_L_BigToe1", "CC_Base_L_ToeBase"),
                   ("CC_Base_L_KneeShareBone", "CC_Base_L_Calf"), ("CC_Base_FacialBone", "CC_Base_Head")]),
        {"hips": "CC_Base_Hip", "spine": "CC_Base_Waist", "head": "CC_Base_Head", "left_toe": "CC_Base_L_ToeBase",
         "left_lower_leg": "CC_Base_L_Calf", "left_upper_leg": "CC_Base_L_Thigh", "left_hand": "CC_Base_L_Hand"},
    ),
    "unreal": (
        rig("pelvis", ["spine_01", "spine_02", "spine_03", "neck_01"], "head",
            {"L": ["thigh_l", "calf_l", "foot_l", "ball_l"], "R": ["thigh_r", "calf_r", "foot_r", "ball_r"]},
            {"L": ["clavicle_l", "upperarm_l", "lowerarm_l", "hand_l"], "R": ["clavicle_r", "upperarm_r", "lowerarm_r", "hand_r"]},
            root="root", extra=[("ik_foot_root", "root"), ("ik_foot_l", "ik_foot_root"), ("calf_twist_01_l", "calf_l")]),
        {"hips": "pelvis", "spine": "spine_01", "left_foot": "foot_l", "left_toe": "ball_l", "left_lower_leg": "calf_l"},
    ),
    "mixamo": (
        rig("mixamorig:Hips", ["mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Neck"], "mixamorig:Head",
            {"L": ["mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:LeftFoot", "mixamorig:LeftToeBase"],
             "R": ["mixamorig:RightUpLeg", "mixamorig:RightLeg", "mixamorig:RightFoot", "mixamorig:RightToeBase"]},
            {"L": ["mixamorig:LeftShoulder", "mixamorig:LeftArm", "mixamorig:LeftForeArm", "mixamorig:LeftHand"],
             "R": ["mixamorig:RightShoulder", "mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand"]},
            extra=[("mixamorig:HeadTop_End", "mixamorig:Head"), ("mixamorig:LeftToe_End", "mixamorig:LeftToeBase")]),
        {"hips": "mixamorig:Hips", "head": "mixamorig:Head", "left_toe": "mixamorig:LeftToeBase"},
    ),
}


@pytest.mark.parametrize("rig_name", sorted(RIGS))
def test_detects_every_role_for_each_naming_style(rig_name):
    skeleton, expected = RIGS[rig_name]
    roles = bone_roles(skeleton)
    assert tuple(roles) == ROLE_NAMES
    for role, joint in expected.items():
        assert roles[role] == joint, role
    # Hierarchy sanity holds whatever the names: toe < foot < lower leg < upper leg < hips.
    for side in ("left", "right"):
        path = [roles[f"{side}_{r}"] for r in ("toe", "foot", "lower_leg", "upper_leg")] + [roles["hips"]]
        for child, parent in zip(path, path[1:]):
            assert is_below(skeleton, child, parent)
    assert is_below(skeleton, roles["head"], roles["spine"])
    assert roles["left_foot"] != roles["right_foot"]


def is_below(skeleton: Skeleton, child: str, ancestor: str) -> bool:
    j, a = skeleton.index(child), skeleton.index(ancestor)
    while j >= 0:
        j = int(skeleton.parents[j])
        if j == a:
            return True
    return False


def test_tokenizer_reads_case_separators_and_glued_sides():
    assert tokenize("CC_Base_L_ToeBase") == ("cc", "base", "l", "toe", "base")
    assert tokenize("LeftUpLeg") == ("left", "up", "leg")
    assert tokenize("lowerback") == ("lower", "back")
    assert tokenize("lhand") == ("l", "hand")
    assert tokenize("mixamorig:LeftHand") == ("left", "hand")
    assert tokenize("Spine1") == ("spine", "1")
    assert read_name("UpperLeg_L").side == "L"
    assert read_name("RHipJoint").side == "R"
    assert read_name("Bip01 R Thigh").body == ("thigh",)
    assert read_name("lowerneck").side == ""  # a leading 'l' of a real word is not a side
    assert read_name("CC_Base_R_CalfTwist01").helper


def test_a_foot_named_joint_outside_the_legs_is_not_taken():
    skeleton, _ = RIGS["lafan1"]
    spec = [(n, skeleton.names[p] if p >= 0 else None) for n, p in zip(skeleton.names, skeleton.parents)]
    # A prop called like a foot, hanging off the hand, must lose to the real foot under the leg chain.
    spec.append(("L_Foot", "LeftHand"))
    roles = bone_roles(make_skeleton(spec))
    assert roles["left_foot"] == "LeftFoot"


def test_override_wins_and_anchors_the_leg_chain():
    skeleton, _ = RIGS["cmu_3dsmax"]
    roles = bone_roles(skeleton, {"left_foot": "LeftToe", "spine": "Chest"})
    assert roles["left_foot"] == "LeftToe"
    assert roles["spine"] == "Chest"
    # The rest of the left leg is found above the overridden foot.
    assert roles["left_lower_leg"] == "LeftKnee"
    assert roles["right_foot"] == "RightAnkle"


def test_override_naming_an_unknown_joint_suggests_a_close_one():
    skeleton, _ = RIGS["lafan1"]
    with pytest.raises(SkeletonError) as err:
        bone_roles(skeleton, {"left_foot": "LeftFot"})
    assert "LeftFot" in str(err.value) and "left_foot" in str(err.value)
    assert err.value.hint is not None and "LeftFoot" in err.value.hint


def test_override_naming_an_unknown_role_suggests_a_close_one():
    skeleton, _ = RIGS["lafan1"]
    with pytest.raises(SkeletonError) as err:
        bone_roles(skeleton, {"left_feet": "LeftFoot"})
    assert "left_feet" in str(err.value)
    assert "left_foot" in err.value.hint


def test_missing_required_role_names_it_with_a_hint():
    skeleton = make_skeleton([("Root", None), ("Body", "Root"), ("Thing_A", "Body"), ("Thing_B", "Body")])
    with pytest.raises(SkeletonError) as err:
        bone_roles(skeleton)
    assert "'hips'" in str(err.value) or "'left_foot'" in str(err.value)
    assert "override" in err.value.hint
    # With overrides for the required roles the same skeleton works; optional roles are simply absent.
    roles = bone_roles(skeleton, {"hips": "Body", "left_foot": "Thing_A", "right_foot": "Thing_B"})
    assert roles == {"hips": "Body", "left_foot": "Thing_A", "right_foot": "Thing_B"}


def test_missing_foot_is_reported_as_the_foot_role():
    skeleton = make_skeleton(chain("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", parent=None) + [("RightUpLeg", "Hips")])
    with pytest.raises(SkeletonError, match="right_foot"):
        bone_roles(skeleton)


# One file per distinct skeleton of the real data, with the joints each role must get.
REAL_RIGS = {
    "bandai-namco-nc/dataset-1/dataset-1_walk_normal_001.bvh": dict(
        hips="Hips", spine="Spine", head="Head", left_foot="Foot_L", right_foot="Foot_R", left_toe="Toes_L",
        right_toe="Toes_R", left_hand="Hand_L", right_hand="Hand_R", left_upper_leg="UpperLeg_L",
        right_upper_leg="UpperLeg_R", left_lower_leg="LowerLeg_L", right_lower_leg="LowerLeg_R"),
    "cmu-bvh11/131_01.bvh": dict(
        hips="Hips", spine="lowerback", head="Head", left_foot="LeftAnkle", right_foot="RightAnkle", left_toe="LeftToe",
        right_toe="RightToe", left_hand="LeftWrist", right_hand="RightWrist", left_upper_leg="LeftHip",
        right_upper_leg="RightHip", left_lower_leg="LeftKnee", right_lower_leg="RightKnee"),
    "cmu-iclone/002_01.bvh": dict(
        hips="CC_Base_Hip", spine="CC_Base_Waist", head="CC_Base_Head", left_foot="CC_Base_L_Foot",
        right_foot="CC_Base_R_Foot", left_toe="CC_Base_L_ToeBase", right_toe="CC_Base_R_ToeBase",
        left_hand="CC_Base_L_Hand", right_hand="CC_Base_R_Hand", left_upper_leg="CC_Base_L_Thigh",
        right_upper_leg="CC_Base_R_Thigh", left_lower_leg="CC_Base_L_Calf", right_lower_leg="CC_Base_R_Calf"),
    "debian-assimp-testmodels/01_01.bvh": dict(
        hips="Hips", spine="LowerBack", head="Head", left_foot="LeftFoot", right_foot="RightFoot", left_toe="LeftToeBase",
        right_toe="RightToeBase", left_hand="LeftHand", right_hand="RightHand", left_upper_leg="LeftUpLeg",
        right_upper_leg="RightUpLeg", left_lower_leg="LeftLeg", right_lower_leg="RightLeg"),
    "debian-assimp-testmodels/Boxing_Toes.bvh": dict(
        hips="Hips", spine="Ab", head="Head", left_foot="LeftAnkle", right_foot="RightAnkle", left_toe="LeftToes",
        right_toe="RightToes", left_hand="LeftWrist", right_hand="RightWrist", left_upper_leg="LeftHip",
        right_upper_leg="RightHip", left_lower_leg="LeftKnee", right_lower_leg="RightKnee"),
    "lafan1-bvhtools-nc/test.bvh": dict(
        hips="Hips", spine="Spine", head="Head", left_foot="LeftFoot", right_foot="RightFoot", left_toe="LeftToe",
        right_toe="RightToe", left_hand="LeftHand", right_hand="RightHand", left_upper_leg="LeftUpLeg",
        right_upper_leg="RightUpLeg", left_lower_leg="LeftLeg", right_lower_leg="RightLeg"),
}


def skeleton_key(path: Path) -> tuple[str, ...]:
    """The joint names declared in a BVH header (a cheap way to group files by skeleton)."""
    names = []
    with open(path, "rb") as fh:
        for raw in fh:
            tokens = raw.split()
            if tokens[:1] in ([b"ROOT"], [b"JOINT"]):
                names.append(tokens[1].decode("latin-1"))
            elif tokens[:1] == [b"MOTION"]:
                break
    return tuple(names)


def same_rig(a: tuple[str, ...], b: tuple[str, ...]) -> bool:
    """One name list contains the other (the CC rig comes with and without an extra RL_BoneRoot)."""
    return set(a) <= set(b) or set(b) <= set(a)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*header says")  # Boxing_Toes.bvh's known frame-count quirk
def test_every_real_file_gets_all_roles(mocap_dir):
    from engine.motion import bvh

    expected_by_key = {}
    for rel, roles in REAL_RIGS.items():
        expected_by_key[skeleton_key(mocap_dir / rel)] = (rel, roles)
    files = sorted(mocap_dir.rglob("*.bvh"))
    assert len(files) >= 270
    checked = {}
    for path in files:
        key = skeleton_key(path)
        # Every file's rig is one of the known ones (so its expectations below cover it)...
        assert any(same_rig(known, key) for known in expected_by_key), path
        if key in checked:
            continue
        # ...and one parsed file per distinct skeleton keeps this fast.
        clip = bvh.load_bvh(path)
        roles = bone_roles(clip.skeleton)
        ref = next(r for k, (_, r) in expected_by_key.items() if same_rig(k, key))
        assert roles == ref, path
        checked[key] = path
    assert len(checked) >= len(REAL_RIGS)
