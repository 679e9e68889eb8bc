"""Layer 4: montages: sections, slots with bone masks, notifies and their player.

The pieces: `model` (the authored `montages:` / `slots:` models), `timeline` (a montage compiled to
sorted tuples), `slots` (masks resolved on a skeleton), `source` (where poses come from), `player`
(`MontageLayer`: timing, events and the layered pose), `blend` (curves and per-bone layering),
`events` (event fields and their documented order), `validate` (M-coded diagnostics).
"""

from engine.montage.events import EVENT_TYPES
from engine.montage.model import (
    BlendSpec,
    MontageSpec,
    NotifySpec,
    NotifyStateSpec,
    SectionSpec,
    SegmentSpec,
    SlotSpec,
)
from engine.montage.player import LayeredPose, MontageInstance, MontageLayer, RootMotion
from engine.montage.source import (
    ChainedPoseSource,
    ClipInfo,
    ClipPoseSource,
    DatabasePoseSource,
    PoseSource,
    build_pose_source,
    clip_infos,
)
from engine.montage.validate import (
    MONTAGE_CODES,
    MontageRequest,
    validate_all,
    validate_montage,
    validate_requests,
    validate_slots,
)

__all__ = [
    "EVENT_TYPES",
    "MONTAGE_CODES",
    "BlendSpec",
    "ChainedPoseSource",
    "ClipInfo",
    "ClipPoseSource",
    "DatabasePoseSource",
    "LayeredPose",
    "MontageInstance",
    "MontageLayer",
    "MontageRequest",
    "MontageSpec",
    "NotifySpec",
    "NotifyStateSpec",
    "PoseSource",
    "RootMotion",
    "SectionSpec",
    "SegmentSpec",
    "SlotSpec",
    "build_pose_source",
    "clip_infos",
    "validate_all",
    "validate_montage",
    "validate_requests",
    "validate_slots",
]
