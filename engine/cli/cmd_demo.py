"""`statematch demo`: run the product end to end on data it generates itself."""

from __future__ import annotations

import argparse

import numpy as np

from engine.core import quat
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("demo", help="run the embedded demo end to end and summarise it")
    parser.add_argument("--frames", type=int, default=120, help="frames to generate (default 120)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Interim demo: a swinging three-bone leg, through forward kinematics.
    skeleton = Skeleton(("hips", "thigh", "shin", "foot"), np.array([-1, 0, 1, 2]),
                        np.array([[0, 0.9, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.42, 0]]))
    t = np.arange(args.frames) / 30.0
    swing = 0.5 * np.sin(2 * np.pi * t)
    rotations = quat.identity((args.frames, 4))
    rotations[:, 1] = quat.from_axis_angle([1, 0, 0], swing)
    positions = np.broadcast_to(skeleton.offsets, (args.frames, 4, 3)).copy()
    clip = Clip(skeleton, 30.0, rotations, positions, name="swing")
    foot = clip.global_positions()[:, 3]
    print(f"demo: {clip.num_frames} frames, {skeleton.num_joints} joints, {clip.duration:.2f} s")
    print(f"foot height range {foot[:, 1].min():.3f}..{foot[:, 1].max():.3f} m")
    return 0
