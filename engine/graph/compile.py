"""Compile a validated graph into flat, index-based tables the state machine runs on.

States are numbered in declaration order (depth first); each level (the top, or a state with nested
states) keeps its transitions in priority order; guards are compiled closures (a
pickled transition compiles its guard again from its text); the search settings,
channel weights and tag-query template of every state are merged from its ancestors once, here.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable

from engine.core.diagnostics import Diagnostic, render_text, sort_diagnostics
from engine.core.errors import GraphError
from engine.graph.model import Blend, EnumVariable, FloatVariable, IntVariable, MontageState, TriggerVariable, \
    Vec2Variable
from engine.graph.guard import VarInfo, check_guard
from engine.graph.validate import GraphReport, _INTERP, validate_graph

ROOT = -1
"""Level index of the top level."""

_SETTING_FIELDS = ("continuing_pose_bias", "selection_threshold", "jump_threshold_s", "reselect_history_s",
                   "range_end_margin_s", "jump_margin", "min_segment_s", "hold_direction_deg",
                   "hold_winner_deg", "hold_tracking_m", "hold_heading_deg", "truncated_future_cost")


@dataclass(frozen=True)
class VarSpec:
    """A variable as the machine needs it."""

    name: str
    type: str
    default: Any
    lo: float | None = None
    hi: float | None = None
    damping: float | None = None
    max_length: float | None = None
    values: tuple[str, ...] = ()
    expires: float | None = None


@dataclass(frozen=True)
class MontageCall:
    """A montage a state starts on entry (`kind: montage` or `play:`)."""

    montage: str
    slot: str | None
    section: str | None
    rate: float | None
    state: str


@dataclass(frozen=True)
class CompiledState:
    """One state: tree links, entry/exit writes and its (inherited) policy ingredients."""

    index: int
    name: str
    parent: int
    depth: int
    children: tuple[int, ...]
    initial: int
    kind: str
    match: str | None
    match_enums: tuple[str, ...]
    settings: dict[str, Any]
    interrupt: str
    entry: tuple[tuple[str, Any], ...]
    exit: tuple[tuple[str, Any], ...]
    montages: tuple[MontageCall, ...]
    montage: str | None
    tags: tuple[str, ...]
    notify: dict[str, tuple[tuple[str, Any], ...]]
    notify_end: dict[str, tuple[tuple[str, Any], ...]]
    path: tuple[int, ...]  # indices from the top-level ancestor down to this state


@dataclass(frozen=True)
class CompiledTransition:
    """One transition, ready to test: sources (None for "*"), target, conditions, overrides."""

    order: int
    label: str
    level: int
    sources: frozenset[int] | None
    to: int
    guard: Callable[[dict], bool] | None
    trigger: str | None
    after: float
    on_montage: str | None
    blend: Blend | None
    interrupt: str | None
    reads_time: bool = False  # whether its guard reads `time_in_state` (else a function of the variables only)
    # The guard's source (`when:`) and the variables it was checked against: a pickled transition carries
    # these and compiles its guard again (the compiled closures do not pickle; engine.graph.guard).
    when: Any = field(default=None, compare=False, repr=False)
    guard_variables: tuple[VarInfo, ...] = field(default=(), compare=False, repr=False)

    def __reduce__(self) -> tuple:
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "guard"}
        return _unpickled_transition, (values, self.guard is not None)

    def __deepcopy__(self, memo: dict) -> "CompiledTransition":
        return self  # immutable (its guard a pure function of the variables): copies share it


def _unpickled_transition(values: dict[str, Any], guarded: bool) -> CompiledTransition:
    """A transition back from its pickle: the guard compiled again from its source."""
    guard = None
    if guarded:
        check = check_guard(values["when"], {v.name: v for v in values["guard_variables"]})
        if check.fn is None:  # the same text and variables checked fine when the graph was compiled
            raise GraphError(f"transition {values['label']!r}: its guard no longer compiles after unpickling",
                             hint="unpickle with the statematch version that pickled it")
        guard = check.fn
    return CompiledTransition(guard=guard, **values)


@dataclass(frozen=True)
class CompiledGraph:
    """A graph ready to run: variables, states, transitions by level, the initial chain."""

    name: str
    file: str
    database: str | None
    variables: dict[str, VarSpec]
    states: tuple[CompiledState, ...]
    levels: dict[int, tuple[CompiledTransition, ...]]
    initial: int
    index: dict[str, int] = field(default_factory=dict)
    diagnostics: tuple[Diagnostic, ...] = ()
    notify: dict[str, tuple[tuple[str, Any], ...]] = field(default_factory=dict)
    notify_end: dict[str, tuple[tuple[str, Any], ...]] = field(default_factory=dict)
    montages: dict[str, Any] = field(default_factory=dict)  # name -> engine.montage.model.MontageSpec
    slots: dict[str, Any] = field(default_factory=dict)  # name -> engine.montage.model.SlotSpec
    on_curve: dict[str, str] = field(default_factory=dict)  # montage curve name -> float variable
    # MatchPolicy objects shared by every machine running this graph (engine.graph.machine fills it): one
    # policy object per state key means one cached search plan per state, prepared once at load.
    policy_cache: dict = field(default_factory=dict, compare=False, repr=False)

    def state(self, name: str) -> CompiledState:
        return self.states[self.index[name]]

    def initial_chain(self, index: int) -> list[int]:
        """`index` then its initial child, that one's… (the states entering `index` activates)."""
        chain = [index]
        while self.states[chain[-1]].children:
            chain.append(self.states[chain[-1]].initial)
        return chain


def _var_spec(name: str, var: Any) -> VarSpec:
    if isinstance(var, (FloatVariable, IntVariable)):
        lo, hi = (var.range if var.range is not None else (None, None))
        default = var.default
        if lo is not None:
            default = min(max(default, lo), hi)
        return VarSpec(name, var.type, float(default) if var.type == "float" else int(default), lo, hi,
                       getattr(var, "damping", None))
    if isinstance(var, EnumVariable):
        return VarSpec(name, "enum", var.default if var.default is not None else var.values[0],
                       values=tuple(var.values))
    if isinstance(var, TriggerVariable):
        return VarSpec(name, "trigger", False, expires=var.expires)
    if isinstance(var, Vec2Variable):
        return VarSpec(name, "vec2", (float(var.default[0]), float(var.default[1])), damping=var.damping,
                       max_length=var.max_length)
    return VarSpec(name, "bool", bool(var.default))


def compile_report(report: GraphReport) -> CompiledGraph:
    """Compile a report without errors (GraphError listing the diagnostics otherwise)."""
    if not report.ok or report.graph is None or report.index is None:
        raise graph_error(report)
    graph, index = report.graph, report.index
    variables = {name: _var_spec(name, var) for name, var in graph.variables.items()}
    names = list(index.states)
    number = {name: i for i, name in enumerate(names)}
    states: list[CompiledState] = []
    for i, name in enumerate(names):
        info = index.states[name]
        chain = index.ancestors(name)[::-1] + [name]
        models = [index.states[n].model for n in chain]
        match = next((m.match for m in reversed(models) if m.match is not None), None)
        settings: dict[str, Any] = {}
        weights: dict[str, float] = {}
        favour: dict[str, float] = {}
        for m in models:
            for f in _SETTING_FIELDS:
                value = getattr(m.search, f)
                if value is not None:
                    settings[f] = value
            favour.update(m.search.favour_tags or {})
            weights.update(m.weights)
        settings["favour_tags"] = favour
        settings["channel_weights"] = weights
        interrupt = next((m.interrupt for m in reversed(models) if m.interrupt is not None), "on_subset_change")
        model = info.model
        calls = []
        if isinstance(model, MontageState):
            calls.append(MontageCall(model.montage, model.slot, model.section, model.rate, name))
        calls.extend(MontageCall(p.montage, p.slot, p.section, p.rate, name) for p in model.play)
        initial = getattr(model, "initial", None)
        states.append(CompiledState(
            index=i, name=name,
            parent=number[info.parent] if info.parent is not None else ROOT,
            depth=info.depth,
            children=tuple(number[c] for c in info.children),
            initial=number[initial] if initial in number and info.children else -1,
            kind=model.kind, match=match,
            match_enums=tuple(dict.fromkeys(_INTERP.findall(match or ""))),
            settings=settings, interrupt=interrupt,
            entry=tuple((k, _value(variables[k], v)) for k, v in model.set.items()),
            exit=tuple((k, _value(variables[k], v)) for k, v in model.set_on_exit.items()),
            montages=tuple(calls),
            montage=model.montage if isinstance(model, MontageState) else None,
            tags=tuple(model.tags),
            notify=_actions(variables, model.on_notify),
            notify_end=_actions(variables, model.on_notify_end),
            path=tuple(number[n] for n in chain),
        ))
    levels: dict[int, list[CompiledTransition]] = {}
    for t in sorted(index.transitions, key=lambda t: t.order):
        if not t.viable:
            continue
        level = number[t.level] if t.level is not None else ROOT
        guard = None if t.guard.truth is True else t.guard.fn
        levels.setdefault(level, []).append(CompiledTransition(
            order=t.order, label=t.label, level=level,
            sources=None if t.any_state else frozenset(number[s] for s in t.sources),
            to=number[t.model.to], guard=guard, trigger=t.model.trigger, after=float(t.model.after),
            on_montage=t.model.on_montage, blend=t.model.blend, interrupt=t.model.interrupt,
            reads_time=guard is not None and "time_in_state" in t.guard.names,
            when=t.model.when, guard_variables=tuple(index.variables.values()),
        ))
    name = graph.name or Path(report.file).stem
    return CompiledGraph(
        name=name, file=report.file, database=graph.database, variables=variables, states=tuple(states),
        levels={k: tuple(v) for k, v in levels.items()}, initial=number[index.initial], index=number,
        diagnostics=tuple(report.diagnostics),
        notify=_actions(variables, graph.on_notify), notify_end=_actions(variables, graph.on_notify_end),
        montages=dict(graph.montages), slots=dict(graph.slots), on_curve=dict(graph.on_curve),
    )


def _actions(variables: dict[str, VarSpec], actions: dict) -> dict[str, tuple[tuple[str, Any], ...]]:
    return {name: tuple((k, _value(variables[k], v)) for k, v in action.set.items()) for name, action in actions.items()}


def _value(spec: VarSpec, value: Any) -> Any:
    if spec.type == "vec2":
        return (float(value[0]), float(value[1]))
    if spec.type == "float":
        return float(value)
    return value


def graph_error(report: GraphReport) -> GraphError:
    """One GraphError carrying every diagnostic (`.diagnostics`, `.sources`), rendered in its message."""
    diags = sort_diagnostics(report.diagnostics)
    errors = [d for d in diags if d.severity == "error"] or diags
    first = errors[0] if errors else None
    body = render_text(errors, report.sources).rstrip()
    error = GraphError(f"graph {report.file} has {len(errors)} error{'s' if len(errors) != 1 else ''}:\n{body}",
                       path=first.file if first else report.file, line=first.line if first else None,
                       col=first.col if first else None)
    error.diagnostics = diags  # type: ignore[attr-defined]
    error.sources = report.sources  # type: ignore[attr-defined]
    return error


def load_graph(path: str | Path, *, database: Any = None) -> CompiledGraph:
    """Validate and compile a graph file; GraphError (with every diagnostic) when it has errors."""
    return compile_report(validate_graph(path, database=database))


__all__ = ["CompiledGraph", "CompiledState", "CompiledTransition", "MontageCall", "ROOT", "VarSpec",
           "compile_report", "graph_error", "load_graph"]
