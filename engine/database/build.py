"""Build a MotionDatabase from a manifest: load, trim, resample, mirror, root, features, tags, marks.

Each source clip (and each mirrored copy) becomes one range. Per range: forward kinematics, the root
trajectory, bone velocities, foot contacts, raw features, manifest tags and auto-tags, marks. Then
everything is concatenated, normalised per group and packed into the database arrays (float32).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import numpy.typing as npt

from engine.core.errors import DatabaseError, SkeletonError
from engine.database import autotag
from engine.database.features import feature_layout, raw_features
from engine.database.manifest import Manifest, load_manifest, manifest_hash
from engine.database.model import FeatureLayout, MotionDatabase
from engine.database.normalise import normalisation
from engine.database.sources import Source, load_source, prepare, resolve
from engine.database.tags import pack_tag_bits, span_mask, swap_sides
from engine.motion.clip import Clip
from engine.motion.kinematics import linear_velocities
from engine.motion.skeleton import Skeleton

Progress = Callable[[int, int, str], None]
"""progress(done, total, label): called after each source clip is processed."""


@dataclass(frozen=True, eq=False)
class RangeData:
    """Everything the builder computes for one range (one clip or mirrored copy), float64."""

    name: str
    local_rotations: npt.NDArray[np.float64]
    local_positions: npt.NDArray[np.float64]
    root_positions: npt.NDArray[np.float64]
    root_rotations: npt.NDArray[np.float64]
    root_velocities: npt.NDArray[np.float64]
    root_angular_velocities: npt.NDArray[np.float64]
    contacts: npt.NDArray[np.bool_]
    raw: npt.NDArray[np.float64]
    tags: dict[str, npt.NDArray[np.bool_]]
    excluded: npt.NDArray[np.bool_]
    block_transition_in: npt.NDArray[np.bool_]
    cost_bias: npt.NDArray[np.float64]

    @property
    def num_frames(self) -> int:
        return len(self.raw)


@dataclass(frozen=True)
class RigInfo:
    """What every range of one database shares: skeleton, roles, layout and derived constants."""

    skeleton: Skeleton
    roles: dict[str, str]
    layout: FeatureLayout
    hips: int
    feet: tuple[tuple[int, ...], tuple[int, ...]]  # (left joints, right joints) used for contacts
    leg_length: float
    velocity_bones: tuple[str, ...]
    mirror_map: npt.NDArray[np.int64] | None


def leg_length(skeleton: Skeleton, hips: int, foot: int) -> float:
    """Rest length of the leg chain from the hip joint down to `foot` (metres).

    The offset of the chain's top joint from the pelvis is left out: it is the hip's width, not length.
    """
    length = 0.0
    j = foot
    while j >= 0 and skeleton.parents[j] != hips and j != hips:
        length += float(np.linalg.norm(skeleton.offsets[j]))
        j = int(skeleton.parents[j])
    return length


def _rig(manifest: Manifest, skeleton: Skeleton, any_mirror: bool) -> RigInfo:
    from engine.motion.roles import bone_roles

    try:
        roles = bone_roles(skeleton, dict(manifest.skeleton.roles))
    except SkeletonError as error:
        raise manifest.error(
            f"bone roles: {error.message}", ("skeleton", "roles"), hint=error.hint or "add a role override"
        ) from None
    layout = feature_layout(manifest, skeleton, roles)
    hips = skeleton.index(roles["hips"])
    left = [skeleton.index(roles["left_foot"])]
    right = [skeleton.index(roles["right_foot"])]
    if "left_toe" in roles and "right_toe" in roles:
        left.append(skeleton.index(roles["left_toe"]))
        right.append(skeleton.index(roles["right_toe"]))
    legs = [leg_length(skeleton, hips, left[0]), leg_length(skeleton, hips, right[0])]
    mirror_map = None
    if any_mirror:
        from engine.motion.mirror import mirror_joint_map

        mirror_map = np.asarray(mirror_joint_map(skeleton), dtype=np.int64)
    return RigInfo(
        skeleton=skeleton,
        roles=roles,
        layout=layout,
        hips=hips,
        feet=(tuple(left), tuple(right)),
        leg_length=float(np.mean(legs)) if min(legs) > 0 else 1.0,
        velocity_bones=tuple(dict.fromkeys(c.bone for c in layout.channels if c.kind == "bone_velocity")),
        mirror_map=mirror_map,
    )


def _contacts(manifest: Manifest, rig: RigInfo, positions: npt.NDArray[np.float64], fps: float) -> npt.NDArray[np.bool_]:
    """(F, 2) left/right contact: a foot is down when its ankle or its toe is."""
    from engine.motion.contacts import foot_contacts

    settings = {k: v for k, v in manifest.contacts.model_dump().items() if v is not None}
    left, right = rig.feet
    joints = list(left) + list(right)
    flags = foot_contacts(positions[:, joints], fps, **settings)
    n = len(left)
    return np.stack([flags[:, :n].any(axis=1), flags[:, n:].any(axis=1)], axis=1)


def _marks(spans, **where) -> npt.NDArray[np.bool_]:
    if spans is None:
        return np.zeros(where["frames"], dtype=bool)
    return span_mask(spans, **where)


def process_range(manifest: Manifest, rig: RigInfo, source: Source, clip: Clip, name: str, mirrored: bool) -> RangeData:
    """Root, features, contacts, tags and marks of one range."""
    from engine.motion.root import extract_root

    entry = manifest.clips[source.ref.entry]
    fps = clip.fps
    frames = clip.num_frames
    _, positions = clip.global_transforms()
    root = extract_root(clip, rig.roles)
    velocities = {bone: linear_velocities(positions[:, rig.skeleton.index(bone)], fps) for bone in rig.velocity_bones}
    raw = raw_features(
        rig.layout,
        rig.skeleton,
        fps=fps,
        global_positions=positions,
        bone_velocities=velocities,
        root_positions=root.positions,
        root_rotations=root.rotations,
        root_directions=root.directions,
        root_velocities=root.velocities,
    )
    contacts = _contacts(manifest, rig, positions, fps)
    where = dict(frames=frames, fps=fps, source_fps=source.source_fps, source_start_s=source.start_s)
    tags: dict[str, npt.NDArray[np.bool_]] = {}
    for tag, spans in entry.tags.items():
        tag = swap_sides(tag) if mirrored and manifest.mirror_swap_tags else tag
        tags[tag] = tags.get(tag, np.zeros(frames, dtype=bool)) | span_mask(spans, **where)
    auto = autotag.auto_tags(
        manifest.auto_tags,
        fps=fps,
        root_rotations=root.rotations,
        root_velocities=root.velocities,
        root_angular_velocities=root.angular_velocities,
        hip_heights=positions[:, rig.hips, 1],
        leg_length=rig.leg_length,
        contacts=contacts,
    )
    for tag, mask in auto.items():
        tags[tag] = tags[tag] | mask if tag in tags else mask
    bias = np.zeros(frames, dtype=np.float64)
    if isinstance(entry.cost_bias, float | int):
        bias[:] = float(entry.cost_bias)
    elif entry.cost_bias is not None:
        for item in entry.cost_bias:
            bias[span_mask(item.frames, **where)] += item.value
    return RangeData(
        name=name,
        local_rotations=clip.local_rotations,
        local_positions=clip.local_positions,
        root_positions=root.positions,
        root_rotations=root.rotations,
        root_velocities=root.velocities,
        root_angular_velocities=root.angular_velocities,
        contacts=contacts,
        raw=raw,
        tags=tags,
        excluded=_marks(entry.exclude, **where),
        block_transition_in=_marks(entry.block_transition_in, **where),
        cost_bias=bias,
    )


def _range_name(manifest: Manifest, source: Source, count_in_entry: int, used: set[str]) -> str:
    entry = manifest.clips[source.ref.entry]
    stem = Path(source.ref.path).stem if source.ref.path is not None else str(source.ref.generated)
    if entry.name:
        base = entry.name if count_in_entry == 1 else f"{entry.name}/{stem}"
    else:
        base = stem
    name, n = base, 2
    while name in used:
        name, n = f"{base}#{n}", n + 1
    used.add(name)
    return name


def _check_skeleton(manifest: Manifest, first: tuple[Skeleton, str], source: Source) -> None:
    skeleton, first_label = first
    differing = skeleton.same_hierarchy(source.clip.skeleton)
    if differing is not None:
        where = "generated" if source.ref.generated is not None else "file"
        raise manifest.error(
            f"{source.ref.label} has a different skeleton from {first_label}: they first differ at joint {differing!r}",
            ("clips", source.ref.entry, where),
            hint="every clip of a database must share one skeleton (same joint names and hierarchy); "
            "build a separate database per rig",
        )


def build_database(manifest: str | Path | Manifest, *, progress: Progress | None = None) -> MotionDatabase:
    """A MotionDatabase from a manifest path (or Manifest). Bad input raises a located DatabaseError."""
    manifest = load_manifest(manifest)
    refs = resolve(manifest)
    cache: dict = {}
    rig: RigInfo | None = None
    first: tuple[Skeleton, str] | None = None
    ranges: list[RangeData] = []
    digests: dict[str, str] = {}
    used_names: set[str] = set()
    per_entry = {i: sum(1 for r in refs if r.entry == i) for i in range(len(manifest.clips))}
    any_mirror = any(entry.mirror != "none" for entry in manifest.clips)
    for n, ref in enumerate(refs):
        clip, digest = load_source(manifest, ref, cache)
        digests[ref.label] = digest
        source = prepare(manifest, ref, clip, digest)
        if first is None:
            first = (source.clip.skeleton, ref.label)
            rig = _rig(manifest, source.clip.skeleton, any_mirror)
        else:
            _check_skeleton(manifest, first, source)
        assert rig is not None
        entry = manifest.clips[ref.entry]
        name = _range_name(manifest, source, per_entry[ref.entry], used_names)
        if entry.mirror in ("none", "both"):
            ranges.append(process_range(manifest, rig, source, source.clip, name, mirrored=False))
        if entry.mirror in ("mirrored", "both"):
            from engine.motion.mirror import mirror_clip

            mirrored = mirror_clip(source.clip, joint_map=rig.mirror_map)
            mirror_name = f"{name}_mirror"
            used_names.add(mirror_name)
            ranges.append(process_range(manifest, rig, source, mirrored, mirror_name, mirrored=True))
        if progress is not None:
            progress(n + 1, len(refs), ref.label)
    assert rig is not None
    return assemble(manifest, rig, ranges, digests)


def _tag_order(manifest: Manifest, ranges: list[RangeData]) -> list[str]:
    names: list[str] = []
    for entry in manifest.clips:
        for tag in entry.tags:
            names.append(tag)
            if entry.mirror != "none" and manifest.mirror_swap_tags:
                names.append(swap_sides(tag))
    names += autotag.tag_names(manifest.auto_tags)
    for r in ranges:
        names += list(r.tags)
    return list(dict.fromkeys(names))


def _cluster_header(manifest: Manifest, tag_names: tuple[str, ...]) -> dict:
    from engine.core.errors import TagQueryError
    from engine.database import tagquery

    settings = manifest.clustering
    k: dict[str, int] = {}
    for query, count in settings.k.items():
        try:
            node = tagquery.parse(query)
            tagquery.check_names(query, node, tag_names)
        except TagQueryError as error:
            raise manifest.error(f"clustering query {query!r}: {error.message}", ("clustering", "k", query),
                                 hint=error.hint, key=True) from None
        k[tagquery.to_text(node)] = int(count)
    return {
        "frames_per_cluster": settings.frames_per_cluster,
        "k": k,
        "seed": settings.seed,
        "max_iterations": settings.max_iterations,
        "columns": settings.columns,
    }


def assemble(manifest: Manifest, rig: RigInfo, ranges: list[RangeData], digests: dict[str, str]) -> MotionDatabase:
    """Concatenate ranges, normalise features, pack tags and store as float32 arrays."""
    lengths = np.array([r.num_frames for r in ranges], dtype=np.int64)
    total = int(lengths.sum())
    if total == 0:
        raise manifest.error("the manifest's clips hold no frames", ("clips",))
    stops = np.cumsum(lengths)
    range_array = np.stack([stops - lengths, stops], axis=1).astype(np.int64)

    def cat(field: str, dtype) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([getattr(r, field) for r in ranges]), dtype=dtype)

    raw = np.concatenate([r.raw for r in ranges])
    mean, scale = normalisation(raw, rig.layout)
    # Round the statistics first so `db.normalize(raw)` reproduces the stored features exactly.
    mean = mean.astype(np.float32)
    scale = scale.astype(np.float32)
    features = ((raw - mean.astype(np.float64)) / scale.astype(np.float64)).astype(np.float32)
    order = _tag_order(manifest, ranges)
    masks: dict[str, np.ndarray] = {}
    for name in order:
        masks[name] = np.concatenate(
            [r.tags.get(name, np.zeros(r.num_frames, dtype=bool)) for r in ranges]
        )
    tag_names, tag_bits = pack_tag_bits(order, masks, total)
    header = {
        "name": manifest.name or (Path(manifest.source_path).stem if manifest.source_path else "database"),
        "manifest_path": manifest.source_path,
        "schema_hash": manifest_hash(manifest),
        "source_files": dict(digests),
        "clustering": _cluster_header(manifest, tag_names),
        "roles": dict(rig.roles),
        "leg_length": rig.leg_length,
        "num_sources": len(digests),
    }
    return MotionDatabase(
        skeleton=rig.skeleton,
        fps=float(manifest.fps),
        local_rotations=cat("local_rotations", np.float32),
        local_positions=cat("local_positions", np.float32),
        root_positions=cat("root_positions", np.float32),
        root_rotations=cat("root_rotations", np.float32),
        root_velocities=cat("root_velocities", np.float32),
        root_angular_velocities=cat("root_angular_velocities", np.float32),
        contacts=cat("contacts", np.bool_),
        features=features,
        feature_mean=mean,
        feature_scale=scale,
        feature_layout=rig.layout,
        ranges=range_array,
        range_names=tuple(r.name for r in ranges),
        tag_names=tag_names,
        tag_bits=tag_bits,
        excluded=cat("excluded", np.bool_),
        block_transition_in=cat("block_transition_in", np.bool_),
        cost_bias=cat("cost_bias", np.float32),
        header=header,
    )


__all__ = ["build_database", "DatabaseError", "Progress"]
