"""Input scenarios: time-stamped stick / variable keys (or a seeded random stick) that drive a character.

A scenario YAML (in `graphs/scenarios/`) lists keys; each key sets some fields at a time `t`. Every field
is its own track: between two keys that set it, numbers (stick, camera, facing, gait as a number,
variables) are interpolated linearly (or held, with `interpolation: step`); strings and booleans are
held. Before a track's first key the field has its default (released stick, no strafe, variable
unset); after its last key it keeps its last value.
`random:` instead generates keys from a seed. Loading goes through the strict YAML loader, so every
error names its file, line and column.

Graph scenarios: `variables:` set a gameplay graph's declared variables (float / int / bool / enum /
vec2 values, each its own track as above) and `triggers:` fire the named trigger variables once, on the
frame whose step contains the key's time. `check_against_graph` validates both against a graph's
declarations, with the scenario file's line and column in the error.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from engine.core.errors import ScenarioError
from engine.core.yamlio import YamlDoc, load_yaml, load_yaml_text
from engine.runtime.intent import Inputs

Number = float | int

MAX_DURATION_S = 3600.0
"""Longest scenario (s); key times and random hold times are bounded by it too."""

MIN_FPS, MAX_FPS = 1.0, 1000.0
"""Step rates a scenario (or `--fps`) may ask for, in Hz."""

MAX_ANGLE_DEG = 1e6
"""Largest magnitude of a key's camera or facing angle (degrees)."""

MAX_SPEED = 100.0
"""Largest magnitude of a key's desired velocity component (m/s)."""


def check_step_rate(fps: float, duration: float | None = None) -> None:
    """ScenarioError unless `fps` is a finite rate in [MIN_FPS, MAX_FPS] (and `duration`, when given, a
    finite length in (0, MAX_DURATION_S]): what bounds the number and size of the steps a run takes."""
    if not (isinstance(fps, (int, float)) and MIN_FPS <= fps <= MAX_FPS):
        raise ScenarioError(f"step rate {fps!r} Hz is out of range ({MIN_FPS:g} to {MAX_FPS:g} Hz)",
                            hint="pass e.g. --fps 60")
    if duration is not None and not (isinstance(duration, (int, float)) and 0.0 < duration <= MAX_DURATION_S):
        raise ScenarioError(f"duration {duration!r} s is out of range (0 to {MAX_DURATION_S:g} s)")
_BOUNDARY_EPS = 1e-9  # seconds: summed float steps may overshoot a key time by this much


class Key(BaseModel):
    """Values that take effect at time `t`; fields left out keep their own track's values."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    t: float = Field(..., ge=0.0, le=MAX_DURATION_S, description="Time of the key in seconds from the scenario's start.")
    stick: tuple[float, float] | None = Field(
        None, description="Left stick [x, y], x right and y forward, each in -1..1 (camera-relative)."
    )
    camera_yaw_deg: float | None = Field(None, ge=-MAX_ANGLE_DEG, le=MAX_ANGLE_DEG,
                                         description="Camera heading in degrees (0 looks along +Z, 90 along +X).")
    gait: str | float | None = Field(None, description="Gait: walk | run | sprint, or a number 0..2 blending them.")
    strafe: bool | None = Field(None, strict=True, description="Keep facing `facing_deg` (or the camera) instead of the motion.")
    facing_deg: float | None = Field(None, ge=-MAX_ANGLE_DEG, le=MAX_ANGLE_DEG,
                                     description="Facing in degrees while strafing (default: the camera's).")
    velocity: tuple[Annotated[float, Field(ge=-MAX_SPEED, le=MAX_SPEED)],
                    Annotated[float, Field(ge=-MAX_SPEED, le=MAX_SPEED)]] | None = Field(
        None, description="Desired world velocity [x, z] in m/s (each within +-100); overrides the stick while set "
        "(null clears it)."
    )
    variables: dict[str, bool | float | str | tuple[float, float]] | None = Field(
        None, description="Gameplay-graph variables to set (numbers and vec2 [x, y] interpolate, others hold)."
    )
    triggers: tuple[str, ...] | None = Field(
        None, description="Gameplay-graph trigger variables to fire once at `t` (e.g. [wave])."
    )

    @model_validator(mode="after")
    def _stick_range(self) -> "Key":
        if self.stick is not None and not all(-1.0 <= v <= 1.0 and math.isfinite(v) for v in self.stick):
            raise ValueError("stick values must lie in -1..1")
        return self


class RandomStick(BaseModel):
    """A seeded random stick: hold a direction/magnitude for a random time, then ramp to the next."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    seed: int = Field(0, ge=0, le=2**32 - 1, description="Seed of the generator (same seed, same keys).")
    hold: tuple[float, float] = Field(
        (0.5, 3.0), description="Range of seconds each stick value is held (min at least 0.05 s, max at most 3600).")
    ramp: float = Field(0.2, ge=0.0, le=MAX_DURATION_S, description="Seconds taken to move the stick to its next value.")
    idle_probability: float = Field(0.15, ge=0.0, le=1.0, description="Chance that a new value is a released stick.")
    gaits: tuple[str, ...] = Field(("walk", "run"), description="Gaits to pick from for each new value.")
    strafe_probability: float = Field(0.0, ge=0.0, le=1.0, description="Chance that a new value strafes.")

    @model_validator(mode="after")
    def _hold_order(self) -> "RandomStick":
        if not (0.0 < self.hold[0] <= self.hold[1]):
            raise ValueError("hold must be [min, max] seconds with 0 < min <= max")
        if self.hold[0] < 0.05 or self.hold[1] > MAX_DURATION_S:
            raise ValueError(f"hold must lie within [0.05, {MAX_DURATION_S:g}] seconds")
        return self


class Scenario(BaseModel):
    """A scripted input for a character: keys (or a random stick) over a duration."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = Field("", description="Name shown in reports (default: the file's stem).")
    description: str = Field("", description="What the scenario exercises.")
    duration: float = Field(..., gt=0.0, le=MAX_DURATION_S, description="Length of the scenario in seconds (at most 3600).")
    fps: float = Field(60.0, ge=MIN_FPS, le=MAX_FPS,
                       description="Frame rate `statematch run` steps it at by default (1 to 1000 Hz).")
    interpolation: Literal["linear", "step"] = Field(
        "linear", description="How numeric tracks move between keys: linear ramps or held values."
    )
    keys: tuple[Key, ...] = Field((), description="The timed keys, in time order.")
    random: RandomStick | None = Field(None, description="Generate the keys from a seeded random stick instead.")
    _doc: Any = PrivateAttr(default=None)  # the YamlDoc it was read from, for located graph checks

    @model_validator(mode="after")
    def _keys_or_random(self) -> "Scenario":
        if not self.keys and self.random is None:
            raise ValueError("a scenario needs `keys:` or `random:`")
        times = [k.t for k in self.keys]
        if any(b < a for a, b in zip(times, times[1:])):
            raise ValueError("keys must be in time order (non-decreasing `t`)")
        return self


@dataclass(frozen=True)
class Sample:
    """The scenario at one time: the character input and the graph variables."""

    inputs: Inputs
    variables: dict[str, Any]


class _Track:
    """One field's keys: times (K,) and values (K, ...) or held objects."""

    def __init__(self, times: list[float], values: list[Any], numeric: bool, linear: bool) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.numeric = numeric
        self.linear = linear and numeric
        self.values = np.asarray(values, dtype=np.float64) if numeric else list(values)

    def started(self, t: float) -> bool:
        return t >= self.times[0]

    def at(self, t: float) -> Any:
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        if i < 0:
            return self._value(0)
        if i >= len(self.times) - 1 or not self.linear:
            return self._value(i)
        t0, t1 = self.times[i], self.times[i + 1]
        if t1 <= t0:
            return self._value(i + 1)
        u = (t - t0) / (t1 - t0)
        return self.values[i] + (self.values[i + 1] - self.values[i]) * u

    def _value(self, i: int) -> Any:
        return self.values[i]


class ScriptedInput:
    """A compiled scenario: `at(t) -> Sample`, deterministic and cheap."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.name = scenario.name
        self.duration = scenario.duration
        keys = list(scenario.keys) if scenario.random is None else random_keys(scenario.random, scenario.duration)
        linear = scenario.interpolation == "linear"
        self.keys = tuple(keys)
        self._tracks: dict[str, _Track] = {}
        fields = ("stick", "camera_yaw_deg", "gait", "strafe", "facing_deg", "velocity")
        for name in fields:
            entries = [(k.t, getattr(k, name)) for k in keys if name in k.model_fields_set]
            if not entries:
                continue
            values = [v for _, v in entries]
            numeric = name in ("stick", "camera_yaw_deg", "facing_deg") or (
                name == "gait" and all(isinstance(v, (int, float)) for v in values))
            if name == "velocity":
                numeric = all(v is not None for v in values)
            self._tracks[name] = _Track([t for t, _ in entries], values, numeric, linear)
        self._variables: dict[str, _Track] = {}
        names = sorted({n for k in keys if k.variables for n in k.variables})
        for name in names:
            entries = [(k.t, k.variables[name]) for k in keys if k.variables and name in k.variables]
            values = [v for _, v in entries]
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) or (
                all(isinstance(v, tuple) for v in values))
            self._variables[name] = _Track([t for t, _ in entries], values, numeric, linear)
        fired = sorted((k.t, i, name) for i, k in enumerate(keys) for name in (k.triggers or ()))
        self._trigger_times = np.asarray([t for t, _, _ in fired], dtype=np.float64)
        self._trigger_names = tuple(name for _, _, name in fired)

    def at(self, t: float) -> Sample:
        tr = {name: track for name, track in self._tracks.items() if track.started(t)}
        stick = tr["stick"].at(t) if "stick" in tr else (0.0, 0.0)
        camera = math.radians(float(tr["camera_yaw_deg"].at(t))) if "camera_yaw_deg" in tr else 0.0
        facing = tr["facing_deg"].at(t) if "facing_deg" in tr else None
        velocity = tr["velocity"].at(t) if "velocity" in tr else None
        gait = tr["gait"].at(t) if "gait" in tr else None
        inputs = Inputs(
            stick=(float(stick[0]), float(stick[1])),
            camera_yaw=camera,
            gait=float(gait) if isinstance(gait, (float, np.floating)) else gait,
            strafe=bool(tr["strafe"].at(t)) if "strafe" in tr else False,
            facing_yaw=None if facing is None else math.radians(float(facing)),
            desired_velocity=None if velocity is None else (float(velocity[0]), 0.0, float(velocity[1])),
        )
        variables = {}
        for name, track in self._variables.items():
            if not track.started(t):
                continue
            v = track.at(t)
            if isinstance(v, np.ndarray):
                v = tuple(float(x) for x in v)
            variables[name] = float(v) if isinstance(v, (np.floating, float)) else v
        return Sample(inputs, variables)

    def triggers_between(self, t0: float, t1: float) -> tuple[str, ...]:
        """The triggers keyed in `[t0, t1)`, in time order (a step fires those its interval contains).
        Both ends are taken a nanosecond early, so a key on a step boundary belongs to the step that
        starts there even when the summed steps overshoot it by rounding."""
        lo = int(np.searchsorted(self._trigger_times, t0 - _BOUNDARY_EPS, side="left"))
        hi = int(np.searchsorted(self._trigger_times, t1 - _BOUNDARY_EPS, side="left"))
        return self._trigger_names[lo:hi]


def random_keys(spec: RandomStick, duration: float) -> list[Key]:
    """Keys of a seeded random stick over `duration` seconds (same seed → same keys)."""
    rng = np.random.default_rng(spec.seed)
    keys: list[Key] = []
    t = 0.0
    stick = (0.0, 0.0)
    while t < duration:
        if rng.random() < spec.idle_probability:
            new = (0.0, 0.0)
        else:
            angle = rng.uniform(-math.pi, math.pi)
            magnitude = rng.uniform(0.6, 1.0)
            new = (round(math.sin(angle) * magnitude, 6), round(math.cos(angle) * magnitude, 6))
        gait = spec.gaits[int(rng.integers(len(spec.gaits)))] if spec.gaits else None
        strafe = bool(rng.random() < spec.strafe_probability)
        fields: dict[str, Any] = {"stick": new, "strafe": strafe}
        if gait is not None:
            fields["gait"] = gait
        if keys:
            keys.append(Key(t=t, stick=stick))
        keys.append(Key(t=t + (spec.ramp if keys else 0.0), **fields))
        stick = new
        t += spec.ramp + float(rng.uniform(*spec.hold))
    return keys


def _from_doc(doc: YamlDoc, name: str) -> Scenario:
    from engine.core.pydantic_locate import validate_model

    if not isinstance(doc.data, dict):
        mark = doc.nearest_mark(())
        raise ScenarioError("a scenario file must be a mapping with `duration:` and `keys:` or `random:`",
                            path=mark.file, line=mark.line, col=mark.col)
    model, diags = validate_model(Scenario, doc)
    if diags:
        first = diags[0]
        more = f" (and {len(diags) - 1} more problem{'s' if len(diags) > 2 else ''}: " + "; ".join(
            f"{d.line}:{d.col} {d.message}" for d in diags[1:]) + ")" if len(diags) > 1 else ""
        raise ScenarioError(first.message + more, path=first.file, line=first.line, col=first.col,
                            hint=first.hint or None)
    if not model.name:
        model = model.model_copy(update={"name": name})
    model._doc = doc
    return model


def load_scenario(path: str | Path) -> Scenario:
    """A Scenario from a YAML file; ScenarioError (file:line:col) for anything wrong in it."""
    path = Path(path)
    return _from_doc(load_yaml(path), path.stem)


def scenario_schema_text() -> str:
    """The committed JSON Schema of scenario files (`schemas/scenario.schema.json`): sorted, indented."""
    from engine.core.schema_polish import polish_schema  # titles once in editors, defaults in the hovers

    return json.dumps(polish_schema(Scenario.model_json_schema()), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def scenario_diagnostics(path: str | Path) -> tuple[list[Any], dict[str, str]]:
    """Every problem of a scenario file as located diagnostics, with the sources to render them."""
    from engine.core.diagnostics import Diagnostic, from_error
    from engine.core.errors import StatematchError
    from engine.core.pydantic_locate import validate_model

    try:
        doc = load_yaml(Path(path))
    except StatematchError as error:
        return [from_error(error)], dict(getattr(error, "sources", {}) or {})
    if not isinstance(doc.data, dict):
        mark = doc.nearest_mark(())
        return [Diagnostic.at(mark, "error", "S001", "a scenario file must be a mapping with `duration:` and "
                              "`keys:` or `random:`")], dict(doc.sources)
    _, diags = validate_model(Scenario, doc)
    return list(diags), dict(doc.sources)


def parse_scenario(text: str, name: str = "scenario") -> Scenario:
    """A Scenario from YAML text (for tests and embedded scenarios)."""
    return _from_doc(load_yaml_text(text, f"<{name}>"), name)


def scenario_files(folder: str | Path) -> list[Path]:
    """The scenario files of a folder, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ScenarioError(f"no scenario folder at {folder}", hint="pass a folder of *.yaml scenarios")
    return sorted(list(folder.glob("*.yaml")) + list(folder.glob("*.yml")))


def scenario_paths(path: str | Path) -> list[Path]:
    """The scenario files of the folder at `path` (`scenario_files`), or `path` itself when it is not a folder."""
    path = Path(path)
    return scenario_files(path) if path.is_dir() else [path]


# Which scenario fields are also inputs a graph may declare as variables, and the value kinds they carry.
_INPUT_FIELDS = {"stick": "vec2", "gait": "gait", "strafe": "bool"}


def _value_problem(spec: Any, value: Any) -> str | None:
    """Why `value` cannot be given to a variable declared as `spec` (None when it can)."""
    kind = spec.type
    if kind == "trigger":
        return f"{spec.name!r} is a trigger; fire it with `triggers: [{spec.name}]` instead of setting it"
    if kind == "bool":
        return None if isinstance(value, bool) else f"{spec.name!r} is a bool variable, got {value!r}"
    if kind == "enum":
        if isinstance(value, str) and value in spec.values:
            return None
        return f"{value!r} is not a value of enum {spec.name!r} (one of: {', '.join(spec.values)})"
    if kind in ("float", "int"):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return None if kind == "float" or float(value).is_integer() else f"{spec.name!r} is an int variable, got {value!r}"
        return f"{spec.name!r} is a {kind} variable, got {value!r}"
    if kind == "vec2":
        return None if isinstance(value, tuple) and len(value) == 2 else f"{spec.name!r} is a vec2 variable; give [x, y], got {value!r}"
    return None


def check_against_graph(scenario: Scenario, variables: Mapping[str, Any], graph_name: str = "the graph") -> None:
    """Check a scenario's `variables:`, `triggers:` and graph-input keys (stick, gait, strafe) against a
    graph's declared variables (name → spec with `.type` and `.values`, as `CompiledGraph.variables`).

    Raises ScenarioError at the offending key's file/line/col: an unknown variable (with a did-you-mean
    hint), a trigger set as a held value, a non-trigger in `triggers:`, or a value of the wrong type.
    """
    from engine.core.suggest import suggestion_hint

    doc = scenario._doc

    def fail(message: str, path: tuple, hint: str | None = None, key: bool = False) -> None:
        mark = doc.nearest_mark(path, prefer_key=key) if doc is not None else None
        raise ScenarioError(message, path=mark.file if mark else None, line=mark.line if mark else None,
                            col=mark.col if mark else None, hint=hint)

    names = sorted(variables)
    for i, key in enumerate(scenario.keys):
        for name, value in (key.variables or {}).items():
            spec = variables.get(name)
            if spec is None:
                fail(f"unknown variable {name!r}: {graph_name} declares no such variable",
                     ("keys", i, "variables", name), suggestion_hint(name, names, what="variables"), key=True)
            problem = _value_problem(spec, value)
            if problem:
                fail(problem, ("keys", i, "variables", name))
        for j, name in enumerate(key.triggers or ()):
            spec = variables.get(name)
            if spec is None:
                fail(f"unknown trigger {name!r}: {graph_name} declares no such variable",
                     ("keys", i, "triggers", j), suggestion_hint(name, names, what="variables"))
            if spec.type != "trigger":
                fail(f"{name!r} is a {spec.type} variable, not a trigger; set it under `variables:`",
                     ("keys", i, "triggers", j))
        for field_name in _INPUT_FIELDS:
            spec = variables.get(field_name)
            if spec is None or field_name not in key.model_fields_set:
                continue
            value = getattr(key, field_name)
            if value is None:
                continue
            problem = _value_problem(spec, value)
            if problem:
                fail(problem, ("keys", i, field_name))
