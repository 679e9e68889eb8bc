"""What each field of the eval's settings (`MetricSettings`, `OutputMetricSettings`, `BaselineSettings`)
accepts; the classes check them in `__post_init__` (engine.core.settings_check), so a bad threshold fails
when the settings are made instead of scoring every scenario silently wrong (or raising inside numpy)."""

from __future__ import annotations

import math

from engine.core.settings_check import Rule, custom, number

METRIC: dict[str, Rule] = {
    "heading_change_min": number(0.0, math.pi, hi_text="pi", note="rad: smaller commanded turns are not scored"),
    "speed_change_min": number(0.0, note="m/s: smaller commanded speed changes are not scored"),
    "settle_window": number(0.0, note="s: command changes closer than this form one change"),
    "min_steady": number(0.0, note="s a change must hold to be scored"),
    "max_change_duration": number(0.0, note="s: slower, continuous changes are not step commands"),
    "response_fraction": number(0.0, 1.0, lo_open=True, note="share of the change that counts as responded"),
    "speed_smoothing": number(0.0, note="s of centred smoothing of the realised speed"),
    "moving_speed": number(0.0, note="m/s from which commanded speeds count for direction compliance"),
    "clip_moving_speed": number(0.0, note="m/s under which a played clip has no travel direction"),
    "direction_tolerance": number(0.0, math.pi, hi_text="pi", note="rad: a played direction this close complies"),
    "direction_window_s": number(0.0, note="s of root velocity averaged for a clip's travel direction"),
}

OUTPUT_METRIC: dict[str, Rule] = {
    "skate_height": number(0.0, lo_open=True, note="m: H of the weighted skate"),
    "contact_height": number(0.0, note="m: a foot this close to its ground is down"),
    # np.percentile takes 0..100 only (it raises inside the metric otherwise)
    "ground_percentile": number(0.0, 100.0, note="% of a joint's heights below its ground"),
    "contact_speed": number(0.0, note="m/s under which a stay near the ground is a contact"),
    "min_contact": number(0.0, note="s: shorter stays near the ground are not contacts"),
}


def _instance_of(name: str):
    def test(value: object) -> str | None:
        return None if type(value).__name__ == name else f"a {name}"
    return custom(test, f"a {name}")


BASELINE: dict[str, Rule] = {
    "intent": _instance_of("IntentSettings"),
    "simulation": _instance_of("SimulationSettings"),
    "idle_speed": number(0.0, note="m/s: below this desired speed the idle state plays"),
    "hysteresis": number(0.0, note="m/s either side of a threshold before the state changes"),
    "crossfade": number(0.0, note="s of cross-fade on a state change or loop wrap"),
    "turn_halflife": number(0.0, note="s for the facing offset to halve; 0 snaps"),
    # skipped at each end: from a half on, nothing of the clip is left to loop
    "loop_margin": number(0.0, 0.5, hi_open=True, note="share of a clip skipped at each end when looping"),
    "min_clip_seconds": number(0.0, note="s: shorter clips are not picked"),
}

__all__ = ["BASELINE", "METRIC", "OUTPUT_METRIC"]
