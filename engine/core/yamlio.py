"""Strict YAML loading with a source mark for every value, shared by graphs, manifests and scenarios.

Built on PyYAML's composer (nodes keep their positions) with our own resolver and constructor:

- only `true`/`false` (also `True`/`TRUE`/`False`/`FALSE`) are booleans; YAML 1.1's `on/off/yes/no/y/n`
  stay strings, and where they appear is recorded (`YamlDoc.yaml11_booleans`) so the schema layer can
  explain the mistake where a boolean was expected;
- no timestamps, no sexagesimal numbers: `2024-01-01` and `1:30` are strings;
- YAML 1.2 core numbers: `12`, `-3`, `0x1F`, `0o17` are ints, `1.5`, `1e-3`, `1E5`, `.inf`, `.nan` are floats;
- `null`, `~` and an empty value are None;
- mapping keys are always strings (the key's text), so `on:` is the key "on";
- duplicate keys are errors naming both lines; `<<` merge keys are supported;
- `!include other.yaml` inserts another file (path relative to the including file), with cycle detection
  and an include chain on every mark inside it. Includes are confined: only regular files under the
  include root (the top-level file's folder, or the root passed as `include_root=` / set with
  `include_root_set`), never absolute paths, `..` or symlinks leading out of it, devices or FIFOs;
- limits on file size, values, scalar length, number-literal length, include count and depth
  (`MAX_*` below); merge keys (`<<`) run in time linear in what they copy.

Models validated from this data should use pydantic's `strict=True`, so the strings above are never coerced
back into booleans, dates or numbers.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import yaml
from yaml.composer import Composer
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

from engine.core.errors import YamlError
from engine.core.files import FileTooBig, NotRegularFile, read_regular

KeyPath = tuple[str | int, ...]

MAX_DEPTH = 100
"""Deepest nesting of mappings/sequences accepted (deeper input is almost certainly generated garbage)."""

MAX_NODES = 100_000
"""Most values a document may expand to through aliases (guards against alias bombs)."""

MAX_FILE_BYTES = 4 * 1024 * 1024
"""Largest YAML file read (the top-level file or an included one), in bytes."""

MAX_TOTAL_BYTES = 8 * 1024 * 1024
"""Most bytes one document may read across all its included files."""

MAX_SCALAR_CHARS = 65_536
"""Longest scalar (string, number or key) accepted, in characters."""

MAX_NUMBER_CHARS = 64
"""Longest number literal accepted (a 5,000-digit integer is a mistake, and costly to convert)."""

MAX_INCLUDES = 256
"""Most `!include`s one document may perform in all (guards against include fan-out bombs)."""

MAX_INCLUDE_DEPTH = 32
"""Deepest chain of files including files."""

MAX_INCLUDE_NAME = 1024
"""Longest `!include` path accepted, in characters."""

INCLUDE_TAG = "!include"

_INCLUDE_ROOT: contextvars.ContextVar[Path | None] = contextvars.ContextVar("statematch_include_root", default=None)

_STR = "tag:yaml.org,2002:str"
_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_BOOL = "tag:yaml.org,2002:bool"
_NULL = "tag:yaml.org,2002:null"
_MAP = "tag:yaml.org,2002:map"
_SEQ = "tag:yaml.org,2002:seq"
_MERGE = "tag:yaml.org,2002:merge"

_BOOL_RE = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_NULL_RE = re.compile(r"^(?:~|null|Null|NULL|)$")
_INT_RE = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT_RE = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
YAML11_BOOLEANS = frozenset("y Y yes Yes YES n N no No NO on On ON off Off OFF".split())
"""Plain scalars YAML 1.1 would have read as booleans; here they are strings."""


@dataclass(frozen=True)
class Mark:
    """Where a value starts (and ends) in its source: 1-based line and column.

    include_chain: the `!include` sites that led to this file, innermost first (empty for the top file).
    """

    file: str
    line: int
    col: int
    end_line: int = 0
    end_col: int = 0
    include_chain: tuple["Mark", ...] = ()

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass
class YamlDoc:
    """A loaded YAML document: plain data plus the source mark of every value and mapping key.

    data: dict / list / str / int / float / bool / None. Paths are tuples of mapping keys (str) and
    sequence indices (int); `()` is the document root.
    """

    data: Any
    file: str
    marks: dict[KeyPath, Mark] = field(default_factory=dict)
    key_marks: dict[KeyPath, Mark] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    yaml11_booleans: dict[KeyPath, str] = field(default_factory=dict)

    def mark(self, path: KeyPath) -> Mark | None:
        """The mark of the value at `path`, or None if there is no such value."""
        return self.marks.get(tuple(path))

    def key_mark(self, path: KeyPath) -> Mark | None:
        """The mark of the mapping key whose value is at `path` (None for sequence items and the root)."""
        return self.key_marks.get(tuple(path))

    def nearest_mark(self, path: KeyPath, *, prefer_key: bool = False) -> Mark:
        """The mark of `path` or of its closest existing ancestor (the root at worst).

        prefer_key: point at the mapping key rather than the value where the path ends at a mapping entry.
        """
        path = tuple(path)
        while True:
            if prefer_key and path in self.key_marks:
                return self.key_marks[path]
            if path in self.marks:
                return self.marks[path]
            if not path:
                return Mark(self.file, 1, 1)
            path = path[:-1]

    def get(self, path: KeyPath, default: Any = None) -> Any:
        """The value at `path` (keys and indices), or `default` when any step is missing."""
        value = self.data
        for step in path:
            if isinstance(value, dict) and isinstance(step, str) and step in value:
                value = value[step]
            elif isinstance(value, list) and isinstance(step, int) and 0 <= step < len(value):
                value = value[step]
            else:
                return default
        return value


class _StrictLoader(Reader, Scanner, Parser, Composer, BaseResolver):
    """PyYAML's reader/scanner/parser/composer with our own implicit resolvers (no constructor)."""

    def __init__(self, stream: str) -> None:
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        BaseResolver.__init__(self)


LIBYAML_MIN_CHARS = 65_536
"""Texts at least this long are parsed with libyaml (when PyYAML has it): ~30x faster on big files.
Smaller ones use the pure-Python parser, whose error messages the tests pin down."""

try:
    from yaml._yaml import CParser as _CParser  # type: ignore[import-not-found]
except ImportError:  # PyYAML built without libyaml
    _CParser = None


# The resolver tables are class attributes; give our loader its own copies so SafeLoader is untouched.
_StrictLoader.yaml_implicit_resolvers = {}
_StrictLoader.add_implicit_resolver(_BOOL, _BOOL_RE, list("tTfF"))
_StrictLoader.add_implicit_resolver(_NULL, _NULL_RE, ["~", "n", "N", ""])
_StrictLoader.add_implicit_resolver(_INT, _INT_RE, list("-+0123456789"))
_StrictLoader.add_implicit_resolver(_FLOAT, _FLOAT_RE, list("-+0123456789."))
_StrictLoader.add_implicit_resolver(_MERGE, re.compile(r"^<<$"), ["<"])

if _CParser is not None:

    class _FastStrictLoader(_CParser, BaseResolver):  # type: ignore[misc, valid-type]
        """libyaml's parser and composer with the same resolvers as _StrictLoader."""

        def __init__(self, stream: str) -> None:
            _CParser.__init__(self, stream)
            BaseResolver.__init__(self)

        def dispose(self) -> None:
            pass

    _FastStrictLoader.yaml_implicit_resolvers = _StrictLoader.yaml_implicit_resolvers


def _error(message: str, mark: Mark, hint: str | None = None, code: str = "Y001") -> YamlError:
    """A YamlError at `mark`; `.code` is its diagnostic code, `.include_chain` the include sites,
    `.end_col` the column past the offending token (0 when unknown)."""
    error = YamlError(message, path=mark.file, line=mark.line, col=mark.col, hint=hint)
    error.code = code  # type: ignore[attr-defined]
    error.include_chain = mark.include_chain  # type: ignore[attr-defined]
    error.end_col = mark.end_col if mark.end_line == mark.line and mark.end_col > mark.col else 0  # type: ignore[attr-defined]
    return error


class _Builder:
    """Turns composed nodes into plain data, recording marks by key path."""

    def __init__(self, doc: YamlDoc, stack: tuple[tuple[Path, str], ...], chain: tuple[Mark, ...],
                 budget: "_Budget") -> None:
        self.doc = doc
        # (resolved path, display name) of the files being loaded, outermost first (cycle detection).
        self.stack = stack
        self.chain = chain
        self.budget = budget
        self.count = 0

    def mark(self, node: Node) -> Mark:
        start, end = node.start_mark, node.end_mark
        return Mark(self.stack[-1][1], start.line + 1, start.column + 1, end.line + 1, end.column + 1, self.chain)

    def build(self, node: Node, path: KeyPath, depth: int = 0) -> Any:
        self.count += 1
        if self.count > MAX_NODES:
            raise _error(
                f"document expands to more than {MAX_NODES} values",
                self.mark(node),
                "check for aliases (*name) that refer to each other many times over",
            )
        if depth > MAX_DEPTH:
            raise _error(f"nesting deeper than {MAX_DEPTH} levels", self.mark(node), "flatten the document")
        mark = self.mark(node)
        self.doc.marks[path] = mark
        if node.tag == INCLUDE_TAG:
            return self.include(node, path, depth)
        if isinstance(node, ScalarNode):
            return self.scalar(node, path, mark)
        if isinstance(node, SequenceNode):
            if node.tag != _SEQ:
                raise _error(f"unsupported tag {node.tag!r} on a sequence", mark, "remove the tag", code="Y004")
            return [self.build(item, path + (i,), depth + 1) for i, item in enumerate(node.value)]
        if isinstance(node, MappingNode):
            if node.tag != _MAP:
                raise _error(f"unsupported tag {node.tag!r} on a mapping", mark, "remove the tag", code="Y004")
            return self.mapping(node, path, depth)
        raise _error("unsupported YAML node", mark)  # pragma: no cover - PyYAML has only three node kinds

    def scalar(self, node: ScalarNode, path: KeyPath, mark: Mark) -> Any:
        value = node.value
        tag = node.tag
        plain = not node.style  # the pure-Python parser says None for plain scalars, libyaml ''
        _check_scalar_length(value, mark)
        if tag in (_INT, _FLOAT) and len(value) > MAX_NUMBER_CHARS:
            raise _error(f"number of {len(value)} characters is too long (at most {MAX_NUMBER_CHARS})", mark,
                         "write a number of sensible size, or quote it if it is meant as text", code="Y006")

        if tag == _STR:
            if plain and value in YAML11_BOOLEANS:
                self.doc.yaml11_booleans[path] = value
            return value
        if tag == _NULL:
            if value and not _NULL_RE.match(value):
                raise _error(f"{value!r} is not a null", mark, "write null or ~", code="Y004")
            return None
        if tag == _BOOL:
            if not _BOOL_RE.match(value):
                raise _error(f"{value!r} is not a boolean", mark, "write true or false", code="Y004")
            return value.lower() == "true"
        if tag == _INT:
            if not _INT_RE.match(value):
                raise _error(f"{value!r} is not an integer", mark, "remove the !!int tag", code="Y004")
            if value.startswith("0x"):
                return int(value[2:], 16)
            if value.startswith("0o"):
                return int(value[2:], 8)
            return int(value)
        if tag == _FLOAT:
            if not (_FLOAT_RE.match(value) or _INT_RE.match(value)):
                raise _error(f"{value!r} is not a number", mark, "remove the !!float tag", code="Y004")
            lowered = value.lower()
            if lowered.endswith(".inf"):
                return float("-inf") if lowered.startswith("-") else float("inf")
            if lowered == ".nan":
                return float("nan")
            return float(int(value, 0)) if _INT_RE.match(value) and value[:2] in ("0x", "0o") else float(value)
        if tag == _MERGE:
            return value
        raise _error(
            f"unsupported tag {tag!r}",
            mark,
            "only !include is supported; quote the value if it is meant as text",
            code="Y004",
        )

    def key(self, node: Node) -> str:
        if isinstance(node, ScalarNode):
            _check_scalar_length(node.value, self.mark(node))
        if not isinstance(node, ScalarNode) or node.tag == INCLUDE_TAG:
            raise _error(
                "mapping keys must be plain names, not mappings, sequences or includes",
                self.mark(node),
                "use a name such as `walk:` as the key",
                code="Y004",
            )
        if node.tag not in (_STR, _INT, _FLOAT, _BOOL, _NULL, _MERGE):
            raise _error(f"unsupported tag {node.tag!r} on a key", self.mark(node), "remove the tag", code="Y004")
        return node.value

    def mapping(self, node: MappingNode, path: KeyPath, depth: int) -> dict[str, Any]:
        result: dict[str, Any] = {}
        seen: dict[str, Mark] = {}
        merged: dict[str, tuple[Any, "_Detached", str]] = {}
        for key_node, value_node in node.value:
            key_mark = self.mark(key_node)
            if isinstance(key_node, ScalarNode) and key_node.tag == _MERGE:
                self.merge(value_node, depth, merged)
                continue
            key = self.key(key_node)
            if key in seen:
                first = seen[key]
                raise _error(
                    f"duplicate key {key!r} (first at line {first.line}, again at line {key_mark.line})",
                    key_mark,
                    f"remove one of the two {key!r} entries or rename one",
                    code="Y002",
                )
            seen[key] = key_mark
            self.doc.key_marks[path + (key,)] = key_mark
            result[key] = self.build(value_node, path + (key,), depth + 1)
        if not merged:
            return result
        # As in YAML's merge-key spec: merged keys come first, explicit keys override them; merged
        # values keep the marks of where they were defined.
        combined: dict[str, Any] = {}
        for key, (value, source, _) in merged.items():
            if key not in result:
                combined[key] = value
                self._copy_marks(source, key, path)
        combined.update(result)
        return combined

    def merge(self, node: Node, depth: int, merged: dict[str, tuple[Any, "_Detached", str]]) -> None:
        sources = node.value if isinstance(node, SequenceNode) else [node]
        for source in sources:
            if not isinstance(source, MappingNode):
                raise _error("`<<` merges mappings only", self.mark(source), "write `<<: *anchor` of a mapping", code="Y004")
            detached = self.budget.merged.get(id(source))
            if detached is None:  # an anchor merged many times is built once
                detached = self._detached(source, depth + 1)
                self.budget.merged[id(source)] = detached
            for key, item in detached.value.items():
                merged.setdefault(key, (item, detached, key))

    def _detached(self, node: MappingNode, depth: int) -> "_Detached":
        """Build a merge source on its own: its value and its marks by path relative to it, grouped by
        first key (so copying one merged key's marks costs only that key's marks)."""
        doc = self.doc
        saved = doc.marks, doc.key_marks, doc.yaml11_booleans
        doc.marks, doc.key_marks, doc.yaml11_booleans = {}, {}, {}
        try:
            value = self.build(node, (), depth)
            tables = doc.marks, doc.key_marks, doc.yaml11_booleans
        finally:
            doc.marks, doc.key_marks, doc.yaml11_booleans = saved
        grouped: dict[str, list[tuple[int, KeyPath, Any]]] = {}
        for t, table in enumerate(tables):
            for rel, item in table.items():
                if rel:
                    grouped.setdefault(rel[0], []).append((t, rel, item))  # type: ignore[arg-type]
        return _Detached(value, grouped)

    def _copy_marks(self, source: "_Detached", key: str, target: KeyPath) -> None:
        entries = source.marks_by_key.get(key, ())
        self.count += len(entries)
        if self.count > MAX_NODES:
            raise _error(f"document expands to more than {MAX_NODES} values", Mark(self.stack[-1][1], 1, 1),
                         "check for merge keys (<<: *name) that copy large mappings many times over")
        tables = (self.doc.marks, self.doc.key_marks, self.doc.yaml11_booleans)
        for t, rel, item in entries:
            tables[t][target + rel] = item

    def include(self, node: Node, path: KeyPath, depth: int) -> Any:
        site = self.mark(node)
        if not isinstance(node, ScalarNode) or not node.value:
            raise _error("`!include` needs a file name", site, "write `!include other.yaml`", code="Y003")
        here, here_name = self.stack[-1]
        name = node.value
        budget = self.budget
        budget.includes += 1
        if budget.includes > MAX_INCLUDES:
            raise _error(f"more than {MAX_INCLUDES} `!include`s in one document", site,
                         "include fewer, larger files", code="Y006")
        if len(self.stack) > MAX_INCLUDE_DEPTH:
            raise _error(f"includes nested deeper than {MAX_INCLUDE_DEPTH} files", site,
                         "flatten the chain of included files", code="Y006")
        target = _confined_target(name, here, budget.root, site)
        display = str(Path(here_name).parent / name)
        resolved = [p for p, _ in self.stack]
        if target in resolved:
            cycle = " -> ".join(shown for _, shown in self.stack[resolved.index(target):])
            raise _error(
                f"include cycle: {cycle} -> {display}",
                site,
                "an included file must not include (directly or indirectly) a file that includes it",
                code="Y003",
            )
        raw = _read_regular(target, site, name, display, budget)
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = raw.count(b"\n", 0, exc.start) + 1
            raise _error(f"included file {name!r} is not UTF-8 text (line {line})", site,
                         "save the file as UTF-8", code="Y003") from None
        self.doc.sources[display] = text
        root = _compose(text, display, (site,) + self.chain)
        inner = _Builder(self.doc, self.stack + ((target, display),), (site,) + self.chain, budget)
        inner.count = self.count
        if root is None:
            self.doc.marks[path] = site
            return None
        value = inner.build(root, path, depth)
        self.count = inner.count
        return value


@dataclass
class _Detached:
    """A merge source built once: its value and its marks (table index, relative path, mark) by first key."""

    value: dict[str, Any]
    marks_by_key: dict[str, list[tuple[int, KeyPath, Any]]]


@dataclass
class _Budget:
    """What one document may still read: shared by the top-level file's builder and every included one."""

    root: Path
    includes: int = 0
    bytes_read: int = 0
    merged: dict[int, _Detached] = field(default_factory=dict)


def _check_scalar_length(value: str, mark: Mark) -> None:
    if len(value) > MAX_SCALAR_CHARS:
        raise _error(f"value of {len(value)} characters is too long (at most {MAX_SCALAR_CHARS})", mark,
                     "shorten it, or keep large data out of authored YAML", code="Y006")


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def _confined_target(name: str, here: Path, root: Path, site: Mark) -> Path:
    """The resolved file an `!include name` in the file `here` refers to, refused unless it lies under `root`."""
    hint = f"include only files under {root} by relative paths (or pass a wider include root)"
    if "\0" in name:
        raise _error("`!include` path contains a NUL character", site, "remove it from the path", code="Y003")
    if len(name) > MAX_INCLUDE_NAME:
        raise _error(f"`!include` path of {len(name)} characters is too long (at most {MAX_INCLUDE_NAME})", site,
                     code="Y003")
    if os.path.isabs(name) or name.startswith("~") or "://" in name:
        raise _error(f"`!include` takes a path relative to the including file, not {name[:200]!r}", site, hint,
                     code="Y003")
    lexical = Path(os.path.normpath(here.parent / name))
    if not _inside(lexical, root):
        raise _error(f"`!include {name[:200]}` leads outside the include root {root}", site, hint, code="Y003")
    try:
        target = lexical.resolve()
    except (OSError, RuntimeError):
        raise _error(f"included file {name[:200]!r} cannot be resolved (a symlink loop?)", site, code="Y003") from None
    if not _inside(target, root):
        raise _error(f"`!include {name[:200]}` is a symlink leading outside the include root {root}", site, hint,
                     code="Y003")
    return target


def _read_regular(target: Path, site: Mark, name: str, display: str, budget: _Budget) -> bytes:
    """The bytes of a regular file of at most MAX_FILE_BYTES (opened without blocking on FIFOs)."""
    try:
        raw = read_regular(target, MAX_FILE_BYTES)
    except FileNotFoundError:
        raise _error(f"included file {name!r} not found (looked at {display})", site,
                     "the path is relative to the including file", code="Y003") from None
    except NotRegularFile as exc:
        raise _error(f"included file {name!r} is {exc.kind}, not a YAML file", site, "include a YAML file",
                     code="Y003") from None
    except FileTooBig as exc:
        raise _error(f"included file {name!r} is {exc.size} bytes, over the limit of {exc.limit}", site,
                     "split it, or keep large data out of authored YAML", code="Y006") from None
    except (OSError, ValueError) as exc:
        raise _error(f"cannot read included file {name!r}: {getattr(exc, 'strerror', None) or 'unreadable'}", site,
                     code="Y003") from None
    budget.bytes_read += len(raw)
    if budget.bytes_read > MAX_TOTAL_BYTES:
        raise _error(f"included files exceed the limit of {MAX_TOTAL_BYTES} bytes in all", site,
                     "include fewer or smaller files", code="Y006")
    return raw


def include_root_set(root: str | Path | None) -> contextlib.AbstractContextManager[None]:
    """A context in which documents loaded without an explicit `include_root=` are confined to `root`
    (None: each top-level file's own folder). Raises YamlError (Y003) when `root` is not a folder."""
    resolved = check_include_root(root) if root is not None else None

    @contextlib.contextmanager
    def _scope() -> Iterator[None]:
        token = _INCLUDE_ROOT.set(resolved)
        try:
            yield
        finally:
            _INCLUDE_ROOT.reset(token)

    return _scope()


def check_include_root(root: str | Path) -> Path:
    """`root` resolved, or a YamlError (Y003) when it is not an existing folder."""
    text = str(root)
    where = Mark("<include root>", 1, 1)
    if not text or "\0" in text:
        raise _error("the include root must be a folder path", where, code="Y003")
    try:
        resolved = Path(text).resolve()
        is_dir = resolved.is_dir()
    except (OSError, RuntimeError, ValueError):
        is_dir = False
    if not is_dir:
        raise _error(f"include root {text[:200]!r} is not a folder", where, "pass an existing folder", code="Y003")
    return resolved


def _expanded_size(root: Node) -> int:
    """How many values building `root` visits with every alias expanded (capped just past MAX_NODES),
    counted over the distinct nodes only, so an alias bomb is measured without being expanded."""
    memo: dict[int, int] = {}

    def size(node: Node) -> int:
        known = memo.get(id(node))
        if known is not None:
            return known
        total = 1
        if isinstance(node, SequenceNode):
            for item in node.value:
                total += size(item)
                if total > MAX_NODES:
                    break
        elif isinstance(node, MappingNode):
            for _, value in node.value:
                total += size(value)
                if total > MAX_NODES:
                    break
        total = min(total, MAX_NODES + 1)
        memo[id(node)] = total
        return total

    try:
        return size(root)
    except RecursionError:
        return 0  # too deep: the builder reports the nesting


EVENT_PASS_MIN_CHARS = 262_144
"""Texts at least this long have their values counted from libyaml's event stream before composing:
composing runs a Python resolver on every scalar (seconds for a few hundred thousand), counting events
does not, so a document of too many values is refused before that cost."""


def _count_values(text: str, file: str, chain: tuple[Mark, ...]) -> None:
    """A located error when the document holds more than MAX_NODES values (mapping keys not counted,
    aliases counted once: the builder's own count covers their expansion)."""
    parser = _CParser(text)
    stack: list[list[bool]] = []  # per open collection: [is_mapping, next node is a key]
    count = 0
    try:
        while True:
            event = parser.get_event()
            if event is None or isinstance(event, yaml.StreamEndEvent):
                return
            if isinstance(event, (yaml.ScalarEvent, yaml.AliasEvent, yaml.SequenceStartEvent,
                                  yaml.MappingStartEvent)):
                is_key = bool(stack) and stack[-1][0] and stack[-1][1]
                if stack and stack[-1][0]:
                    stack[-1][1] = not stack[-1][1]
                if not is_key:
                    count += 1
                    if count > MAX_NODES:
                        mark = event.start_mark
                        raise _error(f"document expands to more than {MAX_NODES} values",
                                     Mark(file, mark.line + 1, mark.column + 1, include_chain=chain),
                                     "keep large data out of authored YAML")
                if isinstance(event, yaml.SequenceStartEvent):
                    stack.append([False, False])
                elif isinstance(event, yaml.MappingStartEvent):
                    stack.append([True, True])
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)) and stack:
                stack.pop()
    except yaml.YAMLError:
        return  # composing reports the syntax error with its own wording
    finally:
        parser.dispose()


def _check_flow_depth(text: str, file: str, chain: tuple[Mark, ...]) -> None:
    """A located Y001 when `[` / `{` nest deeper than MAX_DEPTH: PyYAML's scanner is quadratic in flow
    depth (20,000 brackets take minutes), so this is checked on the text first. Brackets inside quotes
    count too; a real document never opens a hundred of them in a row."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    import numpy as np

    codes = np.frombuffer(text.encode("utf-32-le"), dtype=np.uint32)
    step = (np.isin(codes, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(codes, (ord("]"), ord("}"))).astype(np.int64))
    depth = np.cumsum(step)
    if depth.size and int(depth.max()) > MAX_DEPTH:
        at = int(np.argmax(depth > MAX_DEPTH))
        line = text.count("\n", 0, at) + 1
        col = at - (text.rfind("\n", 0, at) + 1) + 1
        raise _error(f"nesting deeper than {MAX_DEPTH} levels", Mark(file, line, col, include_chain=chain),
                     "flatten the document")


def _compose(text: str, file: str, chain: tuple[Mark, ...] = ()) -> Node | None:
    """Compose one YAML document into nodes, turning PyYAML's errors into located YamlErrors."""
    _check_flow_depth(text, file, chain)
    if _CParser is not None and len(text) >= EVENT_PASS_MIN_CHARS:
        _count_values(text, file, chain)
    loader = None
    try:
        fast = _CParser is not None and len(text) >= LIBYAML_MIN_CHARS
        loader = _FastStrictLoader(text) if fast else _StrictLoader(text)
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        where = exc.problem_mark or exc.context_mark
        line, col = (where.line + 1, where.column + 1) if where is not None else (1, 1)
        problem = exc.problem or "invalid YAML"
        if exc.context and exc.context_mark is not None and exc.problem_mark is not None:
            problem = f"{problem} ({exc.context} at line {exc.context_mark.line + 1})"
        raise _error(f"YAML syntax error: {problem}", Mark(file, line, col, include_chain=chain),
                     _syntax_hint(problem)) from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        col = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        shown = f"U+{exc.character:04X}" if isinstance(exc.character, int) else (
            repr(exc.character) if exc.character else "(a control character)")
        raise _error(f"unreadable character {shown} in YAML", Mark(file, line, col, include_chain=chain),
                     "remove the control character") from None
    except RecursionError:
        raise _error(f"nesting deeper than {MAX_DEPTH} levels", Mark(file, 1, 1, include_chain=chain),
                     "flatten the document") from None
    finally:
        if loader is not None:
            loader.dispose()
    if node is not None and _expanded_size(node) > MAX_NODES:
        start = node.start_mark
        raise _error(f"document expands to more than {MAX_NODES} values",
                     Mark(file, start.line + 1, start.column + 1, include_chain=chain),
                     "check for aliases (*name) that refer to each other many times over")
    return node


def _syntax_hint(problem: str) -> str | None:
    if "tab" in problem or "\\t" in problem:
        return "indent with spaces, not tabs"
    if "mapping values are not allowed" in problem:
        return "a value containing ': ' must be quoted, or a key is missing its indentation"
    if "could not find expected ':'" in problem:
        return "each mapping entry needs `key: value`"
    if "found undefined alias" in problem:
        return "define the anchor (&name) before using the alias (*name)"
    return None


def load_yaml_text(text: str, path: str | Path = "<string>", *, include_root: str | Path | None = None) -> YamlDoc:
    """Load YAML text strictly; `path` names it in marks and anchors relative `!include`s.

    include_root: the folder `!include`s must stay under (default: the one set by `include_root_set`,
    else the folder of `path`). Raises YamlError (with path, line, col, hint and `.include_chain`) for
    malformed input.
    """
    file = str(path)
    if len(text) > MAX_FILE_BYTES:
        raise _error(f"document of {len(text)} characters is over the limit of {MAX_FILE_BYTES}", Mark(file, 1, 1),
                     "split it, or keep large data out of authored YAML", code="Y006")
    doc = YamlDoc(data=None, file=file, sources={file: text})
    root = _compose(text, file)
    if root is None:
        doc.marks[()] = Mark(file, 1, 1)
        return doc
    try:
        here = Path(file).resolve()
    except (OSError, RuntimeError, ValueError):
        here = Path(os.path.abspath(file.replace("\0", "")))
    if include_root is not None:
        confine = check_include_root(include_root)
    else:
        confine = _INCLUDE_ROOT.get() or here.parent
    builder = _Builder(doc, ((here, file),), (), _Budget(confine))
    doc.data = builder.build(root, ())
    return doc


def load_yaml(path: str | Path, *, include_root: str | Path | None = None) -> YamlDoc:
    """Load a YAML file strictly (see the module docstring). Raises YamlError for unreadable or bad input.

    include_root: see `load_yaml_text`. The file must be a regular file of at most MAX_FILE_BYTES.
    """
    file = str(path)
    where = Mark(file, 1, 1)
    try:
        raw = read_regular(path, MAX_FILE_BYTES)
    except FileNotFoundError:
        raise _error(f"file not found: {file}", where, "check the path", code="Y005") from None
    except NotRegularFile as exc:
        reason = "Is a directory" if exc.kind == "a folder" else f"{exc.kind}, not a regular file"
        raise _error(f"cannot read {file}: {reason}", where, code="Y005") from None
    except FileTooBig as exc:
        raise _error(f"{file} is {exc.size} bytes, over the limit of {exc.limit}", where,
                     "split it, or keep large data out of authored YAML", code="Y006") from None
    except (OSError, ValueError) as exc:
        raise _error(f"cannot read {file}: {getattr(exc, 'strerror', None) or 'unreadable path'}", where,
                     code="Y005") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise _error("file is not UTF-8 text", Mark(file, line, 1), "save the file as UTF-8", code="Y005") from None
    return load_yaml_text(text, file, include_root=include_root)


def iter_paths(data: Any, path: KeyPath = ()) -> Iterator[KeyPath]:
    """Every key path in plain data, parents before children (useful for tests and tools)."""
    yield path
    if isinstance(data, dict):
        for key, value in data.items():
            yield from iter_paths(value, path + (key,))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from iter_paths(value, path + (i,))
