"""Training of learned motion matching (torch, CPU; the `learn` extra). Inference never needs this file.

Three stages, each under its own time budget (and iteration cap), as in Holden et al. 2020:
1. `decompressor`: a compressor encodes each frame's pose vector into a latent z; the decompressor
   rebuilds the pose from the frame's matching features x plus z. Losses, on pairs of consecutive
   frames: the pose vector (local rotations, positions, root motion, contacts), root-space forward
   kinematics (joint positions and rotations), velocities of both, the joints' world-space velocities
   (the predicted root motion composed in, the feet counted twice: what keeps a planted foot still on
   a turn), the feet's world velocity again over the pairs the database has their leg planted in
   (`planted_foot_weight`: where output skate is counted), and a small penalty on z and its change between frames (so the stepper has a smooth
   latent to follow).
2. `stepper`: (x, z) -> its change over one frame, trained by rolling out windows of frames from
   their first state, so that its own errors are in its input and long rollouts stay on the data
   (optionally a curriculum: windows growing from `stepper_window_from` frames to `stepper_window`);
   optionally (`stepper_skate_weight`) the decoded rollouts' own height-weighted foot speed near the
   ground, over the window and `stepper_free_frames` more (no true frame there), and noise on each
   rollout's first state (`stepper_noise`), so that it comes back from a drifted state. See
   engine.learned.drift for how far a trained stepper drifts.
3. `projector`: a query (a frame's features plus noise) and a subset slot -> (x, z) of the nearest
   frame of that subset (brute force), so the gameplay graph's tag queries still restrict what plays.
Beside them the model keeps a *subset codebook* (no training): up to `codebook_size` frames of each
subset, evenly spread through it, as (x, z) states with their subset memberships. The runtime snaps
the projector's answer onto the nearest codebook state of the active subset, so a jump lands on a real
frame of the subset; and, with tag subsets, a *membership set* (engine.learned.membership) that tells
the runtime where a rollout leaves the active subset.
Deterministic for a seed when the iteration caps bind before the time budgets.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.learned.model import FORMAT_VERSION, LearnedModel, Mlp
from engine.learned.targets import foot_joints, foot_sides, planted_pairs, pose_vectors, window_starts

STAGES = ("decompressor", "stepper", "projector")
UNCAPPED = 1_000_000  # the iteration "cap" of a stage that only has a time budget
DEFAULT_ITERATIONS = {"decompressor": 3000, "stepper": 4000, "projector": 1500}
"""The recipe's iteration cap per stage (docs/learned.md): with a seed, training is bit-reproducible."""
SKATE_HEIGHT = 0.025  # m: the output-only skate's H (engine.eval.output_metrics), for the stepper's skate term
SKATE_GROUND_QUANTILE = 0.05  # a joint's ground: this quantile of its heights (the output-only skate's 5th percentile)
DEFAULT_BUDGET_S = 600.0
"""Seconds per stage: a safety stop behind the caps (on a quiet CPU they bind well before it)."""


def import_torch() -> Any:
    try:
        import torch
    except ImportError:
        raise StatematchError("training needs torch, which is not installed",
                              hint='pip install "statematch[learn]" (or pip install -e ".[learn]")') from None
    return torch


@dataclass(frozen=True)
class LearnSettings:
    """Knobs of `statematch learn` (see docs/learned.md); a bad value fails here, naming the field
    (engine.learned.settings_rules)."""

    def __post_init__(self) -> None:
        from engine.core.settings_check import SettingsError, check_fields
        from engine.learned.settings_rules import LEARN

        check_fields(self, LEARN)
        if self.stepper_window_from != 0 and not 2 <= self.stepper_window_from <= self.stepper_window:
            raise SettingsError(f"LearnSettings.stepper_window_from: expected 0 or a whole number from 2 to "
                                f"stepper_window ({self.stepper_window}), got {self.stepper_window_from}",
                                owner="LearnSettings", field="stepper_window_from",
                                hint="stepper_window_from: curriculum start; set it to e.g. the default 0 (no curriculum)")

    latent_size: int = 32
    compressor_width: int = 256
    decompressor_width: int = 256
    stepper_width: int = 256
    projector_width: int = 256
    projector_layers: int = 4
    codebook_size: int = 512  # frames per subset kept as the projector's snapping targets (0: none)
    jump_landing: str = "codebook"  # the model's jumps land on: "codebook" (snapped) or "projector" (its own answer where it stays in the subset)
    membership_error: float = 0.002  # share of its checked points (frames and probe states) the membership set may misplace (0: no set)
    membership_probes: int = 1024  # stepper rollouts the membership set is also checked on (0: frames only)
    membership_probe_frames: int = 24  # states per probe rollout (24: the 0.4 s a learned search steps ahead, at 60 Hz)
    batch_size: int = 64
    learning_rate: float = 1e-3
    budget_s: dict[str, float] = field(default_factory=lambda: {s: DEFAULT_BUDGET_S for s in STAGES})  # safety stop
    iterations: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_ITERATIONS))  # UNCAPPED: the clock only
    stepper_window: int = 20
    stepper_window_from: int = 0  # >= 2: the training rollouts grow from this many frames to stepper_window
    stepper_pose_weight: float = 1.0  # stepper: L1 through the decompressor (pose vector, feet's world velocity)
    stepper_skate_weight: float = 2.0  # stepper: the decoded rollouts' height-weighted foot speed near the ground (m/s)
    stepper_free_frames: int = 0  # stepper: frames its rollouts run on past the window, judged by the skate term only
    stepper_noise: float = 0.1  # stepper: std of the noise added to each rollout's first state (normalised units)
    stepper_clip: float = 0.0  # stepper: gradient norm clip (0: none)
    world_velocity_weight: float = 1.0  # decompressor: L1 on joints' world velocities (m/s), the feet again
    planted_foot_weight: float = 4.0  # decompressor: L1 on the feet's world velocity where the data's foot is planted
    decompressor_skate_weight: float = 0.0  # decompressor: the decoded pairs' height-weighted foot speed near the ground (m/s)
    subsets: tuple[str, ...] = ("",)
    seed: int = 0
    threads: int = 1
    log_every_s: float = 5.0


@dataclass
class StageReport:
    name: str
    iterations: int
    seconds: float
    loss: float
    curve: list[tuple[int, float, float]]


def _mlp(torch: Any, sizes: list[int]) -> Any:
    layers: list[Any] = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(torch.nn.ReLU())
    return torch.nn.Sequential(*layers)


def to_numpy_mlp(net: Any) -> Mlp:
    """A torch Sequential of Linear/ReLU as plain float32 arrays (weights transposed to (in, out))."""
    layers = [(m.weight.detach().cpu().numpy().T.astype(np.float32).copy(),
               m.bias.detach().cpu().numpy().astype(np.float32).copy())
              for m in net if m.__class__.__name__ == "Linear"]
    return Mlp(tuple(layers))


def _six_to_matrix(torch: Any, six: Any) -> Any:
    a, b = six[..., 0:3], six[..., 3:6]
    c0 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    b = b - (c0 * b).sum(-1, keepdim=True) * c0
    c1 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    c2 = torch.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)


def _fk(torch: Any, parents: list[int], rot: Any, pos: Any) -> tuple[Any, Any]:
    """Root-space forward kinematics: (..., J, 3, 3) and (..., J, 3) global rotations and positions
    (a Skeleton's parents come before their children, so index order is a topological order)."""
    g_rot: list[Any] = [None] * len(parents)
    g_pos: list[Any] = [None] * len(parents)
    for j, p in enumerate(parents):
        if p < 0:
            g_rot[j], g_pos[j] = rot[..., j, :, :], pos[..., j, :]
        else:
            g_rot[j] = g_rot[p] @ rot[..., j, :, :]
            g_pos[j] = (g_rot[p] @ pos[..., j, :, None])[..., 0] + g_pos[p]
    return torch.stack(g_rot, dim=-3), torch.stack(g_pos, dim=-2)


class _PoseSpace:
    """The decompressor's output seen as a pose: rotation matrices, root-space forward kinematics and
    the joints' world-space velocities along a sequence (the root's own motion composed in)."""

    def __init__(self, torch: Any, parents: list[int], y_mean: Any, y_std: Any, fps: float) -> None:
        self.torch, self.parents, self.y_mean, self.y_std, self.fps = torch, parents, y_mean, y_std, fps
        self.joints = len(parents)

    def terms(self, yn: Any) -> tuple[Any, Any, Any]:
        """(local rotations, root-space rotations, root-space positions) of normalised pose vectors."""
        torch, j = self.torch, self.joints
        y = yn * self.y_std + self.y_mean
        rot = _six_to_matrix(torch, y[..., :6 * j].reshape(*y.shape[:-1], j, 6))
        pos = y[..., 6 * j:9 * j].reshape(*y.shape[:-1], j, 3)
        g_rot, g_pos = _fk(torch, self.parents, rot, pos)
        return rot, g_rot, g_pos

    def joint_positions(self, yn: Any, wanted: list[int]) -> Any:
        """(..., K, 3) the root-space positions of the `wanted` joints only (forward kinematics along
        their chains: the feet need a third of a rig's joints)."""
        torch, j = self.torch, self.joints
        chain: set[int] = set()
        for k in wanted:
            while k >= 0 and k not in chain:
                chain.add(k)
                k = self.parents[k]
        order = sorted(chain)  # parents come before their children
        y = yn * self.y_std + self.y_mean
        six = y[..., :6 * j].reshape(*y.shape[:-1], j, 6)[..., order, :]
        rot = _six_to_matrix(torch, six)
        pos = y[..., 6 * j:9 * j].reshape(*y.shape[:-1], j, 3)[..., order, :]
        at = {k: i for i, k in enumerate(order)}
        g_rot: dict[int, Any] = {}
        g_pos: dict[int, Any] = {}
        for k in order:
            p, i = self.parents[k], at[k]
            if p < 0:
                g_rot[k], g_pos[k] = rot[..., i, :, :], pos[..., i, :]
            else:
                g_rot[k] = g_rot[p] @ rot[..., i, :, :]
                g_pos[k] = (g_rot[p] @ pos[..., i, :, None])[..., 0] + g_pos[p]
        return torch.stack([g_pos[k] for k in wanted], dim=-2)

    def world_velocity(self, yn: Any, g_pos: Any) -> Any:
        """(B, W-1, J, 3) every joint's velocity (m/s) from each frame of a (B, W) sequence to the next, in
        the first frame's root space with the root's own motion (velocity and yaw rate) composed in: what
        the output's feet show."""
        torch, at, fps = self.torch, 9 * self.joints, self.fps
        root = yn[:, :-1, at:at + 3] * self.y_std[at:at + 3] + self.y_mean[at:at + 3]
        angle = (root[..., 2] / fps)[..., None]
        c, s = torch.cos(angle), torch.sin(angle)
        nxt, now = g_pos[:, 1:], g_pos[:, :-1]
        wx = c * nxt[..., 0] + s * nxt[..., 2] + root[..., 0:1] / fps
        wz = -s * nxt[..., 0] + c * nxt[..., 2] + root[..., 1:2] / fps
        return torch.stack([wx - now[..., 0], nxt[..., 1] - now[..., 1], wz - now[..., 2]], dim=-1) * fps


def curriculum_window(first: int, last: int, progress: float) -> int:
    """The stepper's rollout length at `progress` (0..1) through its stage (`--stepper-window-from`): from
    `first` frames to `last`, linearly, so it learns single steps cheaply first, then to stay on the data
    over as many frames as a learned runtime plays on between jumps (about a second where jumps are rare)."""
    return int(round(first + (last - first) * min(max(progress, 0.0), 1.0)))


def _torch_mlp(torch: Any, net: Mlp) -> Any:
    """A frozen torch copy of a numpy Mlp (the decompressor a stepper is trained through, from --init)."""
    sizes = [net.layers[0][0].shape[0]] + [w.shape[1] for w, _ in net.layers]
    module = _mlp(torch, sizes)
    linears = [m for m in module if m.__class__.__name__ == "Linear"]
    with torch.no_grad():
        for m, (w, b) in zip(linears, net.layers):
            m.weight.copy_(torch.from_numpy(np.ascontiguousarray(w.T)))
            m.bias.copy_(torch.from_numpy(b))
    return module


class _Stage:
    """One stage's loop: budget, iteration cap, learning-rate decay, progress lines."""

    def __init__(self, name: str, settings: LearnSettings, log: Callable[[str], None]) -> None:
        self.name = name
        self.budget = float(settings.budget_s.get(name, DEFAULT_BUDGET_S))
        self.cap = int(settings.iterations.get(name, UNCAPPED))
        self.every = settings.log_every_s
        self.log = log
        self.curve: list[tuple[int, float, float]] = []

    def run(self, torch: Any, params: list[Any], lr: float, one: Callable[[float], Any],
            clip: float = 0.0) -> StageReport:
        """`one(progress)`: one iteration's loss, progress 0..1 through the stage (its cap, or else its budget);
        `clip` > 0: the gradient's norm is clipped to it (long rollouts' gradients can spike)."""
        opt = torch.optim.AdamW(params, lr=lr, amsgrad=True, weight_decay=0.001)
        start = time.perf_counter()
        next_log = self.every
        it, smooth = 0, math.nan
        while it < self.cap:
            elapsed = time.perf_counter() - start
            if elapsed >= self.budget:
                break
            # With an iteration cap the schedule follows iterations only (reproducible); else the clock.
            frac = it / self.cap if self.cap < UNCAPPED else elapsed / self.budget
            for group in opt.param_groups:
                group["lr"] = lr * (0.1 ** min(frac, 1.0))
            loss = one(min(frac, 1.0))
            opt.zero_grad()
            loss.backward()
            if clip > 0:
                torch.nn.utils.clip_grad_norm_(params, clip)
            opt.step()
            value = float(loss.detach())
            smooth = value if math.isnan(smooth) else 0.98 * smooth + 0.02 * value
            it += 1
            if elapsed >= next_log:
                self.curve.append((it, round(elapsed, 2), smooth))
                self.log(f"[{self.name}] iteration {it}  loss {smooth:.5f}  {elapsed:.1f} s")
                next_log += self.every
        seconds = time.perf_counter() - start
        self.curve.append((it, round(seconds, 2), smooth))
        self.log(f"[{self.name}] done: {it} iterations in {seconds:.1f} s, loss {smooth:.5f}")
        return StageReport(self.name, it, seconds, smooth, self.curve)


def train_model(db: Any, playback: Any, settings: LearnSettings = LearnSettings(),
                stages: tuple[str, ...] = STAGES, init: LearnedModel | None = None,
                log: Callable[[str], None] = print
                ) -> tuple[LearnedModel, list[StageReport], npt.NDArray[np.float32]]:
    """Train the three networks on a database (`playback`: its `engine.runtime.player.playback_data`).

    stages: which to train; the others are taken from `init` (a model of the same database).
    Returns the model, one report per trained stage (iterations, seconds, final loss, loss curve) and
    the latents of every database frame (F, L) (what a decompressor-only runtime keeps).
    """
    torch = import_torch()
    for s in stages:
        if s not in STAGES:
            raise StatematchError(f"unknown stage {s!r}", hint=f"stages are: {', '.join(STAGES)}")
    missing = [s for s in STAGES if s not in stages]
    if missing and init is None:
        raise StatematchError(f"stage(s) {', '.join(missing)} not trained and no model to take them from",
                              hint="train every stage, or pass --init MODEL.npz")
    subsets = tuple(settings.subsets) if "projector" in stages else init.subsets
    if settings.codebook_size > 0 and settings.membership_error > 0:  # checked before hours of training
        from engine.learned.membership import MAX_SUBSETS

        if len(subsets) > MAX_SUBSETS:
            raise StatematchError(f"{len(subsets)} tag subsets, but the membership set holds at most {MAX_SUBSETS}",
                                  hint="pass fewer --graph/--subsets queries, or --membership-error 0 (no set)")
    torch.manual_seed(settings.seed)
    torch.set_num_threads(max(1, settings.threads))
    rng = np.random.default_rng(settings.seed)
    reports: list[StageReport] = []

    x_np = np.asarray(db.features, dtype=np.float32)
    frames, dims = x_np.shape
    y_np = pose_vectors(playback, db.contacts).astype(np.float32)
    parents = [int(p) for p in db.skeleton.parents]
    joints = len(parents)
    y_mean = y_np.mean(0)
    y_std = np.maximum(y_np.std(0), 1e-3).astype(np.float32)
    x_scale = np.maximum(x_np.std(0), 1e-3).astype(np.float32)
    x_t, y_t = torch.from_numpy(x_np), torch.from_numpy((y_np - y_mean) / y_std)
    y_mean_t, y_std_t = torch.from_numpy(y_mean), torch.from_numpy(y_std)
    latent = settings.latent_size if init is None or "decompressor" in stages else init.latent_size
    space = _PoseSpace(torch, parents, y_mean_t, y_std_t, float(db.fps))
    feet = torch.from_numpy(np.asarray(foot_joints(db.skeleton), dtype=np.int64))
    planted_t = torch.from_numpy(planted_pairs(db.contacts, foot_sides(db.skeleton)))  # (F, K) the feet's planted pairs

    # -- 1. compressor + decompressor ---------------------------------------------------------------
    if "decompressor" in stages:
        compressor = _mlp(torch, [y_np.shape[1]] + [settings.compressor_width] * 3 + [latent])
        decompressor = _mlp(torch, [dims + latent, settings.decompressor_width, y_np.shape[1]])
        pairs = window_starts(db.ranges, 2)
        if not len(pairs):
            raise StatematchError("the database has no range of two or more frames to learn from")

        pose_terms, world_velocity = space.terms, space.world_velocity
        with torch.no_grad():  # the targets' rotations and forward kinematics, once for every frame
            rot_all, g_rot_all, g_pos_all = pose_terms(y_t)
        decompressor_skate = float(settings.decompressor_skate_weight)
        if decompressor_skate > 0 and len(feet):  # each foot joint's ground, as the output-only skate's
            foot_ground = torch.quantile(g_pos_all[::max(1, frames // 20000), feet, 1], SKATE_GROUND_QUANTILE, dim=0)

        def one(_progress: float) -> Any:
            idx = torch.from_numpy(pairs[rng.integers(0, len(pairs), settings.batch_size)])
            both = torch.stack([idx, idx + 1], dim=1)  # (B, 2)
            yn, x = y_t[both], x_t[both]
            z = compressor(yn)
            out = decompressor(torch.cat([x, z], dim=-1))
            rot, g_rot, g_pos = pose_terms(out)
            rot_t, g_rot_t, g_pos_t = rot_all[both], g_rot_all[both], g_pos_all[both]
            vel = lambda a: a[:, 1] - a[:, 0]  # noqa: E731 - per-pair finite difference
            loss = (out - yn).abs().mean()
            loss = loss + (rot - rot_t).abs().mean() + (g_rot - g_rot_t).abs().mean()
            loss = loss + 4.0 * (g_pos - g_pos_t).abs().mean()
            loss = loss + (vel(out) - vel(yn)).abs().mean() + 4.0 * (vel(g_pos) - vel(g_pos_t)).abs().mean()
            loss = loss + (vel(g_rot) - vel(g_rot_t)).abs().mean()
            # World-space joint velocities with the root's motion composed in (the feet weighted more): the
            # pose and the root motion are predicted apart, and only this ties them so a planted foot stays put.
            world, world_t = world_velocity(out, g_pos), world_velocity(yn, g_pos_t)
            diff = (world - world_t).abs()
            loss = loss + settings.world_velocity_weight * (diff.mean() + (diff[..., feet, :].mean() if len(feet) else 0.0))
            if settings.planted_foot_weight > 0 and len(feet):
                # The feet over pairs the data has their leg planted in: where output skate is counted, and where
                # an error of a few cm/s (the toes' decoded speed was about twice the data's) is what shows.
                mask = planted_t[idx][:, None, :, None]  # (B, 1, K, 1)
                held = (diff[..., feet, :] * mask).sum() / (3.0 * mask.sum()).clamp_min(1.0)
                loss = loss + settings.planted_foot_weight * held
            if decompressor_skate > 0 and len(feet):
                # The output-only skate of the decoded pair itself (as the stepper's skate term, the weight
                # held fixed): the data's own feet slide a little (LaFAN1 3.2 cm/s over random windows) and an
                # L1 towards them leaves the decoded feet sliding more (4.5), what every learned frame shows.
                height = (torch.maximum(g_pos[:, 1, feet, 1], g_pos[:, 0, feet, 1]) - foot_ground).clamp_min(0.0).detach()
                weight = (2.0 - torch.pow(2.0, height / SKATE_HEIGHT)).clamp_min(0.0)
                foot = world[:, 0, feet]
                speed = (foot[..., 0].square() + foot[..., 2].square() + 1e-8).sqrt()
                loss = loss + decompressor_skate * (speed * weight).mean()
            loss = loss + 0.01 * z.square().mean() + 0.1 * vel(z).abs().mean()
            return loss

        reports.append(_Stage("decompressor", settings, log).run(
            torch, list(compressor.parameters()) + list(decompressor.parameters()), settings.learning_rate, one))
        with torch.no_grad():
            z_np = compressor(y_t).numpy().astype(np.float32)
        compressor_np, decompressor_np = to_numpy_mlp(compressor), to_numpy_mlp(decompressor)
    else:
        decompressor_np = init.decompressor
        compressor_np = Mlp(tuple((init.arrays[f"compressor.{i}.weight"], init.arrays[f"compressor.{i}.bias"])
                                  for i in range(len(init.header["layers_compressor"]))))
        # (The init model's pose normalisation, which its compressor and decompressor were trained in; the
        # same as this run's for the same database and pose vectors.)
        y_mean, y_std = init.arrays["y_mean"], init.arrays["y_std"]
        z_np = compressor_np((y_np - y_mean) / y_std).astype(np.float32)
        space = _PoseSpace(torch, parents, torch.from_numpy(np.asarray(y_mean, dtype=np.float32)),
                           torch.from_numpy(np.asarray(y_std, dtype=np.float32)), float(db.fps))
    z_mean = z_np.mean(0).astype(np.float32)
    z_scale = np.maximum(z_np.std(0), 1e-3).astype(np.float32)
    state_np = np.concatenate([x_np / x_scale, (z_np - z_mean) / z_scale], axis=1).astype(np.float32)
    state_t = torch.from_numpy(state_np)
    span = state_np.max(0) - state_np.min(0)
    state_lo, state_hi = state_np.min(0) - 0.1 * span, state_np.max(0) + 0.1 * span

    # -- 2. stepper ----------------------------------------------------------------------------------
    if "stepper" in stages:
        width = state_np.shape[1]
        stepper = _mlp(torch, [width, settings.stepper_width, settings.stepper_width, width])
        window = settings.stepper_window
        starts = window_starts(db.ranges, window)
        while not len(starts) and window > 2:
            window = max(2, window // 2)
            starts = window_starts(db.ranges, window)

        pose_weight, skate_weight = float(settings.stepper_pose_weight), float(settings.stepper_skate_weight)
        if pose_weight > 0 or skate_weight > 0:  # the stepper is also judged by the poses its states decompress to
            decoder = _torch_mlp(torch, decompressor_np)
            for param in decoder.parameters():
                param.requires_grad_(False)
            scales = torch.from_numpy(np.concatenate([x_scale, z_scale]).astype(np.float32))
            offsets = torch.from_numpy(np.concatenate([np.zeros(dims, np.float32), z_mean]))
            decode = lambda st: decoder(st * scales + offsets)  # noqa: E731 - normalised state -> pose vector
            tracked = [int(k) for k in feet] or list(range(joints))  # the joints whose world velocity counts
            with torch.no_grad():  # the decompressed poses of every frame's true state, once
                dec_all = decode(state_t)
                g_pos_dec = space.joint_positions(dec_all, tracked)
                # Each tracked joint's ground: a low percentile of its decoded heights (as the output-only skate's).
                ground = torch.quantile(g_pos_dec[::max(1, frames // 20000), :, 1], SKATE_GROUND_QUANTILE, dim=0)
            sub = max(1, settings.batch_size // 4)  # the rollouts judged through the decompressor (its cost)

        first = min(window, settings.stepper_window_from) if settings.stepper_window_from >= 2 else window
        noise = float(settings.stepper_noise)
        free = int(settings.stepper_free_frames) if skate_weight > 0 else 0

        def one(progress: float) -> Any:
            length = curriculum_window(first, window, progress)
            idx = torch.from_numpy(starts[rng.integers(0, len(starts), settings.batch_size)])
            frames_t = idx[:, None] + torch.arange(length)[None]  # (B, W)
            truth = state_t[frames_t]  # (B, W, S)
            s = truth[:, 0]
            if noise > 0:  # a start off the data: the stepper learns to bring a drifted state back
                s = s + noise * torch.from_numpy(rng.standard_normal(tuple(s.shape)).astype(np.float32))
            preds = [s]
            for _ in range(1, length):
                s = s + stepper(s)
                preds.append(s)
            pred = torch.stack(preds, dim=1)
            loss = ((pred - truth).abs().mean()
                    + 2.0 * ((pred[:, 1:] - pred[:, :-1]) - (truth[:, 1:] - truth[:, :-1])).abs().mean())
            if pose_weight > 0 or skate_weight > 0:
                yn = decode(pred[:sub])
                g_pos = space.joint_positions(yn, tracked)
                world = space.world_velocity(yn, g_pos)
            if pose_weight > 0:
                # Through the (frozen) decompressor: L1 on the pose vector and on the feet's world-space
                # velocity against the true states' decompressed poses, so the state errors that move a
                # planted foot weigh most (an L1 on the state weighs every value alike).
                yn_t = dec_all[frames_t[:sub]]
                world_t = space.world_velocity(yn_t, g_pos_dec[frames_t[:sub]])
                loss = loss + pose_weight * ((yn - yn_t).abs().mean() + (world - world_t).abs().mean())
            if skate_weight > 0:
                # The output-only skate of the decoded rollout itself (no true frame to line up with, so a
                # rollout whose steps fall out of phase with the data's is still judged): each tracked
                # joint's horizontal world speed, weighted 2 - 2^(h/H) while its height h stays under H.
                if free > 0:  # the judged rollouts run on past the window, as the runtime plays on (no truth there)
                    s, more = pred[:sub, -1], []
                    for _ in range(free):
                        s = s + stepper(s)
                        more.append(s)
                    yn_more = decode(torch.stack(more, dim=1))
                    yn = torch.cat([yn, yn_more], dim=1)
                    g_pos = torch.cat([g_pos, space.joint_positions(yn_more, tracked)], dim=1)
                    world = space.world_velocity(yn, g_pos)
                # The weight is held fixed (no gradient through the height): lifting a foot off the ground
                # would lower the term too, but that floats the feet (it did: 1.2 cm higher on Bandai).
                height = (torch.maximum(g_pos[:, 1:, :, 1], g_pos[:, :-1, :, 1]) - ground).clamp_min(0.0).detach()
                weight = (2.0 - torch.pow(2.0, height / SKATE_HEIGHT)).clamp_min(0.0)
                speed = (world[..., 0].square() + world[..., 2].square() + 1e-8).sqrt()
                loss = loss + skate_weight * (speed * weight).mean()
            return loss

        reports.append(_Stage("stepper", settings, log).run(torch, list(stepper.parameters()),
                                                            settings.learning_rate, one, clip=settings.stepper_clip))
        stepper_np = to_numpy_mlp(stepper)
    else:
        stepper_np = init.stepper

    # -- 3. projector (conditioned on the subset) ------------------------------------------------------
    if "projector" in stages:
        candidates = []
        for query in subsets:
            mask = db.frame_mask(query or None) & ~np.asarray(db.excluded, dtype=bool)
            idx = np.flatnonzero(mask)
            if not len(idx):
                raise StatematchError(f"the tag query {query!r} selects no playable frame of the database",
                                      hint="drop it from --subsets (or the graph)")
            candidates.append((idx, torch.from_numpy(idx), x_t[torch.from_numpy(idx)]))
        projector = _mlp(torch, [dims + len(subsets)] + [settings.projector_width] * settings.projector_layers
                         + [state_np.shape[1]])
        x_scale_t = torch.from_numpy(x_scale)
        per = max(1, settings.batch_size // len(subsets))

        def one(_progress: float) -> Any:
            queries, onehots, targets = [], [], []
            for k, (idx_np, idx_t, xs) in enumerate(candidates):
                src = torch.from_numpy(rng.integers(0, frames, per))
                noise = torch.from_numpy(rng.standard_normal((per, dims)).astype(np.float32))
                level = torch.from_numpy(rng.uniform(0.0, 1.0, (per, 1)).astype(np.float32))
                q = x_t[src] + noise * level * x_scale_t
                with torch.no_grad():
                    nearest = idx_t[torch.cdist(q, xs).argmin(dim=1)]
                hot = torch.zeros(per, len(subsets))
                hot[:, k] = 1.0
                queries.append(q)
                onehots.append(hot)
                targets.append(state_t[nearest])
            q, hot, target = torch.cat(queries), torch.cat(onehots), torch.cat(targets)
            out = projector(torch.cat([q / x_scale_t, hot], dim=-1))
            dist_pred = ((out[:, :dims] * x_scale_t - q) ** 2).sum(-1)
            dist_true = ((target[:, :dims] * x_scale_t - q) ** 2).sum(-1)
            return (out - target).abs().mean() + 0.1 * (dist_pred - dist_true).abs().mean()

        reports.append(_Stage("projector", settings, log).run(torch, list(projector.parameters()),
                                                              settings.learning_rate, one))
        projector_np = to_numpy_mlp(projector)
    else:
        projector_np = init.projector

    header = _header(db, y_np.shape[1], latent, subsets)
    header["jump_landing"] = settings.jump_landing  # (engine.runtime.learned_source reads it)
    header["layers_compressor"] = compressor_np.shapes
    header["training"] = {"seed": settings.seed, "stages": {r.name: {"iterations": r.iterations,
                          "seconds": round(r.seconds, 2), "loss": r.loss, "curve": r.curve} for r in reports}}
    arrays = {"y_mean": y_mean.astype(np.float32), "y_std": y_std.astype(np.float32), "x_scale": x_scale,
              "z_mean": z_mean, "z_scale": z_scale, "state_lo": state_lo.astype(np.float32),
              "state_hi": state_hi.astype(np.float32),
              "start": np.concatenate([x_np[int(db.ranges[0][0])], z_np[int(db.ranges[0][0])]]).astype(np.float32),
              "latents": z_np.astype(np.float32)}  # for the decompressor-only mode (not counted in learned MM)
    for i, (w, b) in enumerate(compressor_np.layers):
        arrays[f"compressor.{i}.weight"], arrays[f"compressor.{i}.bias"] = w, b
    if settings.codebook_size > 0:
        arrays["codebook_states"], arrays["codebook_members"], book = subset_codebook(
            db, state_np, subsets, settings.codebook_size)
        if settings.membership_error > 0 and any(subsets):  # tag subsets to keep rollouts inside
            from engine.learned.membership import membership_set

            masks = np.stack([db.frame_mask(q or None) for q in subsets], axis=1)
            probes = _stepped_probes(LearnedModel(header, decompressor_np, stepper_np, projector_np, arrays),
                                     db, x_np, z_np, settings, rng, book)
            arrays.update(membership_set(x_np, masks, book, settings.membership_error, seed=settings.seed,
                                         probes=probes))
            # A set checked on stepped states too places them as the database does, so the runtime may cut
            # a rollout at its first state out (engine.runtime.learned_source.MEMBER_RUN otherwise).
            header = {**header, "membership_run": 1 if probes is not None and len(probes) else 2}
    return LearnedModel(header, decompressor_np, stepper_np, projector_np, arrays), reports, z_np


def _stepped_probes(model: LearnedModel, db: Any, x: npt.NDArray[np.float32], z: npt.NDArray[np.float32],
                    settings: LearnSettings, rng: np.random.Generator, book: npt.NDArray[np.int64]
                    ) -> npt.NDArray[np.float32] | None:
    """(P, D) the features of the trained stepper's rollouts (`membership_probe_frames` states each) from
    every codebook frame (where the runtime's jumps land, every subset's) and `membership_probes` random
    playable frames: what the runtime asks the membership set about."""
    from engine.learned.inference import rollout

    playable = np.flatnonzero(~np.asarray(db.excluded, dtype=bool))
    count = min(int(settings.membership_probes), len(playable))
    if count <= 0 or settings.membership_probe_frames < 1:
        return None
    starts = np.unique(np.concatenate([np.asarray(book, dtype=np.int64), rng.choice(playable, count, replace=False)]))
    xs, _ = rollout(model, x[starts], z[starts], int(settings.membership_probe_frames) + 1)
    return np.ascontiguousarray(xs[1:].reshape(-1, x.shape[1]), dtype=np.float32)


def subset_codebook(db: Any, state: npt.NDArray[np.float32], subsets: tuple[str, ...], size: int
                    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """Up to `size` playable frames of each subset ("" too: every frame), evenly spaced through it (their
    union, in frame order): (U, D + L) normalised states, (U, S) uint8 memberships (1 where the frame
    lies in a subset) and the (U,) frames."""
    masks = np.stack([db.frame_mask(q or None) & ~np.asarray(db.excluded, dtype=bool) for q in subsets], axis=1)
    chosen = []
    for k in range(len(subsets)):
        idx = np.flatnonzero(masks[:, k])
        if len(idx) > size:
            idx = idx[np.linspace(0, len(idx) - 1, size).round().astype(np.int64)]
        chosen.append(idx)
    frames = np.unique(np.concatenate(chosen))
    return state[frames].astype(np.float32), masks[frames].astype(np.uint8), frames


def _header(db: Any, pose_size: int, latent: int, subsets: tuple[str, ...]) -> dict[str, Any]:
    from engine.database.store import layout_to_json

    return {
        "format_version": FORMAT_VERSION,
        "schema_hash": db.header.get("schema_hash", ""),
        "features_hash": features_hash(np.asarray(db.features, dtype=np.float32)),
        "fps": float(db.fps),
        "num_features": int(db.num_features),
        "num_joints": int(db.skeleton.num_joints),
        "latent_size": int(latent),
        "pose_size": int(pose_size),
        "pose_layout": "rotation columns (J*6) | positions (J*3) | root vx, vz, yaw rate (3) | contacts (2)",
        "subsets": list(subsets),
        "skeleton": {"names": list(db.skeleton.names), "parents": [int(p) for p in db.skeleton.parents],
                     "end_sites": {str(j): list(v) for j, v in sorted(db.skeleton.end_sites.items())}},
        "roles": db.header.get("roles"),
        "feature_layout": layout_to_json(db.feature_layout),
        "feature_mean": [float(v) for v in db.feature_mean],
        "feature_scale": [float(v) for v in db.feature_scale],
        "tag_names": list(db.tag_names),
    }


def features_hash(features: npt.NDArray[np.float32]) -> str:
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(features).tobytes()).hexdigest()
