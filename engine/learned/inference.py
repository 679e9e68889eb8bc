"""Numpy inference of the three networks (no torch): decompress, step, project.

The pose vector the decompressor predicts (per frame, `pose_layout` in the header):
`[rotations as two columns of each joint's rotation matrix (J*6) | local positions (J*3) |
root velocity x, z in the root's own frame (m/s) and yaw rate (rad/s) (3) | foot contacts (2)]`, in the
player's convention (engine.runtime.player.PlaybackData): the hips relative to the frame's root.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import StatematchError
from engine.learned.model import LearnedModel

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class DecodedPoses:
    """Decompressed frames: rotations (N, J, 4), positions (N, J, 3), root_velocity (N, 2) x/z in the
    root's frame, yaw_rate (N,), contacts (N, 2) bool."""

    rotations: F64
    positions: F64
    root_velocity: F64
    yaw_rate: F64
    contacts: npt.NDArray[np.bool_]


def rotations_from_columns(six: F64) -> F64:
    """(..., 6) two rotation-matrix columns -> (..., 4) unit quaternions (Gram-Schmidt, then from_matrix)."""
    a, b = six[..., 0:3], six[..., 3:6]
    c0 = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
    b = b - (c0 * b).sum(-1, keepdims=True) * c0
    c1 = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-9)
    c2 = np.cross(c0, c1)
    return quat.normalize(quat.from_matrix(np.stack([c0, c1, c2], axis=-1)))


def columns_from_rotations(q: F64) -> F64:
    """(..., 4) quaternions -> (..., 6) the first two columns of their rotation matrices."""
    m = quat.to_matrix(q)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def decompress(model: LearnedModel, x: npt.ArrayLike, z: npt.ArrayLike) -> DecodedPoses:
    """Poses of N frames from their features x (N, D) (the database's normalised space) and latents z (N, L)."""
    return poses_from_rows(model, decode_rows(model, x, z))


def decode_rows(model: LearnedModel, x: npt.ArrayLike, z: npt.ArrayLike) -> F64:
    """(N, Y) the decompressor's pose vectors (`pose_layout`, de-normalised) of N frames' (x, z)."""
    x = np.atleast_2d(np.asarray(x, dtype=np.float32))
    z = np.atleast_2d(np.asarray(z, dtype=np.float32))
    y = model.decompressor(np.concatenate([x, z], axis=-1)).astype(np.float64)
    y *= model.arrays["y_std"]
    y += model.arrays["y_mean"]
    return y


def decode_each(model: LearnedModel, x: npt.ArrayLike, z: npt.ArrayLike) -> F64:
    """`decode_rows`, every row through the compiled forward pass (`kernels.mlp_rows_together`) at any
    batch size: a row's pose vector is then the same bits however many rows are decoded with it (BLAS's batched
    product is not), so a buffer decoded a few states at a time equals one decoded at once. (One compiled
    call, `kernels.decode_rows_together`, de-normalisation included.)"""
    from engine.learned.kernels import decode_rows_together

    x = np.atleast_2d(np.asarray(x, dtype=np.float32))
    z = np.atleast_2d(np.asarray(z, dtype=np.float32))
    flat, meta = model.decompressor.packed
    arrays = model.arrays
    return decode_rows_together(np.ascontiguousarray(x), np.ascontiguousarray(z), flat, meta, arrays["y_std"],
                                arrays["y_mean"])


def poses_from_rows(model: LearnedModel, y: F64) -> DecodedPoses:
    """The poses of pose vectors (N, Y) (`decode_rows`): quaternions, positions, root motion, contacts."""
    j = int(model.header["num_joints"])
    n = len(y)
    from engine.learned.kernels import columns_to_quaternions  # compiled: rotations_from_columns, fused

    rotations = columns_to_quaternions(np.ascontiguousarray(y[:, :6 * j]).reshape(n * j, 6)).reshape(n, j, 4)
    positions = y[:, 6 * j:9 * j].reshape(n, j, 3)
    root = y[:, 9 * j:9 * j + 3]
    contacts = y[:, 9 * j + 3:9 * j + 5] > 0.5
    return DecodedPoses(rotations, positions, root[:, :2], root[:, 2], contacts)


def step(model: LearnedModel, x: F32, z: F32) -> tuple[F32, F32]:
    """(x, z) one database frame later (the stepper predicts the change in its normalised space)."""
    xs, zs = rollout(model, x, z, 2)  # the same single step, in the same normalised space
    return xs[1], zs[1]


def rollout(model: LearnedModel, x: F32, z: F32, frames: int, states: bool = False):
    """`frames` states from (x, z) on (the first is (x, z) itself): (frames, D), (frames, L); a batch of
    starts (B, D), (B, L) rolls out together to (frames, B, D), (frames, B, L). With `states`, also the
    stepper's normalised states (frames, ..., D + L), from which `resume` goes on exactly as this would."""
    x, z = np.asarray(x, dtype=np.float32), np.asarray(z, dtype=np.float32)
    sx, zm, sz = model.arrays["x_scale"], model.arrays["z_mean"], model.arrays["z_scale"]
    d = model.num_features
    held = np.empty((frames,) + x.shape[:-1] + (d + z.shape[-1],), dtype=np.float32)
    held[0, ..., :d] = x / sx
    held[0, ..., d:] = (z - zm) / sz
    xs, zs = _stepped(model, held)
    xs[0], zs[0] = x, z
    return (xs, zs, held) if states else (xs, zs)


def resume(model: LearnedModel, state: F32, frames: int) -> tuple[F32, F32, F32]:
    """`frames` states on from one normalised state (a `rollout(..., states=True)` row, the first
    returned), stepped exactly as the rollout it came from would have gone on: (xs, zs, states)."""
    held = np.empty((frames,) + state.shape, dtype=np.float32)
    held[0] = state
    xs, zs = _stepped(model, held)
    return xs, zs, held


def _stepped(model: LearnedModel, states: F32) -> tuple[F32, F32]:
    """Fill normalised states[1:] from states[0] (the stepper, in place) and return them de-normalised."""
    sx, zm, sz = model.arrays["x_scale"], model.arrays["z_mean"], model.arrays["z_scale"]
    d = model.num_features
    frames = len(states)
    # Kept within the data's bounds (plus a margin): a long rollout can wander, never run away.
    lo, hi = model.arrays.get("state_lo"), model.arrays.get("state_hi")
    clip = lo is not None and hi is not None
    if not clip:
        lo = hi = np.zeros(states.shape[-1], dtype=np.float32)
    if frames > 1:  # what `step` does, in the normalised space throughout (compiled: every step in one call)
        from engine.learned.kernels import step_rollout

        flat, meta = model.stepper.packed
        step_rollout(states.reshape(frames, -1, states.shape[-1]), flat, meta, lo, hi, clip)
    from engine.learned.kernels import denormalised

    # (states[..., :d] * sx and states[..., d:] * sz + zm, in one compiled call)
    xs, zs = denormalised(states.reshape(frames, -1, states.shape[-1]), d, sx, sz, zm)
    return xs.reshape(states.shape[:-1] + (d,)), zs.reshape(states.shape[:-1] + (states.shape[-1] - d,))


def subset_index(model: LearnedModel, query: str | None) -> int:
    """The projector's subset slot of a tag query (normalised like the database's subsets)."""
    from engine.database.tagquery import normalise_query

    key = normalise_query(query) or ""
    try:
        return model.subsets.index(key)
    except ValueError:
        shown = ", ".join(repr(s) if s else "'' (every frame)" for s in model.subsets)
        raise StatematchError(f"the learned model's projector was not trained for the tag query {key!r}; "
                              f"it knows: {shown}",
                              hint="retrain with `statematch learn DB --graph GRAPH` (or --subsets QUERY)") from None


def project(model: LearnedModel, query: npt.ArrayLike, subset: int = 0) -> tuple[F32, F32]:
    """(x, z) of the database frame nearest to `query` (D,) (normalised features) within subset `subset`."""
    q = np.asarray(query, dtype=np.float32)
    onehot = np.zeros(q.shape[:-1] + (len(model.subsets),), dtype=np.float32)
    onehot[..., subset] = 1.0
    xs, zm, zs = model.arrays["x_scale"], model.arrays["z_mean"], model.arrays["z_scale"]
    out = model.projector(np.concatenate([q / xs, onehot], axis=-1))
    d = model.num_features
    return (out[..., :d] * xs).astype(np.float32), (out[..., d:] * zs + zm).astype(np.float32)
