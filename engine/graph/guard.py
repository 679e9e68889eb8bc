"""The guard language of transitions: parsed with `ast` under a whitelist, type-checked, compiled once.

    speed > 2.5 and not crouch
    gait == 'run' or length(move) >= 0.8
    clamp(abs(turn), 0, 1) * 2 > 1.5 and time_in_state > 0.2

Allowed: number/bool/string literals (`true`/`false` too), declared variable names, `time_in_state`,
`v.x` / `v.y` of vec2 variables, `+ - * / %` and unary `-`, comparisons (chains too), `and or not`,
and the functions `abs min max clamp length`. Nothing is ever `eval`ed: the checked tree is turned into
nested closures over a `dict` of variable values. Division or `%` by zero yields 0 (never an exception).

Type checking also bounds every number by the declared ranges (interval arithmetic), so a guard that
can never be true (`speed > 20` with `range: [0, 10]`) is reported.
"""

from __future__ import annotations

import ast
import math
import operator
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from engine.core.suggest import did_you_mean

Env = dict[str, Any]
Fn = Callable[[Env], Any]

BUILTIN_NAMES = {"time_in_state": "seconds spent in the transition's source state"}
FUNCTIONS = ("abs", "min", "max", "clamp", "length")
_INF = math.inf

MAX_GUARD_CHARS = 32_768
"""Longest guard accepted, in characters."""

MAX_LITERAL = 1e15
"""Largest magnitude of a number literal in a guard (bigger ones are mistakes and overflow floats)."""


@dataclass(frozen=True)
class VarInfo:
    """What the checker knows of a declared variable: its type, enum values and numeric bounds."""

    name: str
    type: str  # float | int | bool | enum | trigger | vec2
    values: tuple[str, ...] = ()
    lo: float = -_INF
    hi: float = _INF


@dataclass(frozen=True)
class GuardProblem:
    """A problem in a guard; col/end_col are 1-based offsets into the guard text (0: the whole guard)."""

    code: str
    message: str
    col: int = 0
    end_col: int = 0
    hint: str = ""


@dataclass
class _T:
    """Static type of a sub-expression: kind number|bool|str|enum|vec2, bounds and known truth."""

    kind: str
    is_int: bool = False
    lo: float = -_INF
    hi: float = _INF
    truth: bool | None = None  # for bool: always True / always False / unknown
    values: tuple[str, ...] = ()  # for enum
    const: Any = None  # literal value (str/number/bool) when known
    has_const: bool = False


@dataclass
class GuardCheck:
    """Result of checking a guard: problems (empty when fine), its constant truth, names read, the function."""

    problems: list[GuardProblem] = field(default_factory=list)
    truth: bool | None = None
    names: set[str] = field(default_factory=set)
    fn: Fn | None = None


_ARITH = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul}
_COMPARE = {
    ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
    ast.Gt: operator.gt, ast.GtE: operator.ge,
}
_OP_TEXT = {ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">="}


def _div(a: float, b: float) -> float:
    return a / b if b != 0 else 0.0


def _mod(a: float, b: float) -> float:
    return a % b if b != 0 else 0.0


def _interval_mul(a: _T, b: _T) -> tuple[float, float]:
    products = []
    for x in (a.lo, a.hi):
        for y in (b.lo, b.hi):
            p = x * y
            if math.isnan(p):  # 0 * inf: the bound is unknown
                return -_INF, _INF
            products.append(p)
    return min(products), max(products)


class _Checker:
    def __init__(self, text: str, variables: Mapping[str, VarInfo]) -> None:
        self.text = text
        self.variables = variables
        self.problems: list[GuardProblem] = []
        self.names: set[str] = set()

    # -- helpers ---------------------------------------------------------------------------------
    def problem(self, code: str, message: str, node: ast.AST | None = None, hint: str = "") -> None:
        col = getattr(node, "col_offset", -1) + 1 if node is not None else 0
        end = getattr(node, "end_col_offset", None)
        end_col = end + 1 if end is not None and getattr(node, "end_lineno", 1) == getattr(node, "lineno", 1) else 0
        self.problems.append(GuardProblem(code, message, max(col, 0), end_col, hint))

    def source(self, node: ast.AST) -> str:
        return ast.get_source_segment(self.text, node) or type(node).__name__

    # -- entry -----------------------------------------------------------------------------------
    def check(self, node: ast.AST) -> tuple[_T | None, Fn | None]:
        method = getattr(self, "_" + type(node).__name__, None)
        if method is None:
            self.problem("G010", f"{self.describe(node)} is not allowed in a guard", node,
                         "guards use variables, numbers, comparisons, and/or/not, + - * / % and "
                         "abs/min/max/clamp/length()")
            return None, None
        return method(node)

    @staticmethod
    def describe(node: ast.AST) -> str:
        names = {
            "Subscript": "indexing (`a[...]`)", "Lambda": "a lambda", "IfExp": "`x if c else y`",
            "List": "a list", "Tuple": "a tuple", "Dict": "a mapping", "Set": "a set", "ListComp": "a comprehension",
            "NamedExpr": "`:=`", "Await": "await", "JoinedStr": "an f-string", "Starred": "`*`",
        }
        return names.get(type(node).__name__, f"`{type(node).__name__}`")

    # -- leaves ----------------------------------------------------------------------------------
    def _Constant(self, node: ast.Constant) -> tuple[_T | None, Fn | None]:
        value = node.value
        if isinstance(value, bool):
            t = _T("bool", truth=value, const=value, has_const=True)
        elif isinstance(value, (int, float)) and not isinstance(value, complex):
            if not (abs(value) <= MAX_LITERAL):  # also refuses inf/nan
                self.problem("G010", f"number literal {self.source(node)[:40]} is out of range "
                             f"(at most {MAX_LITERAL:g} in magnitude)", node, "use a number of sensible size")
                return None, None
            t = _T("number", is_int=isinstance(value, int), lo=value, hi=value, const=value, has_const=True)
        elif isinstance(value, str):
            t = _T("str", const=value, has_const=True)
        else:
            self.problem("G010", f"literal {value!r} is not allowed in a guard", node)
            return None, None
        return t, (lambda env, v=value: v)

    def _Name(self, node: ast.Name) -> tuple[_T | None, Fn | None]:
        name = node.id
        if name in ("true", "false", "True", "False"):
            value = name.lower() == "true"
            return _T("bool", truth=value, const=value, has_const=True), (lambda env, v=value: v)
        if name in BUILTIN_NAMES:
            self.names.add(name)
            return _T("number", lo=0.0, hi=_INF), operator.itemgetter(name)
        info = self.variables.get(name)
        if info is None:
            enum_owner = next((v.name for v in self.variables.values() if name in v.values), None)
            if enum_owner is not None:
                hint = f"{name!r} is a value of enum {enum_owner!r}; quote it: {enum_owner} == '{name}'"
            elif name.lower() in ("yes", "no", "on", "off", "y", "n"):
                hint = "only true and false are booleans (YAML 1.1's on/off/yes/no are not); write true or false"
            else:
                guess = did_you_mean(name, list(self.variables) + list(BUILTIN_NAMES))
                hint = f"did you mean {guess!r}?" if guess else (
                    "declare it under `variables:`" if name not in FUNCTIONS else f"call it: {name}(...)")
            self.problem("G002", f"unknown variable {name!r} in guard", node, hint)
            return None, None
        self.names.add(name)
        get = operator.itemgetter(name)
        if info.type == "trigger":
            self.problem("G024", f"trigger {name!r} cannot be read in a guard", node,
                         f"use `trigger: {name}` on the transition (firing consumes it)")
            return None, None
        if info.type == "bool":
            return _T("bool"), get
        if info.type in ("float", "int"):
            return _T("number", is_int=info.type == "int", lo=info.lo, hi=info.hi), get
        if info.type == "enum":
            return _T("enum", values=info.values), get
        return _T("vec2", lo=info.lo, hi=info.hi), get

    def _Attribute(self, node: ast.Attribute) -> tuple[_T | None, Fn | None]:
        base, fn = self.check(node.value)
        if base is None:
            return None, None
        if base.kind != "vec2" or node.attr not in ("x", "y"):
            self.problem("G009", f"`.{node.attr}` applies to vec2 variables only (as .x or .y)", node,
                         "write move.x or move.y for a vec2 variable `move`")
            return None, None
        index = 0 if node.attr == "x" else 1
        bound = base.hi if math.isfinite(base.hi) else _INF
        return _T("number", lo=-bound, hi=bound), (lambda env, f=fn, i=index: f(env)[i])

    # -- operators -------------------------------------------------------------------------------
    def _UnaryOp(self, node: ast.UnaryOp) -> tuple[_T | None, Fn | None]:
        t, fn = self.check(node.operand)
        if t is None:
            return None, None
        if isinstance(node.op, ast.Not):
            if t.kind != "bool":
                self.problem("G009", f"`not` needs a true/false value, got {self.kind_text(t)}", node.operand)
                return None, None
            truth = None if t.truth is None else not t.truth
            return _T("bool", truth=truth), (lambda env, f=fn: not f(env))
        if isinstance(node.op, (ast.USub, ast.UAdd)):
            if t.kind != "number":
                self.problem("G009", f"unary minus needs a number, got {self.kind_text(t)}", node.operand)
                return None, None
            if isinstance(node.op, ast.UAdd):
                return t, fn
            out = _T("number", is_int=t.is_int, lo=-t.hi, hi=-t.lo)
            if t.has_const:
                out.const, out.has_const = -t.const, True
            return out, (lambda env, f=fn: -f(env))
        self.problem("G010", "bitwise `~` is not allowed in a guard", node, "use `not` for negation")
        return None, None

    def _BinOp(self, node: ast.BinOp) -> tuple[_T | None, Fn | None]:
        a, fa = self.check(node.left)
        b, fb = self.check(node.right)
        op = type(node.op)
        if op not in _ARITH and op not in (ast.Div, ast.Mod):
            self.problem("G010", f"operator `{self.source(node)}` is not allowed in a guard", node,
                         "use + - * / % (powers and bit operations are not supported)")
            return None, None
        if a is None or b is None:
            return None, None
        for side, t in ((node.left, a), (node.right, b)):
            if t.kind != "number":
                self.problem("G009", f"arithmetic needs numbers, got {self.kind_text(t)}", side)
                return None, None
        if op is ast.Add:
            lo, hi = a.lo + b.lo, a.hi + b.hi
        elif op is ast.Sub:
            lo, hi = a.lo - b.hi, a.hi - b.lo
        elif op is ast.Mult:
            lo, hi = _interval_mul(a, b)
        else:
            lo, hi = -_INF, _INF
        if math.isnan(lo) or math.isnan(hi):
            lo, hi = -_INF, _INF
        is_int = a.is_int and b.is_int and op is not ast.Div
        f = {ast.Div: _div, ast.Mod: _mod}.get(op) or _ARITH[op]
        return _T("number", is_int=is_int, lo=lo, hi=hi), (lambda env, f=f, x=fa, y=fb: f(x(env), y(env)))

    def _BoolOp(self, node: ast.BoolOp) -> tuple[_T | None, Fn | None]:
        parts = [self.check(v) for v in node.values]
        if any(t is None for t, _ in parts):
            return None, None
        for value, (t, _) in zip(node.values, parts):
            if t.kind != "bool":
                word = "and" if isinstance(node.op, ast.And) else "or"
                self.problem("G009", f"`{word}` needs true/false operands, got {self.kind_text(t)}", value,
                             "compare it, e.g. `speed > 0`")
                return None, None
        truths = [t.truth for t, _ in parts]
        fns = tuple(f for _, f in parts)
        is_and = isinstance(node.op, ast.And)
        if is_and:
            truth = False if False in truths else (True if all(x is True for x in truths) else None)
        else:
            truth = True if True in truths else (False if all(x is False for x in truths) else None)
        if len(fns) == 2:  # the common case, without the loop
            x, y = fns
            fn = (lambda env: bool(x(env) and y(env))) if is_and else (lambda env: bool(x(env) or y(env)))
        elif is_and:
            def fn(env: Env, fns: tuple = fns) -> bool:
                for f in fns:
                    if not f(env):
                        return False
                return True
        else:
            def fn(env: Env, fns: tuple = fns) -> bool:
                for f in fns:
                    if f(env):
                        return True
                return False
        return _T("bool", truth=truth), fn

    def _Compare(self, node: ast.Compare) -> tuple[_T | None, Fn | None]:
        operands = [node.left] + list(node.comparators)
        if any(type(op) not in _COMPARE for op in node.ops):
            self.problem("G010", f"`{self.source(node)}` uses `in`/`is`, which guards do not support", node,
                         "use == and !=")
            return None, None
        checked = [self.check(o) for o in operands]
        if any(t is None for t, _ in checked):
            return None, None
        truths: list[bool | None] = []
        fns = []
        for i, op in enumerate(node.ops):
            (a, fa), (b, fb) = checked[i], checked[i + 1]
            kind = type(op)
            truth = self.compare_types(kind, a, b, operands[i], operands[i + 1])
            if truth == "error":
                return None, None
            truths.append(truth)
            fns.append((_COMPARE[kind], fa, fb))
        truth = False if False in truths else (True if all(x is True for x in truths) else None)
        if len(fns) == 1:
            cmp, fa, fb = fns[0]
            return _T("bool", truth=truth), (lambda env: cmp(fa(env), fb(env)))
        chain = tuple(fns)

        def fn(env: Env) -> bool:
            for cmp, fa, fb in chain:
                if not cmp(fa(env), fb(env)):
                    return False
            return True
        return _T("bool", truth=truth), fn

    def compare_types(self, op: type, a: _T, b: _T, na: ast.AST, nb: ast.AST) -> bool | None | str:
        text = _OP_TEXT[op]
        if a.kind == "number" and b.kind == "number":
            return _interval_compare(op, a, b)
        equality = op in (ast.Eq, ast.NotEq)
        if {a.kind, b.kind} <= {"enum", "str"} and "enum" in (a.kind, b.kind):
            if not equality:
                self.problem("G009", f"enum values can only be compared with == or !=, not {text}", na)
                return "error"
            enum, other, other_node = (a, b, nb) if a.kind == "enum" else (b, a, na)
            if other.kind == "str" and other.const not in enum.values:
                self.problem("G004", f"{other.const!r} is not a value of this enum", other_node,
                             f"did you mean {did_you_mean(other.const, enum.values)!r}?"
                             if did_you_mean(other.const, enum.values) else
                             f"values: {', '.join(map(repr, enum.values))}")
                return "error"
            if other.kind == "enum" and set(other.values) != set(enum.values):
                return None
            return None
        if a.kind == b.kind and a.kind in ("bool", "str") and equality:
            if a.truth is not None and b.truth is not None or (a.has_const and b.has_const):
                same = a.const == b.const
                return same if op is ast.Eq else not same
            return None
        self.problem("G009", f"cannot compare {self.kind_text(a)} with {self.kind_text(b)} using {text}", na,
                     "vec2 values compare through .x, .y or length(); enums with quoted values")
        return "error"

    def _Call(self, node: ast.Call) -> tuple[_T | None, Fn | None]:
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else self.source(node.func)
            guess = did_you_mean(name, FUNCTIONS) if isinstance(name, str) else None
            self.problem("G010", f"function {name!r} is not available in guards", node.func,
                         f"did you mean {guess!r}?" if guess else f"functions: {', '.join(FUNCTIONS)}")
            return None, None
        name = node.func.id
        if node.keywords:
            self.problem("G010", f"{name}() takes no keyword arguments", node)
            return None, None
        args = [self.check(a) for a in node.args]
        if any(t is None for t, _ in args):
            return None, None
        counts = {"abs": (1, 1), "length": (1, 1), "clamp": (3, 3), "min": (2, 99), "max": (2, 99)}
        lo_n, hi_n = counts[name]
        if not lo_n <= len(args) <= hi_n:
            want = f"{lo_n}" if lo_n == hi_n else f"at least {lo_n}"
            self.problem("G009", f"{name}() takes {want} argument{'s' if lo_n > 1 else ''}, got {len(args)}", node)
            return None, None
        if name == "length":
            t, f = args[0]
            if t.kind != "vec2":
                self.problem("G009", f"length() needs a vec2 variable, got {self.kind_text(t)}", node.args[0])
                return None, None
            bound = t.hi if math.isfinite(t.hi) else _INF
            return _T("number", lo=0.0, hi=bound), (lambda env, f=f: math.hypot(*f(env)))
        for a, (t, _) in zip(node.args, args):
            if t.kind != "number":
                self.problem("G009", f"{name}() needs numbers, got {self.kind_text(t)}", a)
                return None, None
        ts = [t for t, _ in args]
        fs = tuple(f for _, f in args)
        is_int = all(t.is_int for t in ts)
        if name == "abs":
            t, f = args[0]
            lo = 0.0 if t.lo <= 0.0 <= t.hi else min(abs(t.lo), abs(t.hi))
            return _T("number", is_int=is_int, lo=lo, hi=max(abs(t.lo), abs(t.hi))), (lambda env, f=f: abs(f(env)))
        if name == "min":
            return _T("number", is_int=is_int, lo=min(t.lo for t in ts), hi=min(t.hi for t in ts)), (
                lambda env, fs=fs: min(f(env) for f in fs))
        if name == "max":
            return _T("number", is_int=is_int, lo=max(t.lo for t in ts), hi=max(t.hi for t in ts)), (
                lambda env, fs=fs: max(f(env) for f in fs))
        (v, fv), (lo_t, flo), (hi_t, fhi) = args
        # clamp(v, a, b) = min(max(v, a), b) is non-decreasing in every argument, so bounds map to bounds.
        out = _T("number", is_int=is_int, lo=min(max(v.lo, lo_t.lo), hi_t.lo), hi=min(max(v.hi, lo_t.hi), hi_t.hi))
        return out, (lambda env: min(max(fv(env), flo(env)), fhi(env)))

    @staticmethod
    def kind_text(t: _T) -> str:
        return {"number": "a number", "bool": "true/false", "str": "a string", "enum": "an enum",
                "vec2": "a vec2"}.get(t.kind, t.kind)


def _interval_compare(op: type, a: _T, b: _T) -> bool | None:
    """True/False when the comparison holds for every/no value in the bounds, else None."""
    if op is ast.Gt:
        return True if a.lo > b.hi else (False if a.hi <= b.lo else None)
    if op is ast.GtE:
        return True if a.lo >= b.hi else (False if a.hi < b.lo else None)
    if op is ast.Lt:
        return True if a.hi < b.lo else (False if a.lo >= b.hi else None)
    if op is ast.LtE:
        return True if a.hi <= b.lo else (False if a.lo > b.hi else None)
    disjoint = a.hi < b.lo or b.hi < a.lo
    point = a.lo == a.hi == b.lo == b.hi
    if op is ast.Eq:
        return False if disjoint else (True if point else None)
    return True if disjoint else (False if point else None)


def check_guard(text: str | bool | None, variables: Mapping[str, VarInfo]) -> GuardCheck:
    """Parse and type-check a guard; on success `fn(env) -> bool` is set (env maps names to values)."""
    if text is None:
        return GuardCheck(truth=True, fn=lambda env: True)
    if isinstance(text, bool):
        return GuardCheck(truth=text, fn=(lambda env, v=text: v))
    if not text.strip():
        return GuardCheck([GuardProblem("G008", "empty guard", 0, 0, "remove `when:` or write a condition")])
    if len(text) > MAX_GUARD_CHARS:
        return GuardCheck([GuardProblem("G008", f"guard of {len(text)} characters is too long "
                                        f"(at most {MAX_GUARD_CHARS})", 0, 0, "split it over several transitions")])
    if "\x00" in text:
        return GuardCheck([GuardProblem("G008", "guard does not parse: it contains a NUL character", 0, 0,
                                        "remove the control character")])
    if "\n" in text.strip():
        text = " ".join(text.split())
    try:
        with warnings.catch_warnings():
            # Python's own SyntaxWarnings (e.g. "invalid decimal literal") must not leak; errors are ours.
            warnings.simplefilter("ignore")
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        col = (exc.offset or 1) + (len(text) - len(text.lstrip()))
        hint = "use `and`, `or`, `not` (not && || !)" if any(s in text for s in ("&&", "||", "!")) and "!=" not in text \
            else "check parentheses and operators"
        msg = exc.msg if exc.msg else "invalid syntax"
        return GuardCheck([GuardProblem("G008", f"guard does not parse: {msg}", col, 0, hint)])
    except (ValueError, RecursionError, MemoryError) as exc:
        return GuardCheck([GuardProblem("G008", f"guard does not parse: {exc}", 0, 0)])
    checker = _Checker(text.strip(), variables)
    lead = len(text) - len(text.lstrip())
    try:
        t, fn = checker.check(tree.body)
    except RecursionError:
        return GuardCheck([GuardProblem("G008", "guard is nested too deeply", 0, 0)])
    problems = [
        GuardProblem(p.code, p.message, p.col + lead if p.col else 0, p.end_col + lead if p.end_col else 0, p.hint)
        for p in checker.problems
    ]
    if t is not None and t.kind != "bool" and not problems:
        problems.append(GuardProblem("G009", f"a guard must be true/false, this is {_Checker.kind_text(t)}", 0, 0,
                                     "compare it, e.g. `speed > 0.1`"))
    if problems:
        return GuardCheck(problems, None, checker.names, None)
    return GuardCheck([], t.truth, checker.names, fn)


__all__ = ["BUILTIN_NAMES", "FUNCTIONS", "GuardCheck", "GuardProblem", "VarInfo", "check_guard"]
