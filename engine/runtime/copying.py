"""Deep copies and pickles of a character that run on their own while sharing the read-only data.

A `Character` keeps its frame-to-frame numbers as views of three flat buffers (`crowd_state.packed_row`):
the compiled kernels write the buffers, Python reads the views, and its foot lock and swing lift hold views
of rows too. `copy.deepcopy` and `pickle` copy every view into an array of its own, so a copy's kernels
would write buffers its Python side never reads again. Here a character is copied through a pickler that
writes a view as (its base array, offset, shape, strides): in the copy the views are views of the copied
buffers again.

What every character of a database shares and never writes (the `MotionDatabase`, its playback and kernel
arrays, the search policies with their plans, the compiled graph and its transitions, the engine, a
learned model with what its source derives from it, the nearest-frame index, a montage clip source, the
frozen settings; see `SHARED`) is not copied by `deep_copy`: the copy refers to the same objects (a copy
costs its own state, not the database). A pickle carries them once, beside the character's own state.
A learned character's buffer is a `MotionDatabase` too, so its copies share it: safe only because a learned
source replaces its buffer at a swap and never writes one in place (engine.runtime.learned_source); what
gets cached on a buffer (`_cache`) is the same whichever copy computes it.

Pickling a character is for copies within a process and for sending one to another process
(multiprocessing, Ray); it is never a file format (DESIGN §3: no pickle in files).
"""

from __future__ import annotations

import copyreg
import io
import pickle
from typing import Any

import numpy as np

# Classes whose instances are read-only data every character shares (module.qualname: no imports here).
SHARED = frozenset({
    "engine.database.model.MotionDatabase",  # a learned buffer too: replace-only (see the docstring)
    "engine.runtime.player.PlaybackData",
    "engine.runtime.compiled_frame.KernelData",
    "engine.search.policy.MatchPolicy",
    "engine.graph.compile.CompiledGraph",
    "engine.graph.compile.CompiledTransition",
    "engine.runtime.engine.Engine",
    "engine.learned.model.LearnedModel",
    "engine.learned.model.DecompressorOnly",
    "engine.learned.nearest.NearestIndex",  # a database's nearest-frame index (learned reports; its hints: scratch)
    "engine.runtime.learned_source.SourceTables",  # a learned source's model-derived arrays
    "engine.montage.source.ClipPoseSource",
    "engine.montage.source.DatabasePoseSource",
    "engine.montage.source.ChainedPoseSource",
    "engine.runtime.settings.CharacterSettings",  # frozen: a copy keeps the same settings object
})

# Classes copied field by field by this pickler (their own `__reduce__` sends them here in the first place).
OWN = frozenset({
    "engine.runtime.character.Character",
    "engine.runtime.engine.GraphCharacter",
    "engine.graph.machine.StateMachine",
})


def _name(kind: type) -> str:
    return f"{kind.__module__}.{kind.__qualname__}"


def _is_shared(obj: Any) -> bool:
    kind = type(obj)
    return _name(kind) in SHARED or kind.__module__.startswith("numba.")


def _root(array: np.ndarray) -> np.ndarray | None:
    """The array owning the memory `array` views (None when that owner is not a C-contiguous ndarray)."""
    root = array
    while isinstance(root.base, np.ndarray):
        root = root.base
    if root is array or root.base is not None or not root.flags.c_contiguous:
        return None
    return root


def _view(root: np.ndarray, offset: int, shape: tuple, strides: tuple, dtype: np.dtype,
          writeable: bool) -> np.ndarray:
    """The view `offset` bytes into `root` (the inverse of the pickler's view reduction)."""
    out = np.ndarray(shape, dtype=dtype, buffer=root.reshape(-1).view(np.uint8), offset=offset, strides=strides)
    out.flags.writeable = writeable and root.flags.writeable
    return out


def _state(obj: Any) -> Any:
    """The state pickle keeps of `obj`: its own `__getstate__`'s, else what Python 3.11's default
    `object.__getstate__` returns (Python 3.10 has none)."""
    getstate = getattr(obj, "__getstate__", None)
    return getstate() if getstate is not None else _default_state(obj)


def _default_state(obj: Any) -> Any:
    """Python 3.11's `object.__getstate__()` for a plain object: its instance dict itself (None when empty),
    or (that, {slot: value}) when slots of its classes hold values."""
    state = getattr(obj, "__dict__", None) or None
    slots = {}
    for kind in type(obj).__mro__:
        names = kind.__dict__.get("__slots__", ())
        for name in (names,) if isinstance(names, str) else names:
            if name in ("__dict__", "__weakref__"):
                continue
            if name.startswith("__") and not name.endswith("__"):  # (a private slot's stored name is mangled)
                name = f"_{kind.__name__.lstrip('_')}{name}"
            if hasattr(obj, name):
                slots[name] = getattr(obj, name)
    return (state, slots) if slots else state


class _Pickler(pickle.Pickler):
    """Views written as views; shared objects (and, copying, the objects `memo` already has copies of)
    written as indices into `shared` (when sharing)."""

    def __init__(self, file: io.BytesIO, shared: list | None, memo: dict | None = None) -> None:
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.shared = shared
        self.copied = memo
        self.index: dict[int, int] = {}
        self.kept: list = []  # the shared objects written as indices (not those memo had copies of)

    def persistent_id(self, obj: Any) -> int | None:
        if self.shared is None:
            return None
        copied = self.copied
        if copied is not None and id(obj) in copied:
            made = copied[id(obj)]  # (copied earlier in the same copy.deepcopy: that copy, linked)
        elif _is_shared(obj):
            made = obj
            if id(obj) not in self.index:
                self.kept.append(obj)
        else:
            return None
        key = self.index.get(id(obj))
        if key is None:
            key = self.index[id(obj)] = len(self.shared)
            self.shared.append(made)
        return key

    def reducer_override(self, obj: Any) -> Any:
        kind = type(obj)
        if kind is np.ndarray:
            if obj.base is None:
                return NotImplemented
            root = _root(obj)
            if root is None:
                return NotImplemented
            offset = obj.__array_interface__["data"][0] - root.__array_interface__["data"][0]
            return _view, (root, offset, obj.shape, obj.strides, obj.dtype, bool(obj.flags.writeable))
        if _name(kind) in OWN:
            return copyreg.__newobj__, (kind,), _state(obj)
        return NotImplemented


class _Unpickler(pickle.Unpickler):
    def __init__(self, file: io.BytesIO, shared: list) -> None:
        super().__init__(file)
        self.shared = shared

    def persistent_load(self, pid: Any) -> Any:
        return self.shared[pid]


def _dump(obj: Any) -> tuple[list, bytes]:
    shared: list = []
    buffer = io.BytesIO()
    _Pickler(buffer, shared).dump(obj)
    return shared, buffer.getvalue()


def _load(shared: list, data: bytes) -> Any:
    return _Unpickler(io.BytesIO(data), shared).load()


def deep_copy(obj: Any, memo: dict | None = None) -> Any:
    """A copy of `obj` (a Character, GraphCharacter or StateMachine) that runs on its own: its own state
    (views kept as views of its own buffers), the `SHARED` objects the same as the original's.

    memo: `copy.deepcopy`'s. An object inside `obj` that the same deepcopy has already copied is that copy
    here, and every object copied here is entered in it (the shared ones as themselves), so
    `copy.deepcopy([g, g.character])` gives a graph character and the character it drives."""
    shared: list = []
    buffer = io.BytesIO()
    pickler = _Pickler(buffer, shared, memo)
    pickler.dump(obj)
    unpickler = _Unpickler(io.BytesIO(buffer.getvalue()), shared)
    out = unpickler.load()
    if memo is not None:
        made = unpickler.memo.copy()
        originals = []
        for key, (at, original) in pickler.memo.copy().items():  # (the same memo indices, written and read)
            copied = made.get(at, original)
            if copied is not original:
                memo[key] = copied
                originals.append(original)  # (kept alive, as copy.deepcopy does: the memo is keyed by id)
        for original in pickler.kept:  # (shared: a later object of the same deepcopy shares it too)
            memo.setdefault(id(original), original)
        memo.setdefault(id(memo), []).append(originals)
        memo[id(obj)] = out
    return out


def shallow_copy(obj: Any) -> Any:
    """`copy.copy(obj)` as for a plain object: a new instance sharing every attribute (its `__reduce__` is
    this module's deep one, which `copy.copy` would otherwise take)."""
    made = object.__new__(type(obj))
    made.__dict__.update(obj.__dict__)
    return made


def reduce(obj: Any) -> tuple:
    """`obj.__reduce__` for pickle: the shared objects (pickled by the caller's pickler, once however many
    characters share them) and the bytes of the object's own state."""
    shared, data = _dump(obj)
    return _load, (shared, data)


__all__ = ["OWN", "SHARED", "deep_copy", "reduce", "shallow_copy"]
