"""What the gameplay layer asks of motion matching: which subset, which settings, when to interrupt.

It lives in the search layer so the graph layer (4) can produce it and the runtime (5) consume it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from engine.search.settings import SearchSettings


class MatchPolicy(BaseModel):
    """The active state's request to the motion-matching player."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    tags: str | None = Field(None, description="Tag query restricting the search (None: every frame).")
    settings: SearchSettings = Field(
        default_factory=SearchSettings,
        description="Search rules and channel-weight overrides for this state.",
    )
    interrupt: Literal["do_not_interrupt", "on_subset_change", "force"] = Field(
        "on_subset_change",
        description="When entering this policy forces a search: never, when the tag query changes, or always.",
    )
    source: str = Field("", description="Who produced this policy (e.g. the graph state's name), for debugging.")

    def __hash__(self) -> int:
        return hash((self.tags, self.settings.key(), self.interrupt, self.source))
