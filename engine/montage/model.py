"""The authored montage and slot models (the `montages:` and `slots:` maps of a graph YAML).

Unreal's vocabulary: a montage is a timeline of clip segments cut into named sections that link to a
next section; it plays in a slot (a bone mask) of a slot group (one active montage per group), blends
in and out, and carries point notifies and notify states. Times are seconds on the montage timeline
unless a field says frames. Structural checks live here; cross-references (clips, sections, slots,
bones) are checked by `engine.montage.validate`.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from engine.montage.curves import CurveSpec

BlendCurve = Literal["linear", "cubic", "hermite", "sine", "inertialize"]
RootMotionMode = Literal["ignore", "apply"]

DEFAULT_SLOT_GROUP = "DefaultGroup"


class _Strict(BaseModel):
    # Every float finite: a NaN or infinite time, rate or weight is refused where it is written.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class BlendSpec(_Strict):
    """How a montage's weight moves between 0 and 1 (blend in) or back (blend out)."""

    time: float = Field(0.25, ge=0.0, description="Blend duration in seconds (0 snaps).")
    curve: BlendCurve = Field(
        "linear",
        description=(
            "Weight curve: linear, cubic (ease in-out cubic), hermite (smoothstep), sine (half cosine), "
            "or inertialize (the weight snaps and the pose difference decays with `halflife`)."
        ),
    )
    halflife: float | None = Field(
        None,
        gt=0.0,
        description="Decay halflife in seconds for `curve: inertialize` (default: a quarter of `time`, at least 0.05 s).",
    )

    @model_validator(mode="after")
    def _halflife_only_for_inertialize(self) -> "BlendSpec":
        if self.halflife is not None and self.curve != "inertialize":
            raise ValueError("`halflife` only applies to `curve: inertialize`; remove it or change the curve")
        return self

    @property
    def effective_halflife(self) -> float:
        """The inertialization halflife actually used (seconds)."""
        if self.halflife is not None:
            return float(self.halflife)
        return max(0.25 * self.time, 0.05)


class SegmentSpec(_Strict):
    """One piece of the montage timeline: a range of a clip played at a rate."""

    clip: str = Field(
        ..., min_length=1, description="A clip file path (relative to the graph) or a database clip/range name."
    )
    start: float | None = Field(None, ge=0.0, description="First clip second used (default: the clip start).")
    end: float | None = Field(None, ge=0.0, description="Last clip second used (default: the clip end).")
    start_frame: int | None = Field(None, ge=0, description="First clip frame used (instead of `start`).")
    end_frame: int | None = Field(None, ge=0, description="Last clip frame used (instead of `end`).")
    play_rate: float = Field(
        1.0, gt=0.0, le=100.0,
        description="Clip seconds played per montage second in this segment (2 = twice as fast; at most 100).",
    )

    @model_validator(mode="after")
    def _one_unit_per_bound(self) -> "SegmentSpec":
        if self.start is not None and self.start_frame is not None:
            raise ValueError("give `start` (seconds) or `start_frame`, not both")
        if self.end is not None and self.end_frame is not None:
            raise ValueError("give `end` (seconds) or `end_frame`, not both")
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise ValueError(f"segment `end` ({self.end}) must be after `start` ({self.start})")
        if self.start_frame is not None and self.end_frame is not None and self.end_frame <= self.start_frame:
            raise ValueError(f"segment `end_frame` ({self.end_frame}) must be after `start_frame` ({self.start_frame})")
        return self


class SectionSpec(_Strict):
    """A named part of the timeline from `start` to the next section's start (or the montage end)."""

    name: str = Field(..., min_length=1, description="Section name, unique within the montage.")
    start: float = Field(0.0, ge=0.0, description="Montage second where the section begins (the first must be 0).")
    next: str | None = Field(
        None, description="Section played when this one ends; itself to loop; omitted or null to end the montage."
    )


class NotifySpec(_Strict):
    """A point event fired when playback crosses `time`."""

    name: str = Field(..., min_length=1, description="Event name handed to listeners (e.g. `footstep`).")
    time: float = Field(..., ge=0.0, description="Montage second at which it fires.")


class NotifyStateSpec(_Strict):
    """A window `[begin, end)` with a begin event on entry and exactly one end event on exit."""

    name: str = Field(..., min_length=1, description="Window name (e.g. `hit_window`).")
    begin: float = Field(..., ge=0.0, description="Montage second where the window opens.")
    end: float = Field(..., ge=0.0, description="Montage second where the window closes (after `begin`).")


class SlotSpec(_Strict):
    """A named bone mask montages play in, and the slot group it belongs to.

    The mask: `root` (+ optional `depth`) selects a bone and everything below it; `bones` lists
    bones explicitly; `weights` alone selects exactly its bones with those weights; with none of
    them, every bone. Next to `root`/`bones`, `weights` overrides (or adds) single bones' weights.
    """

    group: str = Field(DEFAULT_SLOT_GROUP, min_length=1, description="Slot group: one active montage per group.")
    root: str | None = Field(None, description="Mask root bone: it and all bones below it are in the mask.")
    depth: int | None = Field(None, ge=0, description="With `root`: how many levels below it (default: all).")
    bones: list[str] | None = Field(None, description="Explicit bone list (instead of `root`).")
    weights: dict[str, float] | None = Field(
        None, description="Per-bone mask weights in [0, 1]: the mask itself when alone, else overrides of the weight 1."
    )
    description: str = Field("", description="Free text for people reading the graph.")

    @model_validator(mode="after")
    def _one_selection(self) -> "SlotSpec":
        if self.root is not None and self.bones is not None:
            raise ValueError("give `root` (with optional `depth`) or `bones`, not both")
        if self.depth is not None and self.root is None:
            raise ValueError("`depth` needs `root`")
        for bone, w in (self.weights or {}).items():
            if not 0.0 <= w <= 1.0:
                raise ValueError(f"weight of bone {bone!r} is {w}; mask weights must be in [0, 1]")
        return self


class MontageSpec(_Strict):
    """A one-shot or looping action played over motion matching in a slot."""

    segments: list[SegmentSpec] = Field(..., min_length=1, description="Clip ranges laid end to end in order.")
    sections: list[SectionSpec] = Field(
        default_factory=list,
        description="Sections in time order; none means one section `Default` covering the montage.",
    )
    slot: str = Field("FullBody", min_length=1, description="Slot (declared in `slots:`) the montage plays in.")
    blend_in: BlendSpec = Field(default_factory=BlendSpec, description="Blend from the pose below to this montage.")
    blend_out: BlendSpec = Field(default_factory=BlendSpec, description="Blend back when ending, stopped or interrupted.")
    blend_out_trigger: float = Field(
        -1.0,
        description=(
            "Montage seconds before the end of a final section at which the blend-out starts; "
            "< 0 uses the blend-out time so that the blend finishes as the montage ends."
        ),
    )
    auto_blend_out: bool = Field(True, description="Blend out on its own at the end; false holds the last pose until stopped.")
    play_rate: float = Field(1.0, ge=-100.0, le=100.0,
                             description="Montage seconds per second (within +-100); negative plays backwards; 0 holds.")
    root_motion: RootMotionMode = Field(
        "ignore",
        description="`apply`: the montage's root displacement drives the character (returned as a root delta); `ignore`: it is dropped.",
    )
    notifies: list[NotifySpec] = Field(default_factory=list, description="Point events on the timeline.")
    notify_states: list[NotifyStateSpec] = Field(default_factory=list, description="Windows with begin/end events.")
    loop_intentional: bool = Field(
        False, description="Section links that loop with no exit are meant (silences that warning)."
    )
    curves: list[CurveSpec] = Field(
        default_factory=list,
        description="Float curves the montage drives over its timeline (sampled every tick; see docs/montages.md).",
    )
    meta: dict[str, Any] = Field(default_factory=dict, description="Free-form data for tools and game code.")
