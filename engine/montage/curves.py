"""Montage curves: named float values a montage drives over its timeline (the talk's "curve area").

A curve is a list of keys `(time, value)` in montage seconds with strictly increasing times. Between
key i and key i+1 the value follows key i's interpolation (the curve's default unless the key says):
  linear  straight line between the two values;
  step    key i's value until key i+1's time;
  cubic   a cubic Hermite through both values with Catmull-Rom tangents (the slope between the two
          neighbouring keys; flat at the first and last key), so a curve of cubic keys is smooth.
Before the first key the curve holds the first value, after the last key the last value.

Sampling (`MontageLayer.curves` after each `advance`): each montage instance that played during the
tick is sampled at its position at the tick's end, in play order (older instances first); a curve that
several of them declare takes the value of the one started last. Sampling is exact at any dt: the
value depends only on the position reached, never on the steps taken to reach it.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Iterable, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

CurveInterpolation = Literal["linear", "cubic", "step"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError("must be a finite number")
    return value


class CurveKey(_Strict):
    """One key of a montage curve."""

    time: float = Field(..., ge=0.0, description="Montage second of the key (keys in strictly increasing time).")
    value: float = Field(..., description="Curve value at `time`.")
    interpolation: CurveInterpolation | None = Field(
        None, description="How the value moves from this key to the next (default: the curve's `interpolation`)."
    )

    @field_validator("time", "value")
    @classmethod
    def _finite_number(cls, value: float) -> float:
        return _finite(value)


class CurveSpec(_Strict):
    """A named float curve on a montage's timeline, sampled every tick the montage plays."""

    name: str = Field(..., min_length=1, description="Curve name, unique within the montage (e.g. `arm_ik`).")
    interpolation: CurveInterpolation = Field(
        "linear", description="Default interpolation between keys: linear, cubic (smooth) or step (hold)."
    )
    keys: list[CurveKey] = Field(..., min_length=1, description="Keys in strictly increasing time.")


@dataclass(frozen=True)
class CompiledCurve:
    """A curve as plain tuples: key times, values, per-segment interpolation and cubic tangents."""

    name: str
    times: tuple[float, ...]
    values: tuple[float, ...]
    modes: tuple[str, ...]
    tangents: tuple[float, ...]

    def sample(self, t: float) -> float:
        """The curve's value at montage second `t` (held outside the keys)."""
        times, values = self.times, self.values
        if t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        i = bisect.bisect_right(times, t) - 1
        mode = self.modes[i]
        v0, v1 = values[i], values[i + 1]
        if mode == "step":
            return v0
        h = times[i + 1] - times[i]
        s = (t - times[i]) / h
        if mode == "linear":
            return v0 + (v1 - v0) * s
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * h * self.tangents[i]
                + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * h * self.tangents[i + 1])


def compile_curve(spec: CurveSpec) -> CompiledCurve:
    """A CurveSpec ready to sample (its key times must already be strictly increasing)."""
    times = tuple(float(k.time) for k in spec.keys)
    values = tuple(float(k.value) for k in spec.keys)
    modes = tuple(k.interpolation or spec.interpolation for k in spec.keys)
    n = len(times)
    tangents = [0.0] * n
    for i in range(1, n - 1):
        tangents[i] = (values[i + 1] - values[i - 1]) / (times[i + 1] - times[i - 1])
    return CompiledCurve(spec.name, times, values, modes, tuple(tangents))


def compile_curves(specs: Iterable[CurveSpec]) -> tuple[CompiledCurve, ...]:
    return tuple(compile_curve(s) for s in specs)


def sample_curves(played: Iterable[tuple[tuple[CompiledCurve, ...], float]]) -> dict[str, float]:
    """Curve values of montage instances given in play order as (their curves, their position):
    a later instance overrides an earlier one's curve of the same name."""
    out: dict[str, float] = {}
    for curves, position in played:
        for c in curves:
            out[c.name] = c.sample(position)
    return out


__all__ = ["CompiledCurve", "CurveInterpolation", "CurveKey", "CurveSpec", "compile_curve", "compile_curves",
           "sample_curves"]
