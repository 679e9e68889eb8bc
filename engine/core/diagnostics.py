"""Located diagnostics for authored files, and their text, JSON and GitHub renderings.

A Diagnostic says where (file, 1-based line and column, include chain), how bad (error, warning, info),
what (a stable code documented in docs/diagnostics.md, and a message) and how to fix it (a hint).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Iterable, Mapping, Sequence

from engine.core.errors import StatematchError
from engine.core.suggest import did_you_mean
from engine.core.files import read_regular
from engine.core.yamlio import MAX_FILE_BYTES, Mark

__all__ = [
    "Diagnostic",
    "SEVERITIES",
    "did_you_mean",
    "from_error",
    "has_errors",
    "render",
    "render_github",
    "render_json",
    "render_text",
    "sort_diagnostics",
    "strict",
    "summary",
]

SEVERITIES = ("error", "warning", "info")

MAX_SNIPPET = 120
"""Longest stretch of a source line shown in a text diagnostic (longer lines show a window around the column)."""

# Codes for problems found while reading YAML itself (the graph and database layers add their own).
YAML_CODES = {
    "Y001": "YAML syntax error (includes unreadable characters and too-deep nesting)",
    "Y002": "duplicate mapping key",
    "Y003": "`!include` problem: file missing or unreadable, an include cycle, or a path refused by confinement "
    "(absolute, outside the include root, not a regular file)",
    "Y004": "unsupported YAML tag or key (only `!include` is supported; keys must be plain names)",
    "Y005": "file missing or unreadable",
    "Y006": "a size limit exceeded: file bytes, scalar or number length, include count or depth",
}


@dataclass(frozen=True)
class Diagnostic:
    """One problem (or remark) located in a source file; line and col are 1-based.

    end_col: the column just past the offending token on the same line (0 when unknown), for the caret.
    include_chain: `!include` sites that led to `file`, innermost first, as `(file, line, col)`.
    """

    file: str
    line: int
    col: int
    severity: str
    code: str
    message: str
    hint: str = ""
    end_col: int = 0
    include_chain: tuple[tuple[str, int, int], ...] = ()

    def __post_init__(self) -> None:
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity must be one of {SEVERITIES}, got {self.severity!r}")

    @classmethod
    def at(
        cls,
        mark: Mark,
        severity: str,
        code: str,
        message: str,
        hint: str | None = None,
    ) -> "Diagnostic":
        """A diagnostic at a YAML mark (its caret spans the token when it sits on one line)."""
        end_col = mark.end_col if mark.end_line == mark.line and mark.end_col > mark.col else 0
        return cls(
            file=mark.file,
            line=max(mark.line, 1),
            col=max(mark.col, 1),
            severity=severity,
            code=code,
            message=message,
            hint=hint or "",
            end_col=end_col,
            include_chain=tuple((m.file, m.line, m.col) for m in mark.include_chain),
        )

    @property
    def location(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"

    def to_dict(self) -> dict:
        """The JSON form: file, line, col, severity, code, message, hint, included_from."""
        return {
            "file": self.file,
            "line": self.line,
            "col": self.col,
            "severity": self.severity,
            "code": self.code,
            "message": self.message,
            "hint": self.hint,
            "included_from": [{"file": f, "line": line, "col": col} for f, line, col in self.include_chain],
        }


def from_error(error: StatematchError, code: str | None = None) -> Diagnostic:
    """A Diagnostic for a raised StatematchError (e.g. a YamlError from the loader)."""
    if code is None:
        code = getattr(error, "code", None) or "Y001"
    chain = getattr(error, "include_chain", ())
    return Diagnostic(
        file=error.path or "<input>",
        line=max(error.line or 1, 1),
        col=max(error.col or 1, 1),
        severity="error",
        code=code,
        message=error.message,
        hint=error.hint or "",
        end_col=int(getattr(error, "end_col", 0) or 0),
        include_chain=tuple((m.file, m.line, m.col) for m in chain),
    )


def sort_diagnostics(diags: Iterable[Diagnostic]) -> list[Diagnostic]:
    """File, then line, then column, then code order (stable for equal positions), duplicates dropped."""
    unique = list(dict.fromkeys(diags))
    return sorted(unique, key=lambda d: (d.file, d.line, d.col, d.code, d.message))


def strict(diags: Iterable[Diagnostic]) -> list[Diagnostic]:
    """`--strict`: warnings become errors (infos stay infos)."""
    return [replace(d, severity="error") if d.severity == "warning" else d for d in diags]


def has_errors(diags: Iterable[Diagnostic]) -> bool:
    return any(d.severity == "error" for d in diags)


def summary(diags: Sequence[Diagnostic]) -> str:
    """`2 errors, 1 warning` (or `no problems`)."""
    counts = {s: sum(1 for d in diags if d.severity == s) for s in SEVERITIES}
    parts = [f"{n} {s}{'' if n == 1 else 's'}" for s, n in counts.items() if n]
    return ", ".join(parts) if parts else "no problems"


def _source_line(file: str, line: int, sources: Mapping[str, str] | None, cache: dict[str, list[str]]) -> str | None:
    if file not in cache:
        text = sources.get(file) if sources else None
        if text is None:
            try:  # a regular file of bounded size only: never block on a FIFO or read a device
                text = read_regular(file, MAX_FILE_BYTES).decode("utf-8-sig")
            except (OSError, UnicodeDecodeError, ValueError):
                text = ""
        cache[file] = text.splitlines()
    lines = cache[file]
    return lines[line - 1] if 1 <= line <= len(lines) else None


def render_text(diags: Sequence[Diagnostic], sources: Mapping[str, str] | None = None) -> str:
    """Human form, one block per diagnostic:

        graphs/x.yaml:12:9: error[G101] unknown state 'wlak'
           12 |     to: wlak
              |         ^^^^
          hint: did you mean 'walk'?

    sources: file -> text (files not in it are read from disk; unreadable ones show no snippet).
    """
    cache: dict[str, list[str]] = {}
    blocks = []
    for d in diags:
        out = [f"{d.location}: {d.severity}[{d.code}] {d.message}"]
        text = _source_line(d.file, d.line, sources, cache)
        if text is not None:
            number = str(d.line)
            pad = " " * len(number)
            shown = text.replace("\t", " ")
            col = d.col
            width = max(1, d.end_col - d.col) if d.end_col else 1
            if len(shown) > MAX_SNIPPET:
                # Show a window of the line around the column, so huge lines stay readable.
                start = max(0, col - 1 - MAX_SNIPPET // 3)
                window = shown[start:start + MAX_SNIPPET]
                shown = ("..." if start else "") + window + ("..." if start + MAX_SNIPPET < len(text) else "")
                col = col - start + (3 if start else 0)
            width = min(width, max(1, len(shown) - col + 1), MAX_SNIPPET)
            out.append(f"  {number} | {shown}")
            out.append(f"  {pad} | {' ' * (col - 1)}{'^' * width}")
        if d.hint:
            out.append(f"  hint: {d.hint}")
        for f, line, col in d.include_chain:
            out.append(f"  included from {f}:{line}:{col}")
        blocks.append("\n".join(out))
    return "\n".join(blocks) + ("\n" if blocks else "")


def render_json(diags: Sequence[Diagnostic]) -> str:
    """A JSON list of diagnostic objects (see Diagnostic.to_dict), indented, keys in a fixed order."""
    return json.dumps([d.to_dict() for d in diags], indent=2, ensure_ascii=False) + "\n"


def _gh_escape(text: str, *, prop: bool = False) -> str:
    text = text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
    if prop:
        text = text.replace(":", "%3A").replace(",", "%2C")
    return text


def render_github(diags: Sequence[Diagnostic]) -> str:
    """GitHub Actions workflow commands: `::error file=F,line=L,col=C,title=CODE::message`."""
    kind = {"error": "error", "warning": "warning", "info": "notice"}
    lines = []
    for d in diags:
        message = d.message + (f" (hint: {d.hint})" if d.hint else "")
        props = f"file={_gh_escape(d.file, prop=True)},line={d.line},col={d.col},title={_gh_escape(d.code, prop=True)}"
        lines.append(f"::{kind[d.severity]} {props}::{_gh_escape(message)}")
    return "\n".join(lines) + ("\n" if lines else "")


def render(diags: Sequence[Diagnostic], fmt: str, sources: Mapping[str, str] | None = None) -> str:
    """Render in `text`, `json` or `github` form."""
    if fmt == "json":
        return render_json(diags)
    if fmt == "github":
        return render_github(diags)
    if fmt == "text":
        return render_text(diags, sources)
    raise ValueError(f"unknown diagnostics format {fmt!r}; use text, json or github")
