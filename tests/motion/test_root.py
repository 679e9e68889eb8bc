"""Root (simulation bone) extraction on synthetic walks with known facing, and on real forward walks (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip
from engine.motion.root import extract_root, zero_phase_damper
from engine.motion.skeleton import Skeleton

# A small humanoid facing +Z in its rest pose (left = +X), parents first.
JOINTS = [
    ("Hips", None, (0.0, 0.0, 0.0)),
    ("LeftUpLeg", "Hips", (0.1, -0.05, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -0.42, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -0.42, 0.0)),
    ("LeftToe", "LeftFoot", (0.0, -0.05, 0.12)),
    ("RightUpLeg", "Hips", (-0.1, -0.05, 0.0)),
    ("RightLeg", "RightUpLeg", (0.0, -0.42, 0.0)),
    ("RightFoot", "RightLeg", (0.0, -0.42, 0.0)),
    ("RightToe", "RightFoot", (0.0, -0.05, 0.12)),
    ("Spine", "Hips", (0.0, 0.12, 0.0)),
    ("Chest", "Spine", (0.0, 0.25, 0.0)),
    ("Head", "Chest", (0.0, 0.3, 0.0)),
    ("LeftArm", "Chest", (0.18, 0.2, 0.0)),
    ("LeftHand", "LeftArm", (0.5, 0.0, 0.0)),
    ("RightArm", "Chest", (-0.18, 0.2, 0.0)),
    ("RightHand", "RightArm", (-0.5, 0.0, 0.0)),
]
NAMES = [n for n, _, _ in JOINTS]


def humanoid(rest_yaw: float = 0.0) -> Skeleton:
    """The humanoid with its whole rest pose turned by `rest_yaw` (a rig whose 'forward' is another axis)."""
    turn = quat.from_yaw(rest_yaw)
    offsets = quat.rotate(turn, np.array([o for _, _, o in JOINTS]))
    parents = [NAMES.index(p) if p else -1 for _, p, _ in JOINTS]
    return Skeleton(NAMES, parents, offsets)


def walking_clip(heading, path, fps=60.0, rest_yaw=0.0, sway_deg=12.0, step_hz=1.0, pitch_deg=0.0):
    """A clip whose body faces `heading(t)` and whose hips follow `path(t)` (F, 3), with gait-like pelvis sway
    (yaw oscillation) countered by the chest, and legs swinging."""
    skeleton = humanoid(rest_yaw)
    t = np.arange(int(4.0 * fps)) / fps
    f, j = len(t), len(NAMES)
    rot = quat.identity((f, j))
    pos = np.tile(skeleton.offsets, (f, 1, 1))
    sway = np.radians(sway_deg) * np.sin(2 * np.pi * step_hz * t)
    # Undo the rig's rest turn at the hips so the world pose is the same for every rest_yaw.
    body = quat.mul(quat.from_yaw(heading(t) + sway), quat.from_yaw(-rest_yaw))
    tilt = quat.from_axis_angle(quat.rotate(quat.from_yaw(heading(t)), [1.0, 0.0, 0.0]), np.radians(pitch_deg))
    rot[:, 0] = quat.mul(tilt, body)
    pos[:, 0] = path(t) + np.array([0.0, 0.95, 0.0])
    # The chest turns against the pelvis, as in a real gait.
    rot[:, NAMES.index("Chest")] = quat.from_axis_angle([0.0, 1.0, 0.0], -2.0 * sway)
    swing = np.radians(25.0) * np.sin(2 * np.pi * step_hz * t)
    axis = quat.rotate(quat.from_yaw(rest_yaw), [1.0, 0.0, 0.0])
    rot[:, NAMES.index("LeftUpLeg")] = quat.from_axis_angle(axis, swing)
    rot[:, NAMES.index("RightUpLeg")] = quat.from_axis_angle(axis, -swing)
    return Clip(skeleton, fps, rot, pos, name="synthetic_walk")


def angle_diff(a, b):
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def circle(radius=3.0, speed=1.2):
    w = speed / radius

    def path(t):
        return np.stack([radius * (1 - np.cos(w * t)), np.zeros_like(t), radius * np.sin(w * t)], axis=-1)

    # Moving along the circle the tangent heading is w * t (0 = +Z at the start, turning toward +X).
    return path, (lambda t: w * t), w


def test_root_on_a_circular_walk_matches_the_path_and_heading():
    path, heading, w = circle()
    clip = walking_clip(heading, path)
    root = extract_root(clip)
    t = np.arange(clip.num_frames) / clip.fps
    assert root.positions.shape == (clip.num_frames, 3)
    assert np.all(root.positions[:, 1] == 0.0)
    assert np.allclose(root.positions[:, [0, 2]], path(t)[:, [0, 2]])
    # The sway (+-12 deg) is cancelled by the chest blend and the smoothing: facing follows the heading.
    err = np.degrees(np.abs(angle_diff(root.yaw, heading(t))))
    assert err.max() < 4.0
    assert np.allclose(root.directions, quat.rotate(root.rotations, [0.0, 0.0, 1.0]), atol=1e-12)
    assert np.allclose(np.linalg.norm(root.directions, axis=-1), 1.0)
    assert np.all(root.velocities[:, 1] == 0.0)
    speed = np.linalg.norm(root.velocities, axis=-1)
    assert np.allclose(speed[1:-1], 1.2, rtol=1e-3)
    # The yaw rate of a steady circle is its angular speed (ends and sway aside).
    assert np.median(root.angular_velocities) == pytest.approx(w, rel=0.05)


def test_facing_does_not_depend_on_the_rigs_rest_orientation():
    path, heading, _ = circle()
    reference = extract_root(walking_clip(heading, path))
    for rest_yaw in (np.pi / 2, -np.pi / 2, np.pi, 0.7):
        other = extract_root(walking_clip(heading, path, rest_yaw=rest_yaw))
        assert np.allclose(other.directions, reference.directions, atol=1e-9)
        assert np.allclose(other.positions, reference.positions, atol=1e-12)


def test_forward_lean_does_not_change_facing():
    path, heading, _ = circle()
    upright = extract_root(walking_clip(heading, path, sway_deg=0.0))
    leaning = extract_root(walking_clip(heading, path, sway_deg=0.0, pitch_deg=30.0))
    assert np.allclose(leaning.directions, upright.directions, atol=1e-9)


def test_velocity_direction_matches_facing_on_a_straight_walk():
    def straight(t):
        return np.stack([0.7 * t, np.zeros_like(t), 0.7 * t], axis=-1)

    root = extract_root(walking_clip(lambda t: np.full_like(t, np.pi / 4), straight))
    vdir = root.velocities / np.linalg.norm(root.velocities, axis=-1, keepdims=True)
    assert np.all(np.sum(vdir * root.directions, axis=-1) > np.cos(np.radians(3.0)))


def test_smoothing_is_zero_phase_and_halflife_zero_is_raw():
    # A step is smoothed symmetrically: no lag, so the half-way crossing stays at the step.
    x = np.zeros((201, 1))
    x[101:] = 1.0
    y = zero_phase_damper(x, 0.1, 60.0)[:, 0]
    assert y[100] < 0.5 < y[101]
    assert np.allclose(y[1:101], 1.0 - y[101:][::-1], atol=0.02)
    assert np.array_equal(zero_phase_damper(x, 0.0, 60.0), x)
    path, heading, _ = circle()
    clip = walking_clip(heading, path)
    # Hips only, so the pelvis sway is left for the smoothing to remove.
    raw = extract_root(clip, facing_halflife=0.0, spine_weight=0.0)
    smooth = extract_root(clip, facing_halflife=0.2, spine_weight=0.0)
    t = np.arange(clip.num_frames) / clip.fps
    raw_err = np.abs(angle_diff(raw.yaw, heading(t))).mean()
    smooth_err = np.abs(angle_diff(smooth.yaw, heading(t))).mean()
    assert smooth_err < 0.5 * raw_err


def test_hips_only_facing_follows_the_pelvis_sway():
    path, heading, _ = circle()
    clip = walking_clip(heading, path, sway_deg=20.0)
    t = np.arange(clip.num_frames) / clip.fps
    hips_only = extract_root(clip, spine_weight=0.0, facing_halflife=0.0)
    sway = np.radians(20.0) * np.sin(2 * np.pi * t)
    assert np.allclose(angle_diff(hips_only.yaw, heading(t) + sway), 0.0, atol=1e-9)


def test_without_upper_legs_the_feet_rest_pose_gives_the_axis():
    path, heading, _ = circle()
    clip = walking_clip(heading, path, rest_yaw=1.0)
    roles = {"hips": "Hips", "left_foot": "LeftFoot", "right_foot": "RightFoot"}
    root = extract_root(clip, roles)
    t = np.arange(clip.num_frames) / clip.fps
    assert np.degrees(np.abs(angle_diff(root.yaw, heading(t)))).max() < 13.0


def test_missing_hips_role_is_a_skeleton_error():
    path, heading, _ = circle()
    with pytest.raises(SkeletonError, match="hips"):
        extract_root(walking_clip(heading, path), {"left_foot": "LeftFoot", "right_foot": "RightFoot"})


@pytest.mark.parametrize(
    "kwargs", [dict(facing_halflife=-0.1), dict(spine_weight=1.5), dict(position_halflife=float("nan"))]
)
def test_bad_settings_are_clear_errors(kwargs):
    path, heading, _ = circle()
    with pytest.raises(StatematchError, match=next(iter(kwargs))):
        extract_root(walking_clip(heading, path), **kwargs)


def test_extraction_is_deterministic():
    path, heading, _ = circle()
    clip = walking_clip(heading, path)
    a, b = extract_root(clip), extract_root(clip)
    for field in ("positions", "rotations", "directions", "velocities", "angular_velocities"):
        assert np.array_equal(getattr(a, field), getattr(b, field))


FORWARD_WALKS = [
    "bandai-namco-nc/dataset-2/dataset-2_walk_normal_001.bvh",
    "bandai-namco-nc/dataset-2/dataset-2_walk_normal_002.bvh",
    "bandai-namco-nc/dataset-1/dataset-1_walk_feminine_001.bvh",
    "bandai-namco-nc/dataset-1/dataset-1_run_normal_001.bvh",
    "cmu-iclone/002_01.bvh",
    "cmu-iclone/005_01.bvh",
    "cmu-iclone/007_06.bvh",
]


def travel_vs_facing_deg(root):
    """Signed angle (deg) from facing to travel direction, on frames moving faster than 0.5 m/s."""
    moving = np.linalg.norm(root.velocities, axis=-1) > 0.5
    travel = np.arctan2(root.velocities[:, 0], root.velocities[:, 2])
    return np.degrees(angle_diff(travel, root.yaw))[moving]


@pytest.mark.slow
@pytest.mark.parametrize("rel", FORWARD_WALKS)
def test_real_forward_walks_travel_where_they_face(mocap_dir, rel):
    from engine.motion.bvh import load_bvh

    clip = load_bvh(mocap_dir / rel)
    root = extract_root(clip)
    diff = travel_vs_facing_deg(root)
    assert len(diff) > 0.8 * clip.num_frames - 2
    # The hips sway sideways every step, so single frames wander; the bulk of them agree.
    assert abs(np.median(diff)) < 8.0
    assert np.mean(np.abs(diff) < 20.0) > 0.8
    assert np.all(root.positions[:, 1] == 0.0)


@pytest.mark.slow
def test_real_backward_walk_faces_against_travel(mocap_dir):
    from engine.motion.bvh import load_bvh

    root = extract_root(load_bvh(mocap_dir / "bandai-namco-nc/dataset-1/dataset-1_walk-back_normal_001.bvh"))
    diff = travel_vs_facing_deg(root)
    assert np.mean(np.abs(diff) > 150.0) > 0.8


@pytest.mark.slow
@pytest.mark.parametrize(
    "rel, local_forward",
    [
        ("bandai-namco-nc/dataset-2/dataset-2_walk_normal_001.bvh", [0.0, 0.0, 1.0]),
        ("cmu-iclone/002_01.bvh", [0.0, 0.0, 1.0]),
        ("lafan1-bvhtools-nc/test.bvh", [0.0, 1.0, 0.0]),
    ],
)
def test_rigs_disagree_on_the_hips_forward_axis_and_the_geometric_facing_handles_both(mocap_dir, rel, local_forward):
    from engine.motion.bvh import load_bvh
    from engine.motion.roles import bone_roles

    clip = load_bvh(mocap_dir / rel)
    roles = bone_roles(clip.skeleton)
    root = extract_root(clip, roles, spine_weight=0.0, facing_halflife=0.0)
    hips_rotations = clip.global_transforms()[0][:, clip.skeleton.index(roles["hips"])]
    local = quat.inv_rotate(hips_rotations, root.directions).mean(axis=0)
    local /= np.linalg.norm(local)
    assert local @ np.array(local_forward) > 0.95
