"""A small procedural locomotion database for runtime tests, built directly per CONTRACTS.md features.

Clips integrate a speed profile and a turn-rate profile into a root path; a 7-joint biped (hips, two
three-bone legs) swings its legs with the distance travelled. Features follow the default 27-D schema
(foot positions/velocities, hips velocity, trajectory positions and directions at 1/3, 2/3, 1 s), each
channel its own normalisation group. Independent of the database builder on purpose: the runtime's
tests stay meaningful whatever the builder does.
"""

from __future__ import annotations

import math

import numpy as np

from engine.core import quat
from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase
from engine.motion.kinematics import forward_kinematics
from engine.motion.skeleton import Skeleton

FPS = 30.0
TIMES = (1 / 3, 2 / 3, 1.0)
NAMES = ("hips", "left_thigh", "left_shin", "left_foot", "right_thigh", "right_shin", "right_foot")
PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5])
OFFSETS = np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0],
                    [-0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0]], dtype=float)
STRIDE = 1.4  # metres per full gait cycle


def skeleton() -> Skeleton:
    return Skeleton(NAMES, PARENTS, OFFSETS)


def clip_motion(speed, turn, duration: float, fps: float = FPS, yaw0: float = 0.0):
    """Root positions (F,3), yaws (F,), local rotations (F,J,4), local positions (F,J,3)."""
    n = int(round(duration * fps)) + 1
    t = np.arange(n) / fps
    v = np.broadcast_to(np.asarray(speed(t) if callable(speed) else speed, float), (n,)).copy()
    w = np.broadcast_to(np.asarray(turn(t) if callable(turn) else turn, float), (n,)).copy()
    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(w[:-1] / fps)])
    vel = np.stack([np.sin(yaw) * v, np.zeros(n), np.cos(yaw) * v], -1)
    pos = np.concatenate([[np.zeros(3)], np.cumsum(vel[:-1] / fps, axis=0)])
    phase = 2 * math.pi * np.concatenate([[0.0], np.cumsum(v[:-1] / fps)]) / STRIDE
    amp = np.minimum(v / 4.0, 1.0) * 0.6
    rot = quat.identity((n, len(NAMES)))
    lpos = np.broadcast_to(OFFSETS, (n, len(NAMES), 3)).copy()
    rot[:, 0] = quat.from_yaw(yaw)
    lpos[:, 0] = pos + np.array([0, 0.9, 0]) + 0.02 * np.abs(np.sin(phase))[:, None] * np.array([0, 1, 0])
    x = np.array([1.0, 0, 0])
    for side, sign in ((1, 1.0), (4, -1.0)):
        swing = sign * amp * np.sin(phase)
        knee = amp * 0.8 * np.maximum(0.0, np.sin(phase + sign * math.pi / 2))
        rot[:, side] = quat.from_axis_angle(x, -swing)
        rot[:, side + 1] = quat.from_axis_angle(x, knee)
    return pos, yaw, rot, lpos


DEFAULT_CLIPS = (
    # (speed, turn rate, seconds); clips are long enough that clamped future samples at their ends
    # (which look like stopping) are a small share of each clip.
    (0.0, 0.0, 6.0),
    (1.5, 0.0, 6.0),
    (4.0, 0.0, 6.0),
    (1.5, 0.8, 6.0),
    (1.5, -0.8, 6.0),
    (4.0, 0.8, 6.0),
    (4.0, -0.8, 6.0),
    (0.0, 1.5, 4.0),
    (0.0, -1.5, 4.0),
    (lambda t: np.minimum(t, 1.0) * 4.0, 0.0, 6.0),
    (lambda t: np.maximum(1.0 - t, 0.0) * 4.0, 0.0, 5.0),
    (lambda t: np.minimum(t, 1.0) * 1.5, 0.0, 6.0),
    (lambda t: np.maximum(1.0 - t / 0.7, 0.0) * 1.5, 0.0, 5.0),
    (lambda t: np.where(t < 1.0, 1.5, 4.0), lambda t: np.where((t > 0.5) & (t < 1.5), 2.0, 0.0), 5.0),
    (lambda t: np.where(t < 1.0, 4.0, 1.5), lambda t: np.where((t > 0.5) & (t < 1.5), -2.0, 0.0), 5.0),
    (4.0, lambda t: np.where((t > 1.0) & (t < 1.5), math.pi / 0.5, 0.0), 5.0),
    (lambda t: 4.0 - 3.0 * np.exp(-((t - 1.5) / 0.3) ** 2), lambda t: np.where((t > 1.0) & (t < 2.0), math.pi, 0.0), 5.0),
    # Sharp 90° turns at run and walk speed, both ways.
    (4.0, lambda t: np.where((t > 1.0) & (t < 1.5), math.pi, 0.0), 5.0),
    (4.0, lambda t: np.where((t > 1.0) & (t < 1.5), -math.pi, 0.0), 5.0),
    (1.5, lambda t: np.where((t > 1.0) & (t < 1.6), math.pi / 1.2, 0.0), 5.0),
    (1.5, lambda t: np.where((t > 1.0) & (t < 1.6), -math.pi / 1.2, 0.0), 5.0),
    # Reversals: slow down, flip round at the slowest point, speed up the other way.
    (lambda t: 4.0 * np.abs(np.cos(np.pi * np.clip((t - 1.0) / 0.8, 0.0, 1.0))),
     lambda t: np.where((t > 1.3) & (t < 1.5), math.pi / 0.2, 0.0), 5.0),
    (lambda t: 1.5 * np.abs(np.cos(np.pi * np.clip((t - 1.0) / 0.6, 0.0, 1.0))),
     lambda t: np.where((t > 1.2) & (t < 1.4), -math.pi / 0.2, 0.0), 5.0),
)


def build(clips=DEFAULT_CLIPS, fps: float = FPS, tags: dict[str, list[int]] | None = None) -> MotionDatabase:
    """The database of `clips`; tags maps a tag name to the clip indices that carry it."""
    parts = [clip_motion(s, w, d, fps) for s, w, d in clips]
    ranges, start = [], 0
    for p in parts:
        ranges.append([start, start + len(p[0])])
        start += len(p[0])
    root_pos = np.concatenate([p[0] for p in parts])
    yaw = np.concatenate([p[1] for p in parts])
    rot = np.concatenate([p[2] for p in parts])
    lpos = np.concatenate([p[3] for p in parts])
    root_rot = quat.from_yaw(yaw)
    _, gpos = forward_kinematics(PARENTS, rot, lpos)
    gvel = np.zeros_like(gpos)
    root_vel = np.zeros_like(root_pos)
    root_w = np.zeros(len(yaw))
    for a, b in ranges:
        gvel[a:b - 1] = (gpos[a + 1:b] - gpos[a:b - 1]) * fps
        gvel[b - 1] = gvel[b - 2]
        root_vel[a:b - 1] = (root_pos[a + 1:b] - root_pos[a:b - 1]) * fps
        root_vel[b - 1] = root_vel[b - 2]
        root_w[a:b - 1] = np.diff(yaw[a:b]) * fps
        root_w[b - 1] = root_w[b - 2]
    frames = len(yaw)
    feat = []
    inv = lambda v: quat.inv_rotate(root_rot, v)  # noqa: E731 - local helper
    feat.append(inv(gpos[:, 3] - root_pos))
    feat.append(inv(gpos[:, 6] - root_pos))
    feat.append(inv(gvel[:, 3]))
    feat.append(inv(gvel[:, 6]))
    feat.append(inv(gvel[:, 0]))
    fut_pos, fut_dir = [], []
    idx = np.arange(frames)
    for dt in TIMES:
        k = int(round(dt * fps))
        target = np.empty(frames, dtype=np.int64)
        for a, b in ranges:
            target[a:b] = np.minimum(idx[a:b] + k, b - 1)
        fut_pos.append(inv(root_pos[target] - root_pos)[:, [0, 2]])
        fut_dir.append(inv(quat.rotate(root_rot[target], np.array([0.0, 0, 1])))[:, [0, 2]])
    raw_traj = [np.concatenate(fut_pos, 1), np.concatenate(fut_dir, 1)]
    blocks = feat + raw_traj
    specs = [("left_foot_position", "bone_position", 0.75, "left_foot"),
             ("right_foot_position", "bone_position", 0.75, "right_foot"),
             ("left_foot_velocity", "bone_velocity", 1.0, "left_foot"),
             ("right_foot_velocity", "bone_velocity", 1.0, "right_foot"),
             ("hips_velocity", "bone_velocity", 1.0, "hips"),
             ("trajectory_position", "trajectory_position", 1.0, None),
             ("trajectory_direction", "trajectory_direction", 1.5, None)]
    raw = np.concatenate(blocks, 1)
    channels, col, scale = [], 0, []
    for (name, kind, weight, bone), block in zip(specs, blocks):
        size = block.shape[1]
        times = TIMES if kind.startswith("trajectory") else ()
        channels.append(FeatureChannel(name, kind, col, col + size, weight, name, bone, times))
        std = float(block.std(axis=0).mean()) or 1.0
        scale += [std / weight] * size
        col += size
    mean = raw.mean(axis=0)
    scale = np.asarray(scale)
    features = ((raw - mean) / scale).astype(np.float32)
    base = MotionDatabase.from_arrays(features, ranges, fps=fps, feature_layout=FeatureLayout(tuple(channels)))
    tag_names = tuple(sorted(tags or {}))
    bits = np.zeros(frames, dtype=np.uint64)
    for i, name in enumerate(tag_names):
        for c in tags[name]:
            a, b = ranges[c]
            bits[a:b] |= np.uint64(1 << i)
    contacts = np.stack([gpos[:, 3, 1] < 0.05, gpos[:, 6, 1] < 0.05], -1)
    return MotionDatabase(
        skeleton=skeleton(), fps=fps,
        local_rotations=rot.astype(np.float32), local_positions=lpos.astype(np.float32),
        root_positions=root_pos.astype(np.float32), root_rotations=root_rot.astype(np.float32),
        root_velocities=root_vel.astype(np.float32), root_angular_velocities=root_w.astype(np.float32),
        contacts=contacts, features=features, feature_mean=mean.astype(np.float32),
        feature_scale=scale.astype(np.float32), feature_layout=base.feature_layout,
        ranges=np.asarray(ranges, dtype=np.int64), range_names=tuple(f"clip_{i}" for i in range(len(ranges))),
        tag_names=tag_names, tag_bits=bits, excluded=np.zeros(frames, bool),
        block_transition_in=np.zeros(frames, bool), cost_bias=np.zeros(frames, np.float32),
    )
