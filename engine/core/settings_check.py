"""Range and type checks for frozen settings dataclasses, run once at construction (`__post_init__`).

A settings class lists one `Rule` per field (`number`, `flag`, `choice`, `instance`, `point`, or `free` with
the reason the field takes any value); `check_fields` raises a `SettingsError` naming the first bad field,
its value, what was expected and a fix (its default), in one line. Reads of the fields cost what they did
(the checks run in `__post_init__` only, which `dataclasses.replace` calls too).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from engine.core.errors import StatematchError

_INF = math.inf
_BOOLS = (bool, np.bool_)


class SettingsError(StatematchError):
    """A settings field given a value it cannot take. `owner.field` names it; `field` alone is its key
    (a YAML loader locates it at that key)."""

    def __init__(self, message: str, *, owner: str, field: str, hint: str | None = None) -> None:
        super().__init__(message, hint=hint)
        self.owner = owner
        self.field = field


@dataclass(frozen=True)
class Rule:
    """What one field accepts; `test(value)` is None when fine, else what was expected (a phrase)."""

    test: Callable[[Any], str | None]
    expected: str  # the whole range in words: "a number >= 0"
    note: str = ""  # what the field means, for the hint
    bounds: tuple[float, float, bool, bool, bool] | None = None  # a number's (lo, hi, lo_open, hi_open, inf_ok)


def _is_real(value: Any) -> bool:
    kind = type(value)
    if kind is float or kind is int:
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, _BOOLS)


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool, inf_ok: bool) -> str:
    if lo == -_INF and hi == _INF:
        text = "a number"
    elif hi == _INF:
        text = f"a number {'>' if lo_open else '>='} {lo:g}"
    elif lo == -_INF:
        text = f"a number {'<' if hi_open else '<='} {hi:g}"
    else:
        text = f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if inf_ok and hi == _INF:
        text += " (inf allowed)"
    elif not inf_ok:
        text = text.replace("a number", "a finite number", 1)
    return text


def number(lo: float = -_INF, hi: float = _INF, *, lo_open: bool = False, hi_open: bool = False,
           inf_ok: bool = False, note: str = "", hi_text: str | None = None) -> Rule:
    """A real number (not a bool, never NaN) within [lo, hi] (ends open as asked); +inf only with inf_ok."""
    expected = _interval(lo, hi, lo_open, hi_open, inf_ok)
    if hi_text is not None:
        expected = expected.replace(f"{hi:g}", hi_text)

    def test(value: Any) -> str | None:
        kind = type(value)
        if kind is not float and kind is not int:
            if not _is_real(value):
                return expected
            value = float(value)
        if not lo <= value <= hi:  # NaN fails here too
            return expected
        if value - value != 0.0 and not (inf_ok and value > 0.0):  # +-inf
            return expected
        if (lo_open and value == lo) or (hi_open and value == hi):
            return expected
        return None
    return Rule(test, expected, note, (lo, hi, lo_open, hi_open, inf_ok))


def flag(note: str = "") -> Rule:
    """true or false (a Python or numpy bool; not 0 / 1 or a string)."""
    def test(value: Any) -> str | None:
        return None if isinstance(value, _BOOLS) else "true or false"
    return Rule(test, "true or false", note)


def choice(*values: str, note: str = "") -> Rule:
    """One of the given strings."""
    expected = "one of " + ", ".join(repr(v) for v in values)

    def test(value: Any) -> str | None:
        return None if isinstance(value, str) and value in values else expected
    return Rule(test, expected, note)


def instance(kind: type, note: str = "") -> Rule:
    """An instance of `kind` (a nested settings object, itself checked when it was made)."""
    expected = f"a {kind.__name__}"

    def test(value: Any) -> str | None:
        return None if isinstance(value, kind) else expected
    return Rule(test, expected, note)


def point(size: int, note: str = "") -> Rule:
    """A sequence of `size` finite real numbers."""
    expected = f"{size} finite numbers"

    def test(value: Any) -> str | None:
        if isinstance(value, (str, bytes, Mapping)):
            return expected
        try:
            items = list(value)
        except TypeError:
            return expected
        ok = len(items) == size and all(_is_real(v) and math.isfinite(float(v)) for v in items)
        return None if ok else expected
    return Rule(test, expected, note)


def custom(test: Callable[[Any], str | None], expected: str, note: str = "") -> Rule:
    """A rule of a field's own (`test` returns None or the expectation the value failed)."""
    return Rule(test, expected, note)


def free(why: str) -> Rule:
    """A field that takes any value, and why (the every-field test accepts a rule or such a reason)."""
    return Rule(lambda value: None, "any value", why)


def describe(value: Any) -> str:
    """A short, one-line picture of a bad value."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    kind = type(value).__name__
    return text if kind in ("float", "int", "str", "bool") else f"{text} ({kind})"


_PLANS: dict[tuple[type, int], tuple[tuple[str, Rule], ...]] = {}


def check_fields(obj: Any, rules: Mapping[str, Rule]) -> None:
    """SettingsError for the first field of dataclass `obj` whose value its rule refuses."""
    key = (type(obj), id(rules))
    plan = _PLANS.get(key)
    if plan is None:  # the fields with a rule, in field order, once per class
        plan = _PLANS[key] = tuple((f.name, rules[f.name]) for f in dataclasses.fields(obj) if f.name in rules)
    for name, rule in plan:
        value = getattr(obj, name)
        expected = rule.test(value)
        if expected is not None:
            _refuse(obj, name, rule, value, expected)


def _refuse(obj: Any, name: str, rule: Rule, value: Any, expected: str) -> None:
    owner = type(obj).__name__
    f = next(f for f in dataclasses.fields(obj) if f.name == name)
    default = f.default if f.default is not dataclasses.MISSING else None
    if isinstance(default, _BOOLS):  # as YAML (the graph's and manifest's settings) writes it
        fix = f"set it to e.g. the default {'true' if default else 'false'}"
    elif default is not None and _is_real(default):
        fix = f"set it to e.g. the default {default:g}"
    elif default is not None:
        fix = f"set it to e.g. the default {default!r}"
    else:
        fix = f"give {expected}"
    if rule.note:
        fix = f"{name}: {rule.note}; {fix}"
    raise SettingsError(f"{owner}.{name}: expected {expected}, got {describe(value)}",
                        owner=owner, field=name, hint=fix)


def unchecked(cls: type, rules: Mapping[str, Rule]) -> list[str]:
    """Fields of dataclass `cls` without a rule, and rules naming no field (both should be empty)."""
    names = [f.name for f in dataclasses.fields(cls)]
    return [n for n in names if n not in rules] + [f"(no field) {n}" for n in rules if n not in names]


__all__ = ["Rule", "SettingsError", "check_fields", "choice", "custom", "describe", "flag", "free", "instance",
           "number", "point", "unchecked"]
