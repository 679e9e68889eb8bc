"""BVH writer: a Clip back to text that `load_bvh` (and other tools) read as the same motion."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.atomic import atomic_write_text
from engine.core.errors import BvhError
from engine.motion.bvh_read import UNIT_SCALES, translation_is_delta
from engine.motion.clip import Clip

#: A joint whose local position strays further than this (metres) from its skeleton offset in any
#: frame gets translation channels; the others are written as OFFSET only.
TRANSLATION_TOLERANCE_M = 1e-6

_AXIS_NAMES = {"x": "Xrotation", "y": "Yrotation", "z": "Zrotation"}


def _dfs_order(parents: npt.NDArray[np.int64]) -> list[int]:
    """Joint indices in depth-first pre-order (the order BVH nests and lists channels)."""
    children: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        children.setdefault(int(p), []).append(j)
    order: list[int] = []
    stack = list(reversed(children.get(-1, [])))
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children.get(j, [])))
    return order


def _check_name(name: str) -> None:
    if not name or name != name.strip() or any(c in name for c in "{}\t\r\n\x0b\x0c") or "  " in name:
        raise BvhError(
            f"joint name {name!r} cannot be written to BVH",
            hint="names must be non-empty, without braces, tabs, line breaks or repeated/edge spaces",
        )


def format_bvh(clip: Clip, *, rotation_order: str = "zyx", units: str | float = "cm", decimals: int = 6) -> str:
    """BVH text for `clip` (Y up, Euler angles in degrees, lengths in `units`).

    rotation_order: the channel order of every joint's rotation, one of quat.EULER_ORDERS.
    units: "cm" (default), "m", "mm", "cmu" or metres per unit. decimals: digits after the point.
    Translation channels go on every root and every joint whose local position leaves its offset.
    Joints are written in depth-first order (the only order BVH can express).
    """
    order = str(rotation_order).lower()
    if order not in quat.EULER_ORDERS:
        raise BvhError(f"unknown rotation order {rotation_order!r}",
                       hint=f"use one of {', '.join(quat.EULER_ORDERS)}")
    if isinstance(units, str):
        if units.lower() not in UNIT_SCALES:
            raise BvhError(f"unknown units {units!r}", hint=f"use one of {', '.join(UNIT_SCALES)} or a number")
        scale = UNIT_SCALES[units.lower()]
    else:
        scale = float(units)
        if not (math.isfinite(scale) and scale > 0.0):
            raise BvhError(f"units scale must be a positive number of metres per unit, got {units!r}")
    if not 1 <= int(decimals) <= 15:
        raise BvhError(f"decimals must be between 1 and 15, got {decimals}")
    decimals = int(decimals)
    skeleton = clip.skeleton
    for name in skeleton.names:
        _check_name(name)
    rotations = np.asarray(clip.local_rotations, dtype=np.float64)
    positions = np.asarray(clip.local_positions, dtype=np.float64)
    if clip.num_frames == 0:
        raise BvhError(f"clip {clip.name!r} has no frames to write")
    if not (np.isfinite(rotations).all() and np.isfinite(positions).all()):
        raise BvhError(f"clip {clip.name!r} has non-finite rotations or positions; BVH cannot hold them")

    parents = skeleton.parents
    offsets = skeleton.offsets
    fmt = f"{{:.{decimals}f}}"
    deviation = np.abs(positions - offsets[None]).max(axis=(0, 2))
    angles = np.rad2deg(quat.to_euler(quat.normalize(rotations), order))  # (F, J, 3)

    lines = ["HIERARCHY"]
    columns: list[npt.NDArray[np.float64]] = []
    depth_of: dict[int, int] = {}
    open_depths: list[int] = []  # depths of joints whose blocks are still open

    def close_to(depth: int) -> None:
        while open_depths and open_depths[-1] >= depth:
            d = open_depths.pop()
            lines.append("\t" * d + "}")

    for j in _dfs_order(parents):
        p = int(parents[j])
        depth = 0 if p < 0 else depth_of[p] + 1
        depth_of[j] = depth
        close_to(depth)
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {skeleton.names[j]}")
        lines.append(pad + "{")
        open_depths.append(depth)
        channels: list[str] = []
        offset = offsets[j] / scale
        if p < 0 or deviation[j] > TRANSLATION_TOLERANCE_M:
            values = positions[:, j] / scale
            # Keep the reader's absolute-vs-delta rule unambiguous: a zero OFFSET reads the same both ways.
            if translation_is_delta(values, offset, up=1):
                offset = np.zeros(3)
            channels += ["Xposition", "Yposition", "Zposition"]
            columns.append(values)
        channels += [_AXIS_NAMES[a] for a in order]
        columns.append(angles[:, j])
        lines.append(f"{pad}\tOFFSET {' '.join(fmt.format(v) for v in offset)}")
        lines.append(f"{pad}\tCHANNELS {len(channels)} {' '.join(channels)}")
        if j in skeleton.end_sites:
            site = np.asarray(skeleton.end_sites[j], dtype=np.float64) / scale
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET {' '.join(fmt.format(v) for v in site)}")
            lines.append(f"{pad}\t}}")
    close_to(0)

    data = np.concatenate(columns, axis=1)
    row = " ".join([f"%.{decimals}f"] * data.shape[1])
    lines += ["MOTION", f"Frames: {clip.num_frames}", f"Frame Time: {1.0 / float(clip.fps)!r}"]
    lines += [row % tuple(r) for r in data.tolist()]
    return "\n".join(lines) + "\n"


def save_bvh(clip: Clip, path: str | Path, *, rotation_order: str = "zyx", units: str | float = "cm",
             decimals: int = 6) -> None:
    """Write `clip` to `path` as BVH (see `format_bvh` for the options); BvhError if it cannot."""
    text = format_bvh(clip, rotation_order=rotation_order, units=units, decimals=decimals)
    try:
        atomic_write_text(path, text, newline="\n")
    except OSError as exc:
        raise BvhError(f"cannot write the file: {exc.strerror or exc}", path=str(path)) from None
