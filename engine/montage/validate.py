"""Semantic checks of montages and slots, reported as located diagnostics with stable `M` codes.

Every function returns a list of `engine.core.diagnostics.Diagnostic` and never raises for bad input.
Paths are tuples into the authored document (e.g. `("montages", "wave", "sections", 1, "next")`);
an optional `locate(path)` callback turns a path into a source position (a yamlio `Mark` or a
`(file, line, col)` tuple) so the graph loader can point at the right line. Without it diagnostics
are placed at `<montages>:1:1` and the message names the path.

Codes (documented for `docs/diagnostics.md`):
  M001 unknown clip                      M008 two montages of one slot group requested by one state
  M002 unknown section                   M009 slot bone not in the skeleton
  M003 unknown slot                      M010 segment range outside its clip
  M004 section links loop with no exit   M011 duplicate section name
  M005 notify time outside the montage   M012 unknown montage
  M006 section time outside/out of order M013 empty mask (slot selects no bone with weight > 0)
  M007 notify-state end not after begin  M014 notify at the end of a final section that links on
                                         M015 root motion applied in a slot without the root joint
                                         M016 clip file unreadable or on another skeleton
  M017 curve key outside the montage     M018 curve keys not in increasing time
  M019 duplicate curve name
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

from engine.core.diagnostics import Diagnostic
from engine.core.suggest import suggestion_hint
from engine.montage.model import MontageSpec, SlotSpec
from engine.montage.source import ClipInfo

Path = tuple[Any, ...]
Locate = Callable[[Path], Any]

MONTAGE_CODES = {
    "M001": "unknown clip",
    "M002": "unknown section",
    "M003": "unknown slot",
    "M004": "section links loop with no exit",
    "M005": "notify or notify-state time outside the montage",
    "M006": "section time outside the montage, first section not at 0, or sections out of order",
    "M007": "notify-state end not after its begin",
    "M008": "two montages of one slot group requested by one state",
    "M009": "slot bone not in the skeleton",
    "M010": "segment range outside its clip",
    "M011": "duplicate section name",
    "M012": "unknown montage",
    "M013": "slot mask selects no bone",
    "M014": "notify at the montage end, which a linking final section never rests on",
    "M015": "root motion applied in a slot whose mask leaves out the root joint",
    "M016": "montage clip file cannot be loaded, or its skeleton differs from the database's",
    "M017": "curve key time outside the montage",
    "M018": "curve key times not strictly increasing",
    "M019": "duplicate curve name in a montage",
}

_TOLERANCE = 1e-9  # seconds; authored times equal to a bound up to float noise count as on it


@dataclass(frozen=True)
class MontageRequest:
    """A state's request to play a montage: which, in which slot (None: the montage's), where from.

    path: where the request was authored (for diagnostics), e.g. `("states", "wave", "play", 0)`.
    """

    montage: str
    slot: str | None = None
    section: str | None = None
    rate: float | None = None
    path: Path = ()


def path_text(path: Path) -> str:
    """`montages.wave.sections[1].next` for a path tuple."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _diag(locate: Locate | None, path: Path, severity: str, code: str, message: str, hint: str = "") -> Diagnostic:
    where = None
    if locate is not None:
        try:
            where = locate(path)
        except (KeyError, IndexError, LookupError):
            where = None
    if where is None:
        return Diagnostic("<montages>", 1, 1, severity, code, f"{path_text(path)}: {message}", hint)
    if isinstance(where, tuple):
        file, line, col = where
        return Diagnostic(str(file), max(int(line), 1), max(int(col), 1), severity, code, message, hint)
    return Diagnostic.at(where, severity, code, message, hint or None)


def montage_length(spec: MontageSpec, clips: Mapping[str, ClipInfo]) -> float | None:
    """Montage length in seconds, or None when a segment's bounds cannot be resolved from `clips`."""
    from engine.montage.timeline import segment_bounds

    total = 0.0
    for seg in spec.segments:
        start, end = segment_bounds(seg, clips.get(seg.clip))
        if start is None or end is None or end <= start:
            return None
        total += (end - start) / seg.play_rate
    return total


def validate_montage(
    name: str,
    spec: MontageSpec,
    *,
    clips: Mapping[str, ClipInfo] | None = None,
    slots: Mapping[str, SlotSpec] | None = None,
    path: Path | None = None,
    locate: Locate | None = None,
    maybe: Callable[[str], bool] | None = None,
    unknown_hint: Callable[[str], str | None] | None = None,
) -> list[Diagnostic]:
    """All problems of one montage.

    clips: clip name -> ClipInfo of every clip that exists (None: clips are not checked and times are
    checked only where no clip length is needed); slots: declared slots (None: the slot is not checked).
    maybe: clip names not in `clips` for which this is true may exist elsewhere (e.g. ranges of a
    database not built yet): they are not reported, only their montage's length stays unknown.
    unknown_hint: the hint for an unknown clip (None: a did-you-mean over `clips`).
    """
    base: Path = path if path is not None else ("montages", name)
    out: list[Diagnostic] = []

    def add(p: Path, severity: str, code: str, message: str, hint: str = "") -> None:
        out.append(_diag(locate, base + p, severity, code, message, hint))

    if slots is not None and spec.slot not in slots:
        add(("slot",), "error", "M003", f"montage {name!r} plays in unknown slot {spec.slot!r}",
            suggestion_hint(spec.slot, slots, what="slots"))

    length: float | None = None
    if clips is not None:
        from engine.montage.timeline import segment_bounds

        resolvable = True
        for k, seg in enumerate(spec.segments):
            info = clips.get(seg.clip)
            if info is None and maybe is not None and maybe(seg.clip):
                resolvable = False
                continue
            if info is None:
                add(("segments", k, "clip"), "error", "M001", f"montage {name!r} uses unknown clip {seg.clip!r}",
                    (unknown_hint(seg.clip) if unknown_hint is not None else None)
                    or suggestion_hint(seg.clip, clips, what="clips"))
                resolvable = False
                continue
            start, end = segment_bounds(seg, info)
            assert start is not None and end is not None  # the clip is known, so both bounds are
            if end > info.duration + _TOLERANCE or start >= info.duration:
                field = "end_frame" if seg.end_frame is not None else "end"
                if start >= info.duration:
                    field = "start_frame" if seg.start_frame is not None else "start"
                add(("segments", k, field), "error", "M010",
                    f"segment {k} of montage {name!r} uses clip seconds {start:g}..{end:g} but clip {seg.clip!r} "
                    f"is {info.duration:g} s long",
                    f"keep the range within 0..{info.duration:g} s ({round(info.duration * info.fps)} frames)")
                resolvable = False
            elif end <= start:
                add(("segments", k), "error", "M010",
                    f"segment {k} of montage {name!r} is empty (clip seconds {start:g}..{end:g})",
                    "give an end after the start")
                resolvable = False
        if resolvable:
            length = montage_length(spec, clips)

    out.extend(_check_sections(name, spec, length, base, locate))
    out.extend(_check_notifies(name, spec, length, base, locate))
    out.extend(_check_curves(name, spec, length, base, locate))
    return out


def _check_curves(name: str, spec: MontageSpec, length: float | None, base: Path, locate: Locate | None) -> list[Diagnostic]:
    out: list[Diagnostic] = []

    def add(p: Path, severity: str, code: str, message: str, hint: str = "") -> None:
        out.append(_diag(locate, base + p, severity, code, message, hint))

    seen: set[str] = set()
    for c, curve in enumerate(spec.curves):
        if curve.name in seen:
            add(("curves", c, "name"), "error", "M019", f"montage {name!r} declares curve {curve.name!r} twice",
                "give every curve of a montage a unique name")
        seen.add(curve.name)
        for k in range(1, len(curve.keys)):
            before, key = curve.keys[k - 1].time, curve.keys[k].time
            if key <= before:
                add(("curves", c, "keys", k, "time"), "error", "M018",
                    f"key {k} of curve {curve.name!r} (montage {name!r}) is at {key:g} s, not after key {k - 1} "
                    f"({before:g} s)", "list the keys in strictly increasing time")
        if length is not None:
            for k, key in enumerate(curve.keys):
                if key.time > length + _TOLERANCE:
                    add(("curves", c, "keys", k, "time"), "error", "M017",
                        f"key {k} of curve {curve.name!r} (montage {name!r}) is at {key.time:g} s, past the montage "
                        f"end ({length:g} s)", f"use a time within 0..{length:g}")
    return out


def _check_sections(name: str, spec: MontageSpec, length: float | None, base: Path, locate: Locate | None) -> list[Diagnostic]:
    out: list[Diagnostic] = []

    def add(p: Path, severity: str, code: str, message: str, hint: str = "") -> None:
        out.append(_diag(locate, base + p, severity, code, message, hint))

    sections = spec.sections
    names = [s.name for s in sections]
    seen: set[str] = set()
    for i, s in enumerate(sections):
        if s.name in seen:
            add(("sections", i, "name"), "error", "M011", f"montage {name!r} declares section {s.name!r} twice",
                "give every section a unique name")
        seen.add(s.name)
    if sections and sections[0].start > _TOLERANCE:
        add(("sections", 0, "start"), "error", "M006",
            f"the first section of montage {name!r} starts at {sections[0].start:g} s; it must start at 0",
            "set `start: 0` on the first section")
    for i in range(1, len(sections)):
        if sections[i].start <= sections[i - 1].start:
            add(("sections", i, "start"), "error", "M006",
                f"section {sections[i].name!r} of montage {name!r} starts at {sections[i].start:g} s, not after "
                f"section {sections[i - 1].name!r} ({sections[i - 1].start:g} s)",
                "list sections in time order with increasing, distinct start times")
    if length is not None:
        for i, s in enumerate(sections):
            if s.start >= length - _TOLERANCE and not (i == 0 and length > 0):
                add(("sections", i, "start"), "error", "M006",
                    f"section {s.name!r} of montage {name!r} starts at {s.start:g} s, at or past the montage end "
                    f"({length:g} s)", f"use a start time below {length:g}")
    for i, s in enumerate(sections):
        if s.next is not None and s.next not in names:
            add(("sections", i, "next"), "error", "M002",
                f"section {s.name!r} of montage {name!r} links to unknown section {s.next!r}",
                suggestion_hint(s.next, names, what="sections"))
    if not spec.loop_intentional:
        out.extend(_check_loops(name, spec, base, locate))
    return out


def _check_loops(name: str, spec: MontageSpec, base: Path, locate: Locate | None) -> list[Diagnostic]:
    """Each cycle of `next` links (every section has one next, so a cycle is never left) warns once."""
    names = [s.name for s in spec.sections]
    index = {n: i for i, n in enumerate(names)}
    nxt = [index.get(s.next, -1) if s.next is not None else -1 for s in spec.sections]
    reported: set[int] = set()
    out = []
    for i in range(len(names)):
        seen: list[int] = []
        j = i
        while j != -1 and j not in seen:
            seen.append(j)
            j = nxt[j]
        if j == -1:
            continue
        cycle = seen[seen.index(j):]
        first = min(cycle)
        if first in reported:
            continue
        reported.add(first)
        chain = " -> ".join(names[k] for k in cycle + [cycle[0]])
        out.append(_diag(locate, base + ("sections", first, "next"), "warning", "M004",
                         f"sections of montage {name!r} loop with no exit ({chain}); once entered it never ends",
                         "end the loop from code (set_next_section / jump_to_section) and set "
                         "`loop_intentional: true`, or give one section no `next`"))
    return out


def _check_notifies(name: str, spec: MontageSpec, length: float | None, base: Path, locate: Locate | None) -> list[Diagnostic]:
    out: list[Diagnostic] = []

    def add(p: Path, severity: str, code: str, message: str, hint: str = "") -> None:
        out.append(_diag(locate, base + p, severity, code, message, hint))

    if length is not None:
        last_links = bool(spec.sections) and spec.sections[-1].next is not None
        for k, n in enumerate(spec.notifies):
            if n.time > length + _TOLERANCE:
                add(("notifies", k, "time"), "error", "M005",
                    f"notify {n.name!r} of montage {name!r} is at {n.time:g} s, past the montage end ({length:g} s)",
                    f"use a time within 0..{length:g}")
            elif last_links and abs(n.time - length) <= _TOLERANCE:
                add(("notifies", k, "time"), "warning", "M014",
                    f"notify {n.name!r} of montage {name!r} is at the montage end ({length:g} s), but the last section "
                    f"links on to {spec.sections[-1].next!r}, so playback never rests there and it never fires",
                    "move it a little earlier (a section's end belongs to the section that starts there)")
    for k, s in enumerate(spec.notify_states):
        if s.end <= s.begin:
            add(("notify_states", k, "end"), "error", "M007",
                f"notify state {s.name!r} of montage {name!r} ends at {s.end:g} s, not after its begin ({s.begin:g} s)",
                "give an end after the begin")
        elif length is not None:
            for field, t in (("begin", s.begin), ("end", s.end)):
                if t > length + _TOLERANCE:
                    add(("notify_states", k, field), "error", "M005",
                        f"notify state {s.name!r} of montage {name!r} has {field} {t:g} s, past the montage end "
                        f"({length:g} s)", f"use times within 0..{length:g}")
    return out


def validate_slots(
    slots: Mapping[str, SlotSpec],
    skeleton: Any,
    *,
    path: Path = ("slots",),
    locate: Locate | None = None,
) -> list[Diagnostic]:
    """Every bone a slot names must be in `skeleton` (an `engine.motion.skeleton.Skeleton`)."""
    out: list[Diagnostic] = []
    names = tuple(skeleton.names)
    for slot_name, slot in slots.items():
        named: list[tuple[Path, str]] = []
        if slot.root is not None:
            named.append((("root",), slot.root))
        for k, b in enumerate(slot.bones or []):
            named.append((("bones", k), b))
        for b in slot.weights or {}:
            named.append((("weights", b), b))
        for p, bone in named:
            if bone not in names:
                out.append(_diag(locate, path + (slot_name,) + p, "error", "M009",
                                 f"slot {slot_name!r} names bone {bone!r}, which is not in the skeleton",
                                 suggestion_hint(bone, names, what="bones")))
        weights_only = slot.root is None and slot.bones is None and slot.weights is not None
        if slot.bones == [] or (weights_only and not any(w > 0.0 for w in slot.weights.values())):
            out.append(_diag(locate, path + (slot_name,), "error", "M013",
                             f"slot {slot_name!r} selects no bone with a weight above 0",
                             "list at least one bone, give a `root`, or omit the mask for the full body"))
    return out


def validate_requests(
    requests: Sequence[MontageRequest],
    montages: Mapping[str, MontageSpec],
    slots: Mapping[str, SlotSpec] | None = None,
    *,
    state: str = "",
    locate: Locate | None = None,
) -> list[Diagnostic]:
    """Montage requests of one state: known montages, slots and sections; one request per slot group."""
    out: list[Diagnostic] = []
    groups: dict[str, MontageRequest] = {}
    who = f"state {state!r}" if state else "one state"
    for req in requests:
        spec = montages.get(req.montage)
        if spec is None:
            out.append(_diag(locate, req.path + ("montage",) if req.path else ("montage",), "error", "M012",
                             f"{who} plays unknown montage {req.montage!r}",
                             suggestion_hint(req.montage, montages, what="montages")))
            continue
        slot = req.slot or spec.slot
        if req.section is not None:
            names = [s.name for s in spec.sections] or ["Default"]
            if req.section not in names:
                out.append(_diag(locate, req.path + ("section",), "error", "M002",
                                 f"{who} starts montage {req.montage!r} at unknown section {req.section!r}",
                                 suggestion_hint(req.section, names, what="sections")))
        if slots is None:
            continue
        if slot not in slots:
            out.append(_diag(locate, req.path + ("slot",) if req.slot else req.path, "error", "M003",
                             f"{who} plays montage {req.montage!r} in unknown slot {slot!r}",
                             suggestion_hint(slot, slots, what="slots")))
            continue
        group = slots[slot].group
        if group in groups:
            other = groups[group]
            out.append(_diag(locate, req.path, "error", "M008",
                             f"{who} plays montages {other.montage!r} and {req.montage!r} in slot group {group!r}; "
                             "only one montage per slot group can be active, so the second interrupts the first",
                             "play one of them in a slot of another group, or from another state"))
        else:
            groups[group] = req
    return out


def validate_root_motion(
    montages: Mapping[str, MontageSpec],
    slots: Mapping[str, SlotSpec],
    skeleton: Any,
    *,
    root_joint: str | None = None,
    locate: Locate | None = None,
) -> list[Diagnostic]:
    """`root_motion: apply` only acts in a slot whose mask holds the root joint (default: the hips role)."""
    from engine.montage.slots import resolve_mask
    from engine.core.errors import StatematchError

    if root_joint is None:
        try:
            from engine.motion.roles import bone_roles

            root_joint = bone_roles(skeleton)["hips"]
        except StatematchError:
            return []
    if root_joint not in skeleton.names:
        return []
    r = tuple(skeleton.names).index(root_joint)
    out = []
    for name, spec in montages.items():
        slot = slots.get(spec.slot)
        if spec.root_motion != "apply" or slot is None:
            continue
        try:
            mask = resolve_mask(slot, skeleton, spec.slot)
        except StatematchError:
            continue  # the bad bone is reported by validate_slots
        if mask[r] <= 0.0:
            out.append(_diag(locate, ("montages", name, "root_motion"), "warning", "M015",
                             f"montage {name!r} applies root motion but plays in slot {spec.slot!r}, whose mask "
                             f"leaves out the root joint {root_joint!r}: the root motion is ignored",
                             "play it in a full-body slot, or set `root_motion: ignore`"))
    return out


def validate_all(
    montages: Mapping[str, MontageSpec],
    slots: Mapping[str, SlotSpec],
    *,
    clips: Mapping[str, ClipInfo] | None = None,
    skeleton: Any | None = None,
    locate: Locate | None = None,
) -> list[Diagnostic]:
    """`validate_montage` for each montage, plus `validate_slots` and `validate_root_motion` when a
    skeleton is given."""
    out: list[Diagnostic] = []
    for name, spec in montages.items():
        out.extend(validate_montage(name, spec, clips=clips, slots=slots, locate=locate))
    if skeleton is not None:
        out.extend(validate_slots(slots, skeleton, locate=locate))
        out.extend(validate_root_motion(montages, slots, skeleton, locate=locate))
    return out


def codes(diags: Iterable[Diagnostic]) -> list[str]:
    """The codes of `diags`, in order (handy in tests and tools)."""
    return [d.code for d in diags]
