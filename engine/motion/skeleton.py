"""A skeleton is names, parent indices and rest offsets; joints are ordered parents first."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from engine.core.errors import SkeletonError


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint hierarchy.

    names: joint names (J,); parents: (J,) int, -1 for the root, always `parents[j] < j`;
    offsets: (J, 3) rest offsets from the parent in metres; end_sites: BVH End Site offsets
    keyed by the joint that owns them (kept so files round-trip).
    """

    names: tuple[str, ...]
    parents: npt.NDArray[np.int64]
    offsets: npt.NDArray[np.float64]
    end_sites: dict[int, tuple[float, float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        if len(self.names) != len(parents) or len(parents) != len(offsets):
            raise SkeletonError(
                f"skeleton has {len(self.names)} names, {len(parents)} parents and {len(offsets)} offsets; "
                "they must be equal"
            )
        if len(set(self.names)) != len(self.names):
            dup = next(n for n in self.names if self.names.count(n) > 1)
            raise SkeletonError(f"joint name {dup!r} appears twice in the skeleton")
        for j, p in enumerate(parents):
            if p >= j or (p < 0 and p != -1):
                raise SkeletonError(
                    f"joint {self.names[j]!r} has parent index {p}; parents must come before children"
                )

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called `name`; a SkeletonError (with a close match) if there is none."""
        try:
            return self.names.index(name)
        except ValueError:
            import difflib

            close = difflib.get_close_matches(name, self.names, n=1)
            hint = f"did you mean {close[0]!r}?" if close else None
            raise SkeletonError(f"no joint named {name!r} in the skeleton", hint=hint) from None

    def children(self, joint: int) -> list[int]:
        return [j for j, p in enumerate(self.parents) if p == joint]

    def descendants(self, joint: int, depth: int | None = None) -> list[int]:
        """`joint` and every joint below it (to `depth` levels below, when given), in index order."""
        level = {joint: 0}
        for j in range(joint + 1, self.num_joints):
            p = int(self.parents[j])
            if p in level and (depth is None or level[p] < depth):
                level[j] = level[p] + 1
        return sorted(level)

    def same_hierarchy(self, other: "Skeleton") -> str | None:
        """None when both have the same joint names and parents; otherwise the first differing joint."""
        for j in range(max(self.num_joints, other.num_joints)):
            a = self.names[j] if j < self.num_joints else None
            b = other.names[j] if j < other.num_joints else None
            if a != b or (a is not None and self.parents[j] != other.parents[j]):
                return a or b
        return None
