"""Input bindings derived from a graph's variables (keyboard keys and gamepad controls), overridable in YAML.

A graph's *inputs* are its variables that the graph never writes itself (no `set:`, `set_on_exit:`,
`on_notify`, `on_curve` writes them). Each gets a control by type:
  vec2     the first one is the move stick (W A S D / arrows, the gamepad's left stick; Shift: full
           length); the second the right stick (I J K L); more are not bound;
  trigger  a press (the first: Space / gamepad A);
  bool     held while the key (or button) is down;
  enum     each press steps to the next value;
  float    held: the top of its range (1 without one), released: its default;
  int      each press adds 1 (wrapping inside its range).
Keys are letters of the variable's name (the first free one), else digits. Without a vec2 variable the
character's own `stick` input gets the move controls. Keys are browser `KeyboardEvent.key` names in
lower case (`space` for " "); gamepad controls are `button0`..`button15` (standard mapping: 0 A, 1 B,
2 X, 3 Y).

An override file (`--bindings FILE`, YAML) replaces derived keys and buttons per variable:

    keys: {space: jump, c: crouch}
    gamepad: {button0: jump}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from engine.core.errors import StatematchError
from engine.core.suggest import suggestion_hint

MOVE_KEYS = ("w", "a", "s", "d", "arrowup", "arrowleft", "arrowdown", "arrowright", "shift")
LOOK_KEYS = ("i", "j", "k", "l")
RESERVED = frozenset(MOVE_KEYS + LOOK_KEYS + ("q", "e", "r", "f", "escape"))
"""Keys never given to a variable: the sticks, camera turn (Q / E), follow (F), quit (Esc)."""
BUTTONS = tuple(f"button{i}" for i in (0, 1, 2, 3, 4, 5, 6, 7))


@dataclass(frozen=True)
class Binding:
    """One input and its controls: kind `stick` | `press` | `hold` | `cycle` | `step`."""

    input: str
    kind: str
    keys: tuple[str, ...] = ()
    buttons: tuple[str, ...] = ()
    values: tuple[Any, ...] = ()  # cycle: the enum values; hold: (released, held); step: (lo, hi) or ()
    description: str = ""

    def as_json(self) -> dict[str, Any]:
        return {"input": self.input, "kind": self.kind, "keys": list(self.keys), "buttons": list(self.buttons),
                "values": list(self.values), "description": self.description}


@dataclass(frozen=True)
class Bindings:
    """Every binding of a graph, in the order shown to the user."""

    items: tuple[Binding, ...] = field(default_factory=tuple)

    def get(self, name: str) -> Binding | None:
        return next((b for b in self.items if b.input == name), None)

    def as_json(self) -> list[dict[str, Any]]:
        return [b.as_json() for b in self.items]

    def lines(self) -> list[str]:
        """Human-readable `keys: input (kind)` lines (HUDs, `--help`-like listings)."""
        out = []
        for b in self.items:
            controls = ", ".join([k.upper() if len(k) == 1 else k for k in b.keys] + list(b.buttons))
            out.append(f"{controls or '(unbound)'}: {b.input} ({b.kind})")
        return out


def written_variables(graph: Any) -> set[str]:
    """Variables a graph model (engine.graph.model.Graph) writes itself: not player inputs."""
    out: set[str] = set(graph.on_curve.values()) if hasattr(graph, "on_curve") else set()

    def actions(owner: Any) -> None:
        for table in (owner.on_notify, owner.on_notify_end):
            for action in table.values():
                out.update(action.set)

    def walk(states: Mapping[str, Any]) -> None:
        for state in states.values():
            out.update(state.set)
            out.update(state.set_on_exit)
            actions(state)
            walk(getattr(state, "states", {}) or {})

    actions(graph)
    walk(graph.states)
    return out


def _key_for(name: str, taken: set[str]) -> str | None:
    for ch in name.lower():
        if ch.isalpha() and ch not in taken and ch not in RESERVED:
            return ch
    for ch in "123456789":
        if ch not in taken:
            return ch
    return None


def derive_bindings(graph: Any) -> Bindings:
    """Bindings for a graph model's input variables (see the module docstring)."""
    written = written_variables(graph)
    inputs = [(name, var) for name, var in graph.variables.items() if name not in written]
    items: list[Binding] = []
    sticks = [name for name, var in inputs if var.type == "vec2"]
    move = sticks[0] if sticks else "stick"
    items.append(Binding(move, "stick", ("w", "a", "s", "d", "shift"), ("left_stick",),
                         description="move (camera-relative; Shift: full speed)"))
    if len(sticks) > 1:
        items.append(Binding(sticks[1], "stick", LOOK_KEYS, ("right_stick",), description="second stick"))
    taken: set[str] = set()
    buttons = list(BUTTONS)
    order = {"trigger": 0, "bool": 1, "enum": 2, "float": 3, "int": 4}
    first_trigger = True
    for name, var in sorted((iv for iv in inputs if iv[1].type in order), key=lambda iv: order[iv[1].type]):
        if var.type == "trigger" and first_trigger:
            key = "space"
            first_trigger = False
        else:
            key = _key_for(name, taken)
        keys = (key,) if key else ()
        taken.update(keys)
        button = (buttons.pop(0),) if buttons else ()
        desc = getattr(var, "description", "")
        if var.type == "trigger":
            items.append(Binding(name, "press", keys, button, description=desc))
        elif var.type == "bool":
            items.append(Binding(name, "hold", keys, button, (False, True), desc))
        elif var.type == "enum":
            items.append(Binding(name, "cycle", keys, button, tuple(var.values), desc))
        elif var.type == "float":
            top = float(var.range[1]) if var.range is not None else 1.0
            items.append(Binding(name, "hold", keys, button, (float(var.default), top), desc))
        else:
            rng = tuple(int(v) for v in var.range) if var.range is not None else ()
            items.append(Binding(name, "step", keys, button, rng, desc))
    return Bindings(tuple(items))


def apply_overrides(bindings: Bindings, overrides: Mapping[str, Any], *, source: str = "bindings") -> Bindings:
    """`bindings` with the keys / buttons of an override mapping (`keys:` / `gamepad:`, control -> input)."""
    unknown = sorted(set(overrides) - {"keys", "gamepad"})
    if unknown:
        raise StatematchError(f"{source}: unknown section {unknown[0]!r}",
                              hint="an override file has `keys:` and `gamepad:` maps (control: input)")
    names = [b.input for b in bindings.items]
    keys: dict[str, list[str]] = {}
    buttons: dict[str, list[str]] = {}
    for section, target in (("keys", keys), ("gamepad", buttons)):
        table = overrides.get(section) or {}
        if not isinstance(table, Mapping):
            raise StatematchError(f"{source}: `{section}` must be a map of control: input")
        for control, name in table.items():
            if name not in names:
                raise StatematchError(f"{source}: `{section}.{control}` binds unknown input {name!r}",
                                      hint=suggestion_hint(str(name), names, what="inputs"))
            if section == "gamepad" and control not in BUTTONS + ("left_stick", "right_stick"):
                raise StatematchError(f"{source}: unknown gamepad control {control!r}",
                                      hint="use button0..button7, left_stick or right_stick")
            target.setdefault(name, []).append(str(control).lower())
    out = []
    claimed_keys = {k for ks in keys.values() for k in ks}
    claimed_buttons = {b for bs in buttons.values() for b in bs}
    for b in bindings.items:
        new_keys = tuple(keys.get(b.input, ())) or tuple(k for k in b.keys if k not in claimed_keys)
        new_buttons = tuple(buttons.get(b.input, ())) or tuple(x for x in b.buttons if x not in claimed_buttons)
        out.append(Binding(b.input, b.kind, new_keys, new_buttons, b.values, b.description))
    return Bindings(tuple(out))


def load_bindings(graph: Any, path: str | Path | None = None) -> Bindings:
    """Derived bindings of a graph model, with the override file at `path` applied when given."""
    bindings = derive_bindings(graph)
    if path is None:
        return bindings
    from engine.core.yamlio import load_yaml

    data = load_yaml(path).data
    if data is None:
        return bindings
    if not isinstance(data, Mapping):
        raise StatematchError(f"{path}: a bindings file is a map with `keys:` and `gamepad:`", path=str(path))
    return apply_overrides(bindings, data, source=str(path))


def inputs_from_controls(bindings: Bindings, held: Iterable[str], pressed: Iterable[str],
                         stick: tuple[float, float] = (0.0, 0.0), state: dict[str, Any] | None = None) -> dict:
    """Graph/character inputs from the controls down (`held`), just pressed (`pressed`) and the move
    stick; `state` keeps cycle / step positions between calls (pass the same dict every frame)."""
    held, pressed = set(held), set(pressed)
    state = state if state is not None else {}
    out: dict[str, Any] = {}
    for b in bindings.items:
        controls = set(b.keys) | set(b.buttons)
        if b.kind == "stick":
            if b is bindings.items[0]:
                out[b.input] = stick
        elif b.kind == "press":
            out[b.input] = bool(controls & pressed)
        elif b.kind == "hold":
            out[b.input] = b.values[1] if controls & held else b.values[0]
        elif b.kind == "cycle":
            k = state.get(b.input, 0)
            if controls & pressed:
                k = (k + 1) % len(b.values)
                state[b.input] = k
            out[b.input] = b.values[k]
        elif b.kind == "step":
            v = state.get(b.input, b.values[0] if b.values else 0)
            if controls & pressed:
                v += 1
                if b.values and v > b.values[1]:
                    v = b.values[0]
                state[b.input] = v
            out[b.input] = v
    return out


__all__ = ["Binding", "Bindings", "apply_overrides", "derive_bindings", "inputs_from_controls", "load_bindings",
           "written_variables"]
