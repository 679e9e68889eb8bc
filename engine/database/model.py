"""The in-memory motion database: a handful of per-frame arrays plus the layout that explains them.

This is the contract between the database builder (which fills it), the store (which saves it),
search (which reads `features`, the rule masks and subsets) and the runtime (which plays poses).
Arrays have a leading frame axis F; ranges are `[start, stop)` rows into it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core.errors import DatabaseError
from engine.motion.skeleton import Skeleton

FloatArray = npt.NDArray[np.floating]


@dataclass(frozen=True)
class FeatureChannel:
    """One feature channel's place in the feature vector: columns `[start, stop)`.

    kind: `bone_position | bone_velocity | trajectory_position | trajectory_direction |
    trajectory_velocity | foot_contact | foot_phase`; bone: the joint for bone channels; times: sample times in seconds for
    trajectory channels; weight and group as declared in the manifest.
    """

    name: str
    kind: str
    start: int
    stop: int
    weight: float = 1.0
    group: str = ""
    bone: str | None = None
    times: tuple[float, ...] = ()

    @property
    def columns(self) -> slice:
        return slice(self.start, self.stop)

    @property
    def size(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class FeatureLayout:
    """The ordered channels of the feature vector."""

    channels: tuple[FeatureChannel, ...]

    @property
    def num_features(self) -> int:
        return self.channels[-1].stop if self.channels else 0

    def channel(self, name: str) -> FeatureChannel:
        for c in self.channels:
            if c.name == name:
                return c
        raise DatabaseError(
            f"no feature channel named {name!r}; channels are: {', '.join(c.name for c in self.channels)}"
        )

    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)


def future_horizon(layout: FeatureLayout) -> float:
    """Seconds to the layout's furthest future trajectory sample (0 without one)."""
    return max([float(t) for c in layout.channels if c.kind.startswith("trajectory_") for t in c.times] + [0.0])


def end_ramp(ranges: npt.ArrayLike, fps: float, horizon: float) -> npt.NDArray[np.float64]:
    """(F,) per range: 0 until a frame's furthest future sample (`horizon` s ahead) passes the range's last
    frame, then rising linearly to 1 at that frame (0 everywhere when `horizon` is 0)."""
    ranges = np.asarray(ranges, dtype=np.int64).reshape(-1, 2)
    total = int(ranges[-1, 1]) if len(ranges) else 0
    ramp = np.zeros(total, dtype=np.float64)
    if horizon <= 0.0:
        return ramp
    for start, stop in ranges:
        left = (int(stop) - 1 - np.arange(int(start), int(stop))) / fps  # seconds to the range's last frame
        ramp[start:stop] = np.clip(1.0 - left / horizon, 0.0, 1.0)
    return ramp


@dataclass(frozen=True, eq=False)
class Clusters:
    """K-means clusters of one subset's frames, with ball bounds in the full feature space.

    members: the subset's frame indices grouped by cluster (cluster k is
    `members[offsets[k]:offsets[k+1]]`); centroids (K, D) and radii (K,) bound every member:
    `|features[f] - centroids[k]| <= radii[k]`.
    """

    members: npt.NDArray[np.int64]
    offsets: npt.NDArray[np.int64]
    centroids: npt.NDArray[np.float32]
    radii: npt.NDArray[np.float32]

    @property
    def num_clusters(self) -> int:
        return int(len(self.radii))


@dataclass(frozen=True, eq=False)
class Subset:
    """The frames one tag query selects (before the exclude / block / range-end rules)."""

    query: str | None
    mask: npt.NDArray[np.bool_]
    indices: npt.NDArray[np.int64]

    @property
    def size(self) -> int:
        return int(len(self.indices))


@dataclass(frozen=True, eq=False)
class MotionDatabase:
    """Poses, features, tags and rule masks of every frame, with ranges and layout.

    Shapes: local_rotations (F, J, 4) float32, local_positions (F, J, 3) float32,
    root_positions (F, 3) on the ground, root_rotations (F, 4) (yaw only), root_velocities (F, 3)
    in world space, root_angular_velocities (F,) rad/s about +Y, contacts (F, 2) bool (left, right
    foot), features (F, D) float32 normalised with weights folded in, feature_mean/feature_scale (D,)
    so that `normalize(raw) = (raw - mean) / scale`, ranges (R, 2) int64 `[start, stop)`,
    tag_bits (F,) uint64 (bit i = tag_names[i]), excluded / block_transition_in (F,) bool,
    cost_bias (F,) float32 added to a frame's cost.
    """

    skeleton: Skeleton
    fps: float
    local_rotations: npt.NDArray[np.float32]
    local_positions: npt.NDArray[np.float32]
    root_positions: npt.NDArray[np.float32]
    root_rotations: npt.NDArray[np.float32]
    root_velocities: npt.NDArray[np.float32]
    root_angular_velocities: npt.NDArray[np.float32]
    contacts: npt.NDArray[np.bool_]
    features: npt.NDArray[np.float32]
    feature_mean: npt.NDArray[np.float32]
    feature_scale: npt.NDArray[np.float32]
    feature_layout: FeatureLayout
    ranges: npt.NDArray[np.int64]
    range_names: tuple[str, ...]
    tag_names: tuple[str, ...]
    tag_bits: npt.NDArray[np.uint64]
    excluded: npt.NDArray[np.bool_]
    block_transition_in: npt.NDArray[np.bool_]
    cost_bias: npt.NDArray[np.float32]
    header: dict[str, Any] = field(default_factory=dict)
    _cache: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def num_frames(self) -> int:
        return int(self.features.shape[0])

    @property
    def num_features(self) -> int:
        return int(self.features.shape[1])

    @property
    def num_ranges(self) -> int:
        return int(self.ranges.shape[0])

    @property
    def range_of_frame(self) -> npt.NDArray[np.int32]:
        """(F,) index of the range each frame belongs to."""
        if "range_of_frame" not in self._cache:
            out = np.empty(self.num_frames, dtype=np.int32)
            for r, (start, stop) in enumerate(self.ranges):
                out[start:stop] = r
            self._cache["range_of_frame"] = out
        return self._cache["range_of_frame"]

    # -- tag queries, subsets and clusters (cached per normalised query) -------------------------

    def _count(self, key: str) -> None:
        stats = self._cache.setdefault("stats", {"hits": 0, "misses": 0})
        stats[key] += 1

    def cache_stats(self) -> dict[str, int]:
        """Subset/cluster cache hits and misses so far (for tests and diagnostics)."""
        return dict(self._cache.get("stats", {"hits": 0, "misses": 0}))

    def frame_mask(self, query: str | None) -> npt.NDArray[np.bool_]:
        """(F,) bool: frames the tag query selects (None or blank: every frame). Read-only."""
        return self.subset(query).mask

    def subset(self, query: str | None) -> Subset:
        """The frames a tag query selects, computed once per normalised query and cached.

        Unknown tags and syntax errors raise TagQueryError (with the column and a did-you-mean).
        """
        from engine.database import tagquery

        # The exact text is looked up first, so a query asked every frame costs one dict lookup.
        text_key = ("subset_text", query)
        cached = self._cache.get(text_key)
        if cached is not None:
            self._count("hits")
            return cached
        key = ("subset", tagquery.normalise_query(query))
        cached = self._cache.get(key)
        if cached is not None:
            self._cache[text_key] = cached
            self._count("hits")
            return cached
        self._count("misses")
        mask = tagquery.compile_mask(query, self.tag_bits, self.tag_names)
        mask.setflags(write=False)
        indices = np.flatnonzero(mask).astype(np.int64)
        indices.setflags(write=False)
        subset = Subset(query=key[1] or None, mask=mask, indices=indices)
        self._cache[key] = subset
        self._cache[text_key] = subset
        return subset

    @property
    def cluster_settings(self):
        """The k-means settings recorded in the header (`header["clustering"]`)."""
        from engine.database.clusters import ClusterSettings

        return ClusterSettings.from_json(self.header.get("clustering"))

    def clusters(self, query: str | None = None) -> Clusters:
        """K-means clusters of a subset (trajectory columns), ball-bounded in the full space; cached."""
        from engine.database import clusters as clustering

        subset = self.subset(query)
        key = ("clusters", subset.query or "")
        cached = self._cache.get(key)
        if cached is not None:
            self._count("hits")
            return cached
        self._count("misses")
        settings = self.cluster_settings
        result = clustering.build_clusters(
            self.features,
            subset.indices,
            settings.clusters_for(subset.query or "", subset.size),
            columns=clustering.cluster_columns(self.feature_layout, settings.columns),
            seed=settings.seed,
            max_iterations=settings.max_iterations,
        )
        for array in (result.members, result.offsets, result.centroids, result.radii):
            array.setflags(write=False)
        self._cache[key] = result
        return result

    # -- store ------------------------------------------------------------------------------------

    def save(self, path) -> None:
        """Write the database to one `.npz` (no pickle) with a JSON header inside."""
        from engine.database import store

        store.save_database(self, path)

    @classmethod
    def load(cls, path, *, manifest=None, check_sources: bool = False) -> "MotionDatabase":
        """Read a store written by `save`; with `manifest`, check the store was built from it.

        check_sources: also require the manifest's source files to be unchanged (re-hashes them).
        Problems raise DatabaseError saying what is wrong and how to rebuild.
        """
        from engine.database import store

        return store.load_database(path, manifest=manifest, check_sources=check_sources)

    def normalize(self, raw: FloatArray) -> npt.NDArray[np.float32]:
        """Raw feature vectors (..., D) to the normalised, weighted space searches run in."""
        raw = np.asarray(raw, dtype=np.float64)
        if raw.shape[-1] != self.num_features:
            raise DatabaseError(f"feature vectors have {raw.shape[-1]} values; this database uses {self.num_features}")
        return ((raw - self.feature_mean) / self.feature_scale).astype(np.float32)

    def denormalize(self, x: FloatArray) -> npt.NDArray[np.float64]:
        """Inverse of `normalize`."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1] != self.num_features:
            raise DatabaseError(f"feature vectors have {x.shape[-1]} values; this database uses {self.num_features}")
        return x * self.feature_scale + self.feature_mean

    @classmethod
    def from_arrays(
        cls,
        features: FloatArray,
        ranges: npt.ArrayLike | None = None,
        *,
        fps: float = 30.0,
        tag_names: tuple[str, ...] = (),
        tag_bits: npt.ArrayLike | None = None,
        excluded: npt.ArrayLike | None = None,
        block_transition_in: npt.ArrayLike | None = None,
        cost_bias: npt.ArrayLike | None = None,
        feature_layout: FeatureLayout | None = None,
    ) -> "MotionDatabase":
        """A database of already-normalised features with a one-joint skeleton and rest poses.

        For tests, benchmarks and search over synthetic data; real databases come from the builder.
        """
        features = np.ascontiguousarray(features, dtype=np.float32)
        frames, dims = features.shape
        if ranges is None:
            ranges = [[0, frames]]
        ranges = np.asarray(ranges, dtype=np.int64).reshape(-1, 2)
        if feature_layout is None:
            feature_layout = FeatureLayout((FeatureChannel("features", "synthetic", 0, dims),))
        zeros3 = np.zeros((frames, 3), dtype=np.float32)
        rot = np.zeros((frames, 4), dtype=np.float32)
        rot[:, 0] = 1.0
        return cls(
            skeleton=Skeleton(("root",), np.array([-1]), np.zeros((1, 3))),
            fps=float(fps),
            local_rotations=rot[:, None, :].copy(),
            local_positions=zeros3[:, None, :].copy(),
            root_positions=zeros3.copy(),
            root_rotations=rot.copy(),
            root_velocities=zeros3.copy(),
            root_angular_velocities=np.zeros(frames, dtype=np.float32),
            contacts=np.zeros((frames, 2), dtype=bool),
            features=features,
            feature_mean=np.zeros(dims, dtype=np.float32),
            feature_scale=np.ones(dims, dtype=np.float32),
            feature_layout=feature_layout,
            ranges=ranges,
            range_names=tuple(f"range_{i}" for i in range(len(ranges))),
            tag_names=tuple(tag_names),
            tag_bits=np.zeros(frames, dtype=np.uint64) if tag_bits is None else np.asarray(tag_bits, dtype=np.uint64),
            excluded=np.zeros(frames, dtype=bool) if excluded is None else np.asarray(excluded, dtype=bool),
            block_transition_in=(
                np.zeros(frames, dtype=bool) if block_transition_in is None else np.asarray(block_transition_in, dtype=bool)
            ),
            cost_bias=np.zeros(frames, dtype=np.float32) if cost_bias is None else np.asarray(cost_bias, dtype=np.float32),
        )
