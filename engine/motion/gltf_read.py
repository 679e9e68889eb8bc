"""Read glTF 2.0 (`.glb` or `.gltf`) skeletons and animations as Clips, per the specification, no dependency.

The skeleton: the first skin's joints when the file has a skin, else every node of the scene's tree
except meshes and end sites (leaf nodes named `*_end` / `*End*` without animation, kept as the
skeleton's end sites). Joints are ordered depth-first from the roots (children by node index), so
`parents[j] < j`; rest offsets are the nodes' translations. Units are metres, Y up and +Z forward in
glTF as here, so nothing is converted. One animation (the first by default) becomes the clip: its
rotation and translation channels (LINEAR, STEP, or CUBICSPLINE's values) are resampled at `fps`
(default: the rate of its key times); joints a channel does not animate keep their node's rest
rotation / translation. Scale channels are ignored. Quaternions become (w, x, y, z).
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton

GLB_MAGIC = 0x46546C67
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class GltfError(StatematchError):
    """A glTF file that cannot be read as a skeleton with an animation."""


def _load(path: Path) -> tuple[dict, list[bytes]]:
    try:
        data = path.read_bytes()
    except OSError as error:
        raise GltfError(f"cannot read {path}: {error.strerror or error}", path=str(path)) from None
    if data[:4] == struct.pack("<I", GLB_MAGIC):
        if len(data) < 20:
            raise GltfError(f"{path} is a truncated .glb", path=str(path))
        length = struct.unpack_from("<I", data, 8)[0]
        offset, doc, binary = 12, None, b""
        while offset + 8 <= min(length, len(data)):
            size, kind = struct.unpack_from("<II", data, offset)
            chunk = data[offset + 8:offset + 8 + size]
            if kind == CHUNK_JSON:
                doc = json.loads(chunk.decode("utf-8"))
            elif kind == CHUNK_BIN:
                binary = chunk
            offset += 8 + size
        if doc is None:
            raise GltfError(f"{path} has no JSON chunk", path=str(path))
        buffers = [binary if "uri" not in b else _uri(b["uri"], path) for b in doc.get("buffers", [])]
        return doc, buffers
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GltfError(f"{path} is neither a .glb nor glTF JSON ({error})", path=str(path),
                        hint="export glTF 2.0 (.glb or .gltf) from your tool") from None
    return doc, [_uri(b.get("uri", ""), path) for b in doc.get("buffers", [])]


def _uri(uri: str, path: Path) -> bytes:
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    target = path.parent / uri
    try:
        return target.read_bytes()
    except OSError:
        raise GltfError(f"{path}: buffer file {uri!r} not found (looked at {target})", path=str(path)) from None


def _accessor(doc: dict, buffers: list[bytes], index: int) -> npt.NDArray[np.float64]:
    acc = doc["accessors"][index]
    width = _SIZES[acc["type"]]
    dtype = np.dtype(_COMPONENTS[acc["componentType"]]).newbyteorder("<")
    count = int(acc["count"])
    if "bufferView" not in acc:
        return np.zeros((count, width))
    view = doc["bufferViews"][acc["bufferView"]]
    data = buffers[view["buffer"]]
    start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
    stride = int(view.get("byteStride", 0)) or dtype.itemsize * width
    raw = np.ndarray((count, width), dtype=dtype, buffer=data, offset=start, strides=(stride, dtype.itemsize))
    out = raw.astype(np.float64)
    if acc.get("normalized") and dtype.kind in "iu":
        out /= float(np.iinfo(dtype).max)
    return out


def _is_end_site(node: dict) -> bool:
    name = str(node.get("name", ""))
    return not node.get("children") and (name.endswith("_end") or "End" in name or name.lower().endswith("end"))


def _joint_nodes(doc: dict, animated: set[int]) -> list[int]:
    nodes = doc.get("nodes", [])
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    if doc.get("skins"):
        chosen = set(doc["skins"][0]["joints"])
    else:
        chosen = {i for i, n in enumerate(nodes) if "mesh" not in n and "camera" not in n
                  and (i in animated or not _is_end_site(n))}
    roots = sorted(i for i in chosen if parent.get(i) not in chosen)
    order: list[int] = []

    def visit(i: int) -> None:
        order.append(i)
        for c in sorted(nodes[i].get("children", [])):
            if c in chosen:
                visit(c)

    for r in roots:
        visit(r)
    return order


def _sample(times: npt.NDArray[np.float64], values: npt.NDArray[np.float64], at: npt.NDArray[np.float64],
            mode: str, rotation: bool) -> npt.NDArray[np.float64]:
    if mode == "CUBICSPLINE":  # (in-tangent, value, out-tangent) per key: keep the values
        values = values.reshape(len(times), 3, -1)[:, 1]
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 1)
    if mode == "STEP" or len(times) == 1:
        return values[k]
    k = np.minimum(k, len(times) - 2)
    span = np.maximum(times[k + 1] - times[k], 1e-12)
    w = np.clip((at - times[k]) / span, 0.0, 1.0)[:, None]
    a, b = values[k], values[k + 1]
    if rotation:
        b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
        out = a * (1.0 - w) + b * w
        return out / np.linalg.norm(out, axis=-1, keepdims=True)
    return a * (1.0 - w) + b * w


def load_gltf(path: str | Path, *, fps: float | None = None, animation: int | str = 0) -> Clip:
    """The skeleton and one animation of a glTF file as a Clip (see the module docstring)."""
    path = Path(path)
    doc, buffers = _load(path)
    anims = doc.get("animations", [])
    if not anims:
        raise GltfError(f"{path} has no animation", path=str(path), hint="export the file with its animation")
    if isinstance(animation, str):
        names = [a.get("name") for a in anims]
        if animation not in names:
            raise GltfError(f"{path} has no animation {animation!r} (it has {names})", path=str(path))
        anim = anims[names.index(animation)]
    else:
        anim = anims[animation]
    channels = [c for c in anim.get("channels", []) if c.get("target", {}).get("path") in ("rotation", "translation")
                and "node" in c.get("target", {})]
    animated = {c["target"]["node"] for c in channels}
    order = _joint_nodes(doc, animated)
    if not order:
        raise GltfError(f"{path} has no skeleton (no skin and no node tree)", path=str(path))
    nodes = doc["nodes"]
    index = {n: j for j, n in enumerate(order)}
    parent_of: dict[int, int] = {}  # child -> its (first) parent, one pass over the nodes
    for p, pn in enumerate(nodes):
        for c in pn.get("children", []):
            parent_of.setdefault(c, p)
    parents = np.array([index.get(parent_of.get(n, -1), -1) for n in order], dtype=np.int64)
    offsets = np.array([nodes[n].get("translation", [0.0, 0.0, 0.0]) for n in order], dtype=np.float64)
    rest_rot = np.array([(lambda q: [q[3], q[0], q[1], q[2]])(nodes[n].get("rotation", [0.0, 0.0, 0.0, 1.0]))
                         for n in order], dtype=np.float64)
    end_sites = {}
    for n in order:
        for c in nodes[n].get("children", []):
            if c not in index and _is_end_site(nodes[c]):
                end_sites[index[n]] = tuple(float(v) for v in nodes[c].get("translation", [0.0, 0.0, 0.0]))
    names = tuple(str(nodes[n].get("name") or f"node{n}") for n in order)
    skeleton = Skeleton(names, parents, offsets, end_sites)

    keyed = [(c, anim["samplers"][c["sampler"]]) for c in channels if c["target"]["node"] in index]
    all_times = [_accessor(doc, buffers, s["input"])[:, 0] for _, s in keyed]
    if not all_times:
        raise GltfError(f"{path}: animation {anim.get('name', animation)!r} moves no joint of the skeleton",
                        path=str(path))
    start = min(float(t[0]) for t in all_times)
    end = max(float(t[-1]) for t in all_times)
    if fps is None:
        steps = np.concatenate([np.diff(t) for t in all_times if len(t) > 1]) if any(len(t) > 1 for t in all_times) else []
        fps = 1.0 / float(np.median(steps)) if len(steps) else 30.0
        fps = round(fps, 3)
    frames = int(round((end - start) * fps)) + 1
    at = start + np.arange(frames) / fps
    j = len(order)
    rot = np.broadcast_to(rest_rot, (frames, j, 4)).copy()
    pos = np.broadcast_to(offsets, (frames, j, 3)).copy()
    for (channel, sampler), times in zip(keyed, all_times):
        joint = index[channel["target"]["node"]]
        values = _accessor(doc, buffers, sampler["output"])
        mode = sampler.get("interpolation", "LINEAR")
        if channel["target"]["path"] == "rotation":
            q = _sample(times, values, at, mode, rotation=True)
            rot[:, joint] = q[:, [3, 0, 1, 2]]
        else:
            pos[:, joint] = _sample(times, values, at, mode, rotation=False)
    return Clip(skeleton, float(fps), rot, pos, name=str(anim.get("name") or path.stem), source_path=str(path))


__all__ = ["GltfError", "load_gltf"]
