"""Motion quality from the output pose alone (docs/quality.md): foot skate, touchdown skid, joint acceleration.

Every function here takes world joint positions `(N, J, 3)` at a fixed frame rate and the joint indices of
each foot — nothing from the database's contact labels, the foot lock or the player. The same functions
score the output motion, the raw clips it played and the baseline, so the three are measured alike:

- **foot skate** (`skate_sums`): the height-weighted skating measure of the motion-synthesis literature
  (Zhang et al. 2018, "Mode-adaptive neural networks for quadruped motion control", and later works):
  each foot joint's horizontal speed `v` between two frames counts as `v * (2 - 2**(h / H))` while its
  height `h` above the ground is below `H` (2.5 cm), and not at all above it. `h` is measured from the
  joint's own ground: a low percentile of that joint's heights over the motion (its planted height).
  The ankle stands for the heel only while the foot is flat (its toe within H too).
- **touchdown skid** (`touchdown_skids`): the horizontal speed of the lowest foot joint over the first
  frame step of each contact found from the motion (a foot joint comes within `contact_height`, 1 cm, of
  its ground and, in that stay, slows below `contact_speed`): how far a foot keeps sliding once it is down. (A central difference
  would mix in the swing's speed of the frame before. Within 2.5 cm, the ankle is still rolling over the
  heel at ~3 m/s in clean Bandai heel strikes; within 1 cm the foot is flat or on its toe.)
- **joint acceleration** (`joint_accelerations`): finite-difference acceleration of every joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import numpy.typing as npt

from engine.core.settings_check import check_fields as _check_fields
from engine.eval import settings_rules as _rules

FloatArray = npt.NDArray[np.float64]
Feet = Sequence[Sequence[int]]  # per foot, its joints (ankle/heel and toe)


@dataclass(frozen=True)
class OutputMetricSettings:
    """Thresholds of the output-only metrics (the defaults are the documented ones, docs/quality.md)."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.eval.settings_rules)
        _check_fields(self, _rules.OUTPUT_METRIC)

    skate_height: float = 0.025  # m: H of the weighted skate
    contact_height: float = 0.01  # m: a foot joint this close to its ground is down (contact onsets)
    ground_percentile: float = 5.0  # % of a joint's heights below its ground (its planted height)
    contact_speed: float = 0.3  # m/s: a stay near the ground is a contact once the foot slows below this
    min_contact: float = 0.1  # s: shorter stays near the ground are not contacts


def resample_positions(t: FloatArray, positions: FloatArray, fps: float) -> FloatArray:
    """Positions (N, J, 3) at times t (N,) linearly resampled at `fps` from t[0] (so every metric differences
    the output at the raw clips' own rate: interpolated frames would otherwise halve speeds' jumps)."""
    if len(t) < 2:
        return np.asarray(positions, dtype=np.float64)
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)
    flat = np.asarray(positions, dtype=np.float64).reshape(len(t), -1)
    out = np.empty((len(times), flat.shape[1]))
    for i in range(flat.shape[1]):
        out[:, i] = np.interp(times, t, flat[:, i])
    return out.reshape((len(times),) + positions.shape[1:])


def foot_heights(positions: FloatArray, joints: Sequence[int], settings: OutputMetricSettings) -> FloatArray:
    """(N, K) height of each of the K joints above its own ground (its low percentile), clamped at 0."""
    y = np.asarray(positions, dtype=np.float64)[:, list(joints), 1]
    if not len(y):
        return y
    ground = np.percentile(y, settings.ground_percentile, axis=0)
    return np.maximum(y - ground, 0.0)


def _horizontal_step_speed(positions: FloatArray, fps: float) -> FloatArray:
    """(N-1, K) horizontal speed between consecutive frames of positions (N, K, 3)."""
    step = np.diff(positions, axis=0)
    return np.hypot(step[..., 0], step[..., 2]) * fps


def skate_sums(positions: FloatArray, fps: float, feet: Feet,
               settings: OutputMetricSettings = OutputMetricSettings()) -> tuple[float, int]:
    """(sum of height-weighted foot speeds in m/s, number of joint-frame pairs that count).

    Their ratio is the mean weighted skate; sums let several clips be pooled. A pair counts when both its
    frames are below H, at the higher of the two heights (a pair from the swing into a landing is the
    swing's speed, not a slide: at 30 Hz it would carry 3-4 m/s into every clean touchdown). A foot's first joint is its ankle (heel): it counts only while
    the foot is flat, its other (toe) joints within H too — a foot rolling onto its heel or toe moves the
    ankle over a still contact point (a clean Bandai heel strike carries the ankle forward ~3 m/s within
    2.5 cm of its planted height). Toes, and single-joint feet, always count."""
    total, count = 0.0, 0
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 2:
        return total, count
    for foot in feet:
        joints = [int(j) for j in foot]
        h = foot_heights(p, joints, settings)
        height = np.maximum(h[1:], h[:-1])
        speed = _horizontal_step_speed(p[:, joints], fps)
        near = height < settings.skate_height
        if len(joints) > 1:
            near[:, 0] &= near[:, 1:].all(axis=1)
        weight = 2.0 - np.power(2.0, height / settings.skate_height)
        total += float((speed * weight)[near].sum())
        count += int(near.sum())
    return total, count


def foot_skate(positions: FloatArray, fps: float, feet: Feet,
               settings: OutputMetricSettings = OutputMetricSettings()) -> float:
    """Mean height-weighted horizontal foot speed near the ground (cm/s); 0 when no foot is near it."""
    total, count = skate_sums(positions, fps, feet, settings)
    return total / count * 100.0 if count else 0.0


def _central_speed(positions: FloatArray, fps: float) -> FloatArray:
    """(N, K) horizontal speed at each frame: central differences inside, one-sided at the ends."""
    p = np.asarray(positions, dtype=np.float64)[..., [0, 2]]
    v = np.gradient(p, axis=0) * fps if len(p) > 1 else np.zeros_like(p)
    return np.linalg.norm(v, axis=-1)


def contact_onsets(positions: FloatArray, fps: float, foot: Sequence[int],
                   settings: OutputMetricSettings = OutputMetricSettings()) -> tuple[npt.NDArray[np.int64],
                                                                                    npt.NDArray[np.int64]]:
    """(frames, joints): the first frame of each contact of one foot and which of its joints is lowest there.

    A foot is down while any of its joints is within `contact_height` of its ground; a down stay is a contact when it lasts
    `min_contact` and its lowest joint slows below `contact_speed` in it. Stays already down at frame 0
    have no onset."""
    if len(positions) < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    h = foot_heights(positions, foot, settings)
    lowest = np.argmin(h, axis=1)
    down = h[np.arange(len(h)), lowest] < settings.contact_height
    speed = _central_speed(np.asarray(positions, dtype=np.float64)[:, list(foot)], fps)
    low_speed = speed[np.arange(len(h)), lowest]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], down.astype(np.int8), [0]])))
    starts, stops = edges[0::2], edges[1::2]
    min_frames = max(int(round(settings.min_contact * fps)), 2)
    keep = [(a, lowest[a]) for a, b in zip(starts, stops)
            if a > 0 and b - a >= min_frames and low_speed[a:b].min() < settings.contact_speed]
    frames = np.array([a for a, _ in keep], dtype=np.int64)
    return frames, np.array([foot[int(k)] for _, k in keep], dtype=np.int64)


def touchdown_skids(positions: FloatArray, fps: float, feet: Feet,
                    settings: OutputMetricSettings = OutputMetricSettings()) -> FloatArray:
    """Horizontal speed (m/s) of the lowest foot joint over the first frame step of every contact of every
    foot (unsorted): 0 for a foot that stops where it lands."""
    p = np.asarray(positions, dtype=np.float64)
    skids = []
    for foot in feet:
        frames, joints = contact_onsets(p, fps, foot, settings)
        if len(frames):
            step = p[frames + 1, joints] - p[frames, joints]
            skids.append(np.hypot(step[:, 0], step[:, 2]) * fps)
    return np.concatenate(skids) if skids else np.zeros(0)


def joint_accelerations(positions: FloatArray, fps: float) -> FloatArray:
    """(N-2, J) acceleration magnitude (m/s²) of every joint at every inner frame."""
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 3:
        return np.zeros((0,) + p.shape[1:2])
    a = (p[2:] - 2.0 * p[1:-1] + p[:-2]) * fps * fps
    return np.linalg.norm(a, axis=-1)


def weighted_quantile(values: FloatArray, weights: FloatArray, q: float) -> float | None:
    """The q-quantile (0..1) of values with non-negative weights (the inverse of their weighted CDF);
    None when there is nothing to rank."""
    values = np.asarray(values, dtype=np.float64).ravel()
    weights = np.broadcast_to(np.asarray(weights, dtype=np.float64), values.shape).ravel()
    ok = weights > 0
    if not ok.any():
        return None
    order = np.argsort(values[ok])
    v, w = values[ok][order], weights[ok][order]
    cdf = np.cumsum(w)
    i = int(np.searchsorted(cdf, q * cdf[-1], side="left"))
    return float(v[min(i, len(v) - 1)])


@dataclass(frozen=True)
class OutputSamples:
    """One motion's raw samples for pooling: skate sums, touchdown skids and joint accelerations."""

    skate_total: float
    skate_count: int
    skids: FloatArray
    accelerations: FloatArray  # flattened (frames × joints)
    frames: int


def output_samples(positions: FloatArray, fps: float, feet: Feet,
                   settings: OutputMetricSettings = OutputMetricSettings()) -> OutputSamples:
    """Every per-sample figure of one motion at `fps` (positions (N, J, 3) already at that rate)."""
    total, count = skate_sums(positions, fps, feet, settings)
    return OutputSamples(total, count, touchdown_skids(positions, fps, feet, settings),
                         joint_accelerations(positions, fps).ravel(), len(positions))


def summarise(samples: Sequence[OutputSamples], weights: Sequence[float] | None = None) -> dict[str, float | None]:
    """Pool motions (each weighted per frame by weight / its frame count: a clip played for half the run
    counts half) into foot skate (cm/s), touchdown skid p95 (m/s) and joint-acceleration p99 / max (m/s²)."""
    if weights is None:
        weights = [float(s.frames) for s in samples]
    per_frame = [w / s.frames if s.frames else 0.0 for s, w in zip(samples, weights)]
    count = sum(f * s.skate_count for s, f in zip(samples, per_frame))
    total = sum(f * s.skate_total for s, f in zip(samples, per_frame))
    skids = [s.skids for s in samples]
    skid_w = [np.full(len(s.skids), f) for s, f in zip(samples, per_frame)]
    acc = [s.accelerations for s in samples]
    acc_w = [np.full(len(s.accelerations), f) for s, f in zip(samples, per_frame)]
    all_acc = np.concatenate(acc) if acc else np.zeros(0)
    used = np.concatenate(acc_w) > 0 if acc else np.zeros(0, dtype=bool)
    return {
        "foot_skate_cm_s": total / count * 100.0 if count > 0 else 0.0,
        "touchdown_skid_m_s": weighted_quantile(np.concatenate(skids), np.concatenate(skid_w), 0.95) if skids else None,
        "acc_p99_m_s2": weighted_quantile(all_acc, np.concatenate(acc_w), 0.99) if acc else None,
        "acc_max_m_s2": float(all_acc[used].max()) if used.any() else None,
    }


def output_quality(positions: FloatArray, fps: float, feet: Feet,
                   settings: OutputMetricSettings = OutputMetricSettings()) -> dict[str, float | None]:
    """Foot skate, touchdown skid p95 and joint-acceleration p99 / max of one motion at `fps`."""
    return summarise([output_samples(positions, fps, feet, settings)])
