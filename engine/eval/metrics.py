"""Motion-quality metrics (DESIGN.md §10) over a recorded run and over the raw database clips.

Foot skate (cm/s of horizontal foot speed while in contact), trajectory tracking error (m between the
simulated and the realised root), responsiveness (s to 90 % of a commanded heading / speed change),
pops (largest per-frame joint acceleration right after jumps, over the data's 99th percentile), tag
compliance (% of frames played from the active subset), jumps per second and mean segment length.
All functions take plain arrays; none depends on how the run was produced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.database.model import MotionDatabase
from engine.motion.kinematics import forward_kinematics

FloatArray = npt.NDArray[np.float64]

METRIC_NAMES = ("foot_skate_cm_s", "tracking_error_m", "heading_response_s", "speed_response_s",
                "pops_ratio", "tag_compliance", "jumps_per_s", "mean_segment_s")
# Reported beside them: the data's own foot skate along the played frames, and pops like with like.
EXTRA_METRIC_NAMES = ("foot_skate_data_cm_s", "pops_data_ratio")


@dataclass(frozen=True)
class MetricSettings:
    """Thresholds of the metrics."""

    heading_change_min: float = math.radians(45.0)  # rad: smaller commanded turns are not scored
    speed_change_min: float = 0.75  # m/s: smaller commanded speed changes are not scored
    settle_window: float = 0.25  # s: command changes closer than this form one change
    min_steady: float = 0.6  # s: a change must then hold this long to be scored
    max_change_duration: float = 0.5  # s: slower, continuous changes (circling) are not step commands
    response_fraction: float = 0.9  # share of the change that counts as "responded"
    speed_smoothing: float = 0.25  # s: centred window smoothing the realised speed (gait bob)
    pop_window: float = 0.1  # s after a jump in which accelerations count as pops


def foot_joints(db: MotionDatabase) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(left, right) joint groups that can carry each foot: the foot joint and, where the rig has both
    toes, the toe. A foot in contact stands on whichever of them is on the ground (heel-off rolls onto
    the toe), so skate is measured at the slower one. Falls back to the feature channels' foot bones."""
    try:
        from engine.motion.roles import bone_roles

        roles = bone_roles(db.skeleton)
        groups = [("left_foot", "left_toe"), ("right_foot", "right_toe")]
        if not all(toe in roles for _, toe in groups):
            groups = [("left_foot",), ("right_foot",)]
        left, right = (tuple(db.skeleton.index(roles[r]) for r in group) for group in groups)
        return left, right
    except Exception:  # noqa: BLE001 - fall back to the features' own foot bones below
        pass
    bones = [c.bone for c in db.feature_layout.channels if c.kind == "bone_position" and c.bone]
    left = next((b for b in bones if "left" in b.lower()), None)
    right = next((b for b in bones if "right" in b.lower()), None)
    if left is None or right is None:
        raise ValueError("cannot find the feet: no bone roles and no left/right foot feature channels")
    return (db.skeleton.index(left),), (db.skeleton.index(right),)


def planted_speeds(positions: FloatArray, dt: FloatArray) -> FloatArray:
    """Horizontal speed of the planted point: positions (N, ..., K, 3) of a foot's K joints → (N-1, ...)."""
    step = positions[1:] - positions[:-1]
    speed = np.hypot(step[..., 0], step[..., 2]).min(axis=-1)
    return speed / np.maximum(dt, 1e-9).reshape((-1,) + (1,) * (speed.ndim - 1))


def foot_skate(positions: FloatArray, contacts: npt.NDArray[np.bool_],
               feet: tuple[int | tuple[int, ...], int | tuple[int, ...]], t: FloatArray) -> float:
    """Mean horizontal speed (cm/s) of each foot's planted point over frame pairs in contact at both ends.

    positions (N, J, 3), contacts (N, 2) for (left, right), feet: per side a joint or a group of joints
    (foot, toe), measured at the slower of the group; t (N,) seconds.
    """
    if len(t) < 2:
        return 0.0
    dt = np.diff(t)
    speeds, weights = [], []
    for side, joints in enumerate(feet):
        group = [int(joints)] if np.isscalar(joints) else [int(j) for j in joints]
        speed = planted_speeds(positions[:, group, :], dt)
        both = contacts[1:, side] & contacts[:-1, side] & (dt > 0)
        speeds.append(speed[both])
        weights.append(dt[both])
    speed = np.concatenate(speeds)
    weight = np.concatenate(weights)
    if weight.sum() <= 0.0:
        return 0.0
    return float((speed * weight).sum() / weight.sum() * 100.0)


def tracking_error(sim_positions: FloatArray, root_positions: FloatArray) -> float:
    """Mean horizontal distance (m) between the simulated and the realised root."""
    d = sim_positions - root_positions
    return float(np.hypot(d[:, 0], d[:, 2]).mean()) if len(d) else 0.0


def _change_events(t: FloatArray, desired: FloatArray, minimum: float, settings: MetricSettings
                   ) -> list[tuple[int, int, int]]:
    """(start, end, next_start) frame indices of commanded changes of at least `minimum`."""
    moving = np.flatnonzero(np.abs(np.diff(desired)) > 1e-6) + 1
    groups: list[list[int]] = []
    for k in moving:
        if groups and t[k] - t[groups[-1][-1]] <= settings.settle_window:
            groups[-1].append(int(k))
        else:
            groups.append([int(k)])
    events = []
    for i, g in enumerate(groups):
        start, end = g[0], g[-1]
        nxt = groups[i + 1][0] if i + 1 < len(groups) else len(t)
        if (abs(desired[end] - desired[start - 1]) >= minimum and t[nxt - 1] - t[end] >= settings.min_steady
                and t[end] - t[start - 1] <= settings.max_change_duration):
            events.append((start, end, nxt))
    return events


def response_time(t: FloatArray, desired: FloatArray, realised: FloatArray, minimum: float,
                  settings: MetricSettings = MetricSettings()) -> float | None:
    """Mean seconds from a commanded change's start until the realised value covers 90 % of it.

    desired / realised (N,) continuous series (unwrap angles first). A change never covered before
    the next command counts its whole window (a lower bound). None when the run has no such change.
    """
    times = []
    for start, end, nxt in _change_events(t, desired, minimum, settings):
        before = desired[start - 1]
        change = desired[end] - before
        progress = (realised[start:nxt] - before) / change
        hit = np.flatnonzero(progress >= settings.response_fraction)
        k = start + int(hit[0]) if len(hit) else nxt - 1
        times.append(float(t[k] - t[start]))
    return float(np.mean(times)) if times else None


def smoothed_speed(t: FloatArray, positions: FloatArray, window: float) -> FloatArray:
    """Horizontal speed (N,) from positions (N, 3), averaged over a centred window of `window` seconds."""
    n = len(t)
    if n < 2:
        return np.zeros(n)
    cumulative = np.concatenate([[0.0], np.cumsum(np.hypot(*(np.diff(positions[:, [0, 2]], axis=0).T)))])
    lo = np.searchsorted(t, t - window / 2, side="left")
    hi = np.minimum(np.searchsorted(t, t + window / 2, side="right") - 1, n - 1)
    span = t[hi] - t[lo]
    return np.where(span > 0, (cumulative[hi] - cumulative[lo]) / np.where(span > 0, span, 1.0), 0.0)


def heading_response(t: FloatArray, desired_yaw: FloatArray, realised_yaw: FloatArray,
                     settings: MetricSettings = MetricSettings()) -> float | None:
    """Responsiveness to commanded facing changes (s); yaws (N,) in radians, wrapped or not."""
    return response_time(t, np.unwrap(desired_yaw), _unwrap_near(np.unwrap(realised_yaw), np.unwrap(desired_yaw)),
                         settings.heading_change_min, settings)


def _unwrap_near(realised: FloatArray, reference: FloatArray) -> FloatArray:
    """Shift an unwrapped angle series by whole turns so it starts next to the reference."""
    if not len(realised):
        return realised
    return realised + 2 * math.pi * round((reference[0] - realised[0]) / (2 * math.pi))


def speed_response(t: FloatArray, desired_speed: FloatArray, root_positions: FloatArray,
                   settings: MetricSettings = MetricSettings()) -> float | None:
    """Responsiveness to commanded speed changes (s), from the realised root path (N, 3)."""
    realised = smoothed_speed(t, root_positions, settings.speed_smoothing)
    return response_time(t, desired_speed, realised, settings.speed_change_min, settings)


def joint_accelerations(positions: FloatArray, t: FloatArray) -> FloatArray:
    """Per-frame peak joint acceleration (N,) in m/s² from positions (N, J, 3) (0 at both ends)."""
    out = np.zeros(len(t))
    if len(t) < 3:
        return out
    dt0 = np.maximum(t[1:-1] - t[:-2], 1e-9)
    dt1 = np.maximum(t[2:] - t[1:-1], 1e-9)
    v0 = (positions[1:-1] - positions[:-2]) / dt0[:, None, None]
    v1 = (positions[2:] - positions[1:-1]) / dt1[:, None, None]
    a = (v1 - v0) / (0.5 * (dt0 + dt1))[:, None, None]
    out[1:-1] = np.linalg.norm(a, axis=-1).max(axis=-1)
    return out


def resample(t: FloatArray, values: FloatArray, fps: float) -> tuple[FloatArray, FloatArray]:
    """Values (N, ...) linearly resampled at `fps` over [t0, t_end]."""
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)
    flat = values.reshape(len(t), -1)
    out = np.stack([np.interp(times, t, flat[:, i]) for i in range(flat.shape[1])], axis=-1)
    return times, out.reshape((len(times),) + values.shape[1:])


def data_peak_accelerations(db: MotionDatabase) -> FloatArray:
    """Per-frame peak joint acceleration (m/s²) of every inner frame of the database's clips, sorted."""
    key = "eval.peak_accelerations"
    if key not in db._cache:
        _, positions = forward_kinematics(db.skeleton.parents, db.local_rotations, db.local_positions)
        peaks = []
        for start, stop in db.ranges:
            if stop - start >= 3:
                t = np.arange(stop - start) / db.fps
                peaks.append(joint_accelerations(positions[start:stop], t)[1:-1])
        db._cache[key] = np.sort(np.concatenate(peaks)) if peaks else np.zeros(0)
    return db._cache[key]


def data_acceleration_p99(db: MotionDatabase) -> float:
    """The 99th percentile of per-frame peak joint acceleration over the database's clips (m/s²)."""
    peaks = data_peak_accelerations(db)
    return float(np.percentile(peaks, 99)) if len(peaks) else 0.0


def _near_jump_peaks(t: FloatArray, positions: FloatArray, jumped: npt.NDArray[np.bool_], db: MotionDatabase,
                     settings: MetricSettings) -> FloatArray:
    """Per-frame peak joint accelerations (K,) of the run, resampled at the database's rate, in the
    frames from one frame before each jump to `pop_window` after it."""
    jump_times = t[np.asarray(jumped, dtype=bool)]
    if not len(jump_times) or len(t) < 3:
        return np.zeros(0)
    times, resampled = resample(t, positions, db.fps)
    acc = joint_accelerations(resampled, times)
    near = np.zeros(len(times), dtype=bool)
    for jt in jump_times:
        near |= (times >= jt - 1.0 / db.fps) & (times <= jt + settings.pop_window)
    near[[0, -1]] = False
    return acc[near]


def pops_ratio(t: FloatArray, positions: FloatArray, jumped: npt.NDArray[np.bool_], db: MotionDatabase,
               settings: MetricSettings = MetricSettings()) -> float:
    """Largest per-frame peak joint acceleration within `pop_window` after a jump, over the data's p99.

    The run is first resampled at the database's frame rate, so interpolation between frames does not
    count as acceleration and both sides are measured the same way. 0 when there is no jump. Note that
    this compares the largest of many frames with a percentile: the data itself, cut into as many
    windows, scores 1.2-1.6 on Bandai (see `pops_data_ratio` for the like-with-like figure).
    """
    reference = data_acceleration_p99(db)
    peaks = _near_jump_peaks(t, positions, jumped, db, settings)
    return float(peaks.max() / reference) if len(peaks) and reference > 0.0 else 0.0


def pops_data_ratio(t: FloatArray, positions: FloatArray, jumped: npt.NDArray[np.bool_], db: MotionDatabase,
                    settings: MetricSettings = MetricSettings()) -> float:
    """Like `pops_ratio`, but against what as many frames of the data itself reach: the largest near-jump
    acceleration over the data's (1 - 1/(K+1)) quantile, K the number of near-jump frames (the expected
    largest of K data frames). 1 = jumps accelerate joints no more than the clips themselves do."""
    peaks = _near_jump_peaks(t, positions, jumped, db, settings)
    data = data_peak_accelerations(db)
    if not len(peaks) or not len(data):
        return 0.0
    reference = float(np.quantile(data, 1.0 - 1.0 / (len(peaks) + 1)))
    return float(peaks.max() / reference) if reference > 0.0 else 0.0


def tag_compliance(in_subset: npt.NDArray[np.bool_]) -> float:
    """Percentage of frames played from the active state's subset."""
    return float(np.mean(in_subset) * 100.0) if len(in_subset) else 100.0


def jitter(t: FloatArray, jumped: npt.NDArray[np.bool_]) -> tuple[float, float]:
    """(jumps per second, mean seconds between jumps) over the run."""
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    jumps = int(np.count_nonzero(jumped))
    if duration <= 0.0:
        return 0.0, 0.0
    return jumps / duration, duration / (jumps + 1)


def raw_metrics(db: MotionDatabase) -> dict[str, float | None]:
    """The same metrics on the database's own clips: the floor a controller is compared against."""
    _, positions = forward_kinematics(db.skeleton.parents, db.local_rotations, db.local_positions)
    feet = foot_joints(db)
    skate_sum = weight = 0.0
    for start, stop in db.ranges:
        if stop - start < 2:
            continue
        t = np.arange(stop - start) / db.fps
        n = _contact_pairs(db.contacts[start:stop])
        if n:
            skate_sum += foot_skate(positions[start:stop], db.contacts[start:stop], feet, t) * n
            weight += n
    durations = (db.ranges[:, 1] - db.ranges[:, 0] - 1) / db.fps
    skate = skate_sum / weight if weight else 0.0
    return {
        "foot_skate_cm_s": skate,
        "tracking_error_m": None,
        "heading_response_s": None,
        "speed_response_s": None,
        "pops_ratio": 1.0,  # the data's own p99 is the reference by definition
        "tag_compliance": 100.0,
        "jumps_per_s": 0.0,
        "mean_segment_s": float(durations.mean()) if len(durations) else 0.0,
        "foot_skate_data_cm_s": skate,
        "pops_data_ratio": 1.0,
    }


def _contact_pairs(contacts: npt.NDArray[np.bool_]) -> int:
    return int(np.count_nonzero(contacts[1:] & contacts[:-1]))
