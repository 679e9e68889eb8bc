"""Fixtures for the montage tests (the material itself is in montage_helpers.py)."""

from __future__ import annotations

import pytest
from montage_helpers import small_skeleton, wavy_clip

from engine.montage.source import ClipPoseSource
from engine.motion.skeleton import Skeleton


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
