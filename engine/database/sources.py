"""Resolve manifest clip entries to source clips: files and globs (relative to the manifest) or
generated motion, trimmed to their range and resampled to the database frame rate."""

from __future__ import annotations

import glob
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.core.cache import sha256_file as file_digest  # sha256 of a file's bytes
from engine.core.errors import StatematchError
from engine.database.manifest import ClipEntry, Manifest
from engine.database.tags import span_seconds
from engine.motion.clip import Clip


@dataclass(frozen=True)
class SourceRef:
    """One source a clip entry names: a file path or a generated clip name, and where it was declared."""

    entry: int
    label: str
    path: Path | None = None
    generated: str | None = None


@dataclass(frozen=True, eq=False)
class Source:
    """A source clip ready for the builder.

    clip: trimmed to the entry's range and resampled to the database fps; source_fps: the file's own
    frame rate (spans are read against it); start_s: where the range begins in the source (seconds);
    digest: sha256 of the source file (or of the generated motion).
    """

    ref: SourceRef
    clip: Clip
    source_fps: float
    start_s: float
    digest: str


def resolve(manifest: Manifest) -> list[SourceRef]:
    """Every source in manifest order; a glob expands to its matches in sorted order.

    A file that does not exist, or a glob that matches nothing, is a DatabaseError at the entry's `file:`.
    """
    refs: list[SourceRef] = []
    for i, entry in enumerate(manifest.clips):
        refs.extend(resolve_entry(manifest, i, entry))
    return refs


def resolve_entry(manifest: Manifest, i: int, entry: ClipEntry) -> list[SourceRef]:
    """The sources of clip entry `i` (see `resolve`); `validate` calls it per entry to report every bad one."""
    base = manifest.base_dir
    if entry.generated is not None:
        from engine.motion.synth import CLIP_NAMES

        if entry.generated not in CLIP_NAMES:
            from engine.core.suggest import suggestion_hint

            raise manifest.error(
                f"no generated clip named {entry.generated!r}",
                ("clips", i, "generated"),
                hint=suggestion_hint(entry.generated, CLIP_NAMES, what="generated clips"),
                code="D202",
            )
        return [SourceRef(i, f"generated:{entry.generated}", generated=entry.generated)]
    pattern = str(entry.file)
    full = pattern if Path(pattern).is_absolute() else str(base / pattern)
    if glob.has_magic(pattern):
        matches = sorted(Path(p) for p in glob.glob(full, recursive=True) if Path(p).is_file())
        if not matches:
            raise manifest.error(
                f"clip pattern {pattern!r} matches no files (looked in {Path(full).parent})",
                ("clips", i, "file"),
                hint="paths are relative to the manifest file; check the folder and the pattern",
                code="D201",
            )
    else:
        if not Path(full).is_file():
            raise manifest.error(
                f"clip file {pattern!r} not found (looked at {full})",
                ("clips", i, "file"),
                hint="paths are relative to the manifest file",
                code="D201",
            )
        matches = [Path(full)]
    return [SourceRef(i, _display(path, base), path=path) for path in matches]


def _display(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        import os

        return os.path.relpath(path.resolve(), base.resolve())


def load_source(manifest: Manifest, ref: SourceRef, cache: dict) -> tuple[Clip, str]:
    """The full source clip (cached per path/name) and its digest. Loader errors are located at the entry."""
    key = ref.path or ref.generated
    if key in cache:
        return cache[key]
    try:
        if ref.generated is not None:
            from engine.motion.synth import generate_clip

            # Procedural motion is sampled straight at the database rate (no resampling needed).
            clip = generate_clip(ref.generated, fps=manifest.fps)
            h = hashlib.sha256()
            h.update(np.ascontiguousarray(clip.local_rotations).tobytes())
            h.update(np.ascontiguousarray(clip.local_positions).tobytes())
            digest = h.hexdigest()
        elif ref.path.suffix.lower() in (".glb", ".gltf"):
            from engine.motion.gltf_read import load_gltf  # glTF 2.0 skins and animations (metres, Y up)

            clip = load_gltf(ref.path)
            digest = file_digest(ref.path)
        else:
            from engine.motion.bvh import load_bvh

            clip = load_bvh(ref.path, units=manifest.bvh.units, z_up=manifest.bvh.z_up)
            digest = file_digest(ref.path)
    except StatematchError as error:
        where = "generated" if ref.generated is not None else "file"
        located = manifest.error(
            f"cannot load {ref.label}: {error}", ("clips", ref.entry, where), hint=error.hint, code="D203"
        )
        raise located from None
    cache[key] = (clip, digest)
    return clip, digest


def prepare(manifest: Manifest, ref: SourceRef, clip: Clip, digest: str) -> Source:
    """Trim the source to the entry's range (in its own frames) and resample to the database fps."""
    entry: ClipEntry = manifest.clips[ref.entry]
    start_s = 0.0
    if entry.range is not None:
        lo, hi = span_seconds(entry.range, clip.fps)
        first = int(math.ceil(lo * clip.fps - 1e-9))
        stop = clip.num_frames if math.isinf(hi) else min(int(math.ceil(hi * clip.fps - 1e-9)), clip.num_frames)
        if stop - first < 2:
            raise manifest.error(
                f"range of {ref.label} selects {max(stop - first, 0)} frames of its {clip.num_frames} "
                f"({clip.num_frames / clip.fps:.2f} s); a range needs at least 2",
                ("clips", ref.entry, "range"),
                hint="frame ranges are [start, stop) source frames; seconds are written \"1.0s..4s\"",
                code="D204",
            )
        from engine.motion.resample import trim_clip

        clip = trim_clip(clip, first, stop)
        start_s = first / clip.fps
    source_fps = clip.fps
    if abs(clip.fps - manifest.fps) > 1e-9:
        from engine.motion.resample import resample_clip

        clip = resample_clip(clip, manifest.fps)
    return Source(ref=ref, clip=clip, source_fps=source_fps, start_s=start_s, digest=digest)
