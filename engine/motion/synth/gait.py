"""Gait parameters and the root path: speed profile, facing, ground position and gait phase over time.

Everything is sampled on a fine grid that extends `MARGIN` seconds before and after the clip, so the
foot plants of steps that began before the first frame (or end after the last) are well defined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

from engine.motion.synth.specs import ClipSpec

Array = npt.NDArray[np.float64]

MARGIN = 1.5
"""Seconds of root path simulated before and after the clip (longer than any step)."""
SUBSTEPS = 4
"""Grid samples per frame for integrating the root path and the phase."""
REST_PHASE = 0.56
"""Gait phase held while standing: both feet in stance (double support), left foot steps first."""
GRAVITY = 9.81
SLOW_STEP_SPEED = 0.6
"""Root speed (m/s) below which the cadence falls off with sqrt(speed)."""


@dataclass(frozen=True)
class GaitParams:
    """Shape of one gait (all lengths in m, angles in rad, cadence in strides per second)."""

    duty: float  # share of a stride the foot is on the ground, at rest
    duty1: float  # change of that share per m/s
    cadence0: float  # strides/s at zero speed
    cadence1: float  # extra strides/s per m/s
    lift: float  # swing height of the ankle above its path
    toe_roll: float  # heel-off pitch at toe-off (at 1 m/s or more)
    width: float  # lateral offset of each foot from the root
    height: float  # nominal Hips height
    bob: float  # hips bob amplitude (positive: highest at mid-stance, as in walking)
    sway: float  # lateral hips sway toward the stance foot
    elbow: float  # elbow flexion
    arm_down: float  # how far the arms hang down from the T-pose
    arm_swing: float  # arm swing per metre of fore-aft foot separation
    lean: float  # forward lean of the spine
    twist: float  # pelvis yaw per metre of fore-aft foot separation


WALK = GaitParams(0.64, -0.035, 0.60, 0.25, 0.10, 0.90, 0.10, 0.95, 0.012, 0.02, 0.25, 1.30, 0.55, 0.03, 0.16)
RUN = GaitParams(0.36, -0.01, 1.20, 0.09, 0.20, 0.60, 0.07, 0.92, -0.03, 0.01, 1.45, 1.25, 0.85, 0.14, 0.18)
CROUCH = GaitParams(0.66, -0.03, 0.70, 0.30, 0.07, 0.50, 0.13, 0.68, 0.008, 0.02, 0.70, 1.15, 0.30, 0.45, 0.10)


def smoothstep(x: Array) -> Array:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def blend_params(a: GaitParams, b: GaitParams, w: Array) -> dict[str, Array]:
    """Each parameter of a and b blended by w (0 = a, 1 = b), broadcast to w's shape."""
    return {f.name: (1.0 - w) * getattr(a, f.name) + w * getattr(b, f.name) for f in fields(GaitParams)}


@dataclass(frozen=True)
class RootPath:
    """The root on the fine grid: times t (G,), speed (G,), speed fraction s (G,), facing yaw (G,),
    ground positions (G, 3), yaw rate (G,), phase (G,) (strides), runness (G,), and the gait
    parameters blended per sample (dict of (G,) arrays; GaitParams' fields plus `plant_centre`, the
    share of the stance at which the root passes the planted ankle)."""

    t: Array
    speed: Array
    s: Array
    yaw: Array
    positions: Array
    yaw_rate: Array
    phase: Array
    runness: Array
    params: dict[str, Array]
    first_frame: int  # grid index of the clip's frame 0

    def at(self, times: Array, values: Array) -> Array:
        """Linear interpolation of grid `values` (G, ...) at `times` (...,)."""
        times = np.asarray(times, dtype=np.float64)
        if values.ndim == 1:
            return np.interp(times, self.t, values)
        return np.stack([np.interp(times, self.t, values[:, i]) for i in range(values.shape[1])], axis=-1)

    def time_of_phase(self, phase: Array) -> Array:
        """Grid time at which the phase reaches `phase` (clamped to the grid); any time while it is frozen."""
        # A tiny slope keeps the table strictly increasing where the phase is frozen (standing).
        strict = self.phase + 1e-9 * np.arange(self.phase.size)
        return np.interp(phase, strict, self.t)


def speed_fraction(spec: ClipSpec, t: Array) -> Array:
    """Share of the top speed at times t: 1 throughout, ramped up (start) or down (stop), 0 for idle."""
    if spec.gait == "idle" or spec.speed <= 0.0:
        return np.zeros_like(t)
    ramp = 1.1 if spec.gait != "run" else 1.6
    if spec.profile == "start":
        return smoothstep((t - 0.5) / ramp)
    if spec.profile == "stop":
        return 1.0 - smoothstep((t - (spec.duration - 0.8 - ramp)) / ramp)
    return np.ones_like(t)


def root_path(spec: ClipSpec, fps: float, num_frames: int) -> RootPath:
    """Integrate the root path of `spec` on the fine grid around `num_frames` frames at `fps`."""
    rate = fps * SUBSTEPS
    before = int(math.ceil(MARGIN * rate))
    count = before + (num_frames - 1) * SUBSTEPS + before + 1
    t = (np.arange(count) - before) / rate
    s = speed_fraction(spec, t)
    speed = spec.speed * s
    if spec.gait == "run":
        runness = smoothstep((speed - 1.5) / 1.2)
        params = blend_params(WALK, RUN, runness)
    else:
        runness = np.zeros_like(t)
        params = blend_params(CROUCH if spec.gait == "crouch" else WALK, WALK, runness)
    # Travelling forward the body passes the planted ankle early and then rolls over the ball; other
    # directions plant mid-stance with a smaller heel-off.
    forward = math.cos(spec.travel)
    params["plant_centre"] = np.full_like(t, 0.5 - 0.15 * max(forward, 0.0))
    params["toe_roll"] = params["toe_roll"] * (0.65 + 0.35 * forward)
    # Backward and sideways steps are shorter and quicker than forward ones.
    params["cadence0"] = params["cadence0"] * (1.0 + 0.2 * (1.0 - forward))
    params["cadence1"] = params["cadence1"] * (1.0 + 0.2 * (1.0 - forward))
    yaw_rate = speed / spec.turn_radius if math.isfinite(spec.turn_radius) else np.zeros_like(t)
    dt = 1.0 / rate
    yaw = _integrate(yaw_rate, dt, before)
    heading = yaw + spec.travel
    velocity = np.stack([np.sin(heading), np.zeros_like(t), np.cos(heading)], axis=-1) * speed[:, None]
    positions = np.stack([_integrate(velocity[:, i], dt, before) for i in range(3)], axis=-1)
    # Strides per second; below a slow walk the steps shorten and slow together, freezing at rest.
    cadence = (params["cadence0"] + params["cadence1"] * speed) * np.sqrt(np.clip(speed / SLOW_STEP_SPEED, 0.0, 1.0))
    phase = _integrate(cadence, dt, 0)
    if spec.profile == "stop":
        phase += REST_PHASE - phase[-1]
    else:
        phase += REST_PHASE - phase[0]
    return RootPath(t, speed, s, yaw, positions, yaw_rate, phase, runness, params, before)


def _integrate(rate: Array, dt: float, zero_at: int) -> Array:
    """Trapezoidal running integral of `rate`, shifted to be 0 at index `zero_at`."""
    out = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    return out - out[zero_at]
