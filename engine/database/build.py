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
from engine.database.model import FeatureLayout, MotionDatabase, end_ramp, future_horizon
from engine.database.normalise import normalisation
from engine.database.sources import Source, load_source, prepare, resolve
from engine.database.tags import pack_tag_bits, span_mask, swap_sides
from engine.motion.clip import Clip
from engine.motion.root import extract_root
from engine.motion.skeleton import Skeleton

Progress = Callable[[int, int, str], None]
"""progress(done, total, label): called after each source clip is processed."""


@dataclass(frozen=True, eq=False)
class Piece:
    """One future range: a source clip (or its mirror) at the database rate, before the batched passes."""

    name: str
    clip: Clip
    source: Source
    mirrored: bool

    @property
    def num_frames(self) -> int:
        return self.clip.num_frames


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
            f"bone roles: {error.message}", ("skeleton", "roles"), hint=error.hint or "add a role override",
            code="D206",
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


def _joint_major(arrays: list[np.ndarray]) -> np.ndarray:
    """Concatenate (F_i, J, C) arrays into an (F, J, C) view stored joint by joint.

    Forward kinematics walks joints and touches `[:, j]` slices; in this layout each is contiguous,
    which makes the per-joint quaternion arithmetic several times faster than on frame-major data.
    """
    frames = sum(len(a) for a in arrays)
    joints, channels = arrays[0].shape[1:]
    out = np.empty((joints, frames, channels), dtype=np.float64)
    start = 0
    for a in arrays:
        out[:, start : start + len(a)] = a.transpose(1, 0, 2)
        start += len(a)
    return out.transpose(1, 0, 2)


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
            code="D205",
        )


def build_database(
    manifest: str | Path | Manifest, *, progress: Progress | None = None, cache: dict | None = None
) -> MotionDatabase:
    """A MotionDatabase from a manifest path (or Manifest). Bad input raises a located DatabaseError.

    progress: called as progress(done, total, label) after each source clip. cache: a dict that keeps
    the parsed source clips (by path or generated name); pass the same dict to a later build to skip
    parsing the files again (their digests are kept with them, so edit files only between fresh caches).
    """
    manifest = load_manifest(manifest)
    refs = resolve(manifest)
    cache = {} if cache is None else cache
    rig: RigInfo | None = None
    first: tuple[Skeleton, str] | None = None
    pieces: list[Piece] = []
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
            pieces.append(Piece(name, source.clip, source, mirrored=False))
        if entry.mirror in ("mirrored", "both"):
            from engine.motion.mirror import mirror_clip

            mirror_name = f"{name}_mirror"
            used_names.add(mirror_name)
            pieces.append(Piece(mirror_name, mirror_clip(source.clip, joint_map=rig.mirror_map), source, mirrored=True))
        if progress is not None:
            progress(n + 1, len(refs), ref.label)
    assert rig is not None
    return assemble(manifest, rig, pieces, digests)


def _tag_order(manifest: Manifest) -> list[str]:
    """Manifest tags in order of appearance (with their mirrored names), then the auto-tags."""
    names: list[str] = []
    for entry in manifest.clips:
        for tag in entry.tags:
            names.append(tag)
            if entry.mirror != "none" and manifest.mirror_swap_tags:
                names.append(swap_sides(tag))
    names += autotag.tag_names(manifest.auto_tags)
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
                                 hint=error.hint, key=True, code="D208") from None
        k[tagquery.to_text(node)] = int(count)
    return {
        "frames_per_cluster": settings.frames_per_cluster,
        "k": k,
        "seed": settings.seed,
        "max_iterations": settings.max_iterations,
        "columns": settings.columns,
    }


def _span_masks(manifest: Manifest, pieces: list[Piece], ranges: np.ndarray, total: int):
    """Manifest tags, exclude / block_transition_in marks and cost biases of every frame."""
    tags: dict[str, np.ndarray] = {}
    excluded = np.zeros(total, dtype=bool)
    block = np.zeros(total, dtype=bool)
    bias = np.zeros(total, dtype=np.float64)
    for piece, (start, stop) in zip(pieces, ranges):
        entry = manifest.clips[piece.source.ref.entry]
        where = dict(frames=int(stop - start), fps=piece.clip.fps, source_fps=piece.source.source_fps,
                     source_start_s=piece.source.start_s)
        for tag, spans in entry.tags.items():
            name = swap_sides(tag) if piece.mirrored and manifest.mirror_swap_tags else tag
            tags.setdefault(name, np.zeros(total, dtype=bool))[start:stop] |= span_mask(spans, **where)
        if entry.exclude is not None:
            excluded[start:stop] = span_mask(entry.exclude, **where)
        if entry.block_transition_in is not None:
            block[start:stop] = span_mask(entry.block_transition_in, **where)
        if isinstance(entry.cost_bias, float | int):
            bias[start:stop] = float(entry.cost_bias)
        elif entry.cost_bias is not None:
            for item in entry.cost_bias:
                bias[start:stop][span_mask(item.frames, **where)] += item.value
    return tags, excluded, block, bias


def end_bias(ranges: np.ndarray, fps: float, horizon: float, value: float) -> np.ndarray:
    """(F,) the manifest's `trajectory_end_bias`: `value` times the range-end ramp (`end_ramp`) of frames whose
    furthest future sample (`horizon` s ahead) passes their range's last frame."""
    if value <= 0.0 or horizon <= 0.0:
        return np.zeros(int(ranges[-1, 1]) if len(ranges) else 0, dtype=np.float64)
    return value * end_ramp(ranges, fps, horizon)


def _std_floors(manifest: Manifest, layout: FeatureLayout) -> dict[str, float]:
    """Each normalisation group's std floor: the largest `min_std` of the manifest features in it."""
    floors: dict[str, float] = {}
    for spec, channel in zip(manifest.features, layout.channels):
        if spec.min_std > 0.0:
            floors[channel.group] = max(floors.get(channel.group, 0.0), float(spec.min_std))
    return floors


def _relative_std_floors(manifest: Manifest, layout: FeatureLayout) -> dict[str, tuple[str, float]]:
    """Each normalisation group's relative std floor, (reference group, ratio): the largest `min_std_ratio`
    of the manifest features in it; a reference that names no group is a located error."""
    groups = {channel.group for channel in layout.channels}
    floors: dict[str, tuple[str, float]] = {}
    for i, (spec, channel) in enumerate(zip(manifest.features, layout.channels)):
        if spec.min_std_ratio <= 0.0:
            continue
        if spec.min_std_group not in groups:
            raise manifest.error(
                f"min_std_group {spec.min_std_group!r} names no normalisation group of this schema",
                ("features", i, "min_std_group"),
                hint=f"name one of: {', '.join(sorted(groups))} (the group name: a channel's `group:`, "
                "or its name when it has none)")
        if spec.min_std_group == channel.group:
            raise manifest.error(
                "min_std_group names the channel's own group, so the floor would scale with the spread it floors",
                ("features", i, "min_std_group"), hint="name another group, e.g. trajectory_position")
        known = floors.get(channel.group)
        if known is not None and known[0] != spec.min_std_group:
            raise manifest.error(
                f"the channels of group {channel.group!r} name two references ({known[0]!r}, "
                f"{spec.min_std_group!r}) for their relative floor", ("features", i, "min_std_group"),
                hint="give every channel of one group the same min_std_group")
        if known is None or spec.min_std_ratio > known[1]:
            floors[channel.group] = (spec.min_std_group, float(spec.min_std_ratio))
    return floors


def assemble(manifest: Manifest, rig: RigInfo, pieces: list[Piece], digests: dict[str, str]) -> MotionDatabase:
    """The batched passes over every frame: FK, roots, contacts, features, tags; float32 storage."""
    from engine.motion.kinematics import forward_kinematics
    from engine.motion.root import RootTrajectory  # noqa: F401 - annotation only

    lengths = np.array([p.num_frames for p in pieces], dtype=np.int64)
    total = int(lengths.sum())
    if total == 0:
        raise manifest.error("the manifest's clips hold no frames", ("clips",), code="D209")
    stops = np.cumsum(lengths)
    ranges = np.stack([stops - lengths, stops], axis=1).astype(np.int64)
    fps = float(manifest.fps)

    local_rotations = _joint_major([p.clip.local_rotations for p in pieces])
    local_positions = _joint_major([p.clip.local_positions for p in pieces])
    global_rotations, global_positions = forward_kinematics(rig.skeleton.parents, local_rotations, local_positions)

    # Root trajectories and contacts are smoothed / thresholded per clip.
    roots: list[RootTrajectory] = []
    contacts = np.zeros((total, 2), dtype=bool)
    for piece, (start, stop) in zip(pieces, ranges):
        transforms = (global_rotations[start:stop], global_positions[start:stop])
        # Reuse the database-wide FK rather than recomputing it per clip.
        roots.append(extract_root(piece.clip, rig.roles, global_transforms=transforms))
        contacts[start:stop] = _contacts(manifest, rig, transforms[1], fps)
    root = {name: np.concatenate([getattr(r, name) for r in roots])
            for name in ("positions", "rotations", "directions", "velocities", "angular_velocities")}

    from engine.database.features import frame_bounds, range_velocities

    velocities = {bone: range_velocities(global_positions[:, rig.skeleton.index(bone)], ranges, fps)
                  for bone in rig.velocity_bones}
    raw = raw_features(
        rig.layout, rig.skeleton, fps=fps, ranges=ranges, global_positions=global_positions,
        bone_velocities=velocities, root_positions=root["positions"], root_rotations=root["rotations"],
        root_directions=root["directions"], root_velocities=root["velocities"],
        past_end=manifest.trajectory_past_end, contacts=contacts,
    )
    mean, scale = normalisation(raw, rig.layout, _std_floors(manifest, rig.layout),
                                _relative_std_floors(manifest, rig.layout))
    # Round the statistics first so `db.normalize(raw)` reproduces the stored features exactly.
    mean = mean.astype(np.float32)
    scale = scale.astype(np.float32)
    features = ((raw - mean.astype(np.float64)) / scale.astype(np.float64)).astype(np.float32)

    masks, excluded, block, bias = _span_masks(manifest, pieces, ranges, total)
    bias += end_bias(ranges, fps, future_horizon(rig.layout), manifest.trajectory_end_bias)
    if excluded.all():
        raise manifest.error("every frame of the database is excluded, so there is nothing to search or play",
                             ("clips",), hint="remove `exclude:` from at least one clip (or part of one)", code="D210")
    if not (np.isfinite(features).all() and np.isfinite(bias).all()):
        raise manifest.error("the built features are not finite numbers (a clip holds values too large to use)",
                             ("clips",), hint="check the clips' BVH values and units", code="D200")
    auto = autotag.auto_tags(
        manifest.auto_tags, fps=fps, root_rotations=root["rotations"], root_velocities=root["velocities"],
        root_angular_velocities=root["angular_velocities"], hip_heights=global_positions[:, rig.hips, 1],
        leg_length=rig.leg_length, contacts=contacts, bounds=frame_bounds(ranges),
    )
    for tag, mask in auto.items():
        masks[tag] = masks[tag] | mask if tag in masks else mask
    tag_names, tag_bits = pack_tag_bits(_tag_order(manifest), masks, total)
    header = {
        "name": manifest.name or (Path(manifest.source_path).stem if manifest.source_path else "database"),
        "manifest_path": manifest.source_path,
        "schema_hash": manifest_hash(manifest),
        "source_files": dict(digests),
        "clustering": _cluster_header(manifest, tag_names),
        "roles": dict(rig.roles),
        "leg_length": rig.leg_length,
        "num_sources": len(digests),
        # What search's `truncated_future_cost` reads: only clamp builds hold the samples past a clip's end.
        "trajectory_past_end": manifest.trajectory_past_end,
    }

    def f32(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.float32)

    return MotionDatabase(
        skeleton=rig.skeleton,
        fps=fps,
        local_rotations=f32(local_rotations),
        local_positions=f32(local_positions),
        root_positions=f32(root["positions"]),
        root_rotations=f32(root["rotations"]),
        root_velocities=f32(root["velocities"]),
        root_angular_velocities=f32(root["angular_velocities"]),
        contacts=contacts,
        features=features,
        feature_mean=mean,
        feature_scale=scale,
        feature_layout=rig.layout,
        ranges=ranges,
        range_names=tuple(p.name for p in pieces),
        tag_names=tag_names,
        tag_bits=tag_bits,
        excluded=excluded,
        block_transition_in=block,
        cost_bias=bias.astype(np.float32),
        header=header,
    )


__all__ = ["build_database", "DatabaseError", "Progress"]
