"""The montage layer: montage instances per slot group, their exact timing, events and layered pose.

One `MontageLayer` per character. `play` starts a montage in its slot (interrupting the active
montage of the same slot group, which blends out with its own blend-out); `advance(dt)` moves every
instance through its sections and returns the events of the tick (see `engine.montage.events` for
their fields, order and the exact crossing rule); `evaluate(base_rot, base_pos)` layers the sampled
montage poses over the base (motion-matching) pose. Calls between ticks (play, stop, jumps) queue
their events, which come out at the start (offset 0) of the next `advance`.

Timing: montage time is continuous. An instance moves at `rate` montage seconds per second (negative:
backwards). Reaching the end of a section follows its `next` link, entering the next section at its
start (at its end when playing backwards); a self-link loops; no link ends the montage there: the
position rests and, with `auto_blend_out`, the blend-out starts (it starts earlier, at
`blend_out_trigger` before that end, when the final section is entered). Blend weights move in real
time; after a stop or an interrupt the pose keeps playing while it blends out but fires no more
notifies. Inertialized blends (`curve: inertialize`) snap the weight and decay the pose difference,
with a zero start velocity, using `BlendSpec.effective_halflife`. After each `advance`, `curves` holds
the montages' curve values (see `engine.montage.curves`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import MontageError
from engine.core.suggest import suggestion_hint
from engine.montage import events as ev
from engine.montage.blend import Inertialization, blend_bones, curve_value, place_root, twist_angle, twist_y
from engine.montage.curves import compile_curves, sample_curves
from engine.montage.model import BlendSpec, MontageSpec, SlotSpec
from engine.montage.slots import SlotTable, build_slot_table, default_slots
from engine.montage.source import PoseSource
from engine.montage.timeline import CompiledMontage, compile_montage
from engine.montage.validate import MontageRequest
from engine.motion.skeleton import Skeleton

Array = npt.NDArray[np.float64]

PLAYING, BLENDING_OUT, ENDED = "playing", "blending_out", "ended"
TIE_EPS = 1e-9  # seconds: stops this close together within a tick count as simultaneous


@dataclass(frozen=True)
class RootMotion:
    """Root displacement over one `advance`: `translation` (3,) metres in the character's facing frame
    at the start of the tick (y = 0), `yaw` radians about +Y, both already scaled by the montages'
    weights; `weight`: the largest weight among the root-motion montages (0 when none plays). Mix it
    with the base's own root motion as `base_move * (1 - weight) + translation` (and likewise the yaw),
    then `root_pos += rotate(root_rot, move)`, `root_rot = from_yaw(dyaw) * root_rot`."""

    translation: Array
    yaw: float
    weight: float = 0.0

    @staticmethod
    def zero() -> "RootMotion":
        return RootMotion(np.zeros(3), 0.0, 0.0)


@dataclass(frozen=True)
class LayeredPose:
    """The base pose with the montage slots layered over it: local_rotations (J,4), local_positions
    (J,3), the root motion of the last advance, and each slot's total montage weight."""

    local_rotations: Array
    local_positions: Array
    root_motion: RootMotion
    slot_weights: dict[str, float]


def _compose(translation: Array, yaw: float, step: Array, step_yaw: float) -> tuple[Array, float]:
    """Root motion `step` (in the frame reached so far) appended to (translation, yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    # Rotation about +Y by yaw: x' = c x + s z, z' = -s x + c z.
    moved = np.array([c * step[0] + s * step[2], 0.0, -s * step[0] + c * step[2]])
    return translation + moved, yaw + float(step_yaw)


class MontageInstance:
    """One playing montage: position, section, links, blend state and open notify windows."""

    def __init__(self, montage: CompiledMontage, slot: str, slot_index: int, group: str, rate: float,
                 section: int, serial: int, start_time: float | None = None) -> None:
        self.montage = montage
        self.slot = slot
        self.slot_index = slot_index
        self.group = group
        self.rate = float(rate)
        self.serial = serial
        self.section = section
        self.next = list(montage.section_next)
        self.direction = -1 if self.rate < 0 else 1
        if start_time is None:
            self.position = montage.section_starts[section] if self.direction > 0 else montage.section_ends[section]
        else:
            self.position = float(start_time)
        self.paused = False
        self.state = PLAYING
        self.interrupted = False
        self.silent = False  # after stop/interrupt: no more notify or section events
        self.at_end = False
        self.pending_entry = True
        self.triggered = False
        self.blend_in_elapsed = 0.0
        self.blend_out_spec: BlendSpec | None = None
        self.blend_out_elapsed = 0.0
        self.blend_out_from = 1.0
        self.open = [False] * len(montage.state_names)
        self.inertialize_in = montage.spec.blend_in.curve == "inertialize"
        self.inertialize_out = False
        self.step = 0

    @property
    def name(self) -> str:
        return self.montage.name

    @property
    def section_name(self) -> str:
        return self.montage.section_names[self.section]

    @property
    def active(self) -> bool:
        """Playing and not blending out (the instance `jump_to_section` & co. act on)."""
        return self.state == PLAYING

    def blend_in_weight(self) -> float:
        spec = self.montage.spec.blend_in
        if spec.curve == "inertialize" or spec.time <= 0.0:
            return 1.0
        return curve_value(spec.curve, self.blend_in_elapsed / spec.time)

    def weight(self) -> float:
        """Current montage weight in [0, 1]."""
        if self.state == ENDED:
            return 0.0
        if self.state == BLENDING_OUT:
            spec = self.blend_out_spec
            assert spec is not None  # set whenever the state is BLENDING_OUT
            if spec.curve == "inertialize" or spec.time <= 0.0:
                return 0.0
            return self.blend_out_from * (1.0 - curve_value(spec.curve, self.blend_out_elapsed / spec.time))
        return self.blend_in_weight()


class MontageLayer:
    """Montages of one character, layered over its base pose (see the module docstring).

    montages: name -> MontageSpec; slots: name -> SlotSpec in blend order (None or empty:
    `engine.montage.slots.default_slots`, i.e. FullBody and, where the spine is found, UpperBody);
    skeleton: the character's; source: samples the montages' clips; root_joint: the bone carrying the
    character's ground motion and heading (name or index; default: the hips role, else joint 0);
    max_passes_per_tick: guard against a dt so large that a short loop would spin (raises MontageError).
    """

    def __init__(self, montages: Mapping[str, MontageSpec], source: PoseSource, skeleton: Skeleton,
                 slots: Mapping[str, SlotSpec] | None = None, *, root_joint: int | str | None = None,
                 max_passes_per_tick: int = 100_000) -> None:
        self.source = source
        self.skeleton = skeleton
        self.slot_specs = dict(slots) if slots else default_slots(skeleton)
        self.slots: SlotTable = build_slot_table(self.slot_specs, skeleton)
        self.montages: dict[str, CompiledMontage] = {}
        for name, spec in montages.items():
            if spec.slot not in self.slot_specs:
                raise MontageError(f"montage {name!r} plays in unknown slot {spec.slot!r}",
                                   hint=suggestion_hint(spec.slot, self.slot_specs, what="slots"))
            self.montages[name] = compile_montage(name, spec, source)
        self._curves = {name: compile_curves(spec.curves) for name, spec in montages.items()}
        self.root_joint = self._resolve_root(root_joint)
        # Joints above the root joint (e.g. a static `joint_Root`) carry the character's placement in
        # the base pose, never the montage's: they are left out of every slot.
        above = set()
        j = int(skeleton.parents[self.root_joint])
        while j >= 0:
            above.add(j)
            j = int(skeleton.parents[j])
        self._slot_bones = tuple(np.array([b for b in bones if int(b) not in above], dtype=np.int64)
                                 for bones in self.slots.bones)
        self._slot_masks = tuple(mask[bones] for mask, bones in zip(self.slots.masks, self._slot_bones))
        self.max_passes_per_tick = int(max_passes_per_tick)
        self.instances: list[MontageInstance] = []
        self._queued: list[tuple[float, int, int, int, dict[str, Any]]] = []
        self._seq = 0
        self._serial = 0
        self._latest: dict[str, int] = {}
        self._inertials: list[Inertialization] = []
        self._pending_inertials: list[tuple[MontageInstance, str]] = []
        self.root_motion = RootMotion.zero()
        self._idle_motion: RootMotion | None = None  # what `advance_idle` leaves in root_motion
        self.curves: dict[str, float] = {}  # curve values of the last advance (engine.montage.curves)

    # ---- queries -------------------------------------------------------------------------------

    def _resolve_root(self, root_joint: int | str | None) -> int:
        if isinstance(root_joint, str):
            if root_joint not in self.skeleton.names:
                raise MontageError(f"root joint {root_joint!r} is not in the skeleton",
                                   hint=suggestion_hint(root_joint, self.skeleton.names, what="bones"))
            return self.skeleton.names.index(root_joint)
        if root_joint is not None:
            return int(root_joint)
        try:
            from engine.motion.roles import bone_roles

            return self.skeleton.names.index(bone_roles(self.skeleton)["hips"])
        except Exception:  # noqa: BLE001 - no detectable hips: the skeleton root carries the motion
            return 0

    def active(self, group: str | None = None) -> list[MontageInstance]:
        """Active (not blending out) instances, of one slot group when given."""
        return [i for i in self.instances if i.active and (group is None or i.group == group)]

    def is_playing(self, montage: str | None = None) -> bool:
        return any(i.state != ENDED and (montage is None or i.name == montage) for i in self.instances)

    def _montage(self, name: str) -> CompiledMontage:
        try:
            return self.montages[name]
        except KeyError:
            raise MontageError(f"unknown montage {name!r}",
                               hint=suggestion_hint(name, self.montages, what="montages")) from None

    def _target(self, montage: str | None) -> MontageInstance:
        found = [i for i in self.active() if montage is None or i.name == montage]
        if not found:
            what = f"montage {montage!r} is not playing" if montage else "no montage is playing"
            raise MontageError(what, hint="play it first (a montage that is blending out no longer takes commands)")
        if len(found) > 1:
            names = ", ".join(sorted({i.name for i in found}))
            raise MontageError(f"several montages are playing ({names}); say which one", hint="pass montage=NAME")
        return found[0]

    # ---- control (between ticks) ---------------------------------------------------------------

    def _queue(self, inst: MontageInstance, kind: str, name: str, **extra: Any) -> None:
        event = ev.make_event(kind, inst.name, inst.slot, name, inst.position, 0.0, instance=inst.serial, **extra)
        self._queued.append((0.0, 0, ev.RANK[kind], self._seq, event))
        self._seq += 1

    def play(self, name: str, slot: str | None = None, section: str | None = None, rate: float | None = None,
             *, start_time: float | None = None) -> MontageInstance:
        """Start montage `name` (in `slot`, default its own), from `section`'s start (its end when the
        rate is negative; default the first section, or the last when backwards), at `rate` (default
        the montage's play_rate). Interrupts the active montage of the slot group."""
        m = self._montage(name)
        slot = slot or m.slot
        slot_index = self.slots.index(slot)
        group = self.slots.groups[slot_index]
        rate = m.spec.play_rate if rate is None else float(rate)
        if section is not None:
            sec = m.section_index(section)
        elif start_time is not None:
            if not 0.0 <= start_time <= m.length:
                raise MontageError(f"start_time {start_time} is outside montage {name!r} (0..{m.length:g} s)")
            sec = m.section_at(start_time)
            if rate < 0 and sec > 0 and start_time == m.section_starts[sec]:
                sec -= 1  # backwards, a section's start belongs to the section before it
        else:
            sec = len(m.section_names) - 1 if rate < 0 else 0
        for old in self.active(group):
            self._begin_blend_out(old, old.montage.spec.blend_out, reason="interrupted", interrupted=True)
        self._serial += 1
        inst = MontageInstance(m, slot, slot_index, group, rate, sec, self._serial, start_time)
        self.instances.append(inst)
        self._latest[name] = inst.serial
        if inst.inertialize_in:
            self._pending_inertials.append((inst, "in"))
        return inst

    def play_request(self, request: "MontageRequest | Any") -> MontageInstance:
        """`play` from a state's request: any object with `montage`, `slot`, `section` and `rate`
        (a MontageRequest, or the graph's MontageCall)."""
        return self.play(request.montage, slot=request.slot, section=request.section, rate=request.rate)

    def is_current(self, event: Mapping[str, Any]) -> bool:
        """True when `event` comes from the latest play of its montage (not from an older instance
        of the same montage that a replay interrupted): forward only these to a state machine's
        `on_montage`, or a replayed montage state would see the old instance's blend-out as its own."""
        return event.get("instance") == self._latest.get(event.get("montage"))

    def stop(self, blend_out: float | BlendSpec | None = None, montage: str | None = None) -> None:
        """Blend out every active montage (or those named `montage`); `blend_out`: seconds (the
        montage's curve) or a BlendSpec; default the montage's blend_out. Events say interrupted."""
        for inst in [i for i in self.active() if montage is None or i.name == montage]:
            spec = inst.montage.spec.blend_out
            if isinstance(blend_out, BlendSpec):
                spec = blend_out
            elif blend_out is not None:
                curve = spec.curve
                spec = BlendSpec(time=float(blend_out), curve=curve,
                                 halflife=spec.halflife if curve == "inertialize" else None)
            self._begin_blend_out(inst, spec, reason="stopped", interrupted=True)

    def jump_to_section(self, section: str, montage: str | None = None) -> None:
        """Move the active montage to the start of `section` (its end when playing backwards)."""
        inst = self._target(montage)
        target = inst.montage.section_index(section)
        self._close_windows(inst, "jumped", queued=True)
        previous = inst.section_name
        inst.section = target
        inst.position = (inst.montage.section_starts[target] if inst.direction > 0
                         else inst.montage.section_ends[target])
        inst.at_end = False
        inst.triggered = False
        inst.pending_entry = True
        self._queue(inst, ev.SECTION_CHANGED, inst.section_name, previous=previous, via="jump")

    def set_next_section(self, section: str, next_section: str | None, montage: str | None = None) -> None:
        """Relink: when `section` ends, play `next_section` (None: end there) in the active montage."""
        inst = self._target(montage)
        i = inst.montage.section_index(section)
        inst.next[i] = -1 if next_section is None else inst.montage.section_index(next_section)
        if i == inst.section and inst.next[i] != -1:
            inst.at_end = False
            inst.triggered = False

    def set_play_rate(self, rate: float, montage: str | None = None) -> None:
        """Change the active montage's rate (negative plays backwards from where it is)."""
        self._target(montage).rate = float(rate)

    def pause(self, montage: str | None = None) -> None:
        """Hold the position of the active montages (or of `montage`); blends continue."""
        for inst in [i for i in self.active() if montage is None or i.name == montage]:
            inst.paused = True

    def resume(self, montage: str | None = None) -> None:
        for inst in [i for i in self.instances if montage is None or i.name == montage]:
            inst.paused = False

    # ---- internals shared by control and ticking ----------------------------------------------

    def _begin_blend_out(self, inst: MontageInstance, spec: BlendSpec, *, reason: str, interrupted: bool,
                         emit: list | None = None, offset: float = 0.0) -> None:
        inst.blend_out_from = inst.weight()
        inst.state = BLENDING_OUT
        inst.blend_out_spec = spec
        inst.blend_out_elapsed = 0.0
        inst.interrupted = interrupted
        if interrupted:
            self._close_windows(inst, reason, queued=emit is None, emit=emit, offset=offset)
            inst.silent = True
        if spec.curve == "inertialize":
            inst.inertialize_out = True
            self._pending_inertials.append((inst, "out"))
        if emit is None:
            self._queue(inst, ev.BLENDING_OUT, inst.name, interrupted=interrupted)
        else:
            self._emit(emit, inst, ev.BLENDING_OUT, inst.name, offset, interrupted=interrupted)

    def _emit(self, out: list, inst: MontageInstance, kind: str, name: str, offset: float,
              time: float | None = None, **extra: Any) -> None:
        at = inst.position if time is None else time
        event = ev.make_event(kind, inst.name, inst.slot, name, at, offset, instance=inst.serial, **extra)
        out.append((offset, inst.step, ev.RANK[kind], self._seq, event))
        self._seq += 1

    def _close_windows(self, inst: MontageInstance, reason: str, *, queued: bool = False,
                       emit: list | None = None, offset: float = 0.0) -> None:
        for k, is_open in enumerate(inst.open):
            if is_open:
                inst.open[k] = False
                if queued:
                    self._queue(inst, ev.NOTIFY_END, inst.montage.state_names[k], reason=reason)
                else:
                    assert emit is not None  # ticking code always passes its event list
                    self._emit(emit, inst, ev.NOTIFY_END, inst.montage.state_names[k], offset, reason=reason)

    def _contains(self, m: CompiledMontage, k: int, p: float, d: int) -> bool:
        b, e = m.state_begins[k], m.state_ends[k]
        return (b <= p < e) if d > 0 else (b < p <= e)

    def _enter(self, inst: MontageInstance, out: list, offset: float) -> None:
        """Entry point at inst.position: notifies exactly there fire; windows holding it open."""
        inst.pending_entry = False
        if inst.silent:
            return
        m, p, d = inst.montage, inst.position, inst.direction
        names = range(len(m.notify_times)) if d > 0 else reversed(range(len(m.notify_times)))
        for k in names:
            if m.notify_times[k] == p:
                self._emit(out, inst, ev.NOTIFY, m.notify_names[k], offset)
        for k in range(len(m.state_names)):
            if not inst.open[k] and self._contains(m, k, p, d):
                inst.open[k] = True
                self._emit(out, inst, ev.NOTIFY_BEGIN, m.state_names[k], offset)

    def _reevaluate_windows(self, inst: MontageInstance, out: list, offset: float) -> None:
        """After a change of direction the half-open windows flip sides: re-check the position."""
        if inst.silent:
            return
        m = inst.montage
        for k in range(len(m.state_names)):
            inside = self._contains(m, k, inst.position, inst.direction)
            if inst.open[k] and not inside:
                inst.open[k] = False
                self._emit(out, inst, ev.NOTIFY_END, m.state_names[k], offset, reason="ended")
            elif not inst.open[k] and inside:
                inst.open[k] = True
                self._emit(out, inst, ev.NOTIFY_BEGIN, m.state_names[k], offset)

    def _cross(self, inst: MontageInstance, out: list, p0: float, p1: float, t0: float, t1: float,
               speed: float, exclude_end: bool) -> None:
        """Fire what lies in the half-open path (p0, p1] (direction inst.direction) in path order.

        exclude_end: p1 is a section boundary being left, so points exactly at p1 belong to the next
        section (window ends still close there). t0, t1: tick offsets at p0 and p1; speed: |rate| (> 0).
        """
        if inst.silent or p0 == p1:
            return
        m, d = inst.montage, inst.direction
        items: list[tuple[float, int, int, str, int]] = []  # (path distance, rank, order, kind, index)

        def crossed(n: float, closes: bool) -> bool:
            inside = p0 < n < p1 if d > 0 else p1 < n < p0
            return inside or (n == p1 and (closes or not exclude_end))  # p1 != p0 here

        for k, n in enumerate(m.notify_times):
            if crossed(n, False):
                items.append((abs(n - p0), ev.RANK[ev.NOTIFY], k if d > 0 else -k, ev.NOTIFY, k))
        for k in range(len(m.state_names)):
            opening = m.state_begins[k] if d > 0 else m.state_ends[k]
            closing = m.state_ends[k] if d > 0 else m.state_begins[k]
            if crossed(opening, False):
                items.append((abs(opening - p0), ev.RANK[ev.NOTIFY_BEGIN], k, ev.NOTIFY_BEGIN, k))
            if crossed(closing, True):
                items.append((abs(closing - p0), ev.RANK[ev.NOTIFY_END], k, ev.NOTIFY_END, k))
        items.sort(key=lambda x: (x[0], x[1], x[2]))
        for dist, _, _, kind, k in items:
            # Points at p1 happen exactly at the piece's end offset (no division round-off).
            offset = t1 if dist == abs(p1 - p0) else min(t0 + dist / speed, t1)
            if kind == ev.NOTIFY:
                self._emit(out, inst, kind, m.notify_names[k], offset, time=m.notify_times[k])
            elif kind == ev.NOTIFY_BEGIN and not inst.open[k]:
                inst.open[k] = True
                at = m.state_begins[k] if d > 0 else m.state_ends[k]
                self._emit(out, inst, kind, m.state_names[k], offset, time=at)
            elif kind == ev.NOTIFY_END and inst.open[k]:
                inst.open[k] = False
                at = m.state_ends[k] if d > 0 else m.state_begins[k]
                self._emit(out, inst, kind, m.state_names[k], offset, time=at, reason="ended")

    # ---- ticking -------------------------------------------------------------------------------

    def advance(self, dt: float) -> list[dict[str, Any]]:
        """Move every instance `dt` seconds (dt >= 0) and return the tick's events in order."""
        dt = float(dt)
        if not dt >= 0.0:
            raise MontageError(f"advance needs dt >= 0, got {dt}")
        out: list[tuple[float, int, int, int, dict[str, Any]]] = list(self._queued)
        self._queued = []
        translation = np.zeros(3)
        yaw = 0.0
        weight = 0.0
        played = [i for i in self.instances if i.state != ENDED]
        for inst in list(self.instances):
            inst.step = 0
            moved = self._advance_instance(inst, dt, out)
            if moved is not None:
                translation, yaw = _compose(translation, yaw, *moved[:2])
                weight = max(weight, moved[2])
        self.root_motion = RootMotion(translation, float(yaw), min(weight, 1.0))
        self.curves = sample_curves((self._curves[i.name], i.position) for i in played if self._curves[i.name])
        for rec in self._inertials:
            rec.elapsed += dt
        # An instance that ended with an inertialized blend-out still waiting for its capture stays
        # until the next evaluate, which needs its last pose to start the decay from.
        waiting = {id(i) for i, kind in self._pending_inertials if kind == "out"}
        self.instances = [i for i in self.instances if i.state != ENDED or id(i) in waiting]
        out.sort(key=lambda x: (x[0], x[1], x[2], x[3]))
        return [e[4] for e in out]

    def _advance_instance(self, inst: MontageInstance, dt: float, out: list) -> tuple[Array, float, float] | None:
        """Tick one instance; returns its weighted root motion and weight (None when it has none)."""
        m = inst.montage
        apply_root = (m.spec.root_motion == "apply" and self.slots.masks[inst.slot_index][self.root_joint] > 0.0)
        translation, yaw = np.zeros(3), 0.0
        if inst.state == ENDED:
            return None
        if inst.pending_entry:
            self._enter(inst, out, 0.0)
        elapsed = 0.0
        passes = 0
        while inst.state != ENDED:
            rate = 0.0 if inst.paused else inst.rate
            d = 1 if rate > 0 else (-1 if rate < 0 else 0)
            if d != 0 and d != inst.direction:
                inst.direction = d
                if inst.at_end:
                    inst.at_end = False
                self._reevaluate_windows(inst, out, elapsed)
            speed = abs(rate)
            a, b = m.section_starts[inst.section], m.section_ends[inst.section]
            moving = d != 0 and not inst.at_end
            remaining = dt - elapsed
            # Candidate stops, in tie order: blend-out trigger, section boundary, blend-out done, tick end.
            cands: list[tuple[float, int, str]] = [(remaining, 3, "tick")]
            if inst.state == BLENDING_OUT:
                spec = inst.blend_out_spec
                assert spec is not None  # set whenever the state is BLENDING_OUT
                cands.append((max(spec.time - inst.blend_out_elapsed, 0.0), 2, "done"))
            boundary = b if d > 0 else a
            if moving:
                cands.append((abs(boundary - inst.position) / speed, 1, "boundary"))
                if inst.state == PLAYING and m.spec.auto_blend_out and inst.next[inst.section] == -1 \
                        and not inst.triggered:
                    trig = m.spec.blend_out_trigger
                    if trig < 0:
                        trig = m.spec.blend_out.time * speed
                    mark = b - trig if d > 0 else a + trig
                    dist = max((mark - inst.position) * d, 0.0)
                    cands.append((dist / speed, 0, "trigger"))
            # Stops within TIE_EPS seconds of the first are simultaneous (float noise): take the
            # highest-priority one, so a blend-out that ends as the montage ends sees the end first.
            first = min(c[0] for c in cands)
            h, _, what = min((c for c in cands if c[0] <= first + TIE_EPS), key=lambda c: (c[1], c[0]))
            h = min(max(h, 0.0), remaining)
            if what == "tick" and h < remaining:
                h = remaining
            p0 = inst.position
            if moving and h > 0.0:
                if what == "boundary":
                    p1 = boundary
                elif what == "trigger":
                    p1 = mark
                else:
                    p1 = m.snap(p0 + rate * h)
                    # Never step past the boundary through round-off.
                    p1 = min(p1, b) if d > 0 else max(p1, a)
                at_boundary = p1 == boundary
                montage_end = m.length if d > 0 else 0.0
                leaving = at_boundary and (inst.next[inst.section] != -1 or boundary != montage_end)
                self._cross(inst, out, p0, p1, elapsed, elapsed + h, speed, exclude_end=leaving)
                if apply_root:
                    translation, yaw = _compose(translation, yaw, *self._root_delta(inst, p0, p1))
                inst.position = p1
                if what == "tick" and at_boundary:
                    what = "boundary"
            elapsed += h
            inst.blend_in_elapsed += h
            if inst.state == BLENDING_OUT:
                inst.blend_out_elapsed += h
            if what == "tick":
                break
            if what == "trigger":
                inst.triggered = True
                self._begin_blend_out(inst, m.spec.blend_out, reason="", interrupted=False, emit=out, offset=elapsed)
            elif what == "boundary":
                passes += 1
                if passes > self.max_passes_per_tick:
                    raise MontageError(
                        f"montage {inst.name!r} crossed more than {self.max_passes_per_tick} sections in one tick",
                        hint="advance with a smaller dt, or raise max_passes_per_tick")
                self._follow_link(inst, out, elapsed)
            elif what == "done":
                inst.step += 1
                self._close_windows(inst, "montage_ended", emit=out, offset=elapsed)
                inst.state = ENDED
                self._emit(out, inst, ev.ENDED, inst.name, elapsed, interrupted=inst.interrupted)
        if not apply_root:
            return None
        w = inst.weight() if inst.state != ENDED else 0.0
        return translation * w, yaw * w, w

    def _follow_link(self, inst: MontageInstance, out: list, offset: float) -> None:
        m, d = inst.montage, inst.direction
        nxt = inst.next[inst.section]
        if nxt == -1:
            inst.at_end = True
            if inst.state == PLAYING and m.spec.auto_blend_out:
                inst.triggered = True
                self._begin_blend_out(inst, m.spec.blend_out, reason="", interrupted=False, emit=out, offset=offset)
            return
        entry = m.section_starts[nxt] if d > 0 else m.section_ends[nxt]
        inst.step += 1
        if entry != inst.position:
            self._close_windows(inst, "section_changed", emit=[] if inst.silent else out, offset=offset)
        previous = inst.section_name
        inst.section = nxt
        inst.position = entry
        inst.triggered = False
        if not inst.silent:
            self._emit(out, inst, ev.SECTION_CHANGED, inst.section_name, offset, previous=previous, via="link")
        self._enter(inst, out, offset)

    def _root_delta(self, inst: MontageInstance, p0: float, p1: float) -> tuple[Array, float]:
        r = self.root_joint
        rot0, pos0 = self._sample(inst, p0)
        rot1, pos1 = self._sample(inst, p1)
        t0 = twist_y(rot0[r])
        delta = quat.inv_rotate(t0, pos1[r] - pos0[r])
        delta[1] = 0.0
        yaw = float(twist_angle(quat.mul(quat.inv(t0), twist_y(rot1[r]))))
        return delta, yaw

    # ---- pose ----------------------------------------------------------------------------------

    def update(self, dt: float, base_rotations: Array, base_positions: Array) -> tuple[LayeredPose, list[dict[str, Any]]]:
        """One frame: `advance(dt)` then `evaluate` over the base pose; returns (pose, events)."""
        if self.idle:
            return self._idle(dt, base_rotations, base_positions), []
        events = self.advance(dt)
        return self.evaluate(base_rotations, base_positions), events

    @property
    def idle(self) -> bool:
        """Nothing playing, blending or queued: `update` would return the base pose unchanged."""
        return not (self.instances or self._inertials or self._pending_inertials or self._queued)

    def advance_idle(self, dt: float) -> None:
        """`update` of an idle layer for a caller that keeps its base pose (no copy is made): the same
        state change (no root motion this frame) and no events. Most frames of a character run this, so
        the layer's one idle RootMotion (its translation read-only) is kept rather than made anew."""
        if not float(dt) >= 0.0:  # NaN fails too
            raise MontageError(f"advance needs dt >= 0, got {dt}")
        idle = self._idle_motion
        if idle is None:
            translation = np.zeros(3)
            translation.setflags(write=False)
            idle = self._idle_motion = RootMotion(translation, 0.0, 0.0)
        self.root_motion = idle

    def _idle(self, dt: float, base_rotations: Array, base_positions: Array) -> LayeredPose:
        """`update` with nothing playing, blending or queued (most frames of a character): what `advance`
        and `evaluate` would give — no root motion, the base pose copied, every slot at weight 0."""
        if not float(dt) >= 0.0:
            raise MontageError(f"advance needs dt >= 0, got {dt}")
        self.root_motion = RootMotion(np.zeros(3), 0.0, 0.0)
        rot = np.array(base_rotations, dtype=np.float64, copy=True)
        pos = np.array(base_positions, dtype=np.float64, copy=True)
        j = self.skeleton.num_joints
        if rot.shape != (j, 4) or pos.shape != (j, 3):
            raise MontageError(f"base pose shapes {rot.shape} and {pos.shape} do not match the {j}-joint skeleton")
        return LayeredPose(rot, pos, self.root_motion, dict.fromkeys(self.slots.names, 0.0))

    def _sample(self, inst: MontageInstance, position: float) -> tuple[Array, Array]:
        clip, t = inst.montage.clip_time(position)
        rot, pos = self.source.sample(clip, t)
        return np.asarray(rot, dtype=np.float64), np.asarray(pos, dtype=np.float64)

    def evaluate(self, base_rotations: Array, base_positions: Array) -> LayeredPose:
        """Layer the montages over the base pose: rotations (J,4), positions (J,3) -> LayeredPose.

        Slots blend in declaration order; within a slot older instances first. Bones outside every
        playing slot's mask come back bit-identical to the base.
        """
        rot = np.array(base_rotations, dtype=np.float64, copy=True)
        pos = np.array(base_positions, dtype=np.float64, copy=True)
        j = self.skeleton.num_joints
        if rot.shape != (j, 4) or pos.shape != (j, 3):
            raise MontageError(f"base pose shapes {rot.shape} and {pos.shape} do not match the {j}-joint skeleton")
        pending = {id(i): kind for i, kind in self._pending_inertials}
        self._pending_inertials = []
        slot_weights = {name: 0.0 for name in self.slots.names}
        r = self.root_joint
        for s, slot in enumerate(self.slots.names):
            bones = self._slot_bones[s]
            mask = self._slot_masks[s]
            for inst in [i for i in self.instances
                         if i.slot_index == s and (i.state != ENDED or pending.get(id(i)) == "out")]:
                kind = pending.get(id(inst))
                w = inst.weight()
                if w <= 0.0 and kind is None:
                    continue
                m_rot, m_pos = self._sample(inst, inst.position)
                if self.slots.masks[s][r] > 0.0:
                    m_rot[r], m_pos[r] = place_root(m_rot[r], m_pos[r], rot[r], pos[r])
                if kind is None:
                    blend_bones(rot, pos, bones, m_rot, m_pos, w * mask)
                else:
                    before = (rot.copy(), pos.copy())
                    if kind == "out":
                        blend_bones(*before, bones, m_rot, m_pos, inst.blend_out_from * mask)
                    blend_bones(rot, pos, bones, m_rot, m_pos, w * mask)
                    spec = inst.montage.spec.blend_in if kind == "in" else inst.blend_out_spec
                    assert spec is not None  # an "out" request is only queued with its spec
                    self._inertials.append(Inertialization.capture(s, bones, before, (rot, pos), spec.effective_halflife))
                slot_weights[slot] = max(slot_weights[slot], w)
            for rec in self._inertials:
                if rec.slot_index == s:
                    rec.apply(rot, pos)
        self._inertials = [rec for rec in self._inertials if not rec.finished]
        self.instances = [i for i in self.instances if i.state != ENDED]
        return LayeredPose(rot, pos, self.root_motion, slot_weights)
