"""Montage test material: a small skeleton, procedural clips, a tick harness, shared montages."""

from __future__ import annotations

import numpy as np

from engine.core import quat
from engine.montage.model import MontageSpec, SlotSpec
from engine.montage.player import MontageLayer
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


SLOTS = {
    "FullBody": SlotSpec(group="Full"),
    "UpperBody": SlotSpec(group="Upper", root="Spine"),
}


def make_layer(source, skeleton, **montages) -> MontageLayer:
    specs = {k: (v if isinstance(v, MontageSpec) else MontageSpec.model_validate(v)) for k, v in montages.items()}
    return MontageLayer(specs, source, skeleton, SLOTS, root_joint="Hips")


WAVE = {
    "segments": [{"clip": "act"}],  # 4 s
    "slot": "UpperBody",
    "sections": [
        {"name": "intro", "start": 0.0, "next": "loop"},
        {"name": "loop", "start": 1.0, "next": "loop"},
        {"name": "outro", "start": 3.0},
    ],
    "notifies": [{"name": "start", "time": 0.0}, {"name": "mid", "time": 1.5}, {"name": "late", "time": 3.5},
                 {"name": "last", "time": 4.0}],
    "notify_states": [{"name": "window", "begin": 1.2, "end": 1.8}],
    "blend_in": {"time": 0.2},
    "blend_out": {"time": 0.25},
    "loop_intentional": True,
}

ONESHOT = {
    "segments": [{"clip": "act2", "end": 2.0}],
    "slot": "UpperBody",
    "notifies": [{"name": "a", "time": 0.5}, {"name": "b", "time": 1.0}, {"name": "c", "time": 1.5}],
    "notify_states": [{"name": "s", "begin": 0.25, "end": 1.25}],
    "blend_out": {"time": 0.5},
}
