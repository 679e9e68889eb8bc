"""Slots resolved against a skeleton: per-bone mask weights, slot groups and the blend order.

Slots blend in declaration order (later slots layer over earlier ones), so declare `FullBody` before
`UpperBody` when both can be active.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import numpy.typing as npt

from engine.core.errors import MontageError
from engine.core.suggest import suggestion_hint
from engine.montage.model import SlotSpec
from engine.motion.skeleton import Skeleton

DEFAULT_SLOTS: dict[str, SlotSpec] = {"FullBody": SlotSpec(group="FullBody")}
DEFAULT_SLOT_NAMES: tuple[str, ...] = ("FullBody", "UpperBody")


def default_slots(skeleton: Skeleton) -> dict[str, SlotSpec]:
    """The slots used when a graph declares none: `FullBody` (every bone, group FullBody) and, when
    the skeleton's spine can be found by its bone role, `UpperBody` (the spine and everything below
    it, group UpperBody), blended in that order."""
    slots = dict(DEFAULT_SLOTS)
    try:
        from engine.motion.roles import bone_roles

        spine = bone_roles(skeleton).get("spine")
    except Exception:  # noqa: BLE001 - roles not detectable: only the full-body slot is offered
        spine = None
    if spine:
        slots["UpperBody"] = SlotSpec(group="UpperBody", root=spine, description="default: the spine down")
    return slots


def _bone(skeleton: Skeleton, name: str, slot: str) -> int:
    if name not in skeleton.names:
        raise MontageError(
            f"slot {slot!r} names bone {name!r}, which is not in the skeleton",
            hint=suggestion_hint(name, skeleton.names, what="bones"),
        )
    return skeleton.names.index(name)


def resolve_mask(slot: SlotSpec, skeleton: Skeleton, name: str = "") -> npt.NDArray[np.float64]:
    """Per-bone weights (J,) in [0, 1] of `slot`; a MontageError (with did-you-mean) for unknown bones."""
    j = skeleton.num_joints
    mask = np.zeros(j, dtype=np.float64)
    if slot.root is not None:
        mask[skeleton.descendants(_bone(skeleton, slot.root, name), slot.depth)] = 1.0
    elif slot.bones is not None:
        for b in slot.bones:
            mask[_bone(skeleton, b, name)] = 1.0
    elif slot.weights is None:
        mask[:] = 1.0
    for b, w in (slot.weights or {}).items():
        mask[_bone(skeleton, b, name)] = float(w)
    if not np.any(mask > 0.0):
        raise MontageError(f"slot {name!r} selects no bone with a weight above 0",
                           hint="list at least one bone, give a `root`, or omit the mask for the full body")
    return mask


@dataclass(frozen=True, eq=False)
class SlotTable:
    """Slots in blend order: names (S,), groups (S,), masks (S, J) and the bone indices each touches."""

    names: tuple[str, ...]
    groups: tuple[str, ...]
    masks: npt.NDArray[np.float64]
    bones: tuple[npt.NDArray[np.int64], ...]

    def index(self, slot: str) -> int:
        try:
            return self.names.index(slot)
        except ValueError:
            raise MontageError(f"unknown slot {slot!r}", hint=suggestion_hint(slot, self.names, what="slots")) from None

    def group_of(self, slot: str) -> str:
        return self.groups[self.index(slot)]


def build_slot_table(slots: Mapping[str, SlotSpec], skeleton: Skeleton) -> SlotTable:
    """Resolve every slot's mask against `skeleton` (declaration order is the blend order)."""
    names = tuple(slots)
    masks = np.stack([resolve_mask(slots[n], skeleton, n) for n in names]) if names else np.zeros((0, skeleton.num_joints))
    return SlotTable(
        names=names,
        groups=tuple(slots[n].group for n in names),
        masks=masks,
        bones=tuple(np.flatnonzero(m > 0.0) for m in masks),
    )
