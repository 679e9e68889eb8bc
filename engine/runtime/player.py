"""The motion-matching player's view of a database: poses in root space, sampled in continuous time.

Playback needs every pose relative to its frame's root (the simulation bone), so a pose can be placed
under any character root; velocities per joint for inertialization; and the root path for root motion.
These arrays are derived once per database and cached on it. A player position is `(range, time)`:
seconds into a `[start, stop)` range, sampled between the two nearest frames (slerp / lerp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.database.model import MotionDatabase
from engine.runtime.scalar import COMPILED
from engine.runtime.scalar import jit as _jit  # compiled with numba; the same scalar code as plain Python without

FloatArray = npt.NDArray[np.float64]

PLAYBACK_CACHE_KEY = "runtime.playback"


@dataclass(frozen=True, eq=False)
class PlaybackData:
    """Poses and root path of every database frame, prepared for playback.

    rotations (F, J, 4) / positions (F, J, 3): local transforms, with the hips expressed relative to the
    frame's root (a static joint above them coincides with the root); angular_velocities / velocities (F, J, 3): their rates (rotation rates
    as left-multiplied scaled-angle-axis per second); root_positions (F, 3); root_yaw (F,) unwrapped
    within each range; ranges (R, 2); fps; roots (J,) bool.
    """

    rotations: npt.NDArray[np.float32]
    positions: npt.NDArray[np.float32]
    angular_velocities: npt.NDArray[np.float32]
    velocities: npt.NDArray[np.float32]
    root_positions: FloatArray
    root_yaw: FloatArray
    ranges: npt.NDArray[np.int64]
    fps: float
    roots: npt.NDArray[np.bool_]

    def __post_init__(self) -> None:
        # Plain-Python copies for the per-frame scalar lookups (numpy scalar indexing costs ~10x more).
        # (Made from whole-array conversions: a learned character builds one of these at each buffer swap.)
        bounds = np.asarray(self.ranges, dtype=np.int64)
        starts, stops = bounds[:, 0].tolist(), bounds[:, 1].tolist()
        root_xz = np.ascontiguousarray(self.root_positions[:, [0, 2]], dtype=np.float64)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_stops", stops)
        object.__setattr__(self, "_durations", [max(b - a - 1, 0) / self.fps for a, b in zip(starts, stops)])
        object.__setattr__(self, "_root_yaw", self.root_yaw.tolist())
        object.__setattr__(self, "_root_xz", root_xz.tolist())
        # The root-motion functions' arguments (starts, stops, durations, fps, root_xz, root_yaw): arrays for
        # the compiled ones (a compiled call costs ~1/4 of the scalar Python), else the lists above.
        if COMPILED:
            object.__setattr__(self, "_motion", (
                np.ascontiguousarray(bounds[:, 0]), np.ascontiguousarray(bounds[:, 1]),
                np.array(self._durations, dtype=np.float64), float(self.fps), root_xz,
                np.ascontiguousarray(self.root_yaw, dtype=np.float64)))
        else:  # pragma: no cover - exercised only without numba
            object.__setattr__(self, "_motion", (self._starts, self._stops, self._durations, float(self.fps),
                                                 self._root_xz, self._root_yaw))

    def duration(self, range_index: int) -> float:
        """Seconds from the first to the last frame of a range."""
        return self._durations[range_index]

    def frame(self, range_index: int, time: float) -> int:
        """The database frame nearest to `time` seconds into a range."""
        return min(self._starts[range_index] + int(math.floor(time * self.fps + 0.5)), self._stops[range_index] - 1)

    def time_of(self, frame: int, range_index: int) -> float:
        return (frame - self._starts[range_index]) / self.fps


def _hips_joint(db: MotionDatabase) -> int:
    """The joint carrying the body's motion: the `hips` role (from the store's header or detected),
    else the first root joint."""
    roles = db.header.get("roles") if isinstance(db.header, dict) else None
    name = roles.get("hips") if isinstance(roles, dict) else None
    if name is None:
        try:
            from engine.motion.roles import bone_roles

            name = bone_roles(db.skeleton).get("hips")
        except Exception:  # noqa: BLE001 - a skeleton without detectable roles plays from its root joint
            name = None
    if name in db.skeleton.names:
        return db.skeleton.names.index(name)
    return int(np.flatnonzero(np.asarray(db.skeleton.parents) < 0)[0])


def range_rates(values: FloatArray, ranges: npt.NDArray[np.int64], fps: float, rotations: bool) -> FloatArray:
    """Forward differences per frame within each range (the last frame repeats the previous rate)."""
    out = np.zeros(values.shape[:-1] + (3,))
    for start, stop in ranges:
        start, stop = int(start), int(stop)
        if stop - start < 2:
            continue
        a, b = values[start:stop - 1], values[start + 1:stop]
        if rotations:
            d = quat.to_scaled_angle_axis(quat.abs(quat.mul_inv(b, a))) * fps
        else:
            d = (b - a) * fps
        out[start:stop - 1] = d
        out[stop - 1] = d[-1]
    return out


def playback_data(db: MotionDatabase) -> PlaybackData:
    """The database's playback arrays (computed once, then cached on the database)."""
    cached = db._cache.get(PLAYBACK_CACHE_KEY)
    if cached is not None:
        return cached
    parents = np.asarray(db.skeleton.parents)
    roots = parents < 0
    root_pos = np.asarray(db.root_positions, dtype=np.float64)
    root_rot = quat.normalize(np.asarray(db.root_rotations, dtype=np.float64))
    rotations = np.asarray(db.local_rotations, dtype=np.float64).copy()
    positions = np.asarray(db.local_positions, dtype=np.float64).copy()
    hips = _hips_joint(db)
    chain = [hips]
    while parents[chain[-1]] >= 0:
        chain.append(int(parents[chain[-1]]))
    chain.reverse()  # root joint ... hips
    # Global transform of the hips in the clip, then in the frame's root space.
    g_rot, g_pos = rotations[:, chain[0]].copy(), positions[:, chain[0]].copy()
    for j in chain[1:]:
        g_pos = quat.rotate(g_rot, positions[:, j]) + g_pos
        g_rot = quat.mul(g_rot, rotations[:, j])
    hips_rot = quat.inv_mul(root_rot, g_rot)
    hips_pos = quat.inv_rotate(root_rot, g_pos - root_pos)
    for j in np.flatnonzero(roots):
        if j != chain[0]:
            rotations[:, j] = quat.inv_mul(root_rot, rotations[:, j])
            positions[:, j] = quat.inv_rotate(root_rot, positions[:, j] - root_pos)
    if len(chain) == 1:
        rotations[:, hips], positions[:, hips] = hips_rot, hips_pos
    else:
        # A static root joint above the hips (e.g. Bandai's `joint_Root`) rides on the character root, and
        # the hips carry the motion relative to it: offsets then stay small and smooth for inertialization.
        rotations[:, chain[0]] = quat.identity()
        positions[:, chain[0]] = 0.0
        p_rot, p_pos = quat.identity((len(root_pos),)), np.zeros_like(root_pos)
        for j in chain[1:-1]:
            p_pos = quat.rotate(p_rot, positions[:, j]) + p_pos
            p_rot = quat.mul(p_rot, rotations[:, j])
        rotations[:, hips] = quat.inv_mul(p_rot, hips_rot)
        positions[:, hips] = quat.inv_rotate(p_rot, hips_pos - p_pos)
    rotations = quat.normalize(rotations)
    yaw = np.asarray(quat.yaw(root_rot), dtype=np.float64)
    for start, stop in db.ranges:
        yaw[start:stop] = np.unwrap(yaw[start:stop])
    data = PlaybackData(
        rotations=rotations.astype(np.float32),
        positions=positions.astype(np.float32),
        angular_velocities=range_rates(rotations, db.ranges, db.fps, True).astype(np.float32),
        velocities=range_rates(positions, db.ranges, db.fps, False).astype(np.float32),
        root_positions=root_pos,
        root_yaw=yaw,
        ranges=np.asarray(db.ranges, dtype=np.int64),
        fps=float(db.fps),
        roots=roots,
    )
    db._cache[PLAYBACK_CACHE_KEY] = data
    return data


def frame_pair(data: PlaybackData, range_index: int, time: float) -> tuple[int, int, float]:
    """The two frames around `time` in a range and the blend weight between them."""
    return _frames(data, range_index, time)


def _frames(data: PlaybackData, range_index: int, time: float) -> tuple[int, int, float]:
    starts, stops, durations, fps, _, _ = data._motion
    return frames_at(starts, stops, durations, fps, range_index, time)


# --- root motion over sequences (`PlaybackData._motion`): the one source of this arithmetic, called by the
# player per frame and by the crowd kernels (crowd_kernels) inside their compiled loops.

@_jit
def frames_at(starts, stops, durations, fps, r, t):
    """The two frames around t seconds into range r and the weight between them."""
    last = stops[r] - 1
    position = min(max(t, 0.0), durations[r]) * fps
    k = int(math.floor(position))
    i0 = min(starts[r] + k, last)
    i1 = min(i0 + 1, last)
    return i0, i1, position - k


@_jit
def root_velocity_at(starts, stops, durations, fps, root_xz, root_yaw, r, t):
    """`root_velocity_xz` over the sequences (root_xz: (F, 2) rows, root_yaw: (F,))."""
    stop = stops[r]
    if stop - starts[r] < 2:
        return 0.0, 0.0, 0.0
    i0, _, _ = frames_at(starts, stops, durations, fps, r, t)
    i0 = min(i0, stop - 2)
    a, b = root_xz[i0], root_xz[i0 + 1]
    dx, dz = (b[0] - a[0]) * fps, (b[1] - a[1]) * fps
    yaw = root_yaw[i0]
    c, s = math.cos(yaw), math.sin(yaw)
    return dx * c - dz * s, dx * s + dz * c, (root_yaw[i0 + 1] - yaw) * fps


@_jit
def root_xz_yaw_at(starts, stops, durations, fps, root_xz, root_yaw, r, t):
    """The root's x, z and yaw at t, lerped between the two frames around it."""
    i0, i1, u = frames_at(starts, stops, durations, fps, r, t)
    a, b = root_xz[i0], root_xz[i1]
    y0, y1 = root_yaw[i0], root_yaw[i1]
    return a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u, y0 + (y1 - y0) * u


@_jit
def root_displacement_at(starts, stops, durations, fps, root_xz, root_yaw, r, t0, t1):
    """`root_displacement_xz` over the sequences."""
    end = durations[r]
    x0, z0, y0 = root_xz_yaw_at(starts, stops, durations, fps, root_xz, root_yaw, r, min(t0, end))
    x1, z1, y1 = root_xz_yaw_at(starts, stops, durations, fps, root_xz, root_yaw, r, min(t1, end))
    dx, dz = x1 - x0, z1 - z0
    c, s = math.cos(y0), math.sin(y0)
    lx, lz = dx * c - dz * s, dx * s + dz * c
    dyaw = y1 - y0
    extra = t1 - max(t0, end)
    if extra > 0.0:
        vx, vz, w = root_velocity_at(starts, stops, durations, fps, root_xz, root_yaw, r, end)
        # Express the end velocity in the frame at t0 by turning it through the yaw already covered.
        cy, sy = math.cos(dyaw), math.sin(dyaw)
        lx += extra * (vx * cy + vz * sy)
        lz += extra * (-vx * sy + vz * cy)
        dyaw += w * extra
    return lx, lz, dyaw


def sample_pose(data: PlaybackData, range_index: int, time: float, slerp: Callable = quat.slerp
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Rotations (J, 4), positions (J, 3), angular velocities and velocities (J, 3) at `time` in a range.
    slerp(a, b, u): the rotation interpolation (engine.runtime.pose_kernel.slerp_numba is the compiled one)."""
    i0, i1, u = _frames(data, range_index, time)
    r0 = data.rotations[i0].astype(np.float64)
    if i1 == i0 or u <= 0.0:
        return (r0, data.positions[i0].astype(np.float64),
                data.angular_velocities[i0].astype(np.float64), data.velocities[i0].astype(np.float64))
    rot = slerp(r0, data.rotations[i1].astype(np.float64), u)
    p0, p1 = data.positions[i0], data.positions[i1]
    # Between two frames the pose moves at the rate of that segment (slerp / lerp are constant-rate), so
    # a jump from here is inertialized with the velocity actually shown, not a blend with the next one.
    return (rot, p0 + (p1 - p0) * np.float32(u), data.angular_velocities[i0].astype(np.float64),
            data.velocities[i0].astype(np.float64))


def root_velocity_xz(data: PlaybackData, range_index: int, time: float) -> tuple[float, float, float]:
    """The root's velocity in its own frame (x, z) and its yaw rate at `time`, from neighbouring frames."""
    return root_velocity_at(*data._motion, range_index, time)


def root_displacement(data: PlaybackData, range_index: int, t0: float, t1: float) -> tuple[FloatArray, float]:
    """Root motion from `t0` to `t1` in a range: the displacement in the root's frame at t0 (3,) and the
    yaw change. Past the range's end the motion continues at the last frame's root velocity."""
    lx, lz, dyaw = root_displacement_xz(data, range_index, t0, t1)
    return np.array([lx, 0.0, lz]), dyaw


def root_displacement_xz(data: PlaybackData, range_index: int, t0: float, t1: float) -> tuple[float, float, float]:
    """`root_displacement` as plain floats (x, z, yaw change): the per-frame hot path."""
    return root_displacement_at(*data._motion, range_index, t0, t1)


def subset_run_ends(ranges: npt.NDArray[np.int64], mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
    """(F,) the last frame of the run of consecutive in-subset frames (within one range) that holds each
    frame, or -1 for a frame outside the subset. Playing on from frame f stays in the subset up to
    `run_ends[f]`: the player forces a search (and holds that frame) instead of playing past it."""
    n = len(mask)
    idx = np.arange(n, dtype=np.int64)
    # The first frame at or after each frame that breaks the run: outside the subset or past the range.
    breaks = np.where(mask, n, idx)
    first_break = np.minimum.accumulate(breaks[::-1])[::-1]
    stops = np.full(n, n, dtype=np.int64)
    for start, stop in ranges:
        stops[int(start):int(stop)] = int(stop)
    return np.where(mask, np.minimum(first_break, stops) - 1, -1).astype(np.int64)


def cached_subset_run_ends(db: MotionDatabase, tags: Any) -> npt.NDArray[np.int64]:
    """`subset_run_ends` of the subset `tags` selects in `db`, computed once per database and subset."""
    key = ("runtime.subset_run_ends", tags)
    run_ends = db._cache.get(key)
    if run_ends is None:
        run_ends = db._cache[key] = subset_run_ends(np.asarray(db.ranges, dtype=np.int64), db.frame_mask(tags))
    return run_ends
