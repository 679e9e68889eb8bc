"""The tag-query language: `walk | run`, `(walk | run) & !crouch`, compiled to a per-frame mask.

Grammar (precedence `!` > `&` > `|`, left associative, parentheses group):

    query   := or
    or      := and ("|" and)*
    and     := not ("&" not)*
    not     := "!" not | atom
    atom    := NAME | "(" or ")"

NAME is letters, digits, `_`, `-`, `.` and `:` (so file-derived tags such as `walk-back` work). A
query is parsed by hand (never `eval`), checked against the database's tag names, and evaluated as
bit tests on the (F,) uint64 tag bits. An empty query (None or blank) selects every frame.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from engine.core.errors import TagQueryError

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_\-.:]*")
_OPERATORS = "&|!()"


@dataclass(frozen=True)
class Token:
    """One lexical token; `col` is its 1-based column in the query text."""

    kind: str  # "name", "&", "|", "!", "(", ")", "end"
    text: str
    col: int


@dataclass(frozen=True)
class Name:
    name: str
    col: int


@dataclass(frozen=True)
class Not:
    operand: "Node"


@dataclass(frozen=True)
class And:
    operands: tuple["Node", ...]


@dataclass(frozen=True)
class Or:
    operands: tuple["Node", ...]


Node = Name | Not | And | Or


def tokenize(text: str) -> list[Token]:
    """Split a query into tokens; an unexpected character is a TagQueryError at its column."""
    tokens: list[Token] = []
    i = 0
    while i < len(text):
        ch = text[i]
        if ch.isspace():
            i += 1
            continue
        if ch in _OPERATORS:
            tokens.append(Token(ch, ch, i + 1))
            i += 1
            continue
        match = _NAME.match(text, i)
        if match is None:
            hint = "use & for and, | for or, ! for not" if ch in "~^,+" or text.startswith(("&&", "||"), i) else None
            raise TagQueryError(
                f"unexpected character {ch!r} at column {i + 1} of tag query {text!r}", col=i + 1, hint=hint
            )
        tokens.append(Token("name", match.group(0), i + 1))
        i = match.end()
    tokens.append(Token("end", "", len(text) + 1))
    return tokens


class _Parser:
    """Recursive descent over the token list; one method per grammar rule."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = tokenize(text)
        self.pos = 0

    def peek(self) -> Token:
        return self.tokens[self.pos]

    def take(self) -> Token:
        token = self.tokens[self.pos]
        self.pos += 1
        return token

    def fail(self, token: Token, expected: str) -> TagQueryError:
        found = "the end of the query" if token.kind == "end" else repr(token.text)
        return TagQueryError(
            f"expected {expected} but found {found} at column {token.col} of tag query {self.text!r}",
            col=token.col,
        )

    def parse(self) -> Node:
        node = self.parse_or()
        token = self.peek()
        if token.kind != "end":
            if token.kind == ")":
                raise TagQueryError(
                    f"unmatched ')' at column {token.col} of tag query {self.text!r}", col=token.col
                )
            raise self.fail(token, "'&', '|' or the end of the query")
        return node

    def parse_or(self) -> Node:
        operands = [self.parse_and()]
        while self.peek().kind == "|":
            self.take()
            operands.append(self.parse_and())
        return operands[0] if len(operands) == 1 else Or(tuple(operands))

    def parse_and(self) -> Node:
        operands = [self.parse_not()]
        while self.peek().kind == "&":
            self.take()
            operands.append(self.parse_not())
        return operands[0] if len(operands) == 1 else And(tuple(operands))

    def parse_not(self) -> Node:
        if self.peek().kind == "!":
            self.take()
            return Not(self.parse_not())
        return self.parse_atom()

    def parse_atom(self) -> Node:
        token = self.take()
        if token.kind == "name":
            return Name(token.text, token.col)
        if token.kind == "(":
            node = self.parse_or()
            close = self.take()
            if close.kind != ")":
                if close.kind == "end":
                    raise TagQueryError(
                        f"'(' at column {token.col} of tag query {self.text!r} is never closed",
                        col=token.col,
                        hint="add a ')'",
                    )
                raise self.fail(close, "')'")
            return node
        raise self.fail(token, "a tag name, '!' or '('")


def parse(text: str) -> Node | None:
    """The syntax tree of a query; None for an empty query (every frame)."""
    if text is None or not str(text).strip():
        return None
    return _Parser(str(text)).parse()


def to_text(node: Node | None) -> str:
    """Canonical text of a tree: single spaces, parentheses only where precedence needs them."""
    if node is None:
        return ""
    if isinstance(node, Name):
        return node.name
    if isinstance(node, Not):
        inner = to_text(node.operand)
        return "!" + (inner if isinstance(node.operand, (Name, Not)) else f"({inner})")
    if isinstance(node, And):
        return " & ".join(f"({to_text(o)})" if isinstance(o, Or) else to_text(o) for o in node.operands)
    return " | ".join(to_text(o) for o in node.operands)


def normalise_query(text: str | None) -> str:
    """Canonical form of a query (the subset cache key); syntax errors raise TagQueryError."""
    return to_text(parse(text)) if text is not None else ""


def names_in(node: Node | None) -> list[Name]:
    """Every tag name the query mentions, in text order."""
    if node is None:
        return []
    if isinstance(node, Name):
        return [node]
    if isinstance(node, Not):
        return names_in(node.operand)
    return [n for o in node.operands for n in names_in(o)]


def check_names(text: str, node: Node | None, tag_names: tuple[str, ...]) -> None:
    """TagQueryError for the first name that is not a tag of the database, with a close match."""
    known = set(tag_names)
    for name in names_in(node):
        if name.name not in known:
            close = difflib.get_close_matches(name.name, tag_names, n=1, cutoff=0.5)
            hint = f"did you mean {close[0]!r}?" if close else (
                f"known tags: {', '.join(tag_names)}" if tag_names else "this database has no tags"
            )
            raise TagQueryError(
                f"unknown tag {name.name!r} at column {name.col} of tag query {text!r}", col=name.col, hint=hint
            )


def evaluate(node: Node | None, tag_bits: npt.NDArray[np.uint64], tag_names: tuple[str, ...]) -> npt.NDArray[np.bool_]:
    """(F,) bool mask of the frames a checked tree selects."""
    frames = len(tag_bits)
    if node is None:
        return np.ones(frames, dtype=bool)
    if isinstance(node, Name):
        bit = np.uint64(1) << np.uint64(tag_names.index(node.name))
        return (tag_bits & bit) != 0
    if isinstance(node, Not):
        return ~evaluate(node.operand, tag_bits, tag_names)
    # A run of plain names under | (or &) is one bit test against a combined mask.
    plain = [o for o in node.operands if isinstance(o, Name)]
    rest = [o for o in node.operands if not isinstance(o, Name)]
    combined = np.uint64(0)
    for o in plain:
        combined |= np.uint64(1) << np.uint64(tag_names.index(o.name))
    if isinstance(node, Or):
        mask = (tag_bits & combined) != 0 if plain else np.zeros(frames, dtype=bool)
        for o in rest:
            mask |= evaluate(o, tag_bits, tag_names)
    else:
        mask = (tag_bits & combined) == combined if plain else np.ones(frames, dtype=bool)
        for o in rest:
            mask &= evaluate(o, tag_bits, tag_names)
    return mask


def compile_mask(
    text: str | None, tag_bits: npt.NDArray[np.uint64], tag_names: tuple[str, ...]
) -> npt.NDArray[np.bool_]:
    """Parse, check and evaluate a query: (F,) bool mask; None or blank selects every frame."""
    node = parse(text) if text is not None else None
    check_names(str(text), node, tuple(tag_names))
    return evaluate(node, np.asarray(tag_bits, dtype=np.uint64), tuple(tag_names))
