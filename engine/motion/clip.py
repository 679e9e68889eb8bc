"""A clip is a skeleton plus per-frame local transforms sampled at a fixed frame rate."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.motion.kinematics import forward_kinematics
from engine.motion.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class Clip:
    """Motion of one skeleton.

    local_rotations: (F, J, 4) unit quaternions (w, x, y, z); local_positions: (F, J, 3) metres,
    Y up, +Z forward. For joints without translation channels these repeat the skeleton offset.
    """

    skeleton: Skeleton
    fps: float
    local_rotations: npt.NDArray[np.float64]
    local_positions: npt.NDArray[np.float64]
    name: str = ""
    source_path: str | None = None

    def __post_init__(self) -> None:
        rot = np.asarray(self.local_rotations, dtype=np.float64)
        pos = np.asarray(self.local_positions, dtype=np.float64)
        object.__setattr__(self, "local_rotations", rot)
        object.__setattr__(self, "local_positions", pos)
        j = self.skeleton.num_joints
        if rot.ndim != 3 or rot.shape[1:] != (j, 4) or pos.shape != rot.shape[:2] + (3,):
            raise StatematchError(
                f"clip {self.name!r}: rotations {rot.shape} and positions {pos.shape} do not match a "
                f"{j}-joint skeleton (expected (F, {j}, 4) and (F, {j}, 3))"
            )
        if not self.fps > 0:
            raise StatematchError(f"clip {self.name!r}: fps must be positive, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return int(self.local_rotations.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return max(self.num_frames - 1, 0) / self.fps

    def global_transforms(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Global rotations (F, J, 4) and positions (F, J, 3)."""
        return forward_kinematics(self.skeleton.parents, self.local_rotations, self.local_positions)

    def global_positions(self) -> npt.NDArray[np.float64]:
        """Global joint positions (F, J, 3) in metres."""
        return self.global_transforms()[1]

    def with_motion(self, local_rotations, local_positions, **changes) -> "Clip":
        """A copy with new motion arrays (and any other field changed)."""
        return replace(self, local_rotations=local_rotations, local_positions=local_positions, **changes)
