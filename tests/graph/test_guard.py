"""The guard language: whitelist, type checking, interval analysis, compiled closures."""

from __future__ import annotations

import math

import pytest

from engine.graph.guard import VarInfo, check_guard

V = {
    "speed": VarInfo("speed", "float", lo=0.0, hi=10.0),
    "free": VarInfo("free", "float"),
    "n": VarInfo("n", "int", lo=0, hi=5),
    "crouch": VarInfo("crouch", "bool"),
    "gait": VarInfo("gait", "enum", values=("walk", "run")),
    "move": VarInfo("move", "vec2", lo=-1.0, hi=1.0),
    "jump": VarInfo("jump", "trigger"),
}
ENV = {"speed": 3.0, "free": -2.0, "n": 2, "crouch": False, "gait": "run", "move": (0.3, 0.4), "time_in_state": 1.5}


@pytest.mark.parametrize("text, expected", [
    ("speed > 2.5 and not crouch", True),
    ("speed > 2.5 and crouch", False),
    ("gait == 'run' or length(move) >= 0.8", True),
    ("gait != \"run\"", False),
    ("length(move) == 0.5", True),
    ("move.x < move.y", True),
    ("1 < speed < 4", True),
    ("1 < speed < 2", False),
    ("abs(free) == 2 and min(speed, 1, 2) == 1 and max(n, 7) == 7", True),
    ("clamp(free, 0, 1) == 0 and clamp(speed, 0, 1) == 1", True),
    ("speed * 2 - n / 4 == 5.5", True),
    ("speed % 2 == 1", True),
    ("speed / 0 == 0 and n % 0 == 0", True),  # division by zero is 0, never an exception
    ("-speed < 0 and +speed > 0", True),
    ("time_in_state > 1.0", True),
    ("true and not false", True),
    ("crouch == false", True),
    ("(speed > 1 or crouch) and n >= 2", True),
])
def test_guards_evaluate(text, expected):
    check = check_guard(text, V)
    assert check.problems == []
    assert check.fn(dict(ENV)) is expected


@pytest.mark.parametrize("text, code, col", [
    ("speed && crouch", "G008", None),
    ("speed >", "G008", None),
    ("", "G008", 0),
    ("foo > 1", "G002", 1),
    ("speed > 1 and gait == run", "G002", 23),
    ("gait == 'rnu'", "G004", 9),
    ("jump", "G024", 1),
    ("speed", "G009", 0),
    ("not speed", "G009", 5),
    ("speed and crouch", "G009", 1),
    ("gait < 'run'", "G009", 1),
    ("move > 1", "G009", 1),
    ("move.z > 0", "G009", 1),
    ("speed.x > 0", "G009", 1),
    ("length(speed) > 1", "G009", 8),
    ("clamp(speed, 1) > 0", "G009", 1),
    ("abs(gait) > 0", "G009", 5),
    ("speed + crouch > 1", "G009", 9),
    ("__import__('os').system('x')", "G010", None),
    ("open('f') == 1", "G010", 1),
    ("speed ** 2 > 1", "G010", 1),
    ("[1][0] == 1", "G010", 1),
    ("speed if crouch else 1", "G010", 1),
    ("gait in ('run',)", "G010", 1),
    ("speed.__class__ == 1", "G009", 1),
    ("lambda: 1", "G010", 1),
    ("max(speed, key=1) > 0", "G010", 1),
    ("~n > 0", "G010", 1),
    ("'a' + 'b' == 'ab'", "G009", 1),
])
def test_guard_problems(text, code, col):
    check = check_guard(text, V)
    assert check.fn is None
    assert check.problems and check.problems[0].code == code, check.problems
    if col is not None:
        assert check.problems[0].col == col


def test_unknown_name_hints():
    p = check_guard("sped > 1", V).problems[0]
    assert p.hint == "did you mean 'speed'?"
    p = check_guard("gait == run", V).problems[0]
    assert "quote it" in p.hint


@pytest.mark.parametrize("text, truth", [
    ("speed > 20", False), ("speed >= 0", True), ("speed < 0", False), ("speed <= 10", True),
    ("speed == 11", False), ("speed != 11", True), ("n > 5", False), ("free > 100", None),
    ("speed > 20 or crouch", None), ("speed > 20 and crouch", False), ("speed >= 0 or crouch", True),
    ("not (speed > 20)", True), ("abs(speed - 5) <= 5", True), ("length(move) > 2", False),
    ("clamp(free, 0, 1) > 1", False), ("speed * 2 > 20", False), ("speed + n > 15", False),
    ("move.x > 1", False), ("true", True), ("false", False), ("crouch == crouch", None), ("1 < 2", True),
])
def test_constant_truth_from_ranges(text, truth):
    assert check_guard(text, V).truth is truth


def test_bool_and_none_guards():
    assert check_guard(None, V).truth is True and check_guard(None, V).fn({}) is True
    assert check_guard(False, V).truth is False and check_guard(False, V).fn({}) is False


def test_names_collected_and_multiline():
    check = check_guard("speed > 1\n  and not crouch", V)
    assert check.problems == [] and check.names == {"speed", "crouch"}


def test_deep_nesting_is_a_problem_not_a_crash():
    text = "(" * 300 + "speed > 1" + ")" * 300
    check = check_guard(text, V)
    assert check.fn is not None or check.problems[0].code == "G008"
    text = " and ".join(["speed > 1"] * 2000)
    check = check_guard(text, V)
    assert check.fn is not None and check.fn(dict(ENV)) is True


def test_nan_free_interval_product():
    # 0 * inf bounds must not poison the analysis with NaN
    check = check_guard("free * 0 > 1", V)
    assert check.problems == [] and check.truth is None and check.fn(dict(ENV)) is False
    assert not math.isnan(0.0)


def test_python_syntax_warnings_do_not_leak(recwarn):
    for text in ("1x > 2", "speed > 1is", "0o9 > 1"):
        assert check_guard(text, V).problems[0].code in ("G008", "G002")
    assert not [w for w in recwarn if issubclass(w.category, SyntaxWarning)]
