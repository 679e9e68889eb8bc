"""The objective `statematch tune` minimises, measured from the output motion of each trial.

    objective = sum_k w_k * mean_s[(m_k,s + floor_k) / (m0_k,s + floor_k)] / sum_k w_k

over the terms k of TERMS (output-only foot skate, joint-acceleration p99 ratio, tracking error, heading and speed response;
lower is better for each) and the scenarios s where both the trial and the defaults (m0) have a value;
the floors keep a near-zero default from turning noise into a huge ratio. The defaults score exactly 1.
Constraints, or the trial is infeasible (objective = inf): tag compliance 100 % in every scenario, and
mean tracking error <= `max_tracking_m` (default: 1.25 x the defaults').
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

Metrics = Mapping[str, Mapping[str, float | None]]  # scenario -> metric -> value

# metric -> (weight, floor): what the objective is made of; every metric here is "lower is better".
TERMS: dict[str, tuple[float, float]] = {
    "foot_skate_cm_s": (1.0, 0.1),  # skate, cm/s
    "acc_p99_ratio": (1.0, 0.01),  # joint-acceleration p99 of the output over the raw played clips
    "tracking_error_m": (1.0, 0.005),  # simulated vs realised root, m
    "heading_response_s": (0.5, 0.02),  # responsiveness to a turn, s
    "speed_response_s": (0.5, 0.02),  # responsiveness to a speed change, s
}
TRACKING_SLACK = 1.25  # default constraint: tracking no worse than 1.25 x the defaults'


@dataclass(frozen=True)
class Score:
    """A trial's objective (inf when infeasible), its term ratios and the violated constraint ("" if none)."""

    objective: float
    ratios: dict[str, float]
    feasible: bool
    violation: str


def mean_metric(metrics: Metrics, name: str) -> float | None:
    values = [row.get(name) for row in metrics.values()]
    values = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return float(np.mean(values)) if values else None


def tracking_limit(defaults: Metrics, max_tracking_m: float | None = None) -> float:
    """The tracking constraint in metres: as given, else TRACKING_SLACK x the defaults' mean."""
    if max_tracking_m is not None:
        return float(max_tracking_m)
    base = mean_metric(defaults, "tracking_error_m")
    return math.inf if base is None else TRACKING_SLACK * base


def score(trial: Metrics, defaults: Metrics, *, max_tracking_m: float | None = None,
          terms: Mapping[str, tuple[float, float]] = TERMS) -> Score:
    """The objective of `trial` against `defaults` (both scenario -> metric -> value, same scenarios)."""
    ratios: dict[str, float] = {}
    for name, (_, floor) in terms.items():
        rs = []
        for scenario, row in trial.items():
            value, ref = row.get(name), defaults.get(scenario, {}).get(name)
            if value is None or ref is None or not (math.isfinite(value) and math.isfinite(ref)):
                continue
            rs.append((float(value) + floor) / (float(ref) + floor))
        if rs:
            ratios[name] = float(np.mean(rs))
    total = sum(terms[n][0] for n in ratios)
    objective = sum(terms[n][0] * r for n, r in ratios.items()) / total if total > 0 else math.inf
    violation = ""
    low = [s for s, row in trial.items() if (row.get("tag_compliance") or 0.0) < 100.0 - 1e-9]
    if low:
        violation = f"tag compliance below 100 % in {', '.join(sorted(low))}"
    tracking, limit = mean_metric(trial, "tracking_error_m"), tracking_limit(defaults, max_tracking_m)
    if not violation and tracking is not None and tracking > limit:
        violation = f"tracking error {tracking:.4f} m above the limit {limit:.4f} m"
    feasible = not violation
    return Score(objective if feasible else math.inf, ratios, feasible, violation)
