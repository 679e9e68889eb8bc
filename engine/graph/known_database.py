"""What graph validation knows about a database without always building it, so that `validate` sees what
`Engine.load` sees: a store, a fresh cached store of a manifest, or, for a manifest not built yet, the
names the manifest itself declares (tags, feature channels); plus montage clip lengths and the
character inputs a graph variable may shadow.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from engine.core.errors import StatematchError

SKIPPED_WITHOUT_DATABASE = (
    "tag names and zero-frame tag queries (G003, G012)",
    "feature channels in `weights` (G025)",
    "montage clips that are database ranges and their lengths (M001, M005, M006, M010)",
    "slot bones (M009)",
)
"""The checks that need a database, named in `validate`'s report when none is known."""

SKIPPED_WITH_MANIFEST_ONLY = (
    "zero-frame tag queries (G012)",
    "montage clips that are database ranges and their lengths (M001, M005, M006, M010)",
    "slot bones (M009)",
)
"""The checks that need the built database when only its manifest is known (tags and channels are
checked against the names the manifest declares)."""


@dataclass(frozen=True)
class _Channels:
    channel_names: tuple[str, ...]

    def names(self) -> tuple[str, ...]:
        return self.channel_names


@dataclass(frozen=True)
class ManifestFacts:
    """The names a manifest declares, known without building: tags (as the build orders them, mirrored
    names and auto-tags included) and feature channels. No frames: zero-frame queries are not checked."""

    path: str
    tag_names: tuple[str, ...]
    feature_layout: _Channels
    skeleton: Any = None
    range_names: tuple[str, ...] = ()


def manifest_facts(path: str | Path) -> ManifestFacts | None:
    """The declared names of the manifest at `path`, or None when it does not load (its own errors are
    reported when the manifest itself is validated)."""
    from engine.database.build import _tag_order
    from engine.database.manifest import load_manifest

    try:
        manifest = load_manifest(path)
    except StatematchError:
        return None
    channels = tuple(spec.channel_name for spec in manifest.features)
    return ManifestFacts(str(path), tuple(_tag_order(manifest)), _Channels(channels))


def cached_database(path: str | Path) -> Any:
    """The fresh cached store of the manifest at `path` (the user cache folder), else None."""
    from engine.database.cache import cached_store

    try:
        return cached_store(path)
    except (StatematchError, OSError):
        return None


# -- montage clips -------------------------------------------------------------------------------------

def looks_like_file(clip: str) -> bool:
    """A segment clip written as a path (a folder separator or a motion-file suffix), not a range name."""
    return "/" in clip or "\\" in clip or clip.lower().endswith((".bvh", ".fbx", ".glb", ".gltf"))


@dataclass(frozen=True)
class ClipProblem:
    """A montage clip that cannot be used: where (montage, segment) and why."""

    montage: str
    segment: int
    message: str
    hint: str


def montage_clips(montages: Mapping[str, Any], base_dir: Path, db: Any) -> tuple[dict[str, Any], list[ClipProblem],
                                                                                   bool]:
    """(clip name -> ClipInfo of every clip that resolves, clip problems, whether every clip could be
    judged). Database ranges come from `db` (when it has frames); other names are BVH files relative to
    `base_dir`, loaded once (as `Engine.load` will) and checked against the database's skeleton."""
    from engine.montage.source import ClipInfo

    ranges: dict[str, Any] = {}
    names = tuple(getattr(db, "range_names", ()) or ())
    if db is not None and getattr(db, "ranges", None) is not None and names:
        from engine.montage.source import DatabasePoseSource

        source = DatabasePoseSource(db)
        ranges = {n: source.info(n) for n in names}
    skeleton = getattr(db, "skeleton", None)
    clips: dict[str, Any] = dict(ranges)
    problems: list[ClipProblem] = []
    # With a real database every clip name is judged; else only names written as file paths are.
    complete = db is not None and getattr(db, "ranges", None) is not None
    seen: set[str] = set()
    for name, spec in montages.items():
        for k, seg in enumerate(spec.segments):
            clip = seg.clip
            if clip in clips or clip in seen:
                continue
            seen.add(clip)
            path = Path(clip)
            if not path.is_absolute():
                path = base_dir / path
            if not path.is_file():
                continue  # unknown: reported as M001 where the names are known (or the name is a path)
            try:
                from engine.motion.bvh import load_bvh

                loaded = load_bvh(path)
            except StatematchError as error:
                problems.append(ClipProblem(name, k, f"montage {name!r} clip {clip!r} cannot be loaded: "
                                            f"{error.message}", error.hint or "check the file with `statematch build`"))
                continue
            if skeleton is not None:
                differs = skeleton.same_hierarchy(loaded.skeleton)
                if differs is not None:
                    problems.append(ClipProblem(
                        name, k, f"montage {name!r} clip {clip!r} has another skeleton than the database "
                        f"(first difference at joint {differs!r})",
                        "montage clips must use the character's joint names and hierarchy"))
                    continue
            clips[clip] = ClipInfo(duration=loaded.duration, fps=loaded.fps)
    return clips, problems, complete


# -- character inputs ----------------------------------------------------------------------------------

CHARACTER_INPUTS = ("stick", "camera_yaw", "gait", "strafe", "facing_yaw", "desired_velocity", "path")
"""The fields of `engine.runtime.intent.Inputs` (a higher layer; a test keeps the two equal): input names
`GraphCharacter.update` also hands to the motion-matching character."""

CHARACTER_GAITS = ("walk", "run", "sprint")
"""The gait names the character accepts by default (`engine.runtime.intent.GAITS`; kept equal by a test)."""


def shadowing_problem(name: str, var: Any) -> tuple[str, str] | None:
    """(message, hint) when the graph variable `name` is also a character input and some value it can
    hold is one the character does not accept (the run would fail the first time it is passed)."""
    kind = var.type
    numbers = ("float", "int")
    accepted = {
        "stick": ("vec2",), "camera_yaw": numbers, "facing_yaw": numbers, "strafe": ("bool",),
        "gait": ("enum",) + numbers, "desired_velocity": (), "path": (),
    }.get(name)
    if accepted is None:
        return None
    what = {"stick": "a vec2 [x, y]", "camera_yaw": "a number (radians)", "facing_yaw": "a number (radians)",
            "strafe": "true or false", "gait": f"one of {', '.join(CHARACTER_GAITS)} or a number 0..2",
            "desired_velocity": "a world velocity (x, y, z), which no graph variable type holds",
            "path": "a list of world waypoints, which no graph variable type holds"}[name]
    rename = f"rename the variable (e.g. `{name}_mode`) so it stays the graph's own"
    if kind not in accepted:
        return (f"variable {name!r} is also a character input, which takes {what}; the {kind} values of "
                f"this variable reach the character and fail there", rename)
    if name == "gait" and kind == "enum":
        bad = [v for v in var.values if v not in CHARACTER_GAITS]
        if bad:
            return (f"variable 'gait' is also the character's gait input, which takes {', '.join(CHARACTER_GAITS)}; "
                    f"{', '.join(repr(v) for v in bad)} would fail the run the first time it is passed",
                    f"use only {', '.join(CHARACTER_GAITS)}, or {rename}")
    return None


__all__ = ["ClipProblem", "ManifestFacts", "SKIPPED_WITHOUT_DATABASE", "SKIPPED_WITH_MANIFEST_ONLY", "cached_database",
           "CHARACTER_GAITS", "CHARACTER_INPUTS", "looks_like_file", "manifest_facts", "montage_clips", "shadowing_problem"]
