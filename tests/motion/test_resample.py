"""Resampling in continuous time, trimming and concatenation into ranges."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import SkeletonError, StatematchError
from engine.motion.clip import Clip
from engine.motion.resample import concatenate_clips, resample_clip, sample_clip, trim_clip
from engine.motion.skeleton import Skeleton

OMEGA = np.array([0.0, 1.5, 0.4])  # rad/s of the spinning joint
VELOCITY = np.array([0.8, 0.0, 1.3])  # m/s of the root


def skeleton(names=("Hips", "Spine")) -> Skeleton:
    return Skeleton(names, [-1, 0], [[0.0, 0.9, 0.0], [0.0, 0.2, 0.0]])


def analytic_clip(fps=30.0, frames=31, name="spin") -> Clip:
    """Root moving at constant velocity, spine spinning at constant angular velocity: both exactly
    representable by lerp / slerp between any two samples."""
    t = np.arange(frames) / fps
    rot = quat.identity((frames, 2))
    rot[:, 1] = quat.from_scaled_angle_axis(OMEGA * t[:, None])
    pos = np.zeros((frames, 2, 3))
    pos[:, 0] = [0.0, 0.9, 0.0] + VELOCITY * t[:, None]
    pos[:, 1] = [0.0, 0.2, 0.0]
    return Clip(skeleton(), fps, rot, pos, name=name)


def test_upsampling_follows_continuous_time_exactly_for_lerp_and_slerp_motion():
    clip = analytic_clip(fps=30.0, frames=31)  # exactly 1 s
    out = resample_clip(clip, 120.0)
    assert out.fps == 120.0 and out.name == clip.name
    assert out.num_frames == 121  # t = i / 120 for every t <= 1 s
    t = np.arange(121) / 120.0
    assert np.allclose(out.local_positions[:, 0], [0.0, 0.9, 0.0] + VELOCITY * t[:, None], atol=1e-12)
    expected = quat.from_scaled_angle_axis(OMEGA * t[:, None])
    assert np.allclose(np.abs(quat.dot(out.local_rotations[:, 1], expected)), 1.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(out.local_rotations, axis=-1), 1.0)


def test_last_output_frame_is_not_past_the_duration():
    clip = analytic_clip(fps=30.0, frames=20)  # 19 / 30 s = 0.6333 s
    out = resample_clip(clip, 50.0)
    assert out.num_frames == 32  # 31 / 50 = 0.62 <= 0.6333 < 0.64
    assert (out.num_frames - 1) / 50.0 <= clip.duration
    # Exactly representable durations keep their last frame despite rounding (272 / 30 * 60 = 544).
    assert resample_clip(analytic_clip(fps=30.0, frames=273), 60.0).num_frames == 545


def test_downsampling_by_an_integer_factor_keeps_every_nth_frame_exactly():
    clip = analytic_clip(fps=120.0, frames=121)
    out = resample_clip(clip, 30.0)
    assert out.num_frames == 31
    assert np.array_equal(out.local_rotations, clip.local_rotations[::4])
    assert np.array_equal(out.local_positions, clip.local_positions[::4])


def test_same_fps_is_an_exact_copy_and_bad_fps_is_an_error():
    clip = analytic_clip()
    same = resample_clip(clip, 30.0)
    assert np.array_equal(same.local_rotations, clip.local_rotations)
    assert same.local_rotations is not clip.local_rotations
    for bad in (0.0, -30.0, float("nan"), float("inf"), "60"):
        with pytest.raises(StatematchError, match="fps"):
            resample_clip(clip, bad)


def test_sampling_clamps_outside_the_clip_and_handles_one_frame():
    clip = analytic_clip()
    rot, pos = sample_clip(clip, [-1.0, 0.0, clip.duration, 5.0])
    assert np.array_equal(pos[0], clip.local_positions[0]) and np.array_equal(pos[1], clip.local_positions[0])
    assert np.array_equal(pos[2], clip.local_positions[-1]) and np.array_equal(pos[3], clip.local_positions[-1])
    one = trim_clip(clip, 3, 4)
    assert resample_clip(one, 60.0).num_frames == 1


def test_slerp_takes_the_short_way_across_a_sign_flip():
    clip = analytic_clip(frames=4)
    flipped = clip.local_rotations.copy()
    flipped[1::2] *= -1.0  # same rotations, opposite signs every other frame
    out = resample_clip(clip.with_motion(flipped, clip.local_positions), 60.0)
    t = np.arange(out.num_frames) / 60.0
    expected = quat.from_scaled_angle_axis(OMEGA * t[:, None])
    assert np.allclose(np.abs(quat.dot(out.local_rotations[:, 1], expected)), 1.0, atol=1e-12)


def test_trim_keeps_half_open_ranges_and_rejects_bad_bounds():
    clip = analytic_clip(frames=31)
    part = trim_clip(clip, 5, 12)
    assert part.num_frames == 7
    assert np.array_equal(part.local_positions, clip.local_positions[5:12])
    assert trim_clip(clip, 30).num_frames == 1
    for start, stop in ((5, 5), (-1, 3), (0, 32), (10, 2)):
        with pytest.raises(StatematchError, match=r"\[") as err:
            trim_clip(clip, start, stop)
        assert "31-frame" in str(err.value)
    with pytest.raises(StatematchError, match="integers"):
        trim_clip(clip, 1.5, 3)


def test_concatenation_gives_ranges_in_order():
    a, b, c = analytic_clip(frames=10, name="a"), analytic_clip(frames=1, name="b"), analytic_clip(frames=25, name="c")
    rot, pos, ranges = concatenate_clips([a, b, c])
    assert rot.shape == (36, 2, 4) and pos.shape == (36, 2, 3)
    assert ranges.dtype == np.int64
    assert ranges.tolist() == [[0, 10], [10, 11], [11, 36]]
    assert np.array_equal(rot[11:36], c.local_rotations)
    assert np.array_equal(pos[10], b.local_positions[0])


def test_concatenation_rejects_mismatched_clips():
    a = analytic_clip(name="a")
    with pytest.raises(StatematchError, match="empty"):
        concatenate_clips([])
    other = Clip(skeleton(("Hips", "Chest")), 30.0, a.local_rotations, a.local_positions, name="other")
    with pytest.raises(SkeletonError, match="Spine|Chest"):
        concatenate_clips([a, other])
    with pytest.raises(StatematchError, match="resample") as err:
        concatenate_clips([a, analytic_clip(fps=60.0, name="fast")])
    assert "60.0 fps" in str(err.value)


@pytest.mark.slow
def test_real_120fps_clip_resampled_to_30fps_matches_every_fourth_frame(mocap_dir):
    from engine.motion.bvh import load_bvh

    clip = trim_clip(load_bvh(mocap_dir / "cmu-bvh11" / "131_01.bvh"), 0, 401)
    out = resample_clip(clip, 30.0)
    assert out.num_frames == 101
    assert np.allclose(out.global_positions(), clip.global_positions()[::4], atol=1e-9)
    # Half-way samples of a 240 fps resampling stay close to the neighbouring frames' mean pose.
    half = resample_clip(clip, 240.0).global_positions()[1::2]
    between = 0.5 * (clip.global_positions()[:-1] + clip.global_positions()[1:])
    assert np.abs(half - between).max() < 0.01
