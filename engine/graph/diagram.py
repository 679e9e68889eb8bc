"""Deterministic Mermaid and Graphviz DOT diagrams of a validated graph (plain text, golden-testable)."""

from __future__ import annotations

from engine.graph.validate import GraphIndex, TransitionInfo


def _label(t: TransitionInfo) -> str:
    parts = []
    m = t.model
    if m.trigger:
        parts.append(f"trigger {m.trigger}")
    if m.when is not None and m.when is not True:
        parts.append(str(m.when).lower() if isinstance(m.when, bool) else " ".join(str(m.when).split()))
    if m.after:
        parts.append(f"after {m.after:g}s")
    if m.on_montage:
        parts.append(f"montage {m.on_montage}")
    if t.any_state:
        parts.insert(0, "any")
    return ", ".join(parts)


def _edges(index: GraphIndex, level: str | None) -> list[tuple[str, str, str]]:
    out = []
    for t in sorted(index.transitions, key=lambda t: t.order):
        if t.level != level:
            continue
        label = _label(t)
        for s in t.sources:
            if t.any_state and s == t.model.to:
                continue
            out.append((s, t.model.to, label))
    return out


def _mermaid_id(name: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name) or "_"


def to_mermaid(index: GraphIndex, name: str = "graph") -> str:
    """A Mermaid `stateDiagram-v2`; nested states become composite states; `*` edges are expanded."""
    lines = ["stateDiagram-v2", f"    %% {name}"]

    def emit(level: str | None, indent: str) -> None:
        children = index.children_of(level)
        initial = index.initial if level is None else index.states[level].model.initial
        for child in children:
            info = index.states[child]
            ident = _mermaid_id(child)
            if ident != child:
                lines.append(f"{indent}state \"{child}\" as {ident}")
            if info.children:
                lines.append(f"{indent}state {ident} {{")
                emit(child, indent + "    ")
                lines.append(f"{indent}}}")
        if initial in index.states:
            lines.append(f"{indent}[*] --> {_mermaid_id(initial)}")
        for a, b, label in _edges(index, level):
            text = label.replace(";", ",").replace(":", " ").replace('"', "'")
            lines.append(f"{indent}{_mermaid_id(a)} --> {_mermaid_id(b)}" + (f" : {text}" if text else ""))
        for child in children:
            if index.states[child].model.terminal:
                lines.append(f"{indent}{_mermaid_id(child)} --> [*]")

    emit(None, "    ")
    return "\n".join(lines) + "\n"


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(index: GraphIndex, name: str = "graph") -> str:
    """A Graphviz digraph; nested states sit in clusters with their group state as a node."""
    lines = [f"digraph {_q(name)} {{", "    rankdir=LR;", "    node [shape=box, style=rounded];",
             "    __start [shape=point];"]

    def emit(level: str | None, indent: str) -> None:
        for child in index.children_of(level):
            info = index.states[child]
            shape = ", shape=box3d" if info.children else (", shape=octagon" if info.model.kind == "montage" else "")
            if info.children:
                lines.append(f"{indent}subgraph {_q('cluster_' + child)} {{")
                lines.append(f"{indent}    label={_q(child)};")
                lines.append(f"{indent}    {_q(child)} [label={_q(child + ' (group)')}{shape}];")
                emit(child, indent + "    ")
                lines.append(f"{indent}}}")
            else:
                lines.append(f"{indent}{_q(child)} [label={_q(child)}{shape}];")

    emit(None, "    ")
    if index.initial in index.states:
        lines.append(f"    __start -> {_q(index.initial)};")
    levels = [None] + [s.name for s in index.states.values() if s.children]
    for level in levels:
        if level is not None:
            initial = index.states[level].model.initial
            if initial in index.states:
                lines.append(f"    {_q(level)} -> {_q(initial)} [style=dashed, label=\"initial\"];")
        for a, b, label in _edges(index, level):
            lines.append(f"    {_q(a)} -> {_q(b)}" + (f" [label={_q(label)}];" if label else ";"))
    lines.append("}")
    return "\n".join(lines) + "\n"


__all__ = ["to_dot", "to_mermaid"]
