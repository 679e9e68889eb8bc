"""Did-you-mean suggestions for misspelt names (states, variables, tags, fields)."""

from __future__ import annotations

import difflib
from typing import Iterable


def did_you_mean(name: str, candidates: Iterable[str], *, cutoff: float = 0.6) -> str | None:
    """The candidate closest to `name`, or None when nothing is close enough.

    A case-insensitive exact match wins; then difflib's ratio (≥ cutoff); then a candidate that
    `name` is a prefix of (≥ 3 characters). Ties go to the first candidate in the given order.
    """
    names = [c for c in dict.fromkeys(candidates) if isinstance(c, str)]
    if not isinstance(name, str) or not names or name in names:
        return None
    lowered = name.lower()
    for c in names:
        if c.lower() == lowered:
            return c
    close = difflib.get_close_matches(name, names, n=1, cutoff=cutoff)
    if close:
        return close[0]
    if len(name) >= 3:
        for c in names:
            if c.lower().startswith(lowered):
                return c
    return None


def suggestion_hint(name: str, candidates: Iterable[str], *, what: str = "names", show: int = 8) -> str:
    """`did you mean 'walk'?` or, failing that, the list of valid names (at most `show` of them)."""
    names = list(dict.fromkeys(candidates))
    guess = did_you_mean(name, names)
    if guess is not None:
        return f"did you mean {guess!r}?"
    if not names:
        return f"no {what} are declared"
    listed = ", ".join(repr(n) for n in names[:show])
    more = f" (and {len(names) - show} more)" if len(names) > show else ""
    return f"valid {what}: {listed}{more}"
