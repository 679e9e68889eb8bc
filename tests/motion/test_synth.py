"""The procedural locomotion generator: skeleton, catalogue, gait plausibility and foot plants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import StatematchError
from engine.motion.roles import bone_roles
from engine.motion.synth import CLIP_NAMES, CLIP_SPECS, generate_clip, humanoid_skeleton
from engine.motion.synth.skeleton import ANKLE_HEIGHT, TOE_HEIGHT

CONTACT_HEIGHT = 0.02  # m above the joint's standing height
SKATE_LIMIT = 1.0  # cm/s


@pytest.fixture(scope="module")
def clips():
    return {name: generate_clip(name) for name in CLIP_NAMES}


def _root_velocity(clip):
    hips = clip.global_positions()[:, 0]
    return np.gradient(hips[:, [0, 2]], axis=0) * clip.fps


def foot_skate(clip, threshold=CONTACT_HEIGHT):
    """Mean horizontal speed (cm/s) of each foot's contact point while it is within `threshold` of the
    ground. The contact point is whichever of ankle and ball is nearer its standing height (the ball
    once the heel is up)."""
    g = clip.global_positions()
    total, count = 0.0, 0
    for side in ("Left", "Right"):
        ankle = g[:, clip.skeleton.index(side + "Foot")]
        ball = g[:, clip.skeleton.index(side + "Toe")]
        h_ankle, h_ball = ankle[:, 1] - ANKLE_HEIGHT, ball[:, 1] - TOE_HEIGHT
        use_ankle = (h_ankle < h_ball)[1:, None]
        here = np.where(use_ankle, ankle[1:], ball[1:])
        before = np.where(use_ankle, ankle[:-1], ball[:-1])
        speed = np.linalg.norm((here - before)[:, [0, 2]], axis=1) * clip.fps
        height = np.minimum(h_ankle, h_ball)
        contact = (height[1:] < threshold) & (height[:-1] < threshold)
        total += speed[contact].sum()
        count += int(contact.sum())
    return 100.0 * total / max(count, 1), count


def test_skeleton_is_a_22_joint_humanoid_whose_roles_are_detected():
    skel = humanoid_skeleton()
    assert skel.num_joints == 22
    roles = bone_roles(skel)
    assert roles["hips"] == "Hips" and roles["head"] == "Head"
    assert roles["left_foot"] == "LeftFoot" and roles["right_toe"] == "RightToe"
    assert roles["left_upper_leg"] == "LeftUpLeg" and roles["right_lower_leg"] == "RightLeg"
    assert roles["left_hand"] == "LeftHand"
    clip = generate_clip("idle")
    rest = clip.global_positions()[0]
    assert rest[skel.index("Hips"), 1] == pytest.approx(0.95, abs=0.03)
    assert rest[skel.index("Head"), 1] > 1.5  # Y up
    assert rest[skel.index("LeftFoot"), 0] > 0.05 > -0.05 > rest[skel.index("RightFoot"), 0]  # left is +X
    assert rest[skel.index("LeftToe"), 2] > rest[skel.index("LeftFoot"), 2]  # toes point +Z


def test_catalogue_covers_the_locomotion_set():
    names = set(CLIP_NAMES)
    assert {"idle", "wave", "crouch_walk", "walk_start", "walk_stop", "run_start", "run_stop"} <= names
    walks = [n for n in names if n.startswith("walk_forward")]
    runs = [n for n in names if n.startswith("run_forward")]
    assert len({CLIP_SPECS[n].speed for n in walks}) >= 3 and len({CLIP_SPECS[n].speed for n in runs}) >= 2
    for gait in ("walk", "run"):
        for kind in ("backward", "strafe_left", "strafe_right"):
            assert f"{gait}_{kind}" in names
        radii = {abs(CLIP_SPECS[n].turn_radius) for n in names if n.startswith(f"{gait}_turn_left")}
        assert len(radii) >= 2 and all(f"{gait}_turn_right" + n[len(f"{gait}_turn_left"):] in names
                                       for n in names if n.startswith(f"{gait}_turn_left"))


def test_clips_are_well_formed_and_deterministic(clips):
    for name, clip in clips.items():
        assert clip.name == name and clip.fps == 60.0
        assert clip.num_frames == round(CLIP_SPECS[name].duration * 60) + 1
        assert np.isfinite(clip.local_rotations).all() and np.isfinite(clip.local_positions).all()
        np.testing.assert_allclose(np.linalg.norm(clip.local_rotations, axis=-1), 1.0, atol=1e-9)
        # Only the hips translate; every other joint keeps its rest offset.
        np.testing.assert_array_equal(clip.local_positions[:, 1:], np.broadcast_to(
            clip.skeleton.offsets[1:], clip.local_positions[:, 1:].shape))
    again = generate_clip("walk_turn_left_tight")
    assert np.array_equal(again.local_rotations, clips["walk_turn_left_tight"].local_rotations)
    assert np.array_equal(again.local_positions, clips["walk_turn_left_tight"].local_positions)


def test_any_frame_rate_gives_the_same_motion():
    slow, fast = generate_clip("walk_forward", fps=30.0), generate_clip("walk_forward", fps=60.0)
    assert slow.duration == pytest.approx(fast.duration)
    # Equal up to the hips-height smoothing, which works on the frames it is given (within 1 cm).
    np.testing.assert_allclose(slow.global_positions(), fast.global_positions()[::2], atol=1e-2)


def test_bad_requests_raise_clear_errors():
    with pytest.raises(StatematchError, match="no procedural clip named 'walk_foward'") as info:
        generate_clip("walk_foward")
    assert info.value.hint == "did you mean 'walk_forward'?"
    with pytest.raises(StatematchError, match="fps must be a positive number"):
        generate_clip("idle", fps=0)


@pytest.mark.parametrize("name", CLIP_NAMES)
def test_planted_feet_do_not_slide(clips, name):
    skate, contact_frames = foot_skate(clips[name])
    assert contact_frames > 0.3 * clips[name].num_frames  # the feet do touch the ground
    assert skate <= SKATE_LIMIT, f"{name}: foot skate {skate:.2f} cm/s"


def test_feet_stay_above_the_ground_and_lift_in_the_swing(clips):
    for name, clip in clips.items():
        g = clip.global_positions()
        feet = [clip.skeleton.index(n) for n in ("LeftFoot", "RightFoot", "LeftToe", "RightToe")]
        assert g[:, feet, 1].min() >= TOE_HEIGHT - 1e-9, name
        if CLIP_SPECS[name].speed > 0:
            assert g[:, feet[0], 1].max() > ANKLE_HEIGHT + 0.06, f"{name}: the foot never lifts"


@pytest.mark.parametrize(
    "name, direction",
    [("walk_forward", (0, 1)), ("run_forward", (0, 1)), ("walk_backward", (0, -1)), ("run_backward", (0, -1)),
     ("walk_strafe_left", (1, 0)), ("walk_strafe_right", (-1, 0)), ("run_strafe_left", (1, 0))],
)
def test_root_travels_at_the_clip_speed_in_its_direction(clips, name, direction):
    velocity = _root_velocity(clips[name]).mean(axis=0)
    speed = CLIP_SPECS[name].speed
    np.testing.assert_allclose(velocity, np.array(direction, dtype=float) * speed, atol=0.06 * speed)
    # Facing stays +Z whichever way the character travels.
    hips_yaw = quat.yaw(clips[name].local_rotations[:, 0])
    assert np.abs(hips_yaw).max() < 0.25


@pytest.mark.parametrize("name", [n for n in CLIP_NAMES if "_turn_" in n])
def test_turns_follow_an_arc_of_the_spec_radius(clips, name):
    clip, spec = clips[name], CLIP_SPECS[name]
    yaw = np.unwrap(quat.yaw(clip.local_rotations[:, 0]))
    turned = yaw[-30:].mean() - yaw[:30].mean()
    expected = spec.speed * (clip.duration - 0.5) / spec.turn_radius
    assert np.sign(turned) == np.sign(spec.turn_radius)  # left turns turn toward +X (positive yaw)
    assert turned == pytest.approx(expected, rel=0.1)
    hips = clip.global_positions()[:, 0]
    # Every hips position lies near the circle of the spec's radius around the turn centre.
    centre = np.array([spec.turn_radius, 0.0])
    radius = np.linalg.norm(hips[:, [0, 2]] - centre, axis=1)
    np.testing.assert_allclose(radius, abs(spec.turn_radius), atol=0.05)


def test_starts_and_stops_ramp_the_speed(clips):
    for name in ("walk_start", "run_start", "walk_stop", "run_stop"):
        speed = np.linalg.norm(_root_velocity(clips[name]), axis=1)
        top = CLIP_SPECS[name].speed
        begin, end = speed[:20].mean(), speed[-20:].mean()
        if name.endswith("start"):
            assert begin < 0.05 and end == pytest.approx(top, rel=0.08), name
        else:
            assert end < 0.05 and begin == pytest.approx(top, rel=0.08), name


def test_gait_has_hip_bob_arm_swing_against_the_legs_and_pelvis_twist(clips):
    clip = clips["walk_forward"]
    g = clip.global_positions()
    sk = clip.skeleton
    hips = g[:, 0]
    assert 0.01 < np.ptp(hips[60:, 1]) < 0.12
    local = lambda joint: g[:, sk.index(joint), 2] - hips[:, 2]  # noqa: E731 - forward offset from the hips
    legs = local("LeftFoot") - local("RightFoot")
    arms = local("LeftHand") - local("RightHand")
    assert np.corrcoef(legs, arms)[0, 1] < -0.8
    assert np.ptp(arms) > 0.2
    twist = quat.yaw(clip.local_rotations[:, 0])
    assert np.corrcoef(legs, twist)[0, 1] < -0.8 and np.ptp(twist) > 0.05


def test_run_has_a_flight_phase_and_walk_has_double_support(clips):
    def support(name):
        g = clips[name].global_positions()
        sk = clips[name].skeleton
        down = [np.minimum(g[:, sk.index(s + "Foot"), 1] - ANKLE_HEIGHT, g[:, sk.index(s + "Toe"), 1] - TOE_HEIGHT)
                < 1e-6 for s in ("Left", "Right")]
        return (down[0] | down[1]).mean(), (down[0] & down[1]).mean()

    run_any, _ = support("run_forward")
    _, walk_both = support("walk_forward")
    assert run_any < 0.9  # both feet off the ground part of the time
    assert walk_both > 0.1


def test_crouch_is_low_and_wave_raises_the_right_hand(clips):
    assert clips["crouch_walk"].global_positions()[:, 0, 1].max() < 0.75
    wave = clips["wave"].global_positions()
    sk = clips["wave"].skeleton
    mid = wave[wave.shape[0] // 2]
    assert mid[sk.index("RightHand"), 1] > mid[sk.index("Head"), 1] - 0.1
    assert mid[sk.index("LeftHand"), 1] < 1.0
    # The legs stand still while waving.
    assert np.ptp(wave[:, sk.index("LeftFoot")], axis=0).max() < 1e-9
    hand_x = wave[:, sk.index("RightHand"), 0]
    assert np.ptp(hand_x[90:150]) > 0.1  # it actually waves side to side


def test_hips_stay_at_a_plausible_height(clips):
    for name, clip in clips.items():
        h = clip.global_positions()[:, 0, 1]
        low = 0.6 if CLIP_SPECS[name].gait == "crouch" else 0.8
        assert low < h.min() and h.max() < 0.97, name
        # No sudden drops: hips vertical speed stays under 1.5 m/s.
        assert np.abs(np.diff(h)).max() * clip.fps < 1.5, name


def test_turn_radius_sign_convention():
    assert CLIP_SPECS["walk_turn_left_tight"].turn_radius > 0 > CLIP_SPECS["walk_turn_right_tight"].turn_radius
    assert math.isinf(CLIP_SPECS["walk_forward"].turn_radius)


def test_library_foot_skate_matches_this_test_and_detects_sliding(clips):
    from engine.motion.synth.quality import foot_skate as library_skate

    for name in ("walk_forward", "run_turn_left_tight", "walk_stop"):
        assert library_skate(clips[name]) == pytest.approx(foot_skate(clips[name])[0], abs=0.05)
    idle = clips["idle"]
    sliding = idle.local_positions.copy()
    sliding[:, 0, 0] += 0.5 * np.arange(idle.num_frames) / idle.fps  # the whole body glides at 0.5 m/s
    assert library_skate(idle.with_motion(idle.local_rotations, sliding)) == pytest.approx(50.0, rel=0.02)
    assert library_skate(idle) < 1e-9


def test_stitching_continues_the_root_and_keeps_each_pose():
    from engine.motion.synth.sequence import stitch_clips

    pieces = [generate_clip("walk_forward", fps=30.0), generate_clip("walk_turn_left_tight", fps=30.0),
              generate_clip("run_forward", fps=30.0)]
    stitched, ranges = stitch_clips(pieces)
    assert ranges.tolist() == [[0, 121], [121, 272], [272, 393]]
    np.testing.assert_array_equal(stitched.local_rotations[:121], pieces[0].local_rotations)
    hips = stitched.global_positions()[:, 0]
    steps = np.linalg.norm(np.diff(hips[:, [0, 2]], axis=0), axis=1)
    for start in ranges[1:, 0]:
        # No teleport at a seam: the root moves about as far as in the frames around it.
        assert steps[start - 1] < 1.5 * max(steps[start - 3], steps[start + 2])
    # Once the seam's offset has decayed, the body pose is the clip's own (only moved and turned).
    g, own = stitched.global_positions()[121 + 60 : 272], pieces[1].global_positions()[60:]
    rel, own_rel = g - g[:, :1], own - own[:, :1]
    turn = np.arctan2(rel[:, 1:, 0], rel[:, 1:, 2]) - np.arctan2(own_rel[:, 1:, 0], own_rel[:, 1:, 2])
    np.testing.assert_allclose(np.linalg.norm(rel, axis=-1), np.linalg.norm(own_rel, axis=-1), atol=2e-3)
    np.testing.assert_allclose(rel[..., 1], own_rel[..., 1], atol=2e-3)
    assert np.ptp(np.angle(np.exp(1j * (turn - turn[0, 0])))[np.linalg.norm(own_rel[:, 1:, [0, 2]], axis=-1) > 0.1]) < 0.02
    with pytest.raises(StatematchError, match="nothing to stitch"):
        stitch_clips([])
    with pytest.raises(StatematchError, match="differs"):
        stitch_clips([pieces[0], generate_clip("idle", fps=60.0)])
