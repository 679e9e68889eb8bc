"""Shared montage test material: a small skeleton, procedural clips and a tick harness."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.montage.model import MontageSpec, SlotSpec
from engine.montage.player import MontageLayer
from engine.montage.source import ClipPoseSource
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton

NAMES = ("Root", "Hips", "Spine", "Chest", "Head", "ArmL", "HandL", "ArmR", "HandR", "LegL", "FootL", "LegR", "FootR")
PARENTS = (-1, 0, 1, 2, 3, 3, 5, 3, 7, 1, 9, 1, 11)


def small_skeleton() -> Skeleton:
    offsets = np.zeros((len(NAMES), 3))
    offsets[1] = [0, 0.9, 0]
    offsets[2:] = [0, 0.1, 0]
    return Skeleton(NAMES, np.array(PARENTS), offsets)


def wavy_clip(name: str, seconds: float = 4.0, fps: float = 30.0, freq: float = 1.0, phase: float = 0.0,
              speed: float = 0.0) -> Clip:
    """Every joint swings about a different axis; the hips travel along +Z at `speed` m/s."""
    sk = small_skeleton()
    f = int(round(seconds * fps)) + 1
    t = np.arange(f) / fps
    j = sk.num_joints
    axes = np.stack([np.sin(np.arange(j) + 1.0), np.cos(np.arange(j) * 2.0), np.ones(j) * 0.5], axis=-1)
    angles = 0.6 * np.sin(2 * np.pi * freq * t[:, None] + phase + np.arange(j)[None, :])
    rot = quat.from_axis_angle(np.broadcast_to(axes, (f, j, 3)), angles)
    pos = np.broadcast_to(sk.offsets, (f, j, 3)).copy()
    pos[:, 1, 2] = speed * t
    return Clip(sk, fps, rot, pos, name=name)


class Harness:
    """Records the events of each tick as (tick index, type, name, extra) for compact assertions."""

    def __init__(self, layer: MontageLayer) -> None:
        self.layer = layer
        self.ticks: list[list[dict]] = []

    def tick(self, dt: float) -> list[dict]:
        events = self.layer.advance(dt)
        self.ticks.append(events)
        return events

    def run(self, dt: float, n: int) -> list[dict]:
        out = []
        for _ in range(n):
            out.extend(self.tick(dt))
        return out

    @property
    def all(self) -> list[dict]:
        return [e for t in self.ticks for e in t]


def brief(events: list[dict]) -> list[tuple]:
    """(type, name[, reason | interrupted]) per event."""
    out = []
    for e in events:
        extra = e.get("reason", e.get("interrupted"))
        out.append((e["type"], e["name"]) if extra is None else (e["type"], e["name"], extra))
    return out


@pytest.fixture
def skeleton() -> Skeleton:
    return small_skeleton()


@pytest.fixture
def source() -> ClipPoseSource:
    return ClipPoseSource({
        "act": wavy_clip("act", 4.0, freq=0.7),
        "act2": wavy_clip("act2", 4.0, freq=1.3, phase=1.0),
        "base": wavy_clip("base", 10.0, freq=0.5, phase=2.0),
        "walk": wavy_clip("walk", 4.0, freq=1.0, speed=1.2),
    })


SLOTS = {
    "FullBody": SlotSpec(group="Full"),
    "UpperBody": SlotSpec(group="Upper", root="Spine"),
}


def make_layer(source, skeleton, **montages) -> MontageLayer:
    specs = {k: (v if isinstance(v, MontageSpec) else MontageSpec.model_validate(v)) for k, v in montages.items()}
    return MontageLayer(specs, source, skeleton, SLOTS, root_joint="Hips")
