"""Tag queries: grammar, precedence, canonical form, errors with columns and did-you-mean."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.core.errors import TagQueryError
from engine.database import tagquery
from engine.database.model import MotionDatabase

TAGS = ("walk", "run", "crouch", "idle", "walk-back")


def bits_from(flags: np.ndarray) -> np.ndarray:
    """(F, T) bool -> (F,) uint64 tag bits."""
    out = np.zeros(len(flags), dtype=np.uint64)
    for i in range(flags.shape[1]):
        out |= flags[:, i].astype(np.uint64) << np.uint64(i)
    return out


@pytest.fixture(scope="module")
def flags() -> np.ndarray:
    rng = np.random.default_rng(3)
    return rng.random((200, len(TAGS))) < 0.4


@pytest.fixture()
def db(flags) -> MotionDatabase:
    features = np.random.default_rng(0).normal(size=(len(flags), 4))
    return MotionDatabase.from_arrays(features, tag_names=TAGS, tag_bits=bits_from(flags))


def test_single_names_select_their_bit(db, flags):
    for i, name in enumerate(TAGS):
        np.testing.assert_array_equal(db.frame_mask(name), flags[:, i])


def test_operators_and_parentheses(db, flags):
    walk, run, crouch, idle, back = flags.T
    np.testing.assert_array_equal(db.frame_mask("(walk | run) & !crouch"), (walk | run) & ~crouch)
    np.testing.assert_array_equal(db.frame_mask("walk & run"), walk & run)
    np.testing.assert_array_equal(db.frame_mask("!!walk"), walk)
    np.testing.assert_array_equal(db.frame_mask("walk-back|idle"), back | idle)
    np.testing.assert_array_equal(db.frame_mask("!(walk & run) | idle"), ~(walk & run) | idle)


def test_precedence_not_over_and_over_or(db, flags):
    walk, run, crouch, idle, _ = flags.T
    # `|` binds loosest: walk | (run & crouch), not (walk | run) & crouch
    np.testing.assert_array_equal(db.frame_mask("walk | run & crouch"), walk | (run & crouch))
    assert not np.array_equal(walk | (run & crouch), (walk | run) & crouch)
    # `!` binds tightest: (!walk) & run
    np.testing.assert_array_equal(db.frame_mask("!walk & run"), ~walk & run)
    assert not np.array_equal(~walk & run, ~(walk & run))
    np.testing.assert_array_equal(db.frame_mask("idle & !walk | run & crouch"), (idle & ~walk) | (run & crouch))


def test_empty_query_selects_everything(db):
    assert db.frame_mask(None).all()
    assert db.frame_mask("   ").all()


def test_canonical_form():
    assert tagquery.normalise_query("  walk|run ") == "walk | run"
    assert tagquery.normalise_query("(walk | run) & ! crouch") == "(walk | run) & !crouch"
    assert tagquery.normalise_query("((walk))") == "walk"
    assert tagquery.normalise_query("!(a & b)") == "!(a & b)"
    assert tagquery.normalise_query("a | (b & c)") == "a | b & c"


@pytest.mark.parametrize(
    ("query", "col", "fragment"),
    [
        ("walk &", 7, "end of the query"),
        ("walk | | run", 8, "'|'"),
        ("(walk | run", 1, "never closed"),
        ("walk)", 5, "unmatched ')'"),
        ("walk run", 6, "'run'"),
        ("walk && run", 7, "'&'"),
        ("walk $ run", 6, "unexpected character"),
        ("", None, None),
    ],
)
def test_syntax_errors_report_the_column(db, query, col, fragment):
    if col is None:
        assert db.frame_mask(query).all()
        return
    with pytest.raises(TagQueryError) as info:
        db.frame_mask(query)
    assert info.value.col == col
    assert fragment in info.value.message


def test_unknown_tag_has_did_you_mean_and_column(db):
    with pytest.raises(TagQueryError) as info:
        db.frame_mask("run | wlak")
    assert info.value.col == 7
    assert "'wlak'" in info.value.message
    assert info.value.hint == "did you mean 'walk'?"
    with pytest.raises(TagQueryError) as info:
        db.frame_mask("zzzzzz")
    assert "known tags" in info.value.hint


def test_no_eval_of_python(db):
    with pytest.raises(TagQueryError):
        db.frame_mask("__import__('os')")


NAMES = st.sampled_from(TAGS)


def expressions():
    return st.recursive(
        NAMES,
        lambda inner: st.one_of(
            st.builds(lambda a: f"!{a}", inner),
            st.builds(lambda a, b: f"({a} & {b})", inner, inner),
            st.builds(lambda a, b: f"({a} | {b})", inner, inner),
        ),
        max_leaves=8,
    )


def reference(expr: str, flags: np.ndarray) -> np.ndarray:
    """Evaluate a fully parenthesised expression with Python's own precedence on numpy arrays."""
    env = {name.replace("-", "_"): flags[:, i] for i, name in enumerate(TAGS)}
    text = expr.replace("walk-back", "walk_back").replace("!", "~")
    return eval(text, {"__builtins__": {}}, env)  # test oracle only, never in the engine


@settings(max_examples=60, deadline=None)
@given(expressions())
def test_matches_a_reference_evaluator(expr):
    flags = np.random.default_rng(11).random((64, len(TAGS))) < 0.5
    got = tagquery.compile_mask(expr, bits_from(flags), TAGS)
    np.testing.assert_array_equal(got, reference(expr, flags))
    # the canonical text means the same thing
    again = tagquery.compile_mask(tagquery.normalise_query(expr), bits_from(flags), TAGS)
    np.testing.assert_array_equal(again, got)


def test_sixty_four_tags_use_the_top_bit():
    names = tuple(f"t{i}" for i in range(64))
    bits = np.array([np.uint64(1) << np.uint64(63), np.uint64(1)], dtype=np.uint64)
    mask = tagquery.compile_mask("t63", bits, names)
    np.testing.assert_array_equal(mask, [True, False])
    np.testing.assert_array_equal(tagquery.compile_mask("t0 & !t63", bits, names), [False, True])
