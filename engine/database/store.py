"""The on-disk database: one `.npz` of arrays (never pickled) with a JSON header inside it.

The header is self-describing: format name and version, the schema hash (feature schema + manifest),
source file hashes, fps, skeleton, range names, tag names, feature layout and clustering settings.
Anything wrong with a store is a DatabaseError that says what and how to rebuild it.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from engine.core.atomic import atomic_write_with
from engine.core.errors import DatabaseError
from engine.core.files import FileTooBig, NotRegularFile, open_regular
from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase
from engine.motion.skeleton import Skeleton

FORMAT_NAME = "statematch-motion-database"
FORMAT_VERSION = 1

# Per-frame arrays saved under their field names, with the dtype they are stored (and loaded) as.
ARRAYS: dict[str, Any] = {
    "local_rotations": np.float32,
    "local_positions": np.float32,
    "root_positions": np.float32,
    "root_rotations": np.float32,
    "root_velocities": np.float32,
    "root_angular_velocities": np.float32,
    "contacts": np.bool_,
    "features": np.float32,
    "feature_mean": np.float32,
    "feature_scale": np.float32,
    "ranges": np.int64,
    "tag_bits": np.uint64,
    "excluded": np.bool_,
    "block_transition_in": np.bool_,
    "cost_bias": np.float32,
}


def rebuild_hint(path: str | Path) -> str:
    return f"rebuild it with `statematch build MANIFEST -o {path}`"


def layout_to_json(layout: FeatureLayout) -> list[dict[str, Any]]:
    return [
        {
            "name": c.name,
            "kind": c.kind,
            "start": c.start,
            "stop": c.stop,
            "weight": c.weight,
            "group": c.group,
            "bone": c.bone,
            "times": list(c.times),
        }
        for c in layout.channels
    ]


def layout_from_json(data: list[dict[str, Any]]) -> FeatureLayout:
    return FeatureLayout(
        tuple(
            FeatureChannel(
                name=str(c["name"]),
                kind=str(c["kind"]),
                start=int(c["start"]),
                stop=int(c["stop"]),
                weight=float(c["weight"]),
                group=str(c["group"]),
                bone=None if c["bone"] is None else str(c["bone"]),
                times=tuple(float(t) for t in c["times"]),
            )
            for c in data
        )
    )


def make_header(db: MotionDatabase) -> dict[str, Any]:
    """The JSON header of a store: the database's own header plus everything needed to rebuild it."""
    header = dict(db.header)
    header.update(
        {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "fps": db.fps,
            "skeleton": {
                "names": list(db.skeleton.names),
                "parents": [int(p) for p in db.skeleton.parents],
                "end_sites": {str(j): list(v) for j, v in sorted(db.skeleton.end_sites.items())},
            },
            "range_names": list(db.range_names),
            "tag_names": list(db.tag_names),
            "feature_layout": layout_to_json(db.feature_layout),
        }
    )
    header.setdefault("schema_hash", "")
    header.setdefault("source_files", {})
    return header


def save_database(db: MotionDatabase, path: str | Path) -> None:
    """Write `db` to `path` (one uncompressed `.npz`), atomically: on failure the old file is kept."""
    path = Path(path)
    header = make_header(db)
    arrays = {name: np.ascontiguousarray(getattr(db, name), dtype=dtype) for name, dtype in ARRAYS.items()}
    arrays["skeleton_offsets"] = np.asarray(db.skeleton.offsets, dtype=np.float64)
    arrays["header"] = np.frombuffer(json.dumps(header, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    # np.savez appends ".npz" to names without it; write through a file object to keep the exact name.
    # Atomic: a write that fails half-way leaves the old store as it was.
    atomic_write_with(path, lambda handle: np.savez(handle, **arrays))


MAX_STORE_FILE_BYTES = 64 * 1024**3
"""Largest store file opened (bytes)."""

MAX_HEADER_BYTES = 64 * 1024**2
"""Largest JSON header member (bytes)."""

MAX_EXPANSION = 100
"""Most the members may expand to, as a multiple of the file size (plus 64 MiB): stores are written
uncompressed, and a recompressed one shrinks far less than this; a deflate bomb far more."""

MAX_FPS = 1000.0
"""Highest frame rate a store may declare."""

_MEMBER_DTYPES: dict[str, Any] = {**ARRAYS, "skeleton_offsets": np.float64, "header": np.uint8}

MEMBERS = frozenset(_MEMBER_DTYPES)
"""The `.npy` members a store holds; any other member is refused unread."""


def _member_plan(path: Path, z: zipfile.ZipFile, file_size: int) -> dict[str, zipfile.ZipInfo]:
    """Check the members from the zip directory and their .npy headers, before reading any data: known
    names only, each once, sizes consistent with the shapes their headers declare, no object arrays,
    bounded total expansion."""
    infos: dict[str, zipfile.ZipInfo] = {}
    unknown: list[str] = []
    for info in z.infolist():
        name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        if name not in MEMBERS:
            unknown.append(info.filename)
            continue
        if name in infos:
            raise _corrupt(path, f"member {info.filename[:80]!r} appears twice")
        infos[name] = info
    if "header" not in infos:
        raise DatabaseError(
            f"{path} is not a statematch database store (it has no header)", path=path, hint=rebuild_hint(path)
        )
    if unknown:
        header = infos["header"]
        if header.file_size <= MAX_HEADER_BYTES and FORMAT_NAME.encode() not in z.read(header):
            raise DatabaseError(f"{path} is not a statematch database store (format unknown)", path=path,
                                hint=rebuild_hint(path))
        raise _corrupt(path, f"unknown member {unknown[0][:80]!r}")
    total = sum(info.file_size for info in infos.values())
    if total > 64 * 1024**2 + MAX_EXPANSION * file_size:
        raise _corrupt(path, f"its members expand to {total} bytes from a {file_size}-byte file")
    for name, info in infos.items():
        with z.open(info) as member:
            try:
                version = np.lib.format.read_magic(member)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)
                else:
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)
            except (ValueError, OSError, EOFError, SyntaxError, TypeError) as error:
                raise _corrupt(path, f"member {name!r} is not a numpy array ({type(error).__name__})") from None
            offset = member.tell()
        if dtype.hasobject:
            raise _corrupt(path, f"member {name!r} holds Python objects (a pickle), which a store never does")
        expected = np.dtype(_MEMBER_DTYPES[name])
        if dtype != expected:
            raise _corrupt(path, f"member {name!r} has dtype {dtype}, expected {expected}")
        if offset + math.prod(shape) * dtype.itemsize != info.file_size:
            raise _corrupt(path, f"member {name!r} declares shape {tuple(shape)[:4]} of {dtype} but holds "
                           f"{info.file_size - offset} bytes of data")
        if name == "header" and info.file_size > MAX_HEADER_BYTES:
            raise _corrupt(path, f"its header is {info.file_size} bytes, over the limit of {MAX_HEADER_BYTES}")
    return infos


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    try:
        handle = open_regular(path, MAX_STORE_FILE_BYTES)
    except FileNotFoundError:
        raise DatabaseError(f"no database store at {path}", path=path, hint=rebuild_hint(path)) from None
    except NotRegularFile as error:
        if error.kind == "a folder":
            raise DatabaseError(f"no database store at {path}", path=path, hint=rebuild_hint(path)) from None
        raise DatabaseError(f"{path} is {error.kind}, not a database store", path=path,
                            hint="pass a store file (.npz) written by `statematch build`") from None
    except FileTooBig as error:
        raise DatabaseError(f"{path} is {error.size} bytes, over the limit of {error.limit}", path=path) from None
    except (OSError, ValueError) as error:
        raise DatabaseError(f"cannot read database store {path}: {getattr(error, 'strerror', None) or 'unreadable'}",
                            path=path) from None
    try:
        with handle, zipfile.ZipFile(handle) as z:
            plan = _member_plan(path, z, os.fstat(handle.fileno()).st_size)
            arrays = {}
            for name, info in plan.items():
                with z.open(info) as member:
                    arrays[name] = np.lib.format.read_array(member, allow_pickle=False)
            return arrays
    except DatabaseError:
        raise
    except _UNREADABLE_ZIP as error:
        raise DatabaseError(
            f"database store {path} is truncated or corrupt ({type(error).__name__}: {str(error)[:200]})",
            path=path,
            hint=rebuild_hint(path),
        ) from None


# What reading a damaged or foreign zip can raise: zipfile raises NotImplementedError for a compression
# method it does not support and RuntimeError for an encrypted member.
_UNREADABLE_ZIP = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError, KeyError,
                   NotImplementedError, RuntimeError)


def _corrupt(path: Path, what: str) -> DatabaseError:
    return DatabaseError(f"database store {path} is corrupt: {what}", path=path, hint=rebuild_hint(path))


def load_database(path: str | Path, *, manifest: Any = None, check_sources: bool = False) -> MotionDatabase:
    """Read a store; with `manifest` (a path or Manifest), the store must have been built from it.

    check_sources: also re-hash the manifest's source files and require them unchanged (reads every file).
    """
    path = Path(path)
    arrays = _read_arrays(path)
    if "header" not in arrays:
        raise DatabaseError(
            f"{path} is not a statematch database store (it has no header)", path=path, hint=rebuild_hint(path)
        )
    try:
        header = json.loads(arrays.pop("header").tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise _corrupt(path, f"its header is not valid JSON ({str(error)[:200]})") from None
    except RecursionError:
        raise _corrupt(path, "its header is not valid JSON (nested too deeply)") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        found = header.get("format") if isinstance(header, dict) else None
        raise DatabaseError(
            f"{path} is not a statematch database store (format {found!r})",
            path=path,
            hint=rebuild_hint(path),
        )
    version = header.get("format_version")
    if version != FORMAT_VERSION:
        raise DatabaseError(
            f"database store {path} has format version {version}; this statematch reads version {FORMAT_VERSION}",
            path=path,
            hint=rebuild_hint(path),
        )
    missing = [name for name in list(ARRAYS) + ["skeleton_offsets"] if name not in arrays]
    if missing:
        raise _corrupt(path, f"arrays missing: {', '.join(missing)}")
    if manifest is not None:
        check_manifest(header, manifest, path)
        if check_sources:
            check_source_files(header, manifest, path)
    try:
        skeleton_info = header["skeleton"]
        skeleton = Skeleton(
            tuple(skeleton_info["names"]),
            np.asarray(skeleton_info["parents"], dtype=np.int64),
            arrays.pop("skeleton_offsets"),
            {int(j): tuple(float(x) for x in v) for j, v in skeleton_info.get("end_sites", {}).items()},
        )
        layout = layout_from_json(header["feature_layout"])
        fields = {name: np.ascontiguousarray(arrays[name], dtype=dtype) for name, dtype in ARRAYS.items()}
        fps = header["fps"]
        if isinstance(fps, bool) or not isinstance(fps, (int, float)):
            raise TypeError(f"fps is {type(fps).__name__}, not a number")
        db = MotionDatabase(
            skeleton=skeleton,
            fps=float(fps),
            feature_layout=layout,
            range_names=tuple(header["range_names"]),
            tag_names=tuple(header["tag_names"]),
            header=header,
            **fields,
        )
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as error:
        raise _corrupt(path, f"header or arrays inconsistent ({type(error).__name__}: {str(error)[:200]})") from None
    _check_shapes(db, path)
    _check_values(db, path)
    return db


def _check_shapes(db: MotionDatabase, path: Path) -> None:
    frames, joints = db.num_frames, db.skeleton.num_joints
    expected = {
        "local_rotations": (frames, joints, 4),
        "local_positions": (frames, joints, 3),
        "root_positions": (frames, 3),
        "root_rotations": (frames, 4),
        "root_velocities": (frames, 3),
        "root_angular_velocities": (frames,),
        "contacts": (frames, 2),
        "feature_mean": (db.num_features,),
        "feature_scale": (db.num_features,),
        "tag_bits": (frames,),
        "excluded": (frames,),
        "block_transition_in": (frames,),
        "cost_bias": (frames,),
    }
    for name, shape in expected.items():
        if getattr(db, name).shape != shape:
            raise _corrupt(path, f"{name} has shape {getattr(db, name).shape}, expected {shape}")
    if db.ranges.ndim != 2 or db.ranges.shape[1] != 2 or len(db.range_names) != len(db.ranges):
        raise _corrupt(path, f"ranges {db.ranges.shape} do not match {len(db.range_names)} range names")
    if db.feature_layout.num_features != db.num_features:
        raise _corrupt(
            path, f"feature layout has {db.feature_layout.num_features} columns, features have {db.num_features}"
        )


_FINITE = ("local_rotations", "local_positions", "root_positions", "root_rotations", "root_velocities",
           "root_angular_velocities", "features", "feature_mean", "feature_scale", "cost_bias")


def _check_values(db: MotionDatabase, path: Path) -> None:
    """The values a search and a character rely on: a usable fps, ranges inside the frames, finite
    numbers, tag bits only for named tags, a skeleton whose parents come first, a layout inside the
    features, and something left to play."""
    if not (math.isfinite(db.fps) and 1.0 <= db.fps <= MAX_FPS):
        raise _corrupt(path, f"fps {db.fps!r} is not a frame rate (1 to {MAX_FPS:g})")
    frames = db.num_frames
    if frames == 0:
        raise _corrupt(path, "it holds no frames")
    r = db.ranges
    if len(r) == 0 or (r[:, 0] < 0).any() or (r[:, 1] > frames).any() or (r[:, 0] >= r[:, 1]).any():
        raise _corrupt(path, f"its ranges are not [start, stop) spans inside its {frames} frames")
    if (r[1:, 0] < r[:-1, 1]).any():
        raise _corrupt(path, "its ranges overlap or are out of order")
    for name in _FINITE:
        if not np.isfinite(getattr(db, name)).all():
            raise _corrupt(path, f"{name} holds non-finite values (NaN or infinity)")
    if not np.isfinite(db.skeleton.offsets).all():
        raise _corrupt(path, "skeleton offsets hold non-finite values")
    if (db.feature_scale <= 0).any():
        raise _corrupt(path, "feature_scale holds values <= 0")
    if len(db.tag_names) > 64 or len(set(db.tag_names)) != len(db.tag_names):
        raise _corrupt(path, "its tag names are more than 64 or repeat")
    if len(db.tag_names) < 64 and (db.tag_bits >> np.uint64(len(db.tag_names))).any():
        raise _corrupt(path, f"tag bits name tags beyond its {len(db.tag_names)} tag names")
    parents = np.asarray(db.skeleton.parents)
    names = db.skeleton.names
    if len(parents) != len(names) or len(names) == 0 or (parents >= np.arange(len(parents))).any() \
            or (parents < -1).any() or np.asarray(db.skeleton.offsets).shape != (len(names), 3):
        raise _corrupt(path, "its skeleton's names, parents and offsets do not agree")
    columns = db.num_features
    for c in db.feature_layout.channels:
        if not (0 <= c.start < c.stop <= columns) or not (math.isfinite(c.weight) and c.weight > 0) \
                or not all(math.isfinite(t) and abs(t) <= 3600.0 for t in c.times):
            raise _corrupt(path, f"feature channel {c.name[:40]!r} is outside the features or has bad numbers")
    if db.excluded.all():
        raise _corrupt(path, "every frame is excluded, so there is nothing to search or play")


def check_manifest(header: dict[str, Any], manifest: Any, path: Path) -> None:
    """DatabaseError unless the store's schema hash equals the hash of `manifest`."""
    from engine.database.manifest import load_manifest, manifest_hash

    model = load_manifest(manifest) if isinstance(manifest, (str, Path)) else manifest
    expected = manifest_hash(model)
    stored = header.get("schema_hash", "")
    if stored != expected:
        source = getattr(model, "source_path", None) or header.get("manifest_path") or "MANIFEST"
        raise DatabaseError(
            f"database store {path} (schema hash {stored[:12] or 'none'}) was not built from manifest {source} "
            f"(schema hash {expected[:12]}); the manifest or the feature schema changed since",
            path=path,
            hint=f"rebuild it with `statematch build {source} -o {path}`",
        )


def check_source_files(header: dict[str, Any], manifest: Any, path: Path) -> None:
    """DatabaseError unless every source file of `manifest` has the digest recorded in the store."""
    from engine.database.manifest import load_manifest
    from engine.database.sources import file_digest, resolve

    model = load_manifest(manifest) if isinstance(manifest, (str, Path)) else manifest
    stored = dict(header.get("source_files", {}))
    source = getattr(model, "source_path", None) or "MANIFEST"
    hint = f"rebuild it with `statematch build {source} -o {path}`"
    seen = set()
    for ref in resolve(model):
        seen.add(ref.label)
        if ref.path is None:
            continue
        if ref.label not in stored:
            raise DatabaseError(f"source {ref.label} is not in database store {path} (added since it was built)",
                                path=path, hint=hint)
        if file_digest(ref.path) != stored[ref.label]:
            raise DatabaseError(f"source {ref.label} changed since database store {path} was built",
                                path=path, hint=hint)
    gone = sorted(set(stored) - seen)
    if gone:
        raise DatabaseError(f"database store {path} holds sources the manifest no longer lists: {', '.join(gone[:3])}",
                            path=path, hint=hint)
