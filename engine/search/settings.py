"""The search rules' tunables (DESIGN.md §6), one frozen model with production defaults.

A gameplay state may override any of them; the runtime passes them to every search unchanged.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator


class SearchSettings(BaseModel):
    """How a search picks its frame. Costs are squared distances in the normalised feature space."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    continuing_pose_bias: float = Field(
        -0.01,
        description="Added to the cost of simply continuing the current pose (the current frame's own cost); "
        "negative favours continuing.",
    )
    selection_threshold: float = Field(
        1.0,
        ge=0.0,
        description="Jump only if the best candidate beats continuing (bias included) by more than this much, in "
        "cost units (squared distance in the normalised feature space, so the same margin on any database): "
        "a jump that buys little is not taken (docs/quality.md, calmer jumps; 0: jump on any gain). Forced searches "
        "that could keep the clip (input spike, state change) run without it.",
    )
    jump_threshold_s: float = Field(
        0.33,
        ge=0.0,
        description="Frames of the current frame's range within this many seconds of it (either side) are not "
        "candidates to jump to.",
    )
    reselect_history_s: float = Field(
        0.3,
        ge=0.0,
        description="A frame selected less than this many seconds ago (per the request's history) is not a candidate.",
    )
    range_end_margin_s: float = Field(
        0.33,
        ge=0.0,
        description="Frames closer than this many seconds to the end of their range are not candidates.",
    )
    jump_margin: float = Field(
        0.3,
        ge=0.0,
        lt=1.0,
        description="A regular (interval) search jumps only if the best candidate costs less than (1 - this) x the "
        "cost of continuing: a relative margin, so it means the same at any cost scale (0: off; docs/quality.md, "
        "jumps, sixth pass). Forced searches (start, state change, input spike, range or subset end) are exempt.",
    )
    min_segment_s: float = Field(
        0.2,
        ge=0.0,
        description="A regular (interval) search does not jump until the clip played since the last jump has run "
        "this many seconds (0: off); forced searches are exempt.",
    )
    hold_direction_deg: float = Field(
        30.0,
        ge=0.0,
        le=180.0,
        description="`min_segment_s` and `jump_margin` hold a clip only while its own travel over the first "
        "trajectory sample lies within this many degrees of the prediction's and covers half its distance (or the "
        "prediction stands), so a clip travelling the wrong way is never held (0: hold whatever it does; "
        "engine.search.calm).",
    )
    hold_winner_deg: float = Field(
        90.0,
        ge=0.0,
        le=180.0,
        description="With `hold_direction_deg`: the holds give way to a clip travelling the wrong way only when the "
        "search's winner travels within this many degrees of the prediction and covers half its distance or gains "
        "a tenth of it over the clip playing, so a jump from one wrong-way clip to another (a flick's cascade of slow "
        "walk-turn pivots) is held like any other (0: any winner; engine.search.calm, docs/quality.md \"Jumps, "
        "ninth pass\").",
    )
    hold_tracking_m: float = Field(
        0.0,
        ge=0.0,
        description="A regular (interval) search keeps the clip playing, whatever it found, while the clip's own "
        "future trajectory stays within this many metres of the predicted one at every future sample (scaled by "
        "the sample's time over the last sample's) and within `hold_heading_deg` of its facing: the clip still "
        "tracks, so a jump would change the motion for nothing (0: off). Forced searches are exempt.",
    )
    hold_heading_deg: float = Field(
        20.0,
        ge=0.0,
        le=180.0,
        description="With `hold_tracking_m`: the largest facing difference (degrees) at any future trajectory "
        "sample between the clip and the prediction for the clip to be kept.",
    )
    truncated_future_cost: float = Field(
        0.0,
        ge=0.0,
        le=100.0,
        description="A frame whose clip ends before its furthest future trajectory sample (a clamp build holds the "
        "samples past the end at the last frame, so the clip looks like it stops) has its cost multiplied by 1 + this "
        "x the share of that future window past the end: relative to the cost, so a clip end that matches well (a real "
        "stop) barely moves while one that matches a slow command only through its clamped stop loses (0: off). "
        "No effect on a store built with `trajectory_past_end: extrapolate` (stores from before the header recorded "
        "the mode count as clamp builds).",
    )
    favour_tags: dict[str, float] = Field(
        default_factory=dict,
        description="Cost multiplier per tag name (e.g. {'idle': 0.8} favours idle frames); a frame with several "
        "favoured tags gets the product.",
    )
    channel_weights: dict[str, float] = Field(
        default_factory=dict,
        description="Multiplier of each feature channel's cost by channel name (default 1 for unlisted channels).",
    )

    @field_validator("continuing_pose_bias", "selection_threshold", "jump_threshold_s", "reselect_history_s",
                     "range_end_margin_s", "jump_margin", "min_segment_s", "hold_direction_deg", "hold_winner_deg",
                     "hold_tracking_m", "hold_heading_deg", "truncated_future_cost")
    @classmethod
    def _finite(cls, value: float) -> float:
        if not math.isfinite(value):
            raise ValueError("must be a finite number")
        return value

    @field_validator("favour_tags", "channel_weights")
    @classmethod
    def _non_negative_multipliers(cls, value: dict[str, float]) -> dict[str, float]:
        for name, factor in value.items():
            if not (math.isfinite(factor) and factor >= 0.0):
                raise ValueError(f"multiplier for {name!r} must be a finite number >= 0, got {factor}")
        return value

    def key(self) -> tuple[Any, ...]:
        """A hashable identity of these settings (the dict fields make the model itself unhashable)."""
        return (
            self.continuing_pose_bias,
            self.selection_threshold,
            self.jump_threshold_s,
            self.reselect_history_s,
            self.range_end_margin_s,
            self.jump_margin,
            self.min_segment_s,
            self.hold_direction_deg,
            self.hold_winner_deg,
            self.hold_tracking_m,
            self.hold_heading_deg,
            self.truncated_future_cost,
            tuple(sorted(self.favour_tags.items())),
            tuple(sorted(self.channel_weights.items())),
        )

    def __hash__(self) -> int:
        return hash(self.key())


DEFAULT_SETTINGS = SearchSettings()


def forced_search_settings(settings: SearchSettings) -> SearchSettings:
    """The settings a forced search runs with (an input spike or a state change: the player asks because
    the command changed): no `selection_threshold`, so the new command is answered at once, as the other
    calm-jump rules (`jump_margin`, `min_segment_s`, `hold_tracking_m`) exempt forced searches too."""
    if settings.selection_threshold == 0.0:
        return settings
    # One object per settings object: search plans and caches are kept per settings object (by id), so a
    # fresh copy per search would build a new plan each time.
    found = _FORCED.get(id(settings))
    if found is None or found[0] is not settings:
        if len(_FORCED) >= _FORCED_KEPT:  # a caller building settings every frame: stay bounded
            _FORCED.clear()
        found = _FORCED[id(settings)] = (settings, settings.model_copy(update={"selection_threshold": 0.0}))
    return found[1]


_FORCED: dict[int, tuple[SearchSettings, SearchSettings]] = {}  # id(settings) -> (settings, its forced copy)
_FORCED_KEPT = 256
