"""glTF 2.0 binary (.glb) export of clips, written per the specification with no dependency.

The skeleton becomes a node hierarchy (one node per joint, plus a leaf node per BVH end site) with
its rest offsets as node translations; each clip becomes one animation with a LINEAR rotation
sampler per joint and translation samplers for the joints that move (the root). No skin or mesh:
Blender imports it as animated empties, three.js as an animated Object3D tree.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from engine.core.atomic import atomic_write_bytes
from engine.core.errors import StatematchError
from engine.motion.clip import Clip

GLB_MAGIC = 0x46546C67  # "glTF"
GLB_VERSION = 2
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
FLOAT = 5126  # componentType of float32 accessors
_TYPE_SIZE = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}


def _continuous(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Flip signs so consecutive quaternions (F, ..., 4) lie in the same hemisphere (clean slerps)."""
    q = np.array(q, dtype=np.float64)
    for f in range(1, q.shape[0]):
        flip = np.sum(q[f] * q[f - 1], axis=-1) < 0.0
        q[f][flip] = -q[f][flip]
    return q


class _Buffer:
    """Accumulates float32 accessors in one binary buffer, each in its own 4-byte aligned bufferView."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, values: npt.ArrayLike, kind: str, *, with_bounds: bool = False) -> int:
        array = np.ascontiguousarray(values, dtype="<f4").reshape(-1, _TYPE_SIZE[kind])
        self.data.extend(b"\0" * (-len(self.data) % 4))
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": array.nbytes})
        self.data.extend(array.tobytes())
        accessor = {"bufferView": len(self.views) - 1, "componentType": FLOAT, "count": int(array.shape[0]), "type": kind}
        if with_bounds:
            accessor["min"] = [float(v) for v in array.min(axis=0)]
            accessor["max"] = [float(v) for v in array.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def clips_to_gltf(clips: Clip | Sequence[Clip]) -> tuple[dict, bytes]:
    """The glTF JSON document and its binary buffer for one or more clips of the same skeleton."""
    clips = [clips] if isinstance(clips, Clip) else list(clips)
    if not clips:
        raise StatematchError("nothing to export: give at least one clip")
    skeleton = clips[0].skeleton
    for clip in clips[1:]:
        differs = skeleton.same_hierarchy(clip.skeleton)
        if differs is not None:
            raise StatematchError(
                f"clip {clip.name!r} has a different skeleton from {clips[0].name!r} (first difference at joint "
                f"{differs!r}); one .glb holds one skeleton",
                hint="export clips of different skeletons to separate files",
            )
    joints = skeleton.num_joints
    nodes: list[dict] = []
    for j in range(joints):
        node: dict = {"name": skeleton.names[j]}
        offset = [float(v) for v in skeleton.offsets[j]]
        if any(offset):
            node["translation"] = offset
        nodes.append(node)
    for j, site in sorted(skeleton.end_sites.items()):
        nodes.append({"name": f"{skeleton.names[j]}_end", "translation": [float(v) for v in site]})
        nodes[j].setdefault("children", []).append(len(nodes) - 1)
    for j in range(joints):
        p = int(skeleton.parents[j])
        if p >= 0:
            nodes[p].setdefault("children", []).append(j)
    for node in nodes:
        if "children" in node:
            node["children"].sort()
    roots = [j for j in range(joints) if skeleton.parents[j] < 0]

    buffer = _Buffer()
    animations = []
    for index, clip in enumerate(clips):
        times = np.arange(clip.num_frames, dtype=np.float64) / clip.fps
        time_accessor = buffer.add(times, "SCALAR", with_bounds=True)
        rotations = _continuous(clip.local_rotations)[..., [1, 2, 3, 0]]  # (w, x, y, z) -> glTF (x, y, z, w)
        samplers, channels = [], []
        for j in range(joints):
            output = buffer.add(rotations[:, j], "VEC4")
            samplers.append({"input": time_accessor, "output": output, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": "rotation"}})
            positions = clip.local_positions[:, j]
            if skeleton.parents[j] < 0 or not np.allclose(positions, skeleton.offsets[j], atol=1e-9):
                output = buffer.add(positions, "VEC3")
                samplers.append({"input": time_accessor, "output": output, "interpolation": "LINEAR"})
                channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": "translation"}})
        animations.append({"name": clip.name or f"clip{index}", "samplers": samplers, "channels": channels})

    doc = {
        "asset": {"version": "2.0", "generator": "statematch"},
        "scene": 0,
        "scenes": [{"name": clips[0].name or "scene", "nodes": roots}],
        "nodes": nodes,
        "animations": animations,
        "buffers": [{"byteLength": len(buffer.data)}],
        "bufferViews": buffer.views,
        "accessors": buffer.accessors,
    }
    return doc, bytes(buffer.data)


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    """Pack a glTF document and its buffer as GLB: 12-byte header, JSON chunk (space padded), BIN chunk
    (zero padded), every chunk a multiple of 4 bytes."""
    text = json.dumps(doc, separators=(",", ":"), sort_keys=True).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary = binary + b"\0" * (-len(binary) % 4)
    length = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join(
        [
            struct.pack("<III", GLB_MAGIC, GLB_VERSION, length),
            struct.pack("<II", len(text), CHUNK_JSON),
            text,
            struct.pack("<II", len(binary), CHUNK_BIN),
            binary,
        ]
    )


def save_glb(clips: Clip | Sequence[Clip], path: str | Path) -> Path:
    """Write one or more clips of one skeleton to `path` as a .glb; returns the path."""
    path = Path(path)
    doc, binary = clips_to_gltf(clips)
    atomic_write_bytes(path, glb_bytes(doc, binary))
    return path


def read_glb(data: bytes | str | Path) -> tuple[dict, bytes]:
    """Parse GLB bytes (or a file) into (JSON document, BIN chunk); StatematchError when malformed."""
    where = None
    if not isinstance(data, (bytes, bytearray)):
        where = str(data)
        data = Path(data).read_bytes()
    if len(data) < 20:
        raise StatematchError("not a GLB file: shorter than its header", path=where)
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC or version != GLB_VERSION:
        raise StatematchError(f"not a glTF 2 binary (magic {magic:#x}, version {version})", path=where)
    if length != len(data):
        raise StatematchError(f"GLB header says {length} bytes but the file has {len(data)}", path=where)
    chunks: list[tuple[int, bytes]] = []
    offset = 12
    while offset < length:
        size, kind = struct.unpack_from("<II", data, offset)
        if size % 4 or offset + 8 + size > length:
            raise StatematchError(f"GLB chunk at byte {offset} has a bad length {size}", path=where)
        chunks.append((kind, bytes(data[offset + 8 : offset + 8 + size])))
        offset += 8 + size
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise StatematchError("GLB does not start with a JSON chunk", path=where)
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == CHUNK_BIN else b""
    return json.loads(chunks[0][1].decode("utf-8")), binary


def read_accessor(doc: dict, binary: bytes, index: int) -> npt.NDArray[np.float32]:
    """The float32 data of accessor `index`, shaped (count,) or (count, components)."""
    accessor = doc["accessors"][index]
    view = doc["bufferViews"][accessor["bufferView"]]
    width = _TYPE_SIZE[accessor["type"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    values = np.frombuffer(binary, dtype="<f4", count=accessor["count"] * width, offset=start)
    return values.reshape(-1, width) if width > 1 else values
