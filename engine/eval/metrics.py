"""Motion-quality metrics (DESIGN.md §10, docs/quality.md) over a recorded run and over the raw clips.

The output-only figures (foot skate, touchdown skid, joint acceleration) live in `output_metrics`; here:
the label-based `locked_skate` (horizontal foot speed on the database's contact frames, a diagnostic of
the foot lock), trajectory tracking error (m between the simulated and the realised root),
responsiveness (s to 90 % of a commanded heading / speed change), direction compliance (% of moving
frames whose played clip travels within 30° of the commanded local direction), tag compliance (% of
frames played from the active subset), jumps per second and mean segment length.
All functions take plain arrays; none depends on how the run was produced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core.settings_check import check_fields as _check_fields
from engine.database.model import MotionDatabase
from engine.eval import settings_rules as _rules

FloatArray = npt.NDArray[np.float64]

# The metrics of `statematch run`'s metrics.json and `statematch eval`, output-only ones first.
METRIC_NAMES = ("foot_skate_cm_s", "touchdown_skid_m_s", "acc_p99_ratio", "direction_compliance",
                "locked_skate_cm_s", "jumps_per_s", "tracking_error_m", "heading_response_s", "speed_response_s",
                "tag_compliance")
# Reported beside them: the raw played clips' own figures (like for like), absolute accelerations, the
# largest peak, the mean segment and the rate the output-only metrics difference at.
EXTRA_METRIC_NAMES = ("raw_foot_skate_cm_s", "raw_touchdown_skid_m_s", "acc_p99_m_s2", "raw_acc_p99_m_s2",
                      "acc_max_m_s2", "raw_acc_max_m_s2", "acc_peak_ratio", "raw_locked_skate_cm_s",
                      "mean_segment_s", "metric_fps")


@dataclass(frozen=True)
class MetricSettings:
    """Thresholds of the metrics."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.eval.settings_rules)
        _check_fields(self, _rules.METRIC)

    heading_change_min: float = math.radians(45.0)  # rad: smaller commanded turns are not scored
    speed_change_min: float = 0.75  # m/s: smaller commanded speed changes are not scored
    settle_window: float = 0.25  # s: command changes closer than this form one change
    min_steady: float = 0.6  # s: a change must then hold this long to be scored
    max_change_duration: float = 0.5  # s: slower, continuous changes (circling) are not step commands
    response_fraction: float = 0.9  # share of the change that counts as "responded"
    speed_smoothing: float = 0.25  # s: centred window smoothing the realised speed (gait bob)
    moving_speed: float = 0.3  # m/s: commanded speeds from here on (the idle band's top) count for direction compliance
    clip_moving_speed: float = 0.1  # m/s: played clips slower than this have no travel direction to score
    direction_tolerance: float = math.radians(30.0)  # rad: a played direction this close complies
    # s: a played clip's travel direction is its root velocity averaged over this centred window inside its
    # range (the default window of the database's `moving_*` tags, not read from a manifest), so a walk's
    # hip sway within a step is not a change of travel; 0 reads the frame's own root velocity
    direction_window_s: float = 0.5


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


def locked_skate(positions: FloatArray, contacts: npt.NDArray[np.bool_],
               feet: tuple[int | tuple[int, ...], int | tuple[int, ...]], t: FloatArray) -> float:
    """Mean horizontal speed (cm/s) of each foot's planted point over frame pairs in contact at both ends,
    the contacts given (the database's labels: `locked_skate_cm_s`, what the foot lock pins by construction).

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


def direction_compliance(commanded_local: FloatArray, played_local: FloatArray,
                         settings: MetricSettings = MetricSettings()) -> float | None:
    """% of moving frames whose played clip travels within `direction_tolerance` of the commanded direction.

    commanded_local (N, 2): the commanded velocity (x lateral, z forward) in the commanded facing's frame
    (forward unless strafing); played_local (N, 2): the played clip's travel velocity in its own root frame
    (its root velocity averaged over `direction_window_s`: engine.eval.quality.played_local_velocity).
    Scored frames: commanded speed ≥ `moving_speed` and played speed ≥ `clip_moving_speed` (a standing
    pose has no direction; speed is scored by the responses). None when no frame is scored."""
    commanded = np.asarray(commanded_local, dtype=np.float64)
    played = np.asarray(played_local, dtype=np.float64)
    cs, ps = np.linalg.norm(commanded, axis=-1), np.linalg.norm(played, axis=-1)
    scored = (cs >= settings.moving_speed) & (ps >= settings.clip_moving_speed)
    if not scored.any():
        return None
    cos = (commanded[scored] * played[scored]).sum(axis=-1) / (cs[scored] * ps[scored])
    return float(np.mean(cos >= math.cos(settings.direction_tolerance)) * 100.0)
