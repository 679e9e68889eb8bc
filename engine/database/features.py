"""Raw feature vectors of one database range, in the current frame's root space (CONTRACTS.md).

bone_position: bone - root position; bone_velocity: the bone's world velocity; trajectory_position:
root at t + dt - root now; trajectory_direction: facing at t + dt; trajectory_velocity: root velocity at
t + dt; foot_contact / foot_phase: each foot's contact label / step phase (engine.database.phase). All
bone and trajectory channels are rotated into the current root frame (`inv_rotate(root_rotation, v)`); trajectory channels
keep x and z. Samples past the range's ends are clamped to its first/last frame, or (`past_end=
"extrapolate"`) carried on along the end frame's own velocity and turning rate, so a clip that ends
mid-stride does not claim that its last second stops; times between frames are interpolated linearly
(directions renormalised), so any frame rate works.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.suggest import suggestion_hint
from engine.database.manifest import FeatureSpec, Manifest
from engine.database.model import FeatureChannel, FeatureLayout
from engine.database.phase import foot_contact_columns, foot_phase_columns
from engine.motion.skeleton import Skeleton

Array = npt.NDArray[np.float64]

FOOT_SIZES = {"foot_contact": 2, "foot_phase": 4}
"""Columns of the foot kinds: contact (left, right); phase (cos, sin) left then right."""


def feature_layout(manifest: Manifest, skeleton: Skeleton, roles: dict[str, str]) -> FeatureLayout:
    """Columns of each channel, with bones resolved (role or joint name) to joint names."""
    channels = []
    start = 0
    for i, spec in enumerate(manifest.features):
        size = 3 if spec.kind.startswith("bone_") else FOOT_SIZES.get(spec.kind, 2 * len(spec.times or ()))
        bone = None
        if spec.bone is not None:
            bone = _resolve_bone(manifest, i, spec, skeleton, roles)
        channels.append(
            FeatureChannel(
                name=spec.channel_name,
                kind=spec.kind,
                start=start,
                stop=start + size,
                weight=float(spec.weight),
                group=spec.group or spec.channel_name,
                bone=bone,
                times=tuple(float(t) for t in (spec.times or ())),
            )
        )
        start += size
    return FeatureLayout(tuple(channels))


def _resolve_bone(manifest: Manifest, index: int, spec: FeatureSpec, skeleton: Skeleton, roles: dict[str, str]) -> str:
    if spec.bone in roles:
        return roles[spec.bone]
    if spec.bone in skeleton.names:
        return spec.bone
    raise manifest.error(
        f"feature bone {spec.bone!r} is neither a detected bone role nor a joint of the skeleton",
        ("features", index, "bone"),
        hint=suggestion_hint(spec.bone, list(roles) + list(skeleton.names), what="roles and joints"),
        code="D207",
    )


def frame_bounds(ranges: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(first (F,), last (F,)): the first and last frame of the range each frame belongs to."""
    lengths = ranges[:, 1] - ranges[:, 0]
    return np.repeat(ranges[:, 0], lengths), np.repeat(ranges[:, 1] - 1, lengths)


def range_velocities(values: Array, ranges: npt.NDArray[np.int64], fps: float) -> Array:
    """Finite-difference velocities (F, ...) of values (F, ...) computed inside each range.

    The same as `engine.motion.kinematics.linear_velocities` run per range (central differences,
    one-sided at a range's first and last frame, zero for a one-frame range), in one pass.
    """
    values = np.asarray(values, dtype=np.float64)
    out = np.zeros_like(values)
    if len(values) < 2:
        return out
    out[1:-1] = (values[2:] - values[:-2]) * (0.5 * fps)
    starts, stops = ranges[:, 0], ranges[:, 1]
    long = stops - starts >= 2
    s, e = starts[long], stops[long]
    out[s] = (values[s + 1] - values[s]) * fps
    out[e - 1] = (values[e - 1] - values[e - 2]) * fps
    single = starts[~long]
    out[single] = 0.0
    return out


def _sample(values: Array, offset: float, first: npt.NDArray[np.int64], last: npt.NDArray[np.int64]) -> Array:
    """values (F, ...) at frame i + offset for every i, clamped to i's range [first, last], lerped."""
    s = np.clip(np.arange(len(values)) + offset, first, last)
    i0 = np.floor(s).astype(np.int64)
    w = s - i0
    if not np.any(w):
        return values[i0]
    i1 = np.minimum(i0 + 1, last)
    w = w.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i0] * (1.0 - w) + values[i1] * w


def _end_turning_rates(root_directions: Array, ranges: npt.NDArray[np.int64], fps: float) -> tuple[Array, Array]:
    """(first (R,), last (R,)) yaw rates (rad/s) of each range's root as the clip begins and ends.

    Measured between 0.5 s and 0.2 s from each end: the root's zero-phase smoothing flattens the turning
    of the last few frames toward the edge, which would understate a turn that goes on.
    """
    yaw = np.arctan2(root_directions[:, 0], root_directions[:, 2])
    first = np.zeros(len(ranges))
    last = np.zeros(len(ranges))
    near, far = max(int(round(0.2 * fps)), 0), max(int(round(0.5 * fps)), 1)
    for r, (a, b) in enumerate(ranges):
        n = int(b - a) - 1
        if n < 1:
            continue
        lo, hi = (near, far) if far < n else (0, n)
        head = np.angle(np.exp(1j * (yaw[a + hi] - yaw[a + lo])))
        tail = np.angle(np.exp(1j * (yaw[b - 1 - lo] - yaw[b - 1 - hi])))
        first[r], last[r] = head * fps / (hi - lo), tail * fps / (hi - lo)
    return first, last


def _yaw_turn(v: Array, angle: Array) -> Array:
    """World vectors v (N, 3) turned by `angle` (N,) about +Y (yaw +pi/2 maps +Z to +X)."""
    c, s = np.cos(angle), np.sin(angle)
    out = v.copy()
    out[:, 0] = v[:, 0] * c + v[:, 2] * s
    out[:, 2] = -v[:, 0] * s + v[:, 2] * c
    return out


def _extrapolate(kind: str, sampled: Array, offset: float, fps: float, ranges: npt.NDArray[np.int64],
                 root_positions: Array, root_directions: Array, root_velocities: Array,
                 rates: tuple[Array, Array]) -> Array:
    """`sampled` (clamped samples at frame i + offset) with every sample that fell past its range's end
    replaced by the end frame carried on for the overshoot at that frame's velocity and turning rate
    (an arc: the root keeps walking the way it walked)."""
    first, last = frame_bounds(ranges)
    s = np.arange(len(sampled)) + offset
    base = np.where(s > last, last, first)
    over = np.where(s > last, s - last, np.where(s < first, s - first, 0.0)) / fps
    hit = over != 0.0
    if not hit.any():
        return sampled
    lengths = ranges[:, 1] - ranges[:, 0]
    omega = np.where(s > last, np.repeat(rates[1], lengths), np.repeat(rates[0], lengths))[hit]
    tau = over[hit]
    b = base[hit]
    angle = omega * tau
    out = sampled.copy()
    if kind == "trajectory_direction":
        out[hit] = _yaw_turn(root_directions[b], angle)
    elif kind == "trajectory_velocity":
        out[hit] = _yaw_turn(root_velocities[b], angle)
    else:  # position: the integral of the turning velocity over the overshoot
        small = np.abs(omega) < 1e-6
        safe = np.where(small, 1.0, omega)
        along = np.where(small, tau, np.sin(angle) / safe)
        across = np.where(small, 0.5 * omega * tau * tau, (1.0 - np.cos(angle)) / safe)
        v = root_velocities[b]
        step = np.zeros_like(v)
        step[:, 0] = v[:, 0] * along + v[:, 2] * across
        step[:, 2] = -v[:, 0] * across + v[:, 2] * along
        out[hit] = root_positions[b] + step
    return out


def raw_features(
    layout: FeatureLayout,
    skeleton: Skeleton,
    *,
    fps: float,
    ranges: npt.NDArray[np.int64],
    global_positions: Array,
    bone_velocities: dict[str, Array],
    root_positions: Array,
    root_rotations: Array,
    root_directions: Array,
    root_velocities: Array,
    past_end: str = "clamp",
    contacts: npt.NDArray[np.bool_] | None = None,
) -> Array:
    """(F, D) raw features of every frame; samples never leave their frame's range (`ranges` (R, 2)).

    past_end: "clamp" (trajectory samples past a range's ends hold its first/last frame) or
    "extrapolate" (they carry on along the end frame's velocity and turning rate).

    global_positions (F, J, 3); bone_velocities: joint -> (F, 3) world velocities; root_* as
    RootTrajectory (positions/directions/velocities (F, 3), rotations (F, 4)); contacts (F, 2) left/right
    foot-contact labels, needed by the foot_contact / foot_phase channels (engine.database.phase).
    """
    frames = len(root_positions)
    first, last = frame_bounds(ranges)
    out = np.empty((frames, layout.num_features), dtype=np.float64)
    inv = quat.inv(root_rotations)
    rates = _end_turning_rates(root_directions, ranges, fps) if past_end == "extrapolate" else None
    for c in layout.channels:
        if c.kind == "bone_position":
            rel = global_positions[:, skeleton.index(c.bone)] - root_positions
            out[:, c.columns] = quat.rotate(inv, rel)
        elif c.kind == "bone_velocity":
            out[:, c.columns] = quat.rotate(inv, bone_velocities[c.bone])
        elif c.kind in FOOT_SIZES:
            if contacts is None:
                raise ValueError(f"the {c.kind} channel {c.name!r} needs the foot-contact labels")
            out[:, c.columns] = (foot_contact_columns(contacts) if c.kind == "foot_contact"
                                 else foot_phase_columns(contacts, ranges, fps))
        else:
            for k, t in enumerate(c.times):
                offset = t * fps
                if c.kind == "trajectory_position":
                    v = _sample(root_positions, offset, first, last) - root_positions
                elif c.kind == "trajectory_direction":
                    v = _sample(root_directions, offset, first, last)
                    v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
                else:
                    v = _sample(root_velocities, offset, first, last)
                if rates is not None:
                    if c.kind == "trajectory_position":
                        v = v + root_positions
                    v = _extrapolate(c.kind, v, offset, fps, ranges, root_positions, root_directions,
                                     root_velocities, rates)
                    if c.kind == "trajectory_position":
                        v = v - root_positions
                local = quat.rotate(inv, v)
                out[:, c.start + 2 * k] = local[:, 0]
                out[:, c.start + 2 * k + 1] = local[:, 2]
    return out
