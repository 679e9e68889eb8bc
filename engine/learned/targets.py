"""What the networks learn from: per-frame pose vectors (see engine.learned.inference) and the frame
pairs / windows that stay inside one range."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from engine.learned.inference import columns_from_rotations

F64 = npt.NDArray[np.float64]


def root_motion(root_positions: F64, root_yaw: F64, ranges: npt.NDArray[np.int64], fps: float) -> F64:
    """(F, 3) each frame's root velocity x, z in its own frame (m/s) and yaw rate (rad/s), from the next
    frame (the last frame of a range repeats the previous one)."""
    out = np.zeros((len(root_yaw), 3))
    for start, stop in ranges:
        start, stop = int(start), int(stop)
        if stop - start < 2:
            continue
        d = (root_positions[start + 1:stop] - root_positions[start:stop - 1]) * fps
        yaw = root_yaw[start:stop - 1]
        c, s = np.cos(yaw), np.sin(yaw)
        out[start:stop - 1, 0] = d[:, 0] * c - d[:, 2] * s
        out[start:stop - 1, 1] = d[:, 0] * s + d[:, 2] * c
        out[start:stop - 1, 2] = (root_yaw[start + 1:stop] - yaw) * fps
        out[stop - 1] = out[stop - 2]
    return out


def pose_vectors(playback: Any, contacts: npt.NDArray[np.bool_]) -> F64:
    """(F, 9J + 5) the decompressor's target for every frame of a database's playback arrays
    (`engine.runtime.player.playback_data(db)`: rotations, positions, root_positions, root_yaw, ranges, fps)."""
    rot = np.asarray(playback.rotations, dtype=np.float64)
    n, j = rot.shape[:2]
    six = columns_from_rotations(rot).reshape(n, 6 * j)
    pos = np.asarray(playback.positions, dtype=np.float64).reshape(n, 3 * j)
    root = root_motion(np.asarray(playback.root_positions, dtype=np.float64), np.asarray(playback.root_yaw),
                       np.asarray(playback.ranges), float(playback.fps))
    return np.concatenate([six, pos, root, np.asarray(contacts, dtype=np.float64)], axis=1)


def window_starts(ranges: npt.NDArray[np.int64], window: int) -> npt.NDArray[np.int64]:
    """Every frame f such that f .. f + window - 1 lie in one range."""
    starts = [np.arange(int(a), int(b) - window + 1) for a, b in ranges if int(b) - int(a) >= window]
    return np.concatenate(starts).astype(np.int64) if starts else np.zeros(0, dtype=np.int64)


FOOT_ROLES = ("left_foot", "left_toe", "right_foot", "right_toe")


def _foot_roles(skeleton: Any) -> list[tuple[str, int]]:
    """(role, joint) of each of FOOT_ROLES the rig has, by bone role; none when the roles cannot be found."""
    from engine.motion.roles import bone_roles

    try:
        roles = bone_roles(skeleton, required=())
    except Exception:  # noqa: BLE001 - an unusual rig: no extra weight on its feet
        return []
    return [(r, skeleton.index(roles[r])) for r in FOOT_ROLES if r in roles]


def foot_joints(skeleton: Any) -> list[int]:
    """The joints a foot stands on (both feet and, where the rig has them, the toes), by bone role; none
    when the roles cannot be found (the decompressor's world-velocity loss then weighs every joint alike)."""
    return [joint for _, joint in _foot_roles(skeleton)]


def foot_sides(skeleton: Any) -> list[int]:
    """For each of `foot_joints`, its leg: 0 left, 1 right (the database's contact columns, in that order)."""
    return [0 if role.startswith("left") else 1 for role, _ in _foot_roles(skeleton)]


def planted_pairs(contacts: npt.NDArray[np.bool_], sides: list[int]) -> npt.NDArray[np.float32]:
    """(F, K) 1.0 where frame f and f + 1 both have the leg of foot joint k (`sides`, 0 left / 1 right: the
    contact columns) planted; 0 elsewhere, the last frame too, and everywhere without two contact columns."""
    contacts = np.asarray(contacts, dtype=bool)
    out = np.zeros((len(contacts), len(sides)), dtype=np.float32)
    if len(sides) and contacts.ndim == 2 and contacts.shape[1] >= 2 and len(contacts) > 1:
        both = contacts[:-1] & contacts[1:]
        out[:-1] = both[:, sides]
    return out
