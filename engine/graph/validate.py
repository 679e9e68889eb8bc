"""Two-phase validation of a gameplay graph: structure (pydantic, all errors at once) then semantics.

Semantics: names (states, variables, tags, montages, channels), enum values, value types, guards,
tag queries (zero-frame subsets when a database is given), nesting (`initial`), transitions that can
never fire, unreachable and trap states. Every problem is a located Diagnostic; nothing here raises
for bad input. The checked model plus its index feed `engine.graph.compile`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.core.diagnostics import Diagnostic, from_error, has_errors
from engine.core.errors import StatematchError, TagQueryError, YamlError
from engine.core.pydantic_locate import describe_value, validate_model
from engine.core.suggest import did_you_mean, suggestion_hint
from engine.core.yamlio import KeyPath, Mark, YamlDoc, load_yaml, load_yaml_text
from engine.database import tagquery
from engine.graph.codes import severity_of
from engine.graph.guard import BUILTIN_NAMES, GuardCheck, VarInfo, check_guard
from engine.graph.model import EnumVariable, FloatVariable, Graph, IntVariable, MontageState, MotionState, \
    Transition, Vec2Variable

_INTERP = re.compile(r"\{([^{}]*)\}")
MAX_QUERY_COMBINATIONS = 64
"""Most enum-value combinations of one interpolated tag query checked against the database."""


@dataclass
class StateInfo:
    """A state of the flattened graph: its name, YAML path, parent (None at top level) and children."""

    name: str
    path: KeyPath
    parent: str | None
    model: Any
    depth: int
    children: list[str] = field(default_factory=list)

    @property
    def is_group(self) -> bool:
        return bool(self.children)


@dataclass
class TransitionInfo:
    """A transition with its YAML path, the level (group state or None for the top) it belongs to,
    its expanded sources, its checked guard, and whether it can fire at all."""

    path: KeyPath
    model: Transition
    level: str | None
    sources: tuple[str, ...]
    any_state: bool
    guard: GuardCheck
    viable: bool = True
    order: int = 0

    @property
    def label(self) -> str:
        if self.model.name:
            return self.model.name
        src = "*" if self.any_state else ",".join(self.sources)
        return f"{src}->{self.model.to}"


@dataclass
class GraphIndex:
    """The flattened graph the checks (and the compiler) work on."""

    states: dict[str, StateInfo]
    transitions: list[TransitionInfo]
    variables: dict[str, VarInfo]
    initial: str | None

    def children_of(self, level: str | None) -> list[str]:
        if level is None:
            return [s.name for s in self.states.values() if s.parent is None]
        return list(self.states[level].children)

    def ancestors(self, name: str) -> list[str]:
        out = []
        parent = self.states[name].parent
        while parent is not None:
            out.append(parent)
            parent = self.states[parent].parent
        return out

    def initial_chain(self, name: str) -> list[str]:
        """`name` then the initial child, its initial child… (what entering `name` activates)."""
        chain = [name]
        while True:
            model = self.states[chain[-1]].model
            child = getattr(model, "initial", None)
            if not self.states[chain[-1]].children or child not in self.states:
                return chain
            chain.append(child)


@dataclass
class GraphReport:
    """Everything validation found: the loaded document, the model and index (when structure passed)."""

    file: str
    diagnostics: list[Diagnostic]
    doc: YamlDoc | None = None
    graph: Graph | None = None
    index: GraphIndex | None = None
    database: Any = None
    database_path: str | None = None
    skipped: list[str] = field(default_factory=list)
    """Checks that could not run (no database known, or only its manifest), in words, for the report."""

    @property
    def ok(self) -> bool:
        return not has_errors(self.diagnostics)

    @property
    def sources(self) -> dict[str, str]:
        return dict(self.doc.sources) if self.doc else {}


class _Checker:
    def __init__(self, doc: YamlDoc, graph: Graph, database: Any) -> None:
        self.doc = doc
        self.graph = graph
        self.db = database
        self.diags: list[Diagnostic] = []
        self._lines: dict[str, list[str]] = {}
        self.base_dir = Path(doc.file).parent

    # -- locating ----------------------------------------------------------------------------------
    def mark(self, path: KeyPath, *, key: bool = False) -> Mark:
        return self.doc.nearest_mark(path, prefer_key=key)

    def emit(self, code: str, message: str, path: KeyPath, *, hint: str | None = None, key: bool = False,
             mark: Mark | None = None, severity: str | None = None) -> None:
        where = mark or self.mark(path, key=key)
        self.diags.append(Diagnostic.at(where, severity or severity_of(code), code, message, hint))

    def inner_mark(self, path: KeyPath, col: int, end_col: int = 0) -> Mark:
        """The mark of a column inside a one-line string value (`col` 1-based within the string)."""
        base = self.doc.mark(path)
        if base is None or col <= 0:
            return self.mark(path)
        lines = self._lines.get(base.file)
        if lines is None:
            lines = self._lines[base.file] = self.doc.sources.get(base.file, "").splitlines()
        line = lines[base.line - 1] if 0 < base.line <= len(lines) else ""
        if base.end_line != base.line:
            return base
        quote = 1 if line[base.col - 1:base.col] in ("'", '"') else 0
        start = base.col + quote + col - 1
        end = base.col + quote + end_col - 1 if end_col else 0
        return Mark(base.file, base.line, start, base.line, end, base.include_chain)

    # -- the checks --------------------------------------------------------------------------------
    def run(self) -> GraphIndex:
        variables = self.check_variables()
        states = self.collect_states()
        initial = self.check_initials(states)
        index = GraphIndex(states, [], variables, initial)
        self.check_state_contents(index)
        self.collect_transitions(index)
        self.check_reachability(index)
        self.check_montages(index)
        return index

    def check_variables(self) -> dict[str, VarInfo]:
        out: dict[str, VarInfo] = {}
        for name, var in self.graph.variables.items():
            path = ("variables", name)
            if name in BUILTIN_NAMES:
                self.emit("G026", f"{name!r} is a built-in guard name and cannot be declared", path, key=True,
                          hint="rename the variable")
                continue
            lo, hi = -math.inf, math.inf
            values: tuple[str, ...] = ()
            if isinstance(var, (FloatVariable, IntVariable)) and var.range is not None:
                lo, hi = float(var.range[0]), float(var.range[1])
                if not lo <= var.default <= hi and "default" in (self.doc.get(path) or {}):
                    self.emit("G023", f"default {var.default} of {name!r} is outside its range [{var.range[0]}, "
                              f"{var.range[1]}]", path + ("default",), hint="move the default into the range")
            if isinstance(var, Vec2Variable) and var.max_length is not None:
                lo, hi = -var.max_length, var.max_length
            if isinstance(var, EnumVariable):
                values = tuple(var.values)
                if var.default is not None and var.default not in values:
                    self.emit("G004", f"default {var.default!r} is not a value of enum {name!r}", path + ("default",),
                              hint=suggestion_hint(var.default, values, what="values"))
            if isinstance(var, Vec2Variable) and not all(math.isfinite(v) for v in var.default):
                self.emit("G015", f"default of vec2 {name!r} must be finite", path + ("default",))
            out[name] = VarInfo(name, var.type, values, lo, hi)
            self.check_input_shadowing(name, var, path)
        return out

    def check_input_shadowing(self, name: str, var: Any, path: KeyPath) -> None:
        """A variable named like a character input reaches the character too: its values must be ones
        the character accepts (`gait: [walk, jog]` would fail the run the first time `jog` is set)."""
        from engine.graph.known_database import CHARACTER_GAITS, shadowing_problem

        problem = shadowing_problem(name, var)
        if problem is None:
            return
        if isinstance(var, EnumVariable) and name == "gait":
            first = next(k for k, v in enumerate(var.values) if v not in CHARACTER_GAITS)
            self.emit("G028", problem[0], path + ("values", first), hint=problem[1])  # at the first bad value
        else:
            self.emit("G028", problem[0], path, key=True, hint=problem[1])

    def collect_states(self) -> dict[str, StateInfo]:
        out: dict[str, StateInfo] = {}

        def walk(states: dict, base: KeyPath, parent: str | None, depth: int) -> None:
            for name, model in states.items():
                path = base + (name,)
                if name in out:
                    first = self.mark(out[name].path, key=True)
                    self.emit("G016", f"state {name!r} is declared twice (first at line {first.line})", path, key=True,
                              hint="state names are unique across nesting levels; rename one")
                    continue
                if name == "*" or not name.strip():
                    self.emit("G016", f"{name!r} cannot be a state name", path, key=True, hint="pick a plain name")
                    continue
                out[name] = StateInfo(name, path, parent, model, depth)
                if parent is not None:
                    out[parent].children.append(name)
                if isinstance(model, MotionState) and model.states:
                    walk(model.states, path + ("states",), name, depth + 1)

        walk(self.graph.states, ("states",), None, 0)
        return out

    def check_initials(self, states: dict[str, StateInfo]) -> str | None:
        top = [s for s in states.values() if s.parent is None]
        initial = self.graph.initial
        if initial is None:
            initial = top[0].name if top else None
        elif initial not in states or states[initial].parent is not None:
            self.emit("G001", f"initial state {initial!r} is not a top-level state", ("initial",),
                      hint=suggestion_hint(initial, [s.name for s in top], what="top-level states"))
            initial = top[0].name if top else None
        for info in states.values():
            model = info.model
            if not isinstance(model, MotionState):
                continue
            if info.children and model.initial is None:
                self.emit("G007", f"state {info.name!r} has nested states but no `initial`", info.path, key=True,
                          hint=f"add `initial: {info.children[0]}` to say which nested state is entered first")
            elif model.initial is not None and not info.children:
                self.emit("G007", f"state {info.name!r} has `initial` but no nested states", info.path + ("initial",),
                          hint="remove `initial`, or add `states:` under it")
            elif model.initial is not None and model.initial not in info.children:
                self.emit("G001", f"initial state {model.initial!r} is not nested in {info.name!r}",
                          info.path + ("initial",), hint=suggestion_hint(model.initial, info.children,
                                                                         what="nested states"))
        return initial

    # -- per-state contents ------------------------------------------------------------------------
    def check_state_contents(self, index: GraphIndex) -> None:
        self.check_notify_actions(index, self.graph, ())
        self.check_curve_targets(index)
        for info in index.states.values():
            model = info.model
            for field_name in ("set", "set_on_exit"):
                for var, value in getattr(model, field_name).items():
                    self.check_write(index, info.path + (field_name, var), var, value)
            self.check_notify_actions(index, model, info.path)
            if model.match is not None:
                self.check_query(index, info, model.match)
            if self.db is not None:
                self.check_database_names(info)

    def check_notify_actions(self, index: GraphIndex, owner: Any, base: KeyPath) -> None:
        points = {n.name for m in self.graph.montages.values() for n in m.notifies}
        windows = {n.name for m in self.graph.montages.values() for n in m.notify_states}
        for field_name, known in (("on_notify", points | windows), ("on_notify_end", windows)):
            for notify, action in getattr(owner, field_name).items():
                path = base + (field_name, notify)
                if notify not in known:
                    what = "notify or notify state" if field_name == "on_notify" else "notify state"
                    self.emit("G027", f"no montage declares a {what} named {notify!r}", path, key=True,
                              hint=suggestion_hint(notify, sorted(known), what="notify names"))
                for var, value in action.set.items():
                    self.check_write(index, path + ("set", var), var, value)

    def check_curve_targets(self, index: GraphIndex) -> None:
        """`on_curve: {curve: variable}`: a float variable, and a curve some montage declares."""
        known = sorted({c.name for m in self.graph.montages.values() for c in m.curves})
        for curve, name in self.graph.on_curve.items():
            path = ("on_curve", curve)
            if curve not in known:
                self.emit("G029", f"no montage declares a curve named {curve!r}", path, key=True,
                          hint=suggestion_hint(curve, known, what="curve names"))
            var = index.variables.get(name)
            if var is None:
                self.emit("G002", f"`on_curve` writes unknown variable {name!r}", path,
                          hint=suggestion_hint(name, index.variables, what="variables"))
            elif var.type != "float":
                self.emit("G030", f"`on_curve` writes {name!r}, a {var.type} variable; curves write float variables",
                          path, hint=f"declare {name!r} as `type: float`, or write another variable")

    def check_write(self, index: GraphIndex, path: KeyPath, name: str, value: Any) -> None:
        var = index.variables.get(name)
        if var is None:
            self.emit("G002", f"`set` writes unknown variable {name!r}", path, key=True,
                      hint=suggestion_hint(name, index.variables, what="variables"))
            return
        problem = value_problem(var, value)
        if problem is None:
            return
        code, message = problem
        hint = None
        if code == "G004":
            hint = suggestion_hint(str(value), var.values, what="values")
        elif var.type in ("bool", "trigger") and path in self.doc.yaml11_booleans:
            hint = "only true and false are booleans (YAML 1.1's on/off/yes/no are not); write true or false"
        self.emit(code, message, path, hint=hint)

    def check_query(self, index: GraphIndex, info: StateInfo, text: str) -> None:
        path = info.path + ("match",)
        names = _INTERP.findall(text)
        enums: list[tuple[str, tuple[str, ...]]] = []
        for name in dict.fromkeys(names):
            var = index.variables.get(name)
            if var is None or var.type != "enum":
                col = text.index("{" + name + "}") + 1
                what = "not declared" if var is None else f"a {var.type}, not an enum"
                self.emit("G022", f"`{{{name}}}` in tag query: {name!r} is {what}",
                          path, mark=self.inner_mark(path, col, col + len(name) + 2),
                          hint=suggestion_hint(name, [v.name for v in index.variables.values() if v.type == "enum"],
                                               what="enum variables"))
                return
            enums.append((name, var.values))
        # Syntax: substitute each `{name}` by a same-length name so columns stay right.
        skeleton = _INTERP.sub(lambda m: "x" * len(m.group(0)), text)
        try:
            tagquery.parse(skeleton)
        except RecursionError:
            self.emit("G011", "tag query is nested too deeply", path, hint="simplify the parentheses")
            return
        except TagQueryError as exc:
            col = exc.col or 0
            self.emit("G011", f"tag query does not parse: {_strip_query(exc.message)}", path,
                      mark=self.inner_mark(path, col, col + 1 if col else 0), hint=exc.hint)
            return
        if self.db is None:
            return
        combos = list(itertools.islice(itertools.product(*[v for _, v in enums]), MAX_QUERY_COMBINATIONS))
        if not hasattr(self.db, "frame_mask"):
            self.check_query_names(text, combos, enums, path)
            return
        for combo in combos:
            query = interpolate(text, dict(zip([n for n, _ in enums], combo)))
            try:
                mask = self.db.frame_mask(query)
            except RecursionError:
                return  # reported above: the same query did not parse
            except TagQueryError as exc:
                self.emit_unknown_tag(exc, text, query, path)
                return
            except StatematchError as exc:
                self.emit("G020", f"cannot evaluate tag query {query!r}: {exc.message}", path)
                return
            if not bool(mask.any()):
                where = "" if not enums else " with " + ", ".join(f"{n}={v}" for (n, _), v in zip(enums, combo))
                self.emit("G012", f"tag query {query!r} selects no frames of the database{where}", path,
                          hint="check the tags with `statematch inspect`, or loosen the query")
                return

    def emit_unknown_tag(self, exc: TagQueryError, text: str, query: str, path: KeyPath) -> None:
        """G003 at the unknown tag's column inside the authored query text."""
        bad = _unknown_tag(exc.message)
        col = _find_name(text, bad) if bad else 0
        self.emit("G003", f"unknown tag {bad!r} in tag query {query!r}" if bad else exc.message, path,
                  mark=self.inner_mark(path, col, col + len(bad) if bad else 0), hint=exc.hint)

    def check_query_names(self, text: str, combos: list, enums: list, path: KeyPath) -> None:
        """Tag names of a query against a database known only by the names its manifest declares."""
        tags = tuple(self.db.tag_names)
        for combo in combos:
            query = interpolate(text, dict(zip([n for n, _ in enums], combo)))
            try:
                tagquery.check_names(query, tagquery.parse(query), tags)
            except RecursionError:
                return
            except TagQueryError as exc:
                self.emit_unknown_tag(exc, text, query, path)
                return

    def check_database_names(self, info: StateInfo) -> None:
        model = info.model
        tags = tuple(getattr(self.db, "tag_names", ()))
        for tag in (model.search.favour_tags or {}):
            if tag not in tags:
                self.emit("G003", f"favour_tags names unknown tag {tag!r}", info.path + ("search", "favour_tags", tag),
                          key=True, hint=suggestion_hint(tag, tags, what="tags"))
        layout = getattr(self.db, "feature_layout", None)
        channels = tuple(layout.names()) if layout is not None else ()
        for name in model.weights:
            if channels and name not in channels:
                self.emit("G025", f"unknown feature channel {name!r} in `weights`", info.path + ("weights", name),
                          key=True, hint=suggestion_hint(name, channels, what="channels"))

    # -- transitions -------------------------------------------------------------------------------
    def collect_transitions(self, index: GraphIndex) -> None:
        lists: list[tuple[KeyPath, str | None, list[Transition]]] = [(("transitions",), None, self.graph.transitions)]
        for info in index.states.values():
            if isinstance(info.model, MotionState) and info.model.transitions:
                lists.append((info.path + ("transitions",), info.name, info.model.transitions))
        order = 0
        for base, declared_in, items in lists:
            for i, t in enumerate(items):
                found = self.check_transition(index, base + (i,), declared_in, t)
                if found is not None:
                    found.order = order
                    order += 1
                    index.transitions.append(found)
        self.check_shadowing(index)

    def check_transition(self, index: GraphIndex, path: KeyPath, declared_in: str | None,
                         t: Transition) -> TransitionInfo | None:
        ok = True
        raw = [t.source] if isinstance(t.source, str) else list(t.source)
        any_state = "*" in raw
        if any_state and len(raw) > 1:
            self.emit("G018", "`from` mixes \"*\" with state names", path + ("from",),
                      hint="use \"*\" alone (any state of the level) or list states")
            return None
        sources: list[str] = []
        for k, name in enumerate(raw):
            if name == "*":
                continue
            p = path + ("from",) if isinstance(t.source, str) else path + ("from", k)
            if name not in index.states:
                self.emit("G001", f"unknown state {name!r} in `from`", p,
                          hint=suggestion_hint(name, index.states, what="states"))
                ok = False
            else:
                sources.append(name)
        if any_state:
            level = declared_in
        else:
            parents = {index.states[s].parent for s in sources}
            if len(parents) > 1:
                self.emit("G018", "the `from` states are at different nesting levels", path + ("from",),
                          hint="split the transition: one per level")
                return None
            level = parents.pop() if parents else declared_in
            if declared_in is not None and level != declared_in and sources:
                self.emit("G018", f"transition declared in {declared_in!r} starts from {sources[0]!r}, "
                          f"which is not nested directly in it", path + ("from",),
                          hint=f"move it to the `transitions:` of {level or 'the graph top level'!r}" if level
                          else "move it to the top-level `transitions:`")
                return None
        if t.to not in index.states:
            self.emit("G001", f"unknown state {t.to!r} in `to`", path + ("to",),
                      hint=suggestion_hint(t.to, index.states, what="states"))
            ok = False
        if t.trigger is not None:
            var = index.variables.get(t.trigger)
            if var is None:
                self.emit("G002", f"unknown trigger {t.trigger!r}", path + ("trigger",),
                          hint=suggestion_hint(t.trigger, [v.name for v in index.variables.values()
                                                            if v.type == "trigger"] or index.variables,
                                               what="triggers"))
                ok = False
            elif var.type != "trigger":
                self.emit("G017", f"{t.trigger!r} is a {var.type} variable, not a trigger", path + ("trigger",),
                          hint="declare it with `type: trigger`, or test it in `when:`")
                ok = False
        guard = check_guard(t.when, index.variables)
        for p in guard.problems:
            self.emit(p.code, p.message, path + ("when",), hint=p.hint or None,
                      mark=self.inner_mark(path + ("when",), p.col, p.end_col))
        if guard.problems:
            ok = False
        if t.on_montage is not None:
            candidates = sources if not any_state else index.children_of(level)
            if not any(isinstance(index.states[s].model, MontageState) or index.states[s].model.play
                       for s in candidates if s in index.states):
                self.emit("G019", f"`on_montage: {t.on_montage}` can never fire: "
                          f"{'no state of this level' if any_state else 'the source state'} plays a montage",
                          path + ("on_montage",), hint="use it on transitions out of `kind: montage` states")
                ok = False
        if not ok:
            return None
        info = TransitionInfo(path, t, level, tuple(sources) if not any_state else tuple(index.children_of(level)),
                              any_state, guard)
        if guard.truth is False:
            self.emit("G013", f"transition {info.label!r} can never fire: its guard is always false"
                      + ("" if isinstance(t.when, bool) else " for the declared variable ranges"), path + ("when",),
                      hint="check the comparison against the variables' `range`")
            info.viable = False
        return info

    def check_shadowing(self, index: GraphIndex) -> None:
        # Per level, a source state is "covered" once an unconditional transition from it precedes.
        covered: dict[tuple[str | None, str], TransitionInfo] = {}
        for info in sorted(index.transitions, key=lambda t: t.order):
            if not info.viable:
                continue
            sources = [s for s in info.sources if not (info.any_state and s == info.model.to)]
            blocking = [covered.get((info.level, s)) for s in sources]
            if sources and all(b is not None for b in blocking):
                first = blocking[0]
                line = self.mark(first.path).line
                self.emit("G014", f"transition {info.label!r} can never fire: {first.label!r} (line {line}) "
                          "always fires first from the same state", info.path,
                          hint="move this transition above it, or give the earlier one a condition")
                info.viable = False
                continue
            t = info.model
            unconditional = (info.guard.truth is True and t.trigger is None and t.after == 0.0
                             and t.on_montage is None)
            if unconditional:
                for s in sources:
                    covered.setdefault((info.level, s), info)

    # -- reachability ------------------------------------------------------------------------------
    def check_reachability(self, index: GraphIndex) -> None:
        if index.initial is None:
            return
        # Breadth-first over "source state -> targets" (entering a target enters its parents and initial chain).
        targets: dict[str, list[str]] = {}
        exits: set[str] = set()
        for t in index.transitions:
            if not t.viable:
                continue
            for src in t.sources:
                if t.any_state and src == t.model.to:
                    continue  # any-state edges never re-enter the active state
                targets.setdefault(src, []).append(t.model.to)
                exits.add(src)
        queue = deque(index.initial_chain(index.initial))
        reached: set[str] = set(queue)
        while queue:
            for target in targets.get(queue.popleft(), ()):
                for name in index.ancestors(target)[::-1] + index.initial_chain(target):
                    if name not in reached:
                        reached.add(name)
                        queue.append(name)
        for info in index.states.values():
            if info.parent is not None and getattr(index.states[info.parent].model, "initial", None) \
                    not in index.states[info.parent].children:
                continue  # the missing or unknown `initial` is already reported (G007 / G001)
            if info.name not in reached and (info.parent is None or info.parent in reached):
                self.emit("G005", f"state {info.name!r} is unreachable from the initial state {index.initial!r}",
                          info.path, key=True, hint="add a transition into it, or remove it")
        if len(index.children_of(None)) < 2:
            return  # a lone top-level state has nowhere to go: not a trap
        for info in index.states.values():
            if info.parent is not None or info.name not in reached or info.model.terminal:
                continue
            if info.name not in exits:
                self.emit("G006", f"state {info.name!r} has no transition out of it", info.path, key=True,
                          hint="add a transition from it (or a `from: \"*\"` one), or mark it `terminal: true`")

    # -- montages ----------------------------------------------------------------------------------
    def check_montages(self, index: GraphIndex) -> None:
        from engine.montage.validate import MontageRequest, validate_montage, validate_requests, validate_slots

        def locate(path: KeyPath) -> Mark:
            return self.doc.nearest_mark(tuple(path))

        # Without a `slots:` map the montage layer's default slots apply, so slot names are not checked.
        from engine.graph.known_database import looks_like_file, montage_clips

        slots = self.graph.slots or None
        skeleton = getattr(self.db, "skeleton", None) if self.db is not None else None
        clips, problems, complete = montage_clips(self.graph.montages, self.base_dir, self.db)
        for p in problems:
            self.emit("M016", p.message, ("montages", p.montage, "segments", p.segment, "clip"), hint=p.hint,
                      severity="error")
        broken = {(p.montage, p.segment) for p in problems}

        def maybe(clip: str) -> bool:
            # Without a built database, a plain name may be one of its ranges; a path is judged now.
            return not complete and not looks_like_file(clip)

        def unknown_hint(clip: str) -> str | None:
            if not looks_like_file(clip):
                return None
            where = Path(clip) if Path(clip).is_absolute() else self.base_dir / clip
            near = sorted(p.name for p in where.parent.glob("*.bvh")) if where.parent.is_dir() else []
            guess = did_you_mean(Path(clip).name, near)
            return (f"no file at {where} (paths are relative to the graph file)"
                    + (f"; did you mean {str(Path(clip).with_name(guess))!r}?" if guess else ""))

        for name, spec in self.graph.montages.items():
            if any(m == name for m, _ in broken):
                self.diags.extend(validate_montage(name, spec, slots=slots, locate=locate))
                continue
            self.diags.extend(validate_montage(name, spec, clips=clips, slots=slots, locate=locate, maybe=maybe,
                                               unknown_hint=unknown_hint))
        if skeleton is not None and slots:
            self.diags.extend(validate_slots(slots, skeleton, locate=locate))
        for info in index.states.values():
            model = info.model
            requests = []
            if isinstance(model, MontageState):
                requests.append(MontageRequest(model.montage, model.slot, model.section, model.rate, info.path))
            for k, play in enumerate(model.play):
                requests.append(MontageRequest(play.montage, play.slot, play.section, play.rate,
                                               info.path + ("play", k)))
            if requests:
                self.diags.extend(validate_requests(requests, self.graph.montages, slots, state=info.name,
                                                    locate=locate))


def value_problem(var: VarInfo, value: Any) -> tuple[str, str] | None:
    """(code, message) when `value` cannot be written to `var`, else None."""
    kind = var.type
    ok = {
        "bool": isinstance(value, bool),
        "trigger": isinstance(value, bool),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": isinstance(value, (int, float)) and not isinstance(value, bool),
        "enum": isinstance(value, str),
        "vec2": isinstance(value, list) and len(value) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value),
    }[kind]
    expected = {"bool": "true or false", "trigger": "true (fire) or false (clear)", "int": "an integer",
                "float": "a number", "enum": "one of its values", "vec2": "a list [x, y] of two numbers"}[kind]
    if not ok:
        return "G015", f"{var.name!r} is a {kind} variable; expected {expected}, got {describe_value(value)}"
    if kind == "enum" and value not in var.values:
        return "G004", f"{value!r} is not a value of enum {var.name!r}"
    if kind in ("int", "float") and not (var.lo <= value <= var.hi):
        return "G023", f"{value} is outside the range [{var.lo:g}, {var.hi:g}] of {var.name!r}"
    return None


def interpolate(text: str, values: dict[str, str]) -> str:
    """Replace `{name}` in a tag query by the enum values given."""
    return _INTERP.sub(lambda m: values.get(m.group(1), m.group(0)), text)


def _strip_query(message: str) -> str:
    return re.sub(r" of tag query '.*'$", "", message)


def _unknown_tag(message: str) -> str | None:
    found = re.match(r"unknown tag '([^']*)'", message)
    return found.group(1) if found else None


def _find_name(text: str, name: str) -> int:
    for m in re.finditer(r"[A-Za-z0-9_][A-Za-z0-9_\-.:]*", text):
        if m.group(0) == name:
            return m.start() + 1
    return 0


def load_database(spec: Any, base: Path) -> tuple[Any, str | None, str | None]:
    """(database or None, path text, error message or None) for a database given as object or path.

    A relative path is relative to `base`; `.npz` is loaded as a store, anything else built as a manifest.
    """
    if spec is None:
        return None, None, None
    if not isinstance(spec, (str, Path)):
        return spec, None, None
    path = Path(spec)
    if not path.is_absolute():
        path = base / path
    if not path.exists():
        return None, str(spec), f"database {str(spec)!r} not found (looked at {path})"
    try:
        if path.suffix == ".npz":
            from engine.database.model import MotionDatabase

            return MotionDatabase.load(path), str(spec), None
        from engine.database.cache import load_or_build_store

        return load_or_build_store(path), str(spec), None
    except StatematchError as exc:
        return None, str(spec), f"cannot load database {str(spec)!r}: {exc}"
    except (OSError, ValueError, KeyError) as exc:
        return None, str(spec), f"cannot load database {str(spec)!r}: {exc}"


def validate_doc(doc: YamlDoc, *, database: Any = None, check_graph_database: bool = False,
                 use_cache: bool = True) -> GraphReport:
    """Validate a loaded document as a graph.

    database: a MotionDatabase-like object (with `frame_mask`, `tag_names`, `feature_layout`) or a path
    to a store (.npz) or manifest (built); tag queries are checked against it. Without it, the graph's own
    `database:` is loaded when it is a store (.npz), and built when it is a manifest only with
    check_graph_database (building can take seconds); otherwise a fresh cached store of the manifest is
    used (unless not use_cache), else the names the manifest declares.
    """
    report = GraphReport(doc.file, [], doc)
    if not isinstance(doc.data, dict):
        what = "empty" if doc.data is None else f"{describe_value(doc.data)}, not a mapping"
        report.diagnostics.append(Diagnostic.at(doc.nearest_mark(()), "error", "G021",
                                                f"the document is {what}; a graph is a mapping with `states:`",
                                                "start from graphs/locomotion.yaml"))
        return report
    graph, diags = validate_model(Graph, doc)
    if graph is None:
        report.diagnostics = diags + _salvaged_semantics(doc, database, diags)
        return report
    report.graph = graph
    base = Path(doc.file).parent
    db_diags: list[Diagnostic] = []
    from_graph = False
    facts = None
    if database is None and graph.database is not None:
        target = base / graph.database
        if not target.exists():
            db_diags.append(Diagnostic.at(doc.nearest_mark(("database",)), "error", "G020",
                                          f"database {graph.database!r} not found (looked at {target})",
                                          "the path is relative to the graph file"))
        elif check_graph_database or target.suffix == ".npz":
            # A store loads in a moment, so its tags are always checked; a manifest is built only on request.
            database, from_graph = graph.database, True
        else:
            database, facts = _manifest_database(target, use_cache)
            from_graph = database is not None
    db, db_path, problem = load_database(database, base if from_graph else Path.cwd())
    if problem is not None:
        where = doc.nearest_mark(("database",)) if from_graph else doc.nearest_mark(())
        db_diags.append(Diagnostic.at(where, "error", "G020", problem))
    report.database, report.database_path = db, db_path
    checker = _Checker(doc, graph, db if db is not None else facts)
    report.index = checker.run()
    report.diagnostics = db_diags + checker.diags
    report.skipped = _skipped(db, facts)
    return report


SALVAGE_ATTEMPTS = 32
"""Most structure errors pruned away (one key each) to still check the semantics of the rest."""

_SALVAGE_SAFE = frozenset({"G003", "G008", "G010", "G011", "G012", "G016", "G023", "G025", "G026", "G028",
                           "M001", "M010", "M011", "M016"})
"""Semantic codes that a pruned key elsewhere cannot cause (names of the database, syntax, self-contained
values); the rest need the whole graph and are reported once its structure is fixed."""
_NEEDS_VARIABLES = frozenset({"G002", "G004", "G009", "G015", "G022", "G024"})


def _salvaged_semantics(doc: YamlDoc, database: Any, structure: list[Diagnostic]) -> list[Diagnostic]:
    """Semantic diagnostics of a graph with structure errors: each offending key is pruned from a copy
    (mapping keys only, so every other node keeps its path and location) until the rest validates; then
    the checks that pruning cannot fool run on it. Nothing when the structure cannot be salvaged."""
    import copy

    from pydantic import ValidationError

    data = copy.deepcopy(doc.data)
    removed: list[KeyPath] = []
    graph = None
    for _ in range(SALVAGE_ATTEMPTS):
        try:
            graph = Graph.model_validate(data)
            break
        except ValidationError as error:
            pruned = [p for p in (_prune(data, tuple(e["loc"])) for e in error.errors(include_url=False)) if p]
            if not pruned:
                return []
            removed.extend(pruned)
    if graph is None or not removed:
        return []
    # Only a database object given by the caller is used: a graph whose structure is broken is not worth
    # loading or building its database for.
    checker = _Checker(dataclasses.replace(doc, data=data), graph,
                       database if not isinstance(database, (str, Path)) else None)
    try:
        checker.run()
    except Exception:  # noqa: BLE001 - a half-pruned graph the checks were never meant to see: say nothing more
        return []
    # A key pruned inside one variable keeps the variable; only a variable (or all of them) gone matters.
    variables_pruned = any(p[:1] == ("variables",) and len(p) <= 2 for p in removed)
    seen = {(d.file, d.line, d.col, d.code) for d in structure}
    out = []
    for d in checker.diags:
        if d.code not in _SALVAGE_SAFE and not (d.code in _NEEDS_VARIABLES and not variables_pruned):
            continue
        if (d.file, d.line, d.col, d.code) not in seen:
            out.append(d)
    return out


def _prune(data: Any, loc: tuple) -> KeyPath | None:
    """Delete the deepest mapping key on pydantic's error location `loc` (union tags and validator
    names in it are skipped); its path, or None when only the top level is left (nothing to prune)."""
    node, path, last_mapping = data, [], None
    for part in loc:
        if isinstance(node, dict) and part in node:
            last_mapping = (node, part, len(path))
            path.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            path.append(part)
            node = node[part]
    if last_mapping is None:
        return None
    parent, key, depth = last_mapping
    if depth == 0 and key in ("states",):
        return None  # the graph's skeleton itself is broken: nothing sensible is left to check
    del parent[key]
    return tuple(path[:depth + 1])


def _manifest_database(target: Path, use_cache: bool = True) -> tuple[Any, Any]:
    """(fresh cached store or None, the manifest's declared names or None) for a graph's manifest."""
    from engine.graph.known_database import cached_database, manifest_facts

    cached = cached_database(target) if use_cache else None
    if cached is not None:
        return cached, None
    return None, manifest_facts(target)


def _skipped(db: Any, facts: Any) -> list[str]:
    from engine.graph.known_database import SKIPPED_WITH_MANIFEST_ONLY, SKIPPED_WITHOUT_DATABASE

    if db is not None:
        return []
    return list(SKIPPED_WITH_MANIFEST_ONLY if facts is not None else SKIPPED_WITHOUT_DATABASE)


def validate_graph(path: str | Path, *, database: Any = None, check_graph_database: bool = False,
                   use_cache: bool = True) -> GraphReport:
    """Load and validate a graph file; never raises for bad input (everything is in `.diagnostics`)."""
    try:
        doc = load_yaml(path)
    except YamlError as exc:
        return GraphReport(str(path), [from_error(exc)])
    return validate_doc(doc, database=database, check_graph_database=check_graph_database, use_cache=use_cache)


def validate_graph_text(text: str, path: str = "<graph>", *, database: Any = None) -> GraphReport:
    """Validate graph YAML given as text (`path` names it in diagnostics)."""
    try:
        doc = load_yaml_text(text, path)
    except YamlError as exc:
        report = GraphReport(path, [from_error(exc)])
        return report
    return validate_doc(doc, database=database)


__all__ = ["GraphIndex", "GraphReport", "StateInfo", "TransitionInfo", "interpolate", "load_database", "validate_doc",
           "validate_graph", "validate_graph_text", "value_problem"]
