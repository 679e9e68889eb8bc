"""BVH import and export: `load_bvh` (metres, Y up, any channel layout) and `save_bvh`."""

from __future__ import annotations

from engine.core.errors import BvhError
from engine.motion.bvh_read import CMU_UNIT_M, UNIT_SCALES, BvhWarning, detect_units, load_bvh, parse_bvh
from engine.motion.bvh_write import format_bvh, save_bvh

__all__ = [
    "BvhError",
    "BvhWarning",
    "CMU_UNIT_M",
    "UNIT_SCALES",
    "detect_units",
    "format_bvh",
    "load_bvh",
    "parse_bvh",
    "save_bvh",
]
