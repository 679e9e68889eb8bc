"""Blend curves and the per-bone layering of montage poses over the motion-matching base pose.

Layering touches only the bones of a slot's mask (index arrays), so every other bone of the base
pose, the root included when it is outside the mask, comes out bit-identical. Inside the mask a bone
moves from the pose below toward the montage pose by `weight * mask[bone]` (slerp / lerp).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.spring import decay_spring_exact
from engine.montage.slerp import blend_rows, slerp_rows

Array = npt.NDArray[np.float64]


def curve_value(curve: str, u: float) -> float:
    """Blend curve at progress u in [0, 1] (clamped): 0 at 0, 1 at 1, monotone.

    linear: u; cubic: ease in-out cubic; hermite: smoothstep 3u^2 - 2u^3; sine: (1 - cos(pi u)) / 2;
    inertialize: 1 (the weight snaps; the pose difference is decayed separately).
    """
    u = min(max(float(u), 0.0), 1.0)
    if curve == "linear":
        return u
    if curve == "cubic":
        return 4.0 * u * u * u if u < 0.5 else 1.0 - 4.0 * (1.0 - u) ** 3
    if curve == "hermite":
        return u * u * (3.0 - 2.0 * u)
    if curve == "sine":
        return 0.5 - 0.5 * float(np.cos(np.pi * u))
    if curve == "inertialize":
        return 1.0
    raise ValueError(f"unknown blend curve {curve!r}")


def twist_y(q: Array) -> Array:
    """The rotation about +Y contained in q (swing-twist decomposition), (..., 4)."""
    t = np.zeros_like(np.asarray(q, dtype=np.float64))
    t[..., 0] = q[..., 0]
    t[..., 2] = q[..., 2]
    return quat.normalize(t)


def twist_angle(q: Array) -> Array:
    """Signed angle (radians) of the rotation about +Y contained in q."""
    t = twist_y(q)
    return 2.0 * np.arctan2(t[..., 2], t[..., 0])


def place_root(montage_rot: Array, montage_pos: Array, base_rot: Array, base_pos: Array) -> tuple[Array, Array]:
    """A montage's root joint put where the base's root is: the base's heading (twist about Y) and
    ground position (x, z), the montage's tilt and height. Rotations (4,), positions (3,)."""
    rot = quat.mul(twist_y(base_rot), quat.mul(quat.inv(twist_y(montage_rot)), montage_rot))
    pos = np.array([base_pos[0], montage_pos[1], base_pos[2]], dtype=np.float64)
    return quat.normalize(rot), pos


def blend_bones(rot: Array, pos: Array, bones: npt.NDArray[np.int64], target_rot: Array, target_pos: Array,
                weights: Array) -> None:
    """In place: bones `bones` of (rot (J,4), pos (J,3)) move toward the target by `weights` (len(bones),).

    A weight of exactly 1 copies the target; 0 leaves the bone bit-identical.
    """
    if len(bones) == 0:
        return
    if blend_rows(rot, pos, bones, target_rot, target_pos, weights):  # compiled, bone by bone (slerp.py)
        return
    w = np.asarray(weights, dtype=np.float64)
    full = w >= 1.0
    if full.all():  # the usual case once a montage has blended in: a copy of the target's bones
        rot[bones] = target_rot[bones]
        pos[bones] = target_pos[bones]
        return
    part = (w > 0.0) & ~full
    if full.any():
        b = bones[full]
        rot[b] = target_rot[b]
        pos[b] = target_pos[b]
    if part.any():
        b = bones[part]
        t = w[part]
        rot[b] = slerp_rows(rot[b], target_rot[b], t)
        pos[b] = pos[b] + (target_pos[b] - pos[b]) * t[:, None]


@dataclass
class Inertialization:
    """A pose difference on some bones that decays to zero (critically damped, zero start velocity).

    rot_offset / pos_offset: (B, 3) scaled angle-axis and metres, `source - target` when captured.
    """

    slot_index: int
    bones: npt.NDArray[np.int64]
    rot_offset: Array
    pos_offset: Array
    halflife: float
    elapsed: float = 0.0

    @classmethod
    def capture(cls, slot_index: int, bones: npt.NDArray[np.int64], src: tuple[Array, Array],
                dst: tuple[Array, Array], halflife: float) -> "Inertialization":
        """The offset that makes `dst` look like `src` on `bones` (poses (J,4), (J,3))."""
        r = quat.to_scaled_angle_axis(quat.abs(quat.mul(src[0][bones], quat.inv(dst[0][bones]))))
        p = src[1][bones] - dst[1][bones]
        return cls(slot_index, np.asarray(bones), r, p, float(halflife))

    def current(self) -> tuple[Array, Array]:
        """Offsets (B, 3) after `elapsed` seconds of decay."""
        zero = np.zeros_like(self.rot_offset)
        r, _ = decay_spring_exact(self.rot_offset, zero, self.halflife, self.elapsed)
        p, _ = decay_spring_exact(self.pos_offset, zero, self.halflife, self.elapsed)
        return np.asarray(r), np.asarray(p)

    def apply(self, rot: Array, pos: Array) -> None:
        """In place: add the decayed offset to the bones of (rot (J,4), pos (J,3))."""
        r, p = self.current()
        rot[self.bones] = quat.normalize(quat.mul(quat.from_scaled_angle_axis(r), rot[self.bones]))
        pos[self.bones] = pos[self.bones] + p

    @property
    def finished(self) -> bool:
        """True once the offset is negligible (below 1e-6 rad and 1e-6 m) or 20 halflives have passed."""
        if self.elapsed >= 20.0 * self.halflife:
            return True
        r, p = self.current()
        return bool(np.all(np.abs(r) < 1e-6) and np.all(np.abs(p) < 1e-6))
