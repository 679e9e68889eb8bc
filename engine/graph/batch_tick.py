"""Quiet ticks: a machine's tick that provably only advances its clocks, done without evaluating guards.

Most frames of a crowd character change nothing in its state machine: the same stick and gait as last
frame, no trigger armed, no montage event, nothing fired last tick. Then `StateMachine.tick` would test
the same transitions on the same variable values and find (again) that none fires; the only effects are
its clocks (`time`, each active state's time) and the inputs written (equal values). `QuietTicks.tick`
recognises that case from what the last tick left (`Memo`) and does just those effects, returning the
last `TickResult` (immutable, equal to the one the full tick would build); any other tick runs
`StateMachine.tick` itself and is remembered. Same states, events, policies and variable values as
ticking each machine on its own (`tests/graph/test_batch_tick.py`).

A tick is quiet when all of these hold:
- the last tick (on this memo) fired nothing, emitted no events, montage calls or blend;
- nothing happened to the machine since: no other tick (its clock is where the last left it), its
  variable values equal those the last tick left, no events or montage calls are pending (a `restore`),
  no montage flag is set, the active chain is the same;
- the graph has no damped variables, no trigger is armed (none can expire), no input is a trigger;
- the inputs equal the last tick's (so their coerced values do);
- no transition that can fire from the active chain reads `time_in_state`, and none with `after`
  crosses its threshold this tick (blocked before and after, or open before and after).
"""

from __future__ import annotations

import math
from typing import Any

from engine.graph.compile import ROOT
from engine.graph.machine import StateMachine, TickResult


def _bits_equal(raw: Any, old: Any) -> bool:
    """Whether `raw`, equal to `old`, has its bits too (so coercing it gives what coercing `old` gave): the
    same object, two strings or bools, two floats or pairs of floats of the same signs (equal floats of
    the same sign have the same bits; NaN is never equal). Other types: False (coerced again)."""
    if raw is old:
        return True
    kind = type(raw)
    if kind is not type(old):
        return False
    if kind is str or kind is bool:
        return True
    if kind is float:
        return math.copysign(1.0, raw) == math.copysign(1.0, old)
    if kind is tuple and len(raw) == 2:
        x, y = raw
        a, b = old
        return (type(x) is float and type(y) is float and type(a) is float and type(b) is float
                and math.copysign(1.0, x) == math.copysign(1.0, a) and math.copysign(1.0, y) == math.copysign(1.0, b))
    return False


def _immutable(raw: Any) -> bool:
    """A string, bool, float or pair of floats (what `_bits_equal` may later match)."""
    kind = type(raw)
    return kind is str or kind is bool or kind is float or (
        kind is tuple and len(raw) == 2 and type(raw[0]) is float and type(raw[1]) is float)



class Memo:
    """What one machine's last full or quiet tick left: its inputs, the variable values after it, the
    active chain, the result, and whether the chain's transitions allow a quiet tick at all. (`values`
    holds the machine's value objects; a quiet tick that writes an input's value writes it here too, with
    the input it came from in `inputs`.)"""

    __slots__ = ("inputs", "values", "time", "active", "result", "afters", "recoerce")

    def __init__(self, inputs: dict, values: dict, time: float, active: list, result: TickResult,
                 afters: tuple | None) -> None:
        self.inputs = inputs
        self.values = values
        self.time = time  # the machine's clock after the tick (another tick since would have moved it)
        self.active = active
        self.result = result
        self.afters = afters  # ((depth, after), ...) of the chain's timed transitions; None: never quiet
        self.recoerce: frozenset | set = frozenset()  # inputs a quiet tick always coerces again


class QuietTicks:
    """Ticks the machines of one graph, each quiet tick cheaply (see the module docstring)."""

    def __init__(self) -> None:
        self._chains: dict[tuple[int, ...], tuple | None] = {}  # active chain -> its `Memo.afters`
        self.quiet = 0  # quiet ticks so far (for tests and benchmarks)

    def tick(self, machine: StateMachine, memo: Memo | None, dt: float, inputs: dict) -> tuple[TickResult, Memo]:
        """`machine.tick(dt, inputs)`, quietly when it can be (`inputs`: the machine's own, a fresh dict
        the memo may keep); returns the result and the memo for the next tick."""
        if memo is not None and type(dt) is float and 0.0 <= dt < math.inf:
            result = self.quiet_tick(machine, memo, dt, inputs)
            if result is not None:
                memo.inputs = inputs
                return result, memo
        result = machine.tick(dt, inputs)
        return result, self._remember(machine, inputs, result)

    def full_tick(self, machine: StateMachine, memo: Memo | None, dt: float, inputs: dict) -> tuple[TickResult, Memo]:
        """`machine.tick(dt, inputs)` and the memo it leaves, for a caller whose `quiet_tick` just declined
        this tick (so it is not tried again)."""
        result = machine.tick(dt, inputs)
        return result, self._remember(machine, inputs, result)

    def steady_tick(self, machine: StateMachine, memo: Memo, dt: float, inputs: Any) -> bool:
        """A quiet tick whose inputs all have the memo's bits (so none is coerced again: the machine's values
        stay the very objects they are): does its effects and returns True; else False, having changed
        nothing (`quiet_tick` may still find the tick quiet). The same effects as `quiet_tick` at the cost
        of a few comparisons; `inputs` is only read; `dt` a float in [0, inf) (the caller checked)."""
        if not _untouched(machine, memo):
            return False
        before, values, kept = memo.inputs, machine.values, memo.values
        try:
            if inputs != before or values != kept:
                return False
        except Exception:  # an input that does not compare (an array): the full tick decides
            return False
        for name, raw in inputs.items():
            old = before[name]
            if values[name] is not kept[name]:
                return False
            if raw is old:
                continue
            # (The common case inline: a fresh pair of equal nonzero floats, a game's stick, has the bits.)
            if type(raw) is tuple and type(old) is tuple and len(raw) == 2:
                x, y = raw
                a, b = old
                if type(x) is float and type(y) is float and type(a) is float and type(b) is float \
                        and x != 0.0 and y != 0.0:
                    continue
            if not _bits_equal(raw, old):
                return False
        if not _advanced(machine, memo, dt):
            return False
        self.quiet += 1
        return True

    def steady_ticks(self, machines: list, memos: list, rows: list, dt: float) -> list:
        """`steady_tick` for machines[k] with memos[k] (rows[k] names them) whose caller knows each one's inputs to
        have the bits and names of its memo's (a crowd compares them for all its characters at once):
        only the machine's own conditions are checked here — no other tick since, nothing pending or armed,
        the same chain, variable values the memo's (its inputs' the very objects) and no timed
        transition crossing its threshold. Does the steady ones' effects; returns the rows that were not
        steady (changed nothing there: the caller ticks them in full)."""
        declined = []
        quiet = 0
        for i, machine, memo in zip(rows, machines, memos):
            if not _untouched(machine, memo):
                declined.append(i)
                continue
            values, kept = machine.values, memo.values
            try:
                if values != kept:
                    declined.append(i)
                    continue
            except Exception:  # a value that does not compare (an array): the full tick decides
                declined.append(i)
                continue
            for name in memo.inputs:
                if values[name] is not kept[name]:
                    break
            else:
                if _advanced(machine, memo, dt):
                    quiet += 1
                    continue
            declined.append(i)
        self.quiet += quiet
        return declined

    def quiet_tick(self, machine: StateMachine, memo: Memo, dt: float, inputs: Any) -> TickResult | None:
        """The quiet tick alone: when this tick is quiet (see the module docstring), does its effects and
        returns the memo's result (the memo keeps its own equal inputs: `inputs` is only read, so a caller
        may pass a mapping it goes on to reuse); else None, having changed nothing. `dt`: a float in
        [0, inf) (the caller checked)."""
        if memo.afters is None or machine._pending or machine._calls or machine._armed_at \
                or machine._montage_flags or machine.time != memo.time or machine._active != memo.active:
            return None
        try:
            same = inputs == memo.inputs and machine.values == memo.values
        except Exception:  # an input that does not compare (an array): the full tick decides
            return None
        if not same:
            return None
        times = machine._times
        for depth, after in memo.afters:
            if (times[depth] < after) != (times[depth] + dt < after):
                return None
        # The effects of a tick that fires nothing, in `tick`'s order: the clock, the inputs written (as
        # `tick` writes them: equal values, exceptions alike), the states' times.
        machine.time += dt
        # An input is coerced again unless the held value is the one coerced from the memo's input (the
        # same object as the memo's) and this input has that input's bits: then the coercion gives it again.
        values, coercers, before, kept = machine.values, machine._coercers, memo.inputs, memo.values
        for name, raw in inputs.items():
            if values[name] is kept[name] and _bits_equal(raw, before[name]) and name not in memo.recoerce:
                continue
            value = values[name] = kept[name] = coercers[name][1](raw)
            if _immutable(raw):
                before[name] = raw
            else:  # (an input that may change in place: coerced again at every quiet tick of this memo)
                memo.recoerce = memo.recoerce | {name}
        for i in range(len(times)):
            times[i] += dt
        machine._blend = None
        machine._interrupt = None
        memo.time = machine.time
        self.quiet += 1
        return memo.result

    def _remember(self, machine: StateMachine, inputs: dict, result: TickResult) -> Memo:
        quiet = (not result.fired and not result.events and not result.montage_calls and result.blend is None
                 and not machine._damped
                 and all(name in machine._coercers and machine._coercers[name][0].type != "trigger"
                         for name in inputs))
        afters = self._afters(machine) if quiet else None
        return Memo(inputs, dict(machine.values), machine.time, list(machine._active), result, afters)

    def _afters(self, machine: StateMachine) -> tuple | None:
        """The active chain's timed transitions as (depth, after), or None when one reads `time_in_state`
        (cached per chain; the tick just run filled the machine's candidate lists of this chain)."""
        key = tuple(machine._active)
        if key in self._chains:
            return self._chains[key]
        out: list[tuple[int, float]] | None = []
        for depth, child in enumerate(key):
            level = key[depth - 1] if depth > 0 else ROOT
            candidates = machine._candidates.get((level, child))
            if candidates is None:
                candidates = machine._transitions_from(level, child)
            if any(t.reads_time for t in candidates):
                out = None
                break
            out.extend((depth, t.after) for t in candidates if t.after)
        found = self._chains[key] = None if out is None else tuple(out)
        return found


def _untouched(machine: StateMachine, memo: Memo) -> bool:
    """Whether nothing but its own quiet ticks touched the machine since the memo (no other tick, nothing
    pending, called or armed, no montage flag, the same active chain): a steady tick's own conditions."""
    return not (memo.afters is None or memo.recoerce or machine.time != memo.time or machine._pending
                or machine._calls or machine._armed_at or machine._montage_flags or machine._active != memo.active)


def _advanced(machine: StateMachine, memo: Memo, dt: float) -> bool:
    """A steady tick's effects (the clocks on by dt, no blend or interrupt left) unless a timed transition
    crosses its threshold within dt; whether it did them."""
    times = machine._times
    for depth, after in memo.afters:
        if (times[depth] < after) != (times[depth] + dt < after):
            return False
    machine.time = memo.time = machine.time + dt
    for k in range(len(times)):
        times[k] += dt
    machine._blend = None
    machine._interrupt = None
    return True


__all__ = ["Memo", "QuietTicks"]
