"""What each field of `LearnSettings` accepts, read off what training does with it (engine.learned.train).

`LearnSettings.__post_init__` runs `check_fields(self, LEARN)` (engine.core.settings_check), so a bad value
fails when the settings are made, naming the field, before a database is loaded or a minute is trained;
`statematch learn` turns the field into its flag (`FLAGS`). Conventions behind the ranges:

- sizes and counts are whole numbers (a Python or numpy int, never a bool or a float: torch's layer sizes
  and numpy's sample counts take no 2.5);
- weights, noise and the clip are finite and >= 0 (0 switches their term off); NaN is never accepted (it
  would turn every loss into NaN, and training would write a model of NaNs);
- a stage's budget is > 0 and may be inf (the iteration cap alone stops it).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from engine.core.settings_check import Rule, choice, custom, number
from engine.learned.model import JUMP_LANDINGS

# A copy of engine.learned.train.STAGES: train builds a LearnSettings while it is imported, and that reads this
# module, so it cannot import train; tests/learned/test_learned_settings.py keeps the copies equal.
_STAGES = ("decompressor", "stepper", "projector")


def count(lo: int, note: str = "") -> Rule:
    """A whole number (a Python or numpy int, not a bool) >= lo."""
    expected = f"a whole number >= {lo}"

    def test(value: Any) -> str | None:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
            return expected
        return None if int(value) >= lo else expected
    return Rule(test, expected, note, (float(lo), math.inf, False, False, False))


def per_stage(ok: Any, what: str, note: str) -> Rule:
    """A mapping of stage names to values `ok` accepts (`what` says which)."""
    expected = f"a mapping of stage names ({', '.join(_STAGES)}) to {what}"

    def test(value: Any) -> str | None:
        if not hasattr(value, "items"):
            return expected
        return None if all(key in _STAGES and ok(item) for key, item in value.items()) else expected
    return custom(test, expected, note=note)


def _budget_ok(value: Any) -> bool:
    return number(0.0, lo_open=True, inf_ok=True).test(value) is None


def _iterations_ok(value: Any) -> bool:
    return count(1).test(value) is None


def _subsets(value: Any) -> str | None:
    expected = "a non-empty tuple of tag queries (strings; '' is every frame)"
    if not isinstance(value, (tuple, list)) or not value:
        return expected  # a projector needs at least one subset slot to be conditioned on
    return None if all(isinstance(q, str) for q in value) else expected


LEARN: dict[str, Rule] = {
    "latent_size": count(1, note="latent values per frame"),
    "compressor_width": count(1, note="hidden width of the compressor"),
    "decompressor_width": count(1, note="hidden width of the decompressor"),
    "stepper_width": count(1, note="hidden width of the stepper"),
    "projector_width": count(1, note="hidden width of the projector"),
    "projector_layers": count(1, note="hidden layers of the projector"),
    "codebook_size": count(0, note="frames per subset jumps snap onto; 0 = none (and no membership set)"),
    "jump_landing": choice(*JUMP_LANDINGS,
                           note="what jumps land on: the subset codebook's nearest state, or the projector's own answer where its rollout stays in the subset"),
    # a share of misplaced points: 1 would accept a set that places nothing right
    "membership_error": number(0.0, 1.0, hi_open=True, note="share of checked points the membership set may misplace; 0 = no set"),
    "membership_probes": count(0, note="stepper rollouts the membership set is also checked on; 0 = frames only"),
    "membership_probe_frames": count(0, note="states per probe rollout; 0 = no probes"),
    "batch_size": count(1, note="training samples per iteration"),
    "learning_rate": number(0.0, lo_open=True, note="AdamW's starting learning rate (it decays tenfold over a stage)"),
    "budget_s": per_stage(_budget_ok, "seconds > 0 (inf allowed)",
                          note="seconds of training per stage, a safety stop behind the iteration caps"),
    "iterations": per_stage(_iterations_ok, "whole numbers >= 1", note="iteration cap per stage"),
    "stepper_window": count(2, note="frames of each training rollout (a state and at least one step)"),
    # checked against stepper_window in LearnSettings.__post_init__ (it depends on another field)
    "stepper_window_from": count(0, note="curriculum start, 0 = none, else 2..stepper_window"),
    "stepper_pose_weight": number(0.0, note="stepper loss weight through the decompressor; 0 = off"),
    "stepper_skate_weight": number(0.0, note="stepper loss weight on its decoded rollouts' skate; 0 = off"),
    "stepper_free_frames": count(0, note="frames judged by the skate term past the window"),
    "stepper_noise": number(0.0, note="std of the noise on each rollout's first state; 0 = none"),
    "stepper_clip": number(0.0, note="gradient norm clip of the stepper; 0 = none"),
    "world_velocity_weight": number(0.0, note="decompressor loss weight on joints' world velocities; 0 = off"),
    "planted_foot_weight": number(0.0, note="decompressor loss weight on planted feet's world velocity; 0 = off"),
    "decompressor_skate_weight": number(0.0, note="decompressor loss weight on its decoded pairs' skate; 0 = off"),
    "subsets": custom(_subsets, "a non-empty tuple of tag queries (strings; '' is every frame)",
                      note="tag queries the projector is conditioned on"),
    # numpy's default_rng takes no negative seed
    "seed": count(0, note="random seed"),
    "threads": count(1, note="torch CPU threads"),
    "log_every_s": number(0.0, lo_open=True, inf_ok=True, note="s between progress lines; inf = none"),
}

FLAGS: dict[str, str] = {
    "latent_size": "--latent", "compressor_width": "--width", "decompressor_width": "--width",
    "stepper_width": "--width", "projector_width": "--projector-width", "projector_layers": "--projector-layers",
    "codebook_size": "--codebook", "jump_landing": "--jump-landing", "membership_error": "--membership-error",
    "membership_probes": "--membership-probes", "budget_s": "--budget-s", "iterations": "--iterations",
    "stepper_window": "--stepper-window", "stepper_window_from": "--stepper-window-from",
    "stepper_pose_weight": "--stepper-pose-weight", "stepper_skate_weight": "--stepper-skate-weight",
    "stepper_free_frames": "--stepper-free-frames", "stepper_noise": "--stepper-noise",
    "stepper_clip": "--stepper-clip", "world_velocity_weight": "--world-velocity-weight",
    "planted_foot_weight": "--planted-foot-weight", "decompressor_skate_weight": "--decompressor-skate-weight",
    "seed": "--seed", "threads": "--threads",
    "subsets": "--subsets",
}
"""The `statematch learn` flag that sets each field (the fields without one keep their defaults there)."""

__all__ = ["FLAGS", "LEARN", "count"]
