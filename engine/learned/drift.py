"""How far the stepper's rollouts drift from the database: the training-side check of a learned model.

A learned runtime plays on from a jump by stepping (x, z) frame after frame, for as long as no search
jumps (on Bandai 0.7-2.5 s where the skate was worst). `rollout_drift` rolls the model's stepper out
from random database frames, as the runtime does (the compiled rollout, the state kept in the data's
range), and compares it with the database's own next frames:
- per feature channel and for the latent, the mean absolute error at each horizon, in the stepper's
  normalised units (the database's frame-to-frame change is about 0.05-0.2 of them);
- the skate of the decoded rollouts against that of the decoded true frames (the same decompressor),
  per span of horizons: the horizontal world speed of each foot joint near the ground, height-weighted
  as the output-only skate (`engine.eval.output_metrics.skate_sums`) weighs it, the root motion the
  decompressor predicts composed in. The decoded true frames show the decompressor's own share; the
  excess of the stepped ones is the stepper's.
numpy only (no torch), so a model file can be checked anywhere (`benchmarks/stepper_drift.py`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.learned.inference import decode_rows, poses_from_rows, rollout
from engine.learned.model import LearnedModel
from engine.learned.targets import foot_joints, window_starts
from engine.motion.kinematics import forward_kinematics

F64 = npt.NDArray[np.float64]

SKATE_HEIGHT = 0.025  # m: the output-only skate's H (engine.eval.output_metrics.OutputMetricSettings)
GROUND_PERCENTILE = 5.0  # %: a foot joint's ground is this low percentile of its heights


@dataclass(frozen=True)
class DriftReport:
    """Errors of stepped rollouts against the database, at `horizons` (frames after the start)."""

    horizons: tuple[int, ...]
    errors: dict[str, tuple[float, ...]]  # feature channel (and "latent") -> mean |error| at each horizon
    spans: tuple[tuple[int, int], ...]  # frame spans [a, b) of the rollout the skate is pooled over
    skate_stepped: tuple[float, ...]  # cm/s, the decoded rollouts' height-weighted foot speed per span
    skate_true: tuple[float, ...]  # cm/s, the same of the decoded true frames
    rollouts: int

    def table(self, fps: float) -> str:
        """The report as text: errors per channel by horizon, then the skate per span."""
        head = "".join(f"{h / fps:>8.2f}s" for h in self.horizons)
        lines = [f"{'channel':<24}{head}"]
        lines += [f"{name:<24}" + "".join(f"{v:>9.3f}" for v in values) for name, values in self.errors.items()]
        lines.append(f"{'skate cm/s (s)':<24}{'stepped':>9}{'true':>9}")
        lines += [f"{f'{a / fps:.2f}-{b / fps:.2f}':<24}{s:>9.1f}{t:>9.1f}"
                  for (a, b), s, t in zip(self.spans, self.skate_stepped, self.skate_true)]
        return "\n".join(lines)


def rollout_drift(model: LearnedModel, db, horizons: tuple[int, ...] = (1, 8, 15, 30, 60, 90),
                  count: int = 256, seed: int = 0, latents: npt.ArrayLike | None = None) -> DriftReport:
    """Roll the model's stepper out from `count` random frames of `db` (the model's database) for
    max(horizons) + 1 frames and compare with the database's frames (see the module docstring).

    latents: the database's per-frame latents (F, L); default the model's own (`statematch learn` saves them)."""
    z_all = np.asarray(model.arrays["latents"] if latents is None else latents, dtype=np.float32)
    x_all = np.asarray(db.features, dtype=np.float32)
    length = int(max(horizons)) + 1
    starts = window_starts(db.ranges, length)
    while not len(starts) and length > 2:  # a small database: shorter rollouts
        length = max(2, length // 2)
        starts = window_starts(db.ranges, length)
    horizons = tuple(h for h in horizons if h < length)
    rng = np.random.default_rng(seed)
    starts = rng.choice(starts, min(count, len(starts)), replace=False)
    frames = starts[None, :] + np.arange(length)[:, None]  # (W, B)
    xs, zs = rollout(model, x_all[starts], z_all[starts], length)  # (W, B, D), (W, B, L)
    xt, zt = x_all[frames], z_all[frames]
    ex = np.abs(xs - xt) / model.arrays["x_scale"]
    ez = np.abs(zs - zt) / model.arrays["z_scale"]
    errors = {ch.name: tuple(float(ex[h, :, ch.start:ch.stop].mean()) for h in horizons)
              for ch in db.feature_layout.channels}
    errors["latent"] = tuple(float(ez[h].mean()) for h in horizons)
    feet = foot_joints(db.skeleton)
    parents = np.asarray(db.skeleton.parents)
    stepped = decoded_feet(model, parents, feet, xs, zs, float(db.fps))
    true = decoded_feet(model, parents, feet, xt, zt, float(db.fps))
    ground = np.percentile(true[..., 1].reshape(-1, len(feet)), GROUND_PERCENTILE, axis=0)
    edges = sorted({0, *[h for h in horizons if h > 0], length - 1})
    spans = tuple((a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a)
    return DriftReport(horizons, errors, spans,
                       tuple(weighted_skate(stepped[a:b + 1], ground, float(db.fps)) for a, b in spans),
                       tuple(weighted_skate(true[a:b + 1], ground, float(db.fps)) for a, b in spans), len(starts))


def decoded_feet(model: LearnedModel, parents: npt.NDArray[np.int64], feet: list[int], xs: npt.ArrayLike,
                 zs: npt.ArrayLike, fps: float) -> F64:
    """(W, B, K, 3) world positions of the `feet` joints of B decoded sequences of W states each
    ((W, B, D), (W, B, L)), each sequence's root starting at the origin facing +z and moving by the root
    velocity and yaw rate the decompressor predicts (as the player composes root motion)."""
    xs, zs = np.asarray(xs, dtype=np.float32), np.asarray(zs, dtype=np.float32)
    w, b = xs.shape[:2]
    poses = poses_from_rows(model, decode_rows(model, xs.reshape(w * b, -1), zs.reshape(w * b, -1)))
    _, g_pos = forward_kinematics(parents, poses.rotations, poses.positions)
    local = g_pos.reshape(w, b, -1, 3)[:, :, feet]
    velocity, rate = poses.root_velocity.reshape(w, b, 2), poses.yaw_rate.reshape(w, b)
    yaw = np.zeros((w, b))
    yaw[1:] = np.cumsum(rate[:-1] / fps, axis=0)
    c, s = np.cos(yaw), np.sin(yaw)
    step_x = (velocity[..., 0] * c + velocity[..., 1] * s) / fps
    step_z = (-velocity[..., 0] * s + velocity[..., 1] * c) / fps
    root = np.zeros((w, b, 2))
    root[1:, :, 0], root[1:, :, 1] = np.cumsum(step_x[:-1], axis=0), np.cumsum(step_z[:-1], axis=0)
    c, s = c[..., None], s[..., None]
    out = np.empty_like(local)
    out[..., 0] = c * local[..., 0] + s * local[..., 2] + root[..., 0:1]
    out[..., 1] = local[..., 1]
    out[..., 2] = -s * local[..., 0] + c * local[..., 2] + root[..., 1:2]
    return out


def weighted_skate(positions: F64, ground: npt.ArrayLike, fps: float, height: float = SKATE_HEIGHT) -> float:
    """cm/s: the mean height-weighted horizontal speed of foot joints (W, B, K, 3) over the frame pairs
    both of whose heights above `ground` (K,) are below `height` (the weight 2 - 2^(h/H) at the higher
    of the two, as the output-only skate weighs it; every joint counted alone)."""
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    h = np.maximum(p[..., 1] - np.asarray(ground, dtype=np.float64), 0.0)
    pair = np.maximum(h[1:], h[:-1])
    speed = np.hypot(p[1:, ..., 0] - p[:-1, ..., 0], p[1:, ..., 2] - p[:-1, ..., 2]) * fps
    near = pair < height
    if not near.any():
        return 0.0
    weight = 2.0 - np.power(2.0, pair / height)
    return float((speed * weight)[near].sum() / near.sum() * 100.0)
