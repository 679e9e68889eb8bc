"""The runtime gameplay state machine: inputs → variables → transitions → the active states' MatchPolicy.

One `tick(dt, inputs)`, in this documented order:

1. inputs are read into variables (unknown names and wrong types are GraphErrors; numbers are clamped
   to their range, vec2 scaled to `max_length`; damped variables follow their input with an exact
   halflife damper; a truthy trigger input arms the trigger);
2. the active states' times advance by `dt`; triggers older than their `expires` disarm;
3. transitions are tested level by level, **deepest active level first**, each level in **list order**;
   the first enabled one of a level fires, and testing goes on with the levels above the one whose
   states it changed. At most one transition fires per level and tick. A transition is enabled when
   its source is the level's active state (`"*"`: any, but never into the state already active), its
   trigger is armed, `after` seconds have passed in the source, its montage event arrived, and its
   guard holds (`time_in_state` = seconds in the source);
4. firing exits states deepest first (their `set_on_exit` writes, `state_exited` events), enters the
   target's path outermost first and then its `initial` chain (`set` writes, `state_entered` events,
   montage calls), and consumes the trigger;
5. the active leaf state (inheriting unset fields from its ancestors) gives the MatchPolicy, with
   `{enum}` placeholders of its tag query replaced by the variables' current values.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Mapping, NamedTuple, Sequence

from engine.core.errors import GraphError
from engine.core.spring import LN2
from engine.core.suggest import suggestion_hint
from engine.graph.compile import ROOT, CompiledGraph, CompiledTransition, MontageCall, VarSpec
from engine.graph.model import Blend

_EPS = 1e-5  # as engine.core.spring: keeps a zero halflife finite (an immediate snap)


class TickResult(NamedTuple):
    """What one tick produced: the policy to search with, events, the active path, what fired.

    (A NamedTuple: immutable and cheap to build once per tick.)
    """

    policy: Any
    events: tuple[dict, ...]
    active: tuple[str, ...]
    fired: tuple[str, ...]
    montage_calls: tuple[MontageCall, ...]
    blend: Blend | None


def make_policy(tags: str | None, settings: dict[str, Any], interrupt: str, source: str) -> Any:
    """The search layer's MatchPolicy for a state (kept in one place: the graph → search hand-over)."""
    from engine.search.policy import MatchPolicy
    from engine.search.settings import SearchSettings

    return MatchPolicy(tags=tags, settings=SearchSettings(**settings), interrupt=interrupt, source=source)


def _damp(x: float, goal: float, halflife: float, dt: float) -> float:
    return x + (goal - x) * (1.0 - math.exp(-LN2 * dt / (halflife + _EPS)))


class StateMachine:
    """Runs a CompiledGraph. Deterministic: same graph and input sequence → same states and policies."""

    def __init__(self, graph: CompiledGraph) -> None:
        self.graph = graph
        self._specs = graph.variables
        self._damped = tuple(s for s in graph.variables.values() if s.damping is not None)
        self._expiring = tuple(s for s in graph.variables.values() if s.type == "trigger" and s.expires is not None)
        self._policies: dict[tuple, Any] = graph.policy_cache  # shared: see CompiledGraph.policy_cache
        # Per-frame fast paths (the same results as the general code they stand in front of): each input
        # name's spec and coercer, and per (level, active child) the transitions whose source it can be.
        self._coercers: dict[str, tuple[VarSpec, Any]] = {}
        self._candidates: dict[tuple[int, int], tuple[CompiledTransition, ...]] = {}
        self._last_policy: tuple[Any, str | None, Any] = (None, None, None)  # (state, interrupt, its policy)
        self.reset()

    # -- copies and pickles --------------------------------------------------------------------------
    # A copy has its own variables, clocks and active states; it shares the compiled graph and its policy
    # cache (as a second machine on the graph would), and makes its input coercers (closures over the
    # machine, which do not pickle) again for the same names.
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()  # (the keys kept in their order: restored in place)
        state["_specs"] = state["_policies"] = None  # the graph's own, set again from it
        state["_coercers"] = tuple((name, spec) for name, (spec, _) in self._coercers.items())
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._specs = self.graph.variables
        self._policies = self.graph.policy_cache
        self._coercers = {name: (spec, self._fast_coercer(spec)) for name, spec in state["_coercers"]}

    def __copy__(self) -> "StateMachine":
        made = object.__new__(type(self))  # shallow: every attribute shared (no state round trip)
        made.__dict__.update(self.__dict__)
        return made

    def __deepcopy__(self, memo: dict) -> "StateMachine":
        import copy

        graph = self.graph
        memo[id(graph)] = graph  # shared, with every policy (and its search plan) it holds
        for policy in graph.policy_cache.values():
            memo[id(policy)] = policy
        made = object.__new__(type(self))
        memo[id(self)] = made
        made.__setstate__(copy.deepcopy(self.__getstate__(), memo))
        return made

    # -- state -------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the defaults and the initial chain (its `state_entered` events come with the next tick)."""
        self.time = 0.0
        self.values: dict[str, Any] = {name: spec.default for name, spec in self._specs.items()}
        self._targets: dict[str, Any] = {s.name: s.default for s in self._damped}
        self._armed_at: dict[str, float] = {}
        self._montage_flags: set[tuple[int, str]] = set()
        self._active: list[int] = []
        self._times: list[float] = []
        self._pending: list[dict] = []
        self._calls: list[MontageCall] = []
        self._blend: Blend | None = None
        self._interrupt: str | None = None
        self._active_names: tuple[str, ...] | None = None
        self._enter(0, self.graph.initial_chain(self.graph.initial), None)

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the active states, outermost first."""
        if self._active_names is None:
            self._active_names = tuple(self.graph.states[i].name for i in self._active)
        return self._active_names

    @property
    def state(self) -> str:
        """The active leaf state's name."""
        return self.graph.states[self._active[-1]].name

    def time_in_state(self, name: str | None = None) -> float:
        """Seconds since `name` (default: the leaf) was entered; it must be active."""
        if name is None:
            return self._times[-1]
        for i, s in enumerate(self._active):
            if self.graph.states[s].name == name:
                return self._times[i]
        raise GraphError(f"state {name!r} is not active", hint=f"active states: {', '.join(self.active)}")

    # -- inputs ------------------------------------------------------------------------------------
    def set_variable(self, name: str, value: Any) -> None:
        """Write a variable now, as an input would (damped ones jump there)."""
        spec = self._spec(name)
        value = self._coerce(spec, value)
        if spec.type == "trigger":
            self._arm(name, value)
            return
        self.values[name] = value
        if spec.damping is not None:
            self._targets[name] = value

    def fire(self, trigger: str) -> None:
        """Arm a trigger (as the input `{trigger: True}` would)."""
        self.set_variable(trigger, True)

    def montage_event(self, event: str, montage: str | None = None) -> None:
        """Tell the machine a montage began blending out (`blending_out`) or ended (`ended`).

        Marks every active montage state playing `montage` (any, when None) so its `on_montage`
        transitions can fire at the next tick.
        """
        if event not in ("blending_out", "ended"):
            raise GraphError(f"unknown montage event {event!r}", hint="use 'blending_out' or 'ended'")
        for s in self._active:
            state = self.graph.states[s]
            if state.montage is not None and (montage is None or state.montage == montage):
                self._montage_flags.add((s, event))
                if event == "ended":
                    self._montage_flags.add((s, "blending_out"))

    def notify(self, name: str, *, end: bool = False) -> None:
        """A montage notify (or a notify state's begin; `end=True`: its end) arrived: run the `on_notify`
        (`on_notify_end`) writes of the active states, innermost first, then the graph's own."""
        for s in reversed(self._active):
            table = self.graph.states[s].notify_end if end else self.graph.states[s].notify
            for var, value in table.get(name, ()):
                self._write(var, value)
        for var, value in (self.graph.notify_end if end else self.graph.notify).get(name, ()):
            self._write(var, value)

    def restore(self, state: str | None, values: Mapping[str, Any]) -> None:
        """Take over another machine's situation (a hot reload): `values` of variables this graph declares
        (written as inputs; values that no longer fit are left at their defaults) and, when `state` is one
        of this graph's states and no state of its chain plays a montage, that state's chain as the
        active states (entered without their `set:` writes, times in state from 0). Otherwise the
        machine stays in its initial states."""
        for name, value in values.items():
            if name in self._specs:
                try:
                    self.set_variable(name, value)
                except GraphError:
                    pass
        index = self.graph.index.get(state) if state is not None else None
        if index is None:
            return
        chain = list(self.graph.states[index].path) + self.graph.initial_chain(index)[1:]
        if any(self.graph.states[i].montages for i in chain):
            return
        self._active = chain
        self._times = [0.0] * len(chain)
        self._active_names = None
        self._montage_flags = set()
        self._calls = []
        self._pending = [{"type": "state_entered", "state": self.graph.states[i].name, "transition": "reload"}
                         for i in chain]

    def curves(self, values: Mapping[str, float]) -> None:
        """Montage curve values of the last tick: write each into its `on_curve` variable."""
        for curve, var in self.graph.on_curve.items():
            value = values.get(curve)
            if value is not None:
                self._write(var, float(value))

    def _spec(self, name: str) -> VarSpec:
        spec = self._specs.get(name)
        if spec is None:
            raise GraphError(f"unknown input {name!r} for graph {self.graph.name!r}",
                             hint=suggestion_hint(name, self._specs, what="variables"))
        return spec

    def _coerce(self, spec: VarSpec, value: Any) -> Any:
        kind = spec.type
        if kind == "float" and type(value) is float and value == value and abs(value) != math.inf:
            return value if spec.lo is None else min(max(value, spec.lo), spec.hi)
        if kind in ("bool", "trigger"):
            if isinstance(value, bool) or type(value).__name__ == "bool_":
                return bool(value)
        elif kind == "enum":
            if isinstance(value, str) and value in spec.values:
                return value
            if isinstance(value, str):
                raise GraphError(f"{value!r} is not a value of enum {spec.name!r}",
                                 hint=suggestion_hint(value, spec.values, what="values"))
        elif kind in ("float", "int"):
            if isinstance(value, numbers.Real) and not isinstance(value, bool) and type(value).__name__ != "bool_":
                try:
                    as_float = float(value)
                except OverflowError:  # an int beyond float range
                    raise GraphError(f"input {spec.name!r} is out of range, got {str(value)[:40]}") from None
                if kind == "int" and not as_float.is_integer():
                    raise GraphError(f"input {spec.name!r} is an int variable, got {value!r}", hint="pass a whole number")
                x = as_float if kind == "float" else int(value)
                if not math.isfinite(x):
                    raise GraphError(f"input {spec.name!r} must be finite, got {value!r}")
                if spec.lo is not None:
                    x = min(max(x, spec.lo), spec.hi)
                return x
        elif kind == "vec2":
            try:
                x, y = value
                x, y = float(x), float(y)
            except (TypeError, ValueError, OverflowError):
                raise GraphError(f"input {spec.name!r} is a vec2 variable; pass (x, y), got {str(value)[:60]}") from None
            if not (math.isfinite(x) and math.isfinite(y)):
                raise GraphError(f"input {spec.name!r} must be finite, got {value!r}")
            if spec.max_length is not None:
                n = math.hypot(x, y)
                if n > spec.max_length:
                    x, y = x * spec.max_length / n, y * spec.max_length / n
            return (x, y)
        raise GraphError(f"input {spec.name!r} is a {kind} variable, got {type(value).__name__} {value!r}")

    def _arm(self, name: str, on: bool) -> None:
        if on:
            self._armed_at[name] = self.time
            self.values[name] = True
        else:
            self._armed_at.pop(name, None)
            self.values[name] = False

    def _write(self, name: str, value: Any) -> None:
        spec = self._specs[name]
        if spec.type == "trigger":
            self._arm(name, bool(value))
            return
        if spec.lo is not None:
            value = min(max(value, spec.lo), spec.hi)
        self.values[name] = value
        if spec.damping is not None:
            self._targets[name] = value

    # -- the tick ----------------------------------------------------------------------------------
    def tick(self, dt: float, inputs: Mapping[str, Any] | None = None) -> TickResult:
        """Advance by `dt` seconds with this frame's inputs (see the module docstring for the order)."""
        if not ((type(dt) is float or isinstance(dt, numbers.Real)) and math.isfinite(dt) and dt >= 0.0):
            raise GraphError(f"dt must be a finite number of seconds >= 0, got {dt!r}")
        self.time += dt
        values = self.values
        if inputs:
            coercers = self._coercers
            for name, raw in inputs.items():
                found = coercers.get(name)
                if found is None:
                    spec = self._spec(name)
                    found = coercers[name] = (spec, self._fast_coercer(spec))
                spec, coerce = found
                value = coerce(raw)
                if spec.type == "trigger":
                    if value:
                        self._arm(name, True)
                elif spec.damping is not None:
                    self._targets[name] = value
                else:
                    values[name] = value
        for spec in self._damped:
            goal = self._targets[spec.name]
            if spec.type == "vec2":
                x, y = values[spec.name]
                values[spec.name] = (_damp(x, goal[0], spec.damping, dt), _damp(y, goal[1], spec.damping, dt))
            else:
                values[spec.name] = _damp(values[spec.name], goal, spec.damping, dt)
                if spec.type == "int":
                    values[spec.name] = int(round(values[spec.name]))
        if self._armed_at:  # no trigger armed: none can expire
            for spec in self._expiring:
                armed = self._armed_at.get(spec.name)
                if armed is not None and self.time - armed > spec.expires:
                    self._arm(spec.name, False)
        times = self._times
        for i in range(len(times)):
            times[i] += dt
        fired: list[str] = []
        self._blend = None
        self._interrupt = None
        i = len(self._active) - 1
        candidates = self._candidates
        while i >= 0:
            active = self._active
            child = active[i]
            level = active[i - 1] if i > 0 else ROOT
            chosen = None
            found = candidates.get((level, child))
            if found is None:
                found = candidates[(level, child)] = self._transitions_from(level, child)
            for t in found:
                if t.trigger is not None and not values[t.trigger]:
                    continue
                if t.after and times[i] < t.after:
                    continue
                if t.on_montage is not None and (child, t.on_montage) not in self._montage_flags:
                    continue
                if t.guard is not None:
                    values["time_in_state"] = times[i]
                    if not t.guard(values):
                        continue
                chosen = t
                break
            if chosen is None:
                i -= 1
                continue
            i = self._fire(chosen, i) - 1
            fired.append(chosen.label)
        values.pop("time_in_state", None)
        events = calls = ()
        if self._pending:
            events, self._pending = tuple(self._pending), []
        if self._calls:
            calls, self._calls = tuple(self._calls), []
        return TickResult(self.policy(), events, self.active, tuple(fired), calls, self._blend)

    def _transitions_from(self, level: int, child: int) -> tuple[CompiledTransition, ...]:
        """The transitions of `level`, in list order, that can fire while `child` is its active state:
        from it, or from "*" into another state."""
        return tuple(t for t in self.graph.levels.get(level, ())
                     if (t.to != child if t.sources is None else child in t.sources))

    def _fast_coercer(self, spec: VarSpec) -> Any:
        """`_coerce(spec, value)` for one variable, with the per-frame common case (a finite float for a
        float, a bool for a bool or trigger, a pair of finite floats for a vec2, one of the values for
        an enum) answered before the general code, which takes everything else."""
        slow = self._coerce
        kind, lo, hi = spec.type, spec.lo, spec.hi
        if kind == "float":
            def coerce(value: Any) -> Any:
                if type(value) is float and value == value and abs(value) != math.inf:
                    return value if lo is None else min(max(value, lo), hi)
                return slow(spec, value)
        elif kind in ("bool", "trigger"):
            def coerce(value: Any) -> Any:
                return value if type(value) is bool else slow(spec, value)
        elif kind == "enum":
            allowed = frozenset(spec.values)

            def coerce(value: Any) -> Any:
                return value if type(value) is str and value in allowed else slow(spec, value)
        elif kind == "vec2":
            top = spec.max_length

            def coerce(value: Any) -> Any:
                if type(value) is tuple and len(value) == 2:
                    x, y = value
                    if type(x) is float and type(y) is float and math.isfinite(x) and math.isfinite(y):
                        if top is not None:
                            n = math.hypot(x, y)
                            if n > top:
                                x, y = x * top / n, y * top / n
                        return (x, y)
                return slow(spec, value)
        else:
            def coerce(value: Any) -> Any:
                return slow(spec, value)
        return coerce

    def _fire(self, t: CompiledTransition, depth: int) -> int:
        """Fire `t` whose source is active at `depth`; returns the depth of the first state it changed."""
        target = self.graph.states[t.to]
        path = list(target.path)
        keep = 0
        while keep < depth and keep < len(path) - 1 and self._active[keep] == path[keep]:
            keep += 1
        for k in range(len(self._active) - 1, keep - 1, -1):
            state = self.graph.states[self._active[k]]
            for name, value in state.exit:
                self._write(name, value)
            self._montage_flags = {f for f in self._montage_flags if f[0] != state.index}
            self._pending.append({"type": "state_exited", "state": state.name, "transition": t.label,
                                  "time_in_state": self._times[k]})
        del self._active[keep:]
        del self._times[keep:]
        self._active_names = None
        if t.trigger is not None:
            self._arm(t.trigger, False)
        chain = path[keep:] + self.graph.initial_chain(t.to)[1:]
        self._enter(keep, chain, t)
        if t.blend is not None:
            self._blend = t.blend
        if t.interrupt is not None:
            self._interrupt = t.interrupt
        return keep

    def _enter(self, depth: int, chain: list[int], t: CompiledTransition | None) -> None:
        for index in chain:
            state = self.graph.states[index]
            self._active.append(index)
            self._times.append(0.0)
            for name, value in state.entry:
                self._write(name, value)
            event = {"type": "state_entered", "state": state.name, "transition": t.label if t else None}
            if state.tags:
                event["tags"] = list(state.tags)
            self._pending.append(event)
            self._calls.extend(state.montages)

    # -- policy ------------------------------------------------------------------------------------
    def policy(self) -> Any:
        """The MatchPolicy of the active leaf state, with `{enum}` placeholders filled in (cached)."""
        state = self.graph.states[self._active[-1]]
        enums = state.match_enums
        if not enums:  # the usual state: its policy depends on the state and the interrupt only
            last = self._last_policy
            if last[0] is state and last[1] == self._interrupt:
                return last[2]
            found = _state_policy(self._policies, state, self._interrupt, ())
            self._last_policy = (state, self._interrupt, found)
            return found
        return _state_policy(self._policies, state, self._interrupt, tuple([self.values[e] for e in enums]))


def fill_match(state: Any, enum_values: Sequence[str]) -> str | None:
    """`state.match` with its `{enum}` placeholders set to `enum_values` (in `state.match_enums` order)."""
    tags = state.match
    if tags is not None:
        for e, value in zip(state.match_enums, enum_values):
            tags = tags.replace("{" + e + "}", value)
    return tags


def _state_policy(cache: dict, state: Any, interrupt: str | None, enum_values: tuple) -> Any:
    """The policy of `state` under a transition's `interrupt` override (None: the state's own) with its
    `{enum}` placeholders set to `enum_values`, made once per graph and kept in `cache`."""
    key = (state.index, interrupt) + tuple(enum_values)
    found = cache.get(key)
    if found is None:
        tags = fill_match(state, enum_values)
        found = make_policy(tags, state.settings, interrupt or state.interrupt, state.name)
        cache[key] = found
    return found


def all_policies(graph: CompiledGraph) -> list[Any]:
    """Every MatchPolicy a machine running `graph` can produce (each state under its own interrupt and
    every transition's override, with every value of its `{enum}` placeholders), made now and shared
    by the graph's machines; used to prepare the search plans at load."""
    import itertools

    interrupts = [None] + sorted({t.interrupt for ts in graph.levels.values() for t in ts if t.interrupt is not None})
    out: list[Any] = []
    for state in graph.states:
        choices = [graph.variables[e].values for e in state.match_enums]
        for interrupt in interrupts:
            for values in itertools.product(*choices):
                out.append(_state_policy(graph.policy_cache, state, interrupt, values))
    return out


__all__ = ["StateMachine", "TickResult", "all_policies", "fill_match", "make_policy"]
