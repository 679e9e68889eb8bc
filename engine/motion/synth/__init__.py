"""Procedural locomotion: a 22-joint humanoid and deterministic idle/walk/run/turn/start/stop/crouch/wave clips.

The feet are planned step by step in world space and the legs solved with analytic two-bone IK, so
planted feet do not slide; the upper body swings against the legs. This is the embedded default data.
"""

from engine.motion.synth.generate import generate_clip
from engine.motion.synth.skeleton import humanoid_skeleton
from engine.motion.synth.specs import CLIP_NAMES, CLIP_SPECS, ClipSpec

__all__ = ["CLIP_NAMES", "CLIP_SPECS", "ClipSpec", "generate_clip", "humanoid_skeleton"]
