"""Tags computed from kinematics: root speed bands, moving direction, turning, hip height, airborne.

Every rule works on one database range at a time (smoothing never crosses a clip boundary) and
returns tag name -> (F,) bool. Thresholds come from the manifest's `auto_tags:` block.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.database.manifest import AutoTags

Mask = npt.NDArray[np.bool_]


def smooth(
    values: npt.NDArray[np.float64], window_s: float, fps: float, bounds: tuple[np.ndarray, np.ndarray] | None = None
) -> npt.NDArray[np.float64]:
    """Centred moving average over `window_s` seconds along axis 0, never crossing a range boundary.

    bounds: per-frame (first, last) frame of its range (default: one range); windows shrink at the ends.
    """
    values = np.asarray(values, dtype=np.float64)
    half = int(round(0.5 * window_s * fps))
    frames = len(values)
    if half <= 0 or frames < 2:
        return values.copy()
    if bounds is None:
        bounds = (np.zeros(frames, dtype=np.int64), np.full(frames, frames - 1, dtype=np.int64))
    flat = values.reshape(frames, -1)
    csum = np.zeros((frames + 1, flat.shape[1]))
    np.cumsum(flat, axis=0, out=csum[1:])
    i = np.arange(frames)
    lo = np.maximum(i - half, bounds[0])
    hi = np.minimum(i + half + 1, bounds[1] + 1)
    out = (csum[hi] - csum[lo]) / (hi - lo)[:, None]
    return out.reshape(values.shape)


def tag_names(rules: AutoTags | None) -> list[str]:
    """Every tag the rules can produce, in a fixed order (declared even when no frame gets them)."""
    if rules is None:
        return []
    names: list[str] = []
    if rules.speed is not None:
        names += list(rules.speed.bands)
    if rules.direction is not None:
        names += [rules.direction.prefix + d for d in ("forward", "back", "left", "right")]
    if rules.turning is not None:
        names += [rules.turning.prefix + d for d in ("left", "right")]
    if rules.hip_height is not None:
        names += list(rules.hip_height.tags)
    if rules.airborne is not None:
        names.append(rules.airborne.tag)
    return names


def _runs_at_least(mask: Mask, min_frames: int, first: np.ndarray | None = None) -> Mask:
    """Keep only runs of True at least `min_frames` long; a run also ends where a range starts (`first`)."""
    if min_frames <= 1 or not mask.any():
        return mask.copy()
    frames = len(mask)
    starts_here = mask.copy()
    starts_here[1:] &= ~mask[:-1] | (np.arange(1, frames) == (first[1:] if first is not None else -1))
    run_id = np.cumsum(starts_here) * mask  # 0 outside runs, 1.. inside
    lengths = np.bincount(run_id, minlength=int(run_id.max()) + 1)
    return mask & (lengths[run_id] >= min_frames)


def auto_tags(
    rules: AutoTags | None,
    *,
    fps: float,
    root_rotations: npt.NDArray[np.float64],
    root_velocities: npt.NDArray[np.float64],
    root_angular_velocities: npt.NDArray[np.float64],
    hip_heights: npt.NDArray[np.float64],
    leg_length: float,
    contacts: npt.NDArray[np.bool_],
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, Mask]:
    """Tag -> (F,) mask of every frame; smoothing stays inside each frame's range (`bounds`, see smooth).

    Shapes: root_rotations (F, 4), root_velocities (F, 3) world,
    root_angular_velocities (F,) rad/s about +Y (positive turns left), hip_heights (F,) metres,
    contacts (F, 2) bool (left, right foot)."""
    out: dict[str, Mask] = {}
    if rules is None:
        return out

    def put(tag: str, mask: Mask) -> None:
        # Two rules may name the same tag: a frame has it when either rule says so.
        out[tag] = out[tag] | mask if tag in out else mask

    if rules.speed is not None or rules.direction is not None:
        speed_window = rules.speed.window_s if rules.speed is not None else 0.0
        dir_window = rules.direction.window_s if rules.direction is not None else 0.0
        velocity = smooth(root_velocities, speed_window, fps, bounds)
        if rules.speed is not None:
            speed = np.linalg.norm(velocity[:, [0, 2]], axis=1)
            for tag, (lo, hi) in rules.speed.bands.items():
                low = -math.inf if lo is None else lo
                high = math.inf if hi is None else hi
                put(tag, (speed >= low) & (speed < high))
        if rules.direction is not None:
            rule = rules.direction
            if dir_window != speed_window:
                velocity = smooth(root_velocities, dir_window, fps, bounds)
            local = quat.inv_rotate(root_rotations, velocity)
            speed = np.hypot(local[:, 0], local[:, 2])
            moving = speed >= rule.min_speed
            # Angle of travel relative to facing: 0 forward, +pi/2 left (+X is the character's left).
            angle = np.arctan2(local[:, 0], local[:, 2])
            half = math.radians(rule.half_angle_deg)
            put(rule.prefix + "forward", moving & (np.abs(angle) <= half))
            put(rule.prefix + "back", moving & (np.abs(angle) >= math.pi - half))
            put(rule.prefix + "left", moving & (np.abs(angle - math.pi / 2) <= half))
            put(rule.prefix + "right", moving & (np.abs(angle + math.pi / 2) <= half))
    if rules.turning is not None:
        rule = rules.turning
        rate = smooth(root_angular_velocities, rule.window_s, fps, bounds)
        threshold = math.radians(rule.threshold_deg_s)
        put(rule.prefix + "left", rate > threshold)
        put(rule.prefix + "right", rate < -threshold)
    if rules.hip_height is not None:
        height = smooth(hip_heights, rules.hip_height.window_s, fps, bounds)
        for tag, band in rules.hip_height.tags.items():
            unit = leg_length if band.relative_to == "leg_length" else 1.0
            mask = np.ones(len(height), dtype=bool)
            if band.below is not None:
                mask &= height < band.below * unit
            if band.above is not None:
                mask &= height > band.above * unit
            put(tag, mask)
    if rules.airborne is not None:
        flying = ~contacts[:, 0] & ~contacts[:, 1]
        put(rules.airborne.tag, _runs_at_least(flying, rules.airborne.min_frames, None if bounds is None else bounds[0]))
    return out
