"""Stitch clips into one continuous performance: each clip continues from where the previous one's
root ended (position and facing), and the pose change at every seam is inertialized away."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import StatematchError
from engine.core.spring import decay_spring_exact
from engine.motion.clip import Clip
from engine.motion.root import extract_root

Array = npt.NDArray[np.float64]

SEAM_HALFLIFE = 0.1
"""Seconds: halflife of the inertialization offset that hides the pose change at a seam."""


def stitch_clips(clips: Sequence[Clip], *, halflife: float = SEAM_HALFLIFE) -> tuple[Clip, npt.NDArray[np.int64]]:
    """One clip playing `clips` back to back, and its ranges (R, 2) `[start, stop)` per input clip.

    All clips need the same skeleton and fps. Single-root skeletons only (the root carries the motion).
    """
    clips = list(clips)
    if not clips:
        raise StatematchError("nothing to stitch: give at least one clip")
    first = clips[0]
    for clip in clips[1:]:
        if first.skeleton.same_hierarchy(clip.skeleton) is not None or clip.fps != first.fps:
            raise StatematchError(
                f"clip {clip.name!r} differs from {first.name!r} in skeleton or fps; only matching clips can be stitched"
            )
    if int(np.sum(first.skeleton.parents < 0)) != 1:
        raise StatematchError("stitching needs a skeleton with exactly one root joint")
    dt = 1.0 / first.fps
    rotations = [first.local_rotations]
    positions = [first.local_positions]
    ranges = [(0, first.num_frames)]
    for clip in clips[1:]:
        prev_rot, prev_pos = rotations[-1], positions[-1]
        rot, pos = _align(clip, _root_end(prev_rot, prev_pos, first), dt)
        rot, pos = _inertialize(prev_rot, prev_pos, rot, pos, halflife, dt)
        start = ranges[-1][1]
        rotations.append(rot)
        positions.append(pos)
        ranges.append((start, start + clip.num_frames))
    name = "+".join(c.name for c in clips)
    stitched = first.with_motion(np.concatenate(rotations), np.concatenate(positions), name=name, source_path=None)
    return stitched, np.array(ranges, dtype=np.int64)


def _root_end(rot: Array, pos: Array, like: Clip) -> tuple[Array, float, Array]:
    """Ground position, facing yaw and per-frame ground velocity at the last frame of a motion."""
    root = extract_root(like.with_motion(rot[-3:], pos[-3:]))
    return root.positions[-1], float(quat.yaw(root.rotations[-1])), root.positions[-1] - root.positions[-2]


def _align(clip: Clip, end: tuple[Array, float, Array], dt: float) -> tuple[Array, Array]:
    """Rotate and move `clip` about +Y so its first root frame follows `end` one frame later."""
    end_pos, end_yaw, end_step = end
    root = extract_root(clip.with_motion(clip.local_rotations[:3], clip.local_positions[:3]))
    turn = quat.from_yaw(end_yaw - float(quat.yaw(root.rotations[0])))
    rot = clip.local_rotations.copy()
    pos = clip.local_positions.copy()
    ground = pos[:, 0] - root.positions[0] * np.array([1.0, 0.0, 1.0])
    ground[:, 1] = pos[:, 0, 1]
    pos[:, 0] = quat.rotate(turn, ground) + (end_pos + end_step) * np.array([1.0, 0.0, 1.0])
    rot[:, 0] = quat.mul(turn, rot[:, 0])
    return rot, pos


def _inertialize(prev_rot: Array, prev_pos: Array, rot: Array, pos: Array, halflife: float, dt: float) -> tuple[Array, Array]:
    """Add to the new motion a decaying offset that starts at the pose (and velocity) the old one left."""
    t = np.arange(rot.shape[0]) * dt
    # Where the old motion would be one frame on (extrapolated) versus where the new one starts.
    last_vel = quat.to_scaled_angle_axis(quat.mul_inv(prev_rot[-1], prev_rot[-2])) / dt
    next_vel = quat.to_scaled_angle_axis(quat.mul_inv(rot[1], rot[0])) / dt
    expected = quat.mul(quat.from_scaled_angle_axis(last_vel * dt), prev_rot[-1])
    x_rot = quat.to_scaled_angle_axis(quat.abs(quat.mul_inv(expected, rot[0])))
    x_off, v_off = decay_spring_exact(x_rot[None], (last_vel - next_vel)[None], halflife, t[:, None, None])
    out_rot = quat.mul(quat.from_scaled_angle_axis(x_off), rot)
    # The root's height and sideways position carry over the same way (its ground path is already aligned).
    hips_vel = (prev_pos[-1, 0] - prev_pos[-2, 0]) / dt
    x_pos = prev_pos[-1, 0] + hips_vel * dt - pos[0, 0]
    v_pos = hips_vel - (pos[1, 0] - pos[0, 0]) / dt
    p_off, _ = decay_spring_exact(x_pos[None], v_pos[None], halflife, t[:, None])
    out_pos = pos.copy()
    out_pos[:, 0] += p_off
    return out_rot, out_pos
