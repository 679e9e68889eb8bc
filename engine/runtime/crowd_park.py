"""Parking: a crowd's steady characters left alone by Python between frames, woken by any outside touch.

A steady crowd character (`engine.runtime.crowd`: the same inputs as last frame, on the kernels, a quiet
machine tick, an idle montage layer) changes nothing on its Python objects from frame to frame except its
machine's clocks (`StateMachine.time`, each active state's time, and the memo's copy of the former). A
parked character keeps those clocks in the crowd's arrays instead (`ParkedClocks`), so that a crowd frame
does no per-character Python for it. The objects it would otherwise read or write — its `GraphCharacter`,
`StateMachine`, montage layer and (writes only) `Character` — are switched to a subclass of their own
class (`parked_class`) whose attribute access first wakes the character: its class restored and its
clocks written back, exactly as the steady ticks would have left them. So anything outside the crowd that
reads a parked character's state, events or pose, starts a montage, writes a variable or replaces its
settings (through the crowd's list or a reference kept from before) sees the up-to-date objects, and the
character's next frame goes through the crowd's ordinary checks. Pickling or copying a parked object
wakes it first, so the pickle or copy is of its own class (the parked class, named `Parked` + its class's
name, is not importable by that name). The crowd's own per-frame code reads the few things it needs of a
parked `Character` (policy, settings, selected frames) and writes through `object.__setattr__`
(`PLAIN_SET`), which does not wake it.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

PLAIN_SET = object.__setattr__  # a write that does not wake a parked object (the crowd's own bookkeeping)
_GET = object.__getattribute__
_MARK = "_parked_in"  # the instance attribute naming a parked object's crowd wake-up: (ParkedClocks, row)


def _wake_of(self: Any) -> None:
    """Wake the character a parked object belongs to (restores every parked object of that character). An
    object still of a parked class after that — a stray copy carrying the mark of a row whose objects it is
    not among, made around this module's own copy hooks — just gets its own class back and loses the mark."""
    state = _GET(self, "__dict__")
    mark = state.get(_MARK)
    if mark is not None:
        clocks, row = mark
        clocks.wake_object(row, self)
    base = _BASES.get(type(self))
    if base is not None:
        PLAIN_SET(self, "__class__", base)
        state.pop(_MARK, None)


def _getattribute(self: Any, name: str) -> Any:
    _wake_of(self)
    return getattr(self, name)


def _setattr(self: Any, name: str, value: Any) -> None:
    _wake_of(self)
    setattr(self, name, value)


def _delattr(self: Any, name: str) -> None:
    _wake_of(self)
    delattr(self, name)


# Pickling and copying a parked object wake it first and then do what its own class does, so that neither
# the parked class (not importable by name) nor the park mark ends up in the pickle or the copy.
def _reduce_ex(self: Any, protocol: int) -> Any:
    _wake_of(self)
    return self.__reduce_ex__(protocol)


def _reduce(self: Any) -> Any:
    _wake_of(self)
    return self.__reduce__()


def _copy(self: Any) -> Any:
    _wake_of(self)
    return copy.copy(self)


def _deepcopy(self: Any, memo: dict[int, Any]) -> Any:
    _wake_of(self)
    return copy.deepcopy(self, memo)


_CLASSES: dict[tuple[type, bool], type] = {}
_BASES: dict[type, type] = {}  # parked class -> the class it parks


def parked_class(base: type, reads: bool) -> type:
    """The subclass of `base` a parked object takes (no slots of its own, so its layout is base's): any
    attribute write or delete wakes it, and with `reads` any attribute read too; pickling or copying it
    wakes it and then pickles or copies it as a `base` (cached per base). Its name is `Parked` + base's,
    its module base's."""
    key = (base, reads)
    found = _CLASSES.get(key)
    if found is None:
        name = "Parked" + base.__name__
        namespace: dict[str, Any] = {"__slots__": (), "__setattr__": _setattr, "__delattr__": _delattr,
                                     "__reduce_ex__": _reduce_ex, "__reduce__": _reduce, "__copy__": _copy,
                                     "__deepcopy__": _deepcopy, "__module__": base.__module__,
                                     "__qualname__": name, "__doc__": base.__doc__}
        if reads:
            namespace["__getattribute__"] = _getattribute
        found = _CLASSES[key] = type(name, (base,), namespace)
        _BASES[found] = base
    return found


class ParkedClocks:
    """The clocks of a crowd's parked characters in arrays, and the objects switched while parked.

    Row i (one per crowd character) while parked: `time` the machine's clock, `times` (n, depth) its active
    states' times, `after_depth` / `after` (n, k) the active chain's timed transitions (padding: +inf,
    which never crosses). `advance` does a frame of steady ticks for rows that stay parked; `wake(i)`
    writes row i back into its machine and memo and restores its objects' classes."""

    def __init__(self, n: int) -> None:
        self.parked = np.zeros(n, dtype=np.bool_)
        self.time = np.zeros(n)
        self.times = np.zeros((n, 1))
        self.after_depth = np.zeros((n, 0), dtype=np.int64)
        self.after = np.zeros((n, 0))
        self._objects: list[Any] = [None] * n  # row -> ((object, its own class), ...), None: awake
        self._clocks: list[Any] = [None] * n  # row -> (machine, memo)
        self.woken = 0  # characters woken so far (for tests and benchmarks)

    def park(self, i: int, graph_character: Any, machine: Any, memo: Any, layer: Any, character: Any) -> None:
        """Row i := the machine's clocks and its chain's timed transitions; its objects switched."""
        if self._objects[i] is not None:
            return
        times = machine._times
        afters = memo.afters
        n = len(self.parked)
        if len(times) > self.times.shape[1]:
            self.times = np.hstack([self.times, np.zeros((n, len(times) - self.times.shape[1]))])
        if len(afters) > self.after.shape[1]:
            extra = len(afters) - self.after.shape[1]
            self.after = np.hstack([self.after, np.full((n, extra), math.inf)])
            self.after_depth = np.hstack([self.after_depth, np.zeros((n, extra), dtype=np.int64)])
            self.after[~self.parked, :] = math.inf
        self.time[i] = machine.time
        self.times[i, :len(times)] = times
        self.after[i, :] = math.inf
        self.after_depth[i, :] = 0
        for k, (depth, value) in enumerate(afters):
            self.after_depth[i, k], self.after[i, k] = depth, value
        objects = [(graph_character, True), (machine, True), (character, False)]
        if layer is not None:
            objects.append((layer, True))
        switched = []
        for obj, reads in objects:
            own = type(obj)
            _GET(obj, "__dict__")[_MARK] = (self, i)
            PLAIN_SET(obj, "__class__", parked_class(own, reads))
            switched.append((obj, own))
        self._objects[i] = tuple(switched)
        self._clocks[i] = (machine, memo)
        self.parked[i] = True

    def wake(self, i: int) -> None:
        """Row i back on its objects (classes restored, clocks written back); nothing if it is awake."""
        objects = self._objects[i]
        if objects is None:
            return
        self._objects[i] = None
        self.parked[i] = False
        for obj, own in objects:
            PLAIN_SET(obj, "__class__", own)
        for obj, _ in objects:
            obj.__dict__.pop(_MARK, None)
        machine, memo = self._clocks[i]
        self._clocks[i] = None
        t = float(self.time[i])
        machine.time = memo.time = t
        times = machine._times
        row = self.times[i]
        for k in range(len(times)):
            times[k] = float(row[k])
        self.woken += 1

    def wake_object(self, i: int, obj: Any) -> None:
        """Wake row i if `obj` is one of its parked objects (not a copy that carries its mark)."""
        objects = self._objects[i]
        if objects is not None and any(o is obj for o, _ in objects):
            self.wake(i)

    def wake_all(self) -> None:
        for i in np.flatnonzero(self.parked).tolist():
            self.wake(i)

    def advance(self, rows: np.ndarray, same: np.ndarray, dt: float) -> np.ndarray:
        """A frame for the parked `rows`: those whose inputs are last frame's (`same`, per crowd row) and
        whose chain has no timed transition crossing its threshold within dt (as `batch_tick._advanced`
        checks it) stay parked and have their clocks advanced by dt; the others are woken. Returns the rows
        that stayed."""
        stay = same[rows]
        if self.after.shape[1]:
            t = self.times[rows[:, None], self.after_depth[rows]]
            a = self.after[rows]
            stay &= ~((t < a) != (t + dt < a)).any(axis=1)
        for i in rows[~stay].tolist():
            self.wake(i)
        kept = rows[stay]
        self.time[kept] += dt
        self.times[kept] += dt
        return kept


__all__ = ["PLAIN_SET", "ParkedClocks", "parked_class"]
