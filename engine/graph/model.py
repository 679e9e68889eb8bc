"""The authored gameplay graph (DESIGN.md §7): variables, states, transitions, as pydantic models.

Structure only: names are checked against each other by `engine.graph.validate`, guards by
`engine.graph.guard`. Every model forbids unknown keys and is strict (the YAML loader already typed
every value; `on`/`yes` must not turn into booleans here). Variables are discriminated on `type`,
states on `kind` (default `motion`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator

from engine.montage.model import MontageSpec, SlotSpec

InterruptMode = Literal["do_not_interrupt", "on_subset_change", "force"]
MontageEvent = Literal["blending_out", "ended"]


MAX_SECONDS = 86_400.0
"""Longest time (s) a graph field may name: `after`, trigger `expires`, search windows (one day)."""

MAX_HALFLIFE_S = 60.0
"""Longest halflife (s) of a variable's damping or a blend."""

MAX_RATE = 100.0
"""Largest magnitude of a montage play-rate override."""

MAX_FACTOR = 1e6
"""Largest weight multiplier, tag multiplier or search bias/threshold magnitude (costs stay finite)."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


def _finite(value: float) -> float:
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError("must be a finite number")
    return value


class _Range(_Model):
    """Shared checks of variables with an optional `[min, max]` range."""

    @model_validator(mode="after")
    def _ordered(self) -> "_Range":
        rng = getattr(self, "range", None)
        if rng is not None:
            lo, hi = rng
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ValueError(f"range must be [min, max] with finite min <= max, got [{lo}, {hi}]")
        return self


class FloatVariable(_Range):
    """A real-valued variable (speed, angle…), optionally clamped to a range and smoothed."""

    type: Literal["float"] = Field(description="Variable type.")
    default: float = Field(0.0, description="Value before any input arrives.")
    range: list[float] | None = Field(None, min_length=2, max_length=2, description="[min, max]; inputs and writes are clamped into it.")
    damping: float | None = Field(
        None, ge=0.0, le=MAX_HALFLIFE_S,
        description="Halflife in seconds (at most 60) with which the variable follows its input (None: jumps)."
    )
    description: str = Field("", description="Free text for people reading the graph.")


class IntVariable(_Range):
    """An integer variable (a counter, a combo step…), optionally clamped to a range."""

    type: Literal["int"] = Field(description="Variable type.")
    default: int = Field(0, description="Value before any input arrives.")
    range: list[int] | None = Field(None, min_length=2, max_length=2, description="[min, max]; inputs and writes are clamped into it.")
    description: str = Field("", description="Free text for people reading the graph.")


class BoolVariable(_Model):
    """A true/false variable (crouching, armed…)."""

    type: Literal["bool"] = Field(description="Variable type.")
    default: bool = Field(False, description="Value before any input arrives.")
    description: str = Field("", description="Free text for people reading the graph.")


class EnumVariable(_Model):
    """One of a fixed set of names (a gait, a stance…); may be interpolated into tag queries as `{name}`."""

    type: Literal["enum"] = Field(description="Variable type.")
    values: list[str] = Field(min_length=1, description="The allowed values, e.g. [walk, run].")
    default: str | None = Field(None, description="Value before any input arrives (default: the first value).")
    description: str = Field("", description="Free text for people reading the graph.")

    @field_validator("values")
    @classmethod
    def _unique(cls, values: list[str]) -> list[str]:
        seen = set()
        for v in values:
            if not v:
                raise ValueError("enum values must not be empty strings")
            if v in seen:
                raise ValueError(f"enum value {v!r} is listed twice")
            seen.add(v)
        return values


class TriggerVariable(_Model):
    """A one-shot event (jump pressed): set by an input, consumed by the transition that uses it."""

    type: Literal["trigger"] = Field(description="Variable type.")
    expires: float | None = Field(
        None, gt=0.0, le=MAX_SECONDS,
        description="Seconds (at most a day) an unconsumed trigger stays set (None: until a transition consumes it)."
    )
    description: str = Field("", description="Free text for people reading the graph.")


class Vec2Variable(_Model):
    """A 2-D vector (a stick, a desired velocity on the ground); guards read `.x`, `.y` and `length()`."""

    type: Literal["vec2"] = Field(description="Variable type.")
    default: list[float] = Field([0.0, 0.0], min_length=2, max_length=2, description="Value [x, y] before any input arrives.")
    max_length: float | None = Field(None, gt=0.0, description="Inputs longer than this are scaled down to it.")
    damping: float | None = Field(
        None, ge=0.0, le=MAX_HALFLIFE_S,
        description="Halflife in seconds (at most 60) with which the variable follows its input (None: jumps)."
    )
    description: str = Field("", description="Free text for people reading the graph.")


Variable = Annotated[
    Union[FloatVariable, IntVariable, BoolVariable, EnumVariable, TriggerVariable, Vec2Variable],
    Field(discriminator="type"),
]

VariableValue = Union[bool, int, float, str, list[float]]


class SearchOverrides(_Model):
    """Search settings a state overrides (unset ones inherit from the parent state, then the defaults).

    The names are engine.search.SearchSettings' fields.
    """

    continuing_pose_bias: float | None = Field(None, ge=-MAX_FACTOR, le=MAX_FACTOR,
                                               description="Cost added to continuing the current pose.")
    selection_threshold: float | None = Field(None, ge=0.0, le=MAX_FACTOR,
                                              description="Jump only if better by more than this.")
    jump_threshold_s: float | None = Field(None, ge=0.0, le=MAX_SECONDS,
                                           description="Window (s) around the current time not jumped to.")
    reselect_history_s: float | None = Field(None, ge=0.0, le=MAX_SECONDS,
                                             description="Frames selected this recently are not candidates.")
    range_end_margin_s: float | None = Field(None, ge=0.0, le=MAX_SECONDS,
                                             description="Frames this close to a range end are skipped.")
    favour_tags: dict[str, float] | None = Field(None, description="Cost multiplier per tag (below 1 favours).")
    jump_margin: float | None = Field(None, ge=0.0, lt=1.0,
                                      description="Regular searches jump only below (1 - this) x continuing's cost.")
    min_segment_s: float | None = Field(None, ge=0.0, description="Regular searches do not jump sooner after a jump (s).")
    hold_direction_deg: float | None = Field(None, ge=0.0, le=180.0,
                                             description="min_segment_s / jump_margin hold only a clip travelling "
                                             "within this angle (deg) of the prediction (0: any).")
    hold_winner_deg: float | None = Field(None, ge=0.0, le=180.0,
                                          description="With hold_direction_deg: a wrong-way clip's holds lift only "
                                          "for a winner travelling within this angle (deg) of the prediction that "
                                          "covers half its distance or gains a tenth of it over the clip playing "
                                          "(0: any winner).")
    hold_tracking_m: float | None = Field(None, ge=0.0, le=MAX_FACTOR,
                                          description="Regular searches keep a clip whose future trajectory stays "
                                          "this close (m) to the prediction (0: off).")
    hold_heading_deg: float | None = Field(None, ge=0.0, le=180.0,
                                           description="With hold_tracking_m: the largest facing difference (deg).")
    truncated_future_cost: float | None = Field(None, ge=0.0, le=100.0,
                                                description="A frame whose clip ends before its furthest future "
                                                "trajectory sample costs 1 + this x the share of that window past "
                                                "the end times its cost (0: off).")

    @field_validator("continuing_pose_bias", "selection_threshold", "jump_threshold_s", "reselect_history_s",
                     "range_end_margin_s", "jump_margin", "min_segment_s", "hold_direction_deg", "hold_winner_deg",
                     "hold_tracking_m", "hold_heading_deg", "truncated_future_cost")
    @classmethod
    def _finite_fields(cls, value: float | None) -> float | None:
        return None if value is None else _finite(value)

    @field_validator("favour_tags")
    @classmethod
    def _multipliers(cls, value: dict[str, float] | None) -> dict[str, float] | None:
        for name, factor in (value or {}).items():
            if not (math.isfinite(factor) and factor >= 0.0):
                raise ValueError(f"multiplier for tag {name!r} must be a finite number >= 0, got {factor}")
            if factor > MAX_FACTOR:
                raise ValueError(f"multiplier for tag {name!r} must be at most {MAX_FACTOR:g}, got {factor}")
        return value


class MontagePlay(_Model):
    """A montage a state plays on entry in some slot (e.g. a wave in UpperBody while walking)."""

    montage: str = Field(description="Name of a montage declared under `montages:`.")
    slot: str | None = Field(None, description="Slot to play in (default: the montage's own slot).")
    section: str | None = Field(None, description="Section to start at (default: the first).")
    rate: float | None = Field(None, ge=-MAX_RATE, le=MAX_RATE,
                               description="Play-rate override, within +-100 (default: the montage's play_rate).")


class NotifyAction(_Model):
    """What a montage notify does to the graph: variable writes."""

    set: dict[str, VariableValue] = Field(default_factory=dict, description="Variable writes when it arrives.")


class _StateBase(_Model):
    """Fields every state kind shares."""

    match: str | None = Field(
        None,
        description="Tag query restricting the search, e.g. \"{gait} & !crouch\" ({enum_variable} is replaced by "
        "its value). None: inherit the parent's, or every frame.",
    )
    search: SearchOverrides = Field(default_factory=SearchOverrides, description="Search-setting overrides.")
    weights: dict[str, float] = Field(
        default_factory=dict, description="Feature-channel cost multipliers by channel name (e.g. trajectory_position: 2)."
    )
    interrupt: InterruptMode | None = Field(
        None, description="When entering forces a search: never, when the subset changes (default), or always."
    )
    set: dict[str, VariableValue] = Field(default_factory=dict, description="Variable writes when the state is entered.")
    set_on_exit: dict[str, VariableValue] = Field(
        default_factory=dict, description="Variable writes when the state is left."
    )
    play: list[MontagePlay] = Field(default_factory=list, description="Montages started when the state is entered.")
    on_notify: dict[str, NotifyAction] = Field(
        default_factory=dict,
        description="Per notify name (a point notify, or a notify state's begin): what happens while this state "
        "is active, e.g. {hit_window: {set: {can_combo: true}}}.",
    )
    on_notify_end: dict[str, NotifyAction] = Field(
        default_factory=dict, description="Per notify-state name: what happens when its window ends."
    )
    tags: list[str] = Field(default_factory=list, description="Gameplay labels of the state (reported with its events).")
    terminal: bool = Field(False, description="The state is meant to have no way out (silences the trap warning).")
    description: str = Field("", description="Free text for people reading the graph.")
    meta: dict[str, Any] = Field(default_factory=dict, description="Free-form data for tools and game code.")

    @field_validator("weights")
    @classmethod
    def _weights(cls, value: dict[str, float]) -> dict[str, float]:
        for name, factor in value.items():
            if not (math.isfinite(factor) and factor >= 0.0):
                raise ValueError(f"weight multiplier for channel {name!r} must be a finite number >= 0, got {factor}")
            if factor > MAX_FACTOR:
                raise ValueError(f"weight multiplier for channel {name!r} must be at most {MAX_FACTOR:g}, got {factor}")
        return value


class MotionState(_StateBase):
    """Motion matching restricted by `match`; may hold nested states (then `initial` says which starts)."""

    kind: Literal["motion"] = Field("motion", description="State kind (default motion).")
    states: dict[str, "State"] = Field(default_factory=dict, description="Nested states (names unique in the graph).")
    initial: str | None = Field(None, description="The nested state entered first (required with `states:`).")
    transitions: list["Transition"] = Field(
        default_factory=list, description="Transitions among the nested states (`from: \"*\"` = any nested state)."
    )


class MontageState(_StateBase):
    """Plays a montage on entry; motion matching under `match` continues below it (the fallback)."""

    kind: Literal["montage"] = Field(description="State kind.")
    montage: str = Field(description="Name of a montage declared under `montages:`.")
    slot: str | None = Field(None, description="Slot to play in (default: the montage's own slot).")
    section: str | None = Field(None, description="Section to start at (default: the first).")
    rate: float | None = Field(None, ge=-MAX_RATE, le=MAX_RATE,
                               description="Play-rate override, within +-100 (default: the montage's play_rate).")


def kind(value: Any) -> str:
    """A state's `kind` (default `motion`); the function's name is what pydantic's errors call the tag."""
    if isinstance(value, dict):
        kind = value.get("kind", "motion")
        return kind if isinstance(kind, str) else repr(kind)
    return "motion"


State = Annotated[
    Union[Annotated[MotionState, Tag("motion")], Annotated[MontageState, Tag("montage")]],
    Discriminator(kind),
]


class Blend(_Model):
    """How the pose changes when a transition fires."""

    mode: Literal["inertialize", "none"] = Field("inertialize", description="Inertialize the jump, or cut.")
    halflife: float | None = Field(None, gt=0.0, le=MAX_HALFLIFE_S,
                                   description="Inertialization halflife in seconds, at most 60 (None: the default).")


class Transition(_Model):
    """An edge: from a state (a list, or `"*"` for any state of its level) to a state, when enabled.

    All given conditions must hold: the guard `when`, the `trigger` being set (it is consumed),
    at least `after` seconds in the source state, and the montage event `on_montage`. The first
    enabled transition of a level in list order fires.
    """

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, populate_by_name=True, allow_inf_nan=False)

    source: str | list[str] = Field(
        alias="from", description="Source state, a list of them, or \"*\" (any state of this level)."
    )
    to: str = Field(description="Target state (nested targets enter their parents).")
    when: str | bool | None = Field(None, description="Guard expression over variables, e.g. \"speed > 2.5 and not crouch\".")
    trigger: str | None = Field(None, description="A trigger variable that must be set; firing consumes it.")
    after: float = Field(0.0, ge=0.0, le=MAX_SECONDS,
                         description="Minimum seconds (at most a day) spent in the source state before firing.")
    on_montage: MontageEvent | None = Field(
        None, description="Fire when the source montage state's montage starts blending out or has ended."
    )
    blend: Blend | None = Field(None, description="Pose blend override for this transition.")
    interrupt: InterruptMode | None = Field(None, description="Search interrupt override when this fires.")
    name: str | None = Field(None, description="Label for events and diagrams (default `from->to`).")
    description: str = Field("", description="Free text for people reading the graph.")

    @field_validator("after")
    @classmethod
    def _finite_after(cls, value: float) -> float:
        return _finite(value)


class Graph(_Model):
    """A gameplay graph: variables, states and transitions, run against a motion database."""

    name: str | None = Field(None, description="Graph name (default: the file stem).")
    description: str = Field("", description="Free text for people reading the graph.")
    database: str | None = Field(
        None, description="Database manifest (.yaml) or store (.npz) the graph runs against, relative to this file."
    )
    learned: str | None = Field(
        None, description="Learned motion-matching model (.npz from `statematch learn`) to run instead of pose "
        "lookup, relative to this file (default: none, pose lookup).",
    )
    variables: dict[str, Variable] = Field(default_factory=dict, description="Variables, by name.")
    states: dict[str, State] = Field(min_length=1, description="Top-level states, by name (nested ones inside).")
    initial: str | None = Field(None, description="The top-level state entered first (default: the first listed).")
    transitions: list[Transition] = Field(default_factory=list, description="Transitions, in priority order.")
    montages: dict[str, MontageSpec] = Field(default_factory=dict, description="Montages states may play, by name.")
    on_notify: dict[str, NotifyAction] = Field(
        default_factory=dict, description="Per notify name: what happens whichever state is active (after the states')."
    )
    on_notify_end: dict[str, NotifyAction] = Field(
        default_factory=dict, description="Per notify-state name: what happens when its window ends, in any state."
    )
    slots: dict[str, SlotSpec] = Field(default_factory=dict, description="Slots (bone masks) montages play in.")
    on_curve: dict[str, str] = Field(
        default_factory=dict,
        description="Per montage curve name: the float variable its value is written to each tick a montage "
        "driving it plays, e.g. {arm_ik: ik_weight}.",
    )
    layout: Any = Field(None, description="Editor layout data; ignored by validation and the engine.")
    meta: dict[str, Any] = Field(default_factory=dict, description="Free-form data for tools and game code.")


MotionState.model_rebuild()
MontageState.model_rebuild()
Graph.model_rebuild()

__all__ = [
    "BoolVariable", "Blend", "EnumVariable", "FloatVariable", "Graph", "IntVariable", "MontagePlay", "MontageState",
    "MotionState", "NotifyAction", "SearchOverrides", "State", "Transition", "TriggerVariable", "Variable", "Vec2Variable",
]
