"""Damaged, forged and hostile database stores, made from a good one by a named mutation.

`write(path, mutation, shared)` writes the store a case loads; `shared/base.npz` is the good store.
Mutations: `header:KEY=JSON` (set a header key; JSON may be NaN), `drop:MEMBER`, `extra:MEMBER`,
`shape:MEMBER=JSON-shape` (a member of the right dtype but that shape, filled with zeros), `nan:MEMBER`,
`claim:MEMBER=N` (an .npy header claiming N elements over a few bytes of data), `bomb` (an unknown,
deflated member of hundreds of MB of zeros), `bomb_known:MEMBER`, `truncate:N`, `raw:TEXT` (not a zip),
`object:MEMBER` (a pickled object array), `ranges:JSON`, `rawheader:TEXT`, `dtype:MEMBER=DTYPE`.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np


def _base(shared: Path) -> tuple[dict[str, np.ndarray], dict]:
    with np.load(shared / "base.npz", allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    header = json.loads(arrays.pop("header").tobytes().decode("utf-8"))
    return arrays, header


def _npy_bytes(array: np.ndarray, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=allow_pickle)
    return buf.getvalue()


def _claiming_npy(count: int, dtype: str = "<f4") -> bytes:
    header = "{'descr': '%s', 'fortran_order': False, 'shape': (%d,), }" % (dtype, count)
    header = header + " " * (63 - (len(header) + 10) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode("latin1") + b"\0" * 16


def _zip(path: Path, members: dict[str, bytes], deflated: set[str] = frozenset()) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED if name in deflated else zipfile.ZIP_STORED)


def _bomb_member(z: zipfile.ZipFile, name: str, megabytes: int) -> None:
    """A deflated member of `megabytes` MB of zeros (an .npy header first), streamed into the zip."""
    count = megabytes * (1 << 20) // 4
    info = zipfile.ZipInfo(name)
    info.compress_type = zipfile.ZIP_DEFLATED
    with z.open(info, "w", force_zip64=True) as f:
        head = "{'descr': '<f4', 'fortran_order': False, 'shape': (%d,), }" % count
        head = head + " " * (63 - (len(head) + 10) % 64) + "\n"
        f.write(b"\x93NUMPY\x01\x00" + len(head).to_bytes(2, "little") + head.encode("latin1"))
        chunk = b"\0" * (1 << 22)
        for _ in range(megabytes // 4):
            f.write(chunk)


def write(path: Path, mutation: str, shared: Path) -> None:
    if mutation.startswith("raw:"):
        path.write_bytes(mutation[4:].encode("utf-8"))
        return
    if mutation.startswith("truncate:"):
        data = (shared / "base.npz").read_bytes()
        path.write_bytes(data[: int(mutation.split(":", 1)[1])])
        return
    if mutation == "bomb":
        path.write_bytes((shared / "bomb.npz").read_bytes())
        return
    arrays, header = _base(shared)
    members = {f"{k}.npy": _npy_bytes(v) for k, v in arrays.items()}
    deflated: set[str] = set()
    op, _, arg = mutation.partition(":")
    if op == "header":
        key, _, value = arg.partition("=")
        target = header
        keys = key.split(".")
        for k in keys[:-1]:
            target = target[int(k)] if isinstance(target, list) else target[k]
        last = keys[-1]
        if isinstance(target, list):
            target[int(last)] = json.loads(value)
        elif value == "<delete>":
            target.pop(last, None)
        else:
            target[last] = json.loads(value)
    elif op == "rawheader":
        members["header.npy"] = _npy_bytes(np.frombuffer(arg.encode("utf-8"), dtype=np.uint8))
        _zip(path, members)
        return
    elif op == "drop" and arg == "header":
        _zip(path, members)
        return
    elif op == "drop":
        members.pop(f"{arg}.npy")
    elif op == "extra":
        members[f"{arg}.npy"] = _npy_bytes(np.zeros(4, np.float32))
    elif op == "shape":
        name, _, shape = arg.partition("=")
        members[f"{name}.npy"] = _npy_bytes(np.zeros(tuple(json.loads(shape)), dtype=arrays[name].dtype))
    elif op == "dtype":
        name, _, dtype = arg.partition("=")
        members[f"{name}.npy"] = _npy_bytes(arrays[name].astype(dtype))
    elif op == "nan":
        a = arrays[arg].astype(arrays[arg].dtype, copy=True)
        a.reshape(-1)[: max(1, a.size // 3)] = np.nan
        members[f"{arg}.npy"] = _npy_bytes(a)
    elif op == "inf":
        a = arrays[arg].astype(arrays[arg].dtype, copy=True)
        a.reshape(-1)[:7] = np.inf
        members[f"{arg}.npy"] = _npy_bytes(a)
    elif op == "claim":
        name, _, count = arg.partition("=")
        members[f"{name}.npy"] = _claiming_npy(int(count))
    elif op == "object":
        members[f"{arg}.npy"] = _npy_bytes(np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    elif op == "ranges":
        members["ranges.npy"] = _npy_bytes(np.asarray(json.loads(arg), dtype=np.int64).reshape(-1, 2))
        header["range_names"] = [f"r{i}" for i in range(len(json.loads(arg)))]
    elif op == "tagbits":
        a = arrays["tag_bits"].copy()
        a[:] = np.uint64(int(arg))
        members["tag_bits.npy"] = _npy_bytes(a)
    elif op == "deflate":
        deflated = set(members)
    elif op == "bomb_known":
        path.write_bytes((shared / "bomb_known.npz").read_bytes())
        return
    else:
        raise ValueError(f"unknown mutation {mutation!r}")
    if "header.npy" not in members or op == "header":
        members["header.npy"] = _npy_bytes(np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8))
    _zip(path, members, deflated)


def write_bomb(shared: Path) -> None:
    """`shared/bomb.npz`: the good store plus an unknown deflated member of 512 MB of zeros;
    `shared/bomb_known.npz`: the good store whose `cost_bias` member is such a bomb."""
    arrays, header = _base(shared)
    with zipfile.ZipFile(shared / "bomb.npz", "w") as z:
        for name, value in arrays.items():
            z.writestr(f"{name}.npy", _npy_bytes(value))
        z.writestr("header.npy", _npy_bytes(np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)))
        _bomb_member(z, "padding.npy", 512)
    with zipfile.ZipFile(shared / "bomb_known.npz", "w") as z:
        for name, value in arrays.items():
            if name != "cost_bias":
                z.writestr(f"{name}.npy", _npy_bytes(value))
        z.writestr("header.npy", _npy_bytes(np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)))
        _bomb_member(z, "cost_bias.npy", 512)


__all__ = ["write", "write_bomb"]
