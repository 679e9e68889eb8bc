"""Property tests of guards: compiled closures agree with an independent evaluation of the same tree,
and the range analysis is sound (an "always"/"never" verdict holds for every in-range value)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from engine.graph.guard import VarInfo, check_guard

VARS = {"x": VarInfo("x", "float", lo=-5.0, hi=5.0), "y": VarInfo("y", "float", lo=0.0, hi=3.0),
        "n": VarInfo("n", "int", lo=0, hi=4), "b": VarInfo("b", "bool")}

# A tree is (text, fn(env) -> value). Numbers and booleans are built separately so every tree type-checks.
leaf_num = st.one_of(
    st.sampled_from([("x", lambda e: e["x"]), ("y", lambda e: e["y"]), ("n", lambda e: e["n"])]),
    st.integers(-6, 6).map(lambda k: (str(k), lambda e, k=k: k)),
    st.sampled_from([0.5, 1.25, 2.5]).map(lambda f: (repr(f), lambda e, f=f: f)),
)


def _num(children):
    def binop(pair, op):
        (ta, fa), (tb, fb) = pair
        fns = {"+": lambda e: fa(e) + fb(e), "-": lambda e: fa(e) - fb(e), "*": lambda e: fa(e) * fb(e)}
        return (f"({ta} {op} {tb})", fns[op])

    return st.one_of(
        st.tuples(st.tuples(children, children), st.sampled_from("+-*")).map(lambda p: binop(*p)),
        children.map(lambda a: (f"abs({a[0]})", lambda e, f=a[1]: abs(f(e)))),
        children.map(lambda a: (f"-{a[0]}", lambda e, f=a[1]: -f(e))),
        st.tuples(children, children).map(lambda p: (f"min({p[0][0]}, {p[1][0]})",
                                                     lambda e, a=p[0][1], b=p[1][1]: min(a(e), b(e)))),
        st.tuples(children, children).map(lambda p: (f"max({p[0][0]}, {p[1][0]})",
                                                     lambda e, a=p[0][1], b=p[1][1]: max(a(e), b(e)))),
    )


numbers = st.recursive(leaf_num, _num, max_leaves=6)
CMP = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b, ">=": lambda a, b: a >= b,
       "==": lambda a, b: a == b, "!=": lambda a, b: a != b}
comparisons = st.tuples(numbers, st.sampled_from(sorted(CMP)), numbers).map(
    lambda p: (f"{p[0][0]} {p[1]} {p[2][0]}", lambda e, a=p[0][1], op=CMP[p[1]], b=p[2][1]: op(a(e), b(e))))
leaf_bool = st.one_of(comparisons, st.just(("b", lambda e: e["b"])))


def _bool(children):
    return st.one_of(
        st.tuples(children, children).map(lambda p: (f"({p[0][0]} and {p[1][0]})",
                                                     lambda e, a=p[0][1], b=p[1][1]: a(e) and b(e))),
        st.tuples(children, children).map(lambda p: (f"({p[0][0]} or {p[1][0]})",
                                                     lambda e, a=p[0][1], b=p[1][1]: a(e) or b(e))),
        children.map(lambda a: (f"not {a[0]}", lambda e, f=a[1]: not f(e))),
    )


guards = st.recursive(leaf_bool, _bool, max_leaves=5)
envs = st.fixed_dictionaries({
    "x": st.floats(-5.0, 5.0, allow_nan=False), "y": st.floats(0.0, 3.0, allow_nan=False),
    "n": st.integers(0, 4), "b": st.booleans(),
})


@settings(max_examples=300, deadline=None)
@given(guards, st.lists(envs, min_size=1, max_size=8))
def test_compiled_guard_matches_reference_and_ranges_are_sound(guard, samples):
    text, reference = guard
    check = check_guard(text, VARS)
    assert check.problems == [], (text, check.problems)
    for env in samples:
        env = dict(env, time_in_state=0.0)
        expected = bool(reference(env))
        assert check.fn(env) is expected, text
        if check.truth is not None:
            assert expected is check.truth, (text, env)
    assert all(math.isfinite(env["x"]) for env in samples)
