"""Input → intent: what velocity and facing the player asks of the simulated character.

A gamepad stick (dead zone, magnitude curve, camera-relative), a desired velocity given directly, or an
AI path of waypoints becomes a desired world velocity (y = 0) and a desired facing yaw. Conventions:
Y up, +Z forward, yaw 0 faces +Z and +pi/2 faces +X. A stick is (x, y) with x to the right and y
forward; with the camera looking along +Z, "right" is -X (right-handed, Y up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.core.settings_check import SettingsError, check_fields as _check_fields
from engine.runtime import settings_rules as _rules

GAITS = ("walk", "run", "sprint")


@dataclass(frozen=True)
class GaitSpeeds:
    """Top speeds (m/s) of one gait, by direction of motion relative to the facing."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.runtime.settings_rules)
        _check_fields(self, _rules.GAIT_SPEEDS)

    forward: float
    side: float
    back: float


def _default_gaits() -> dict[str, GaitSpeeds]:
    # Reference values from orangeduck's Motion-Matching demo (walk/run), sprint extrapolated.
    return {
        "walk": GaitSpeeds(forward=1.75, side=1.5, back=1.25),
        "run": GaitSpeeds(forward=4.0, side=3.0, back=2.5),
        "sprint": GaitSpeeds(forward=5.5, side=4.0, back=3.0),
    }



GAIT_CLUSTER_STARTS = (25, 90)  # percentiles of the forward speeds the walk / run clusters start from
GAIT_CLUSTER_ITERATIONS = 20  # at most this many rounds of `two_medians` in `from_database`


def moving_frames(db: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(N,) ground speed of every database frame in its own root frame, and (N,) whether it moves forward,
    sideways or backward (over 0.3 m/s; forward / back within about 37 degrees, side within about 46)."""
    from engine.core import quat

    velocity = quat.inv_rotate(np.asarray(db.root_rotations, dtype=np.float64),
                               np.asarray(db.root_velocities, dtype=np.float64))
    speed = np.hypot(velocity[:, 0], velocity[:, 2])
    moving = speed > 0.3
    forward = moving & (velocity[:, 2] > 0.8 * speed)
    side = moving & (np.abs(velocity[:, 0]) > 0.7 * speed)
    back = moving & (velocity[:, 2] < -0.8 * speed)
    return speed, forward, side, back


def two_medians(speeds: np.ndarray, lo: float, hi: float,
                iterations: int = GAIT_CLUSTER_ITERATIONS) -> tuple[float, float]:
    """Two-cluster 1-D k-medians of `speeds` from the centres (lo, hi): split at their midpoint, move each to
    its side's median; stops at a fixed point, when a side is empty, or after `iterations` rounds."""
    for _ in range(iterations):
        split = speeds < 0.5 * (lo + hi)
        if split.all() or not split.any():
            break
        new = float(np.median(speeds[split])), float(np.median(speeds[~split]))
        if new == (lo, hi):
            break  # (a fixed point: more rounds give the same centres)
        lo, hi = new
    return lo, hi

@dataclass(frozen=True)
class IntentSettings:
    """How raw input maps to a desired velocity and facing."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.runtime.settings_rules)
        _check_fields(self, _rules.INTENT)
        if self.default_gait not in self.gaits:
            raise SettingsError(f"IntentSettings.default_gait: expected one of the gaits "
                                f"({', '.join(sorted(self.gaits))}), got {self.default_gait!r}",
                                owner="IntentSettings", field="default_gait",
                                hint="name a gait of `gaits` (the default is 'run')")

    dead_zone: float = 0.2  # stick magnitudes below this count as zero
    magnitude_exponent: float = 1.0  # response curve after the dead zone: m ** exponent (1 = linear)
    gaits: Mapping[str, GaitSpeeds] = field(default_factory=_default_gaits)  # speeds per gait name
    default_gait: str = "run"  # gait used when the input names none
    waypoint_radius: float = 0.3  # m: an AI path advances to the next waypoint inside this distance
    arrival_radius: float = 1.5  # m: the AI slows down linearly inside this distance of the last waypoint
    arrival_stop: float = 0.05  # m: closer than this to the last waypoint the AI stops

    @classmethod
    def from_database(cls, db: Any, **changes: Any) -> "IntentSettings":
        """Settings whose gait speeds are measured from a motion database's root motion.

        Asking for speeds the data never reaches makes the character lag its simulation and jump
        between clips; this reads them off the data instead. Forward-moving frames give walk / run /
        sprint as the 35th / 80th / 97th percentile of their speed; sideways and backward frames give
        the side and back speeds of walk, scaled by the same ratio as forward for run and sprint.
        """
        speed, forward, side, back = moving_frames(db)
        defaults = _default_gaits()
        if forward.sum() < 10:
            return cls(**changes)
        fwd = speed[forward]
        # Two speed clusters (1-D k-medians from fixed percentiles): walking and running.
        walk, run = two_medians(fwd, *np.percentile(fwd, GAIT_CLUSTER_STARTS))
        sprint = float(np.percentile(fwd, 97))
        walk_side = float(np.median(speed[side])) if side.sum() >= 10 else defaults["walk"].side * walk / 1.75
        walk_back = float(np.median(speed[back])) if back.sum() >= 10 else defaults["walk"].back * walk / 1.75
        walk_side, walk_back = min(walk_side, walk), min(walk_back, walk)
        gaits = {name: GaitSpeeds(float(f), float(walk_side * f / walk), float(walk_back * f / walk))
                 for name, f in (("walk", walk), ("run", run), ("sprint", max(sprint, run)))}
        return cls(gaits=gaits, **changes)

    def speeds(self, gait: str | float | None) -> GaitSpeeds:
        """Speeds of a named gait, or of a blend: 0 = walk, 1 = run, 2 = sprint (fractions interpolate)."""
        if gait is None:
            gait = self.default_gait
        if isinstance(gait, str):
            if gait not in self.gaits:
                raise StatematchError(
                    f"unknown gait {gait!r}", hint=f"use one of {', '.join(sorted(self.gaits))} or a number 0..2"
                )
            return self.gaits[gait]
        g = float(np.clip(gait, 0.0, len(GAITS) - 1))
        lo = min(int(math.floor(g)), len(GAITS) - 2)
        a, b = self.gaits[GAITS[lo]], self.gaits[GAITS[lo + 1]]
        u = g - lo
        return GaitSpeeds(
            forward=a.forward + (b.forward - a.forward) * u,
            side=a.side + (b.side - a.side) * u,
            back=a.back + (b.back - a.back) * u,
        )


@dataclass(frozen=True)
class Inputs:
    """One frame of player or AI input.

    Exactly one source of motion is used, in this order: `desired_velocity` (world m/s), `path`
    (world waypoints (P, 3)), else `stick`. `strafe` decouples facing from motion: the character faces
    `facing_yaw` (or the camera's yaw when that is None) whatever way it moves.
    """

    stick: tuple[float, float] = (0.0, 0.0)  # left stick (x right, y forward), each in [-1, 1]
    camera_yaw: float = 0.0  # radians; the stick is relative to this heading
    gait: str | float | None = None  # "walk" | "run" | "sprint" or 0..2; None = settings.default_gait
    strafe: bool = False  # face `facing_yaw` / the camera instead of the direction of motion
    facing_yaw: float | None = None  # explicit facing (radians) while strafing
    desired_velocity: tuple[float, float, float] | None = None  # world m/s; overrides the stick
    path: tuple[tuple[float, float, float], ...] | None = None  # AI waypoints in world space

    def __post_init__(self) -> None:
        check_inputs(self)

    @classmethod
    def coerce(cls, value: "Inputs | Mapping[str, Any] | None") -> "Inputs":
        """An Inputs from itself, a plain mapping of its fields, or None (no input)."""
        if value is None:
            return _NO_INPUT
        if isinstance(value, Inputs):
            return value
        if type(value) is dict and cls is Inputs and value.keys() <= _INPUT_FIELDS:
            # The per-frame case: the dataclass's own __init__ sets each field through object.__setattr__;
            # filling the instance dict at once gives the same record, checked the same way.
            made = object.__new__(Inputs)
            made.__dict__.update(_INPUT_DEFAULTS)
            made.__dict__.update(value)
            check_inputs(made)
            return made
        try:
            return cls(**dict(value))
        except TypeError as error:
            raise StatematchError(f"bad character inputs: {error}", hint=f"fields are {', '.join(cls.__dataclass_fields__)}") from None


MAX_DT = 10.0
"""Longest frame (s) `Character.update` accepts; longer pauses (a debugger stop, a loading screen) are the
caller's to clamp or step in pieces, since one update's work grows with dt."""

MAX_INPUT = 1e6
"""Largest magnitude of any numeric character input (stick, angles, velocities, waypoint coordinates)."""

MAX_PATH_POINTS = 10_000
"""Most waypoints of an AI path."""


def _real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _bad(name: str, expected: str, value: Any) -> StatematchError:
    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return StatematchError(f"bad character input `{name}`: expected {expected}, got {shown}",
                           hint=f"see engine.runtime.intent.Inputs for what `{name}` takes")


def _number(name: str, value: Any, expected: str) -> None:
    if not (_real(value) and math.isfinite(value) and abs(value) <= MAX_INPUT):
        raise _bad(name, expected, value)


def _vector(name: str, value: Any, size: int, expected: str) -> None:
    if isinstance(value, np.ndarray):
        if value.shape != (size,) or not np.issubdtype(value.dtype, np.number) or np.iscomplexobj(value) \
                or not np.all(np.isfinite(value)) or np.any(np.abs(value) > MAX_INPUT):
            raise _bad(name, expected, value)
        return
    if not isinstance(value, (tuple, list)) or len(value) != size:
        raise _bad(name, expected, value)
    for v in value:
        if not (_real(v) and math.isfinite(v) and abs(v) <= MAX_INPUT):
            raise _bad(name, expected, value)


def check_inputs(inputs: "Inputs") -> None:
    """StatematchError naming the input unless every field has its documented shape, type and a finite value
    (numbers at most MAX_INPUT in magnitude, a path of 1..MAX_PATH_POINTS waypoints)."""
    stick = inputs.stick
    # Fast path for the per-frame common case (plain floats); NaN fails `<=` and takes the full check.
    if not (type(stick) is tuple and len(stick) == 2 and type(stick[0]) is float and type(stick[1]) is float
            and abs(stick[0]) <= MAX_INPUT and abs(stick[1]) <= MAX_INPUT):
        _vector("stick", stick, 2, "two numbers [x, y] (each in -1..1)")
    yaw = inputs.camera_yaw
    if not (type(yaw) is float and abs(yaw) <= MAX_INPUT):
        _number("camera_yaw", yaw, "a finite angle in radians")
    gait = inputs.gait
    if gait is not None and type(gait) is not str:
        _number("gait", gait, "a gait name (walk, run, sprint) or a number 0..2")
    if type(inputs.strafe) is not bool and not isinstance(inputs.strafe, np.bool_):
        raise _bad("strafe", "true or false", inputs.strafe)
    if inputs.facing_yaw is not None:
        _number("facing_yaw", inputs.facing_yaw, "a finite angle in radians, or None")
    if inputs.desired_velocity is not None:
        _vector("desired_velocity", inputs.desired_velocity, 3, "three numbers [x, y, z] in m/s, or None")
    path = inputs.path
    if path is not None:
        expected = f"a list of 1 to {MAX_PATH_POINTS} waypoints [x, y, z], or None"
        if isinstance(path, (str, bytes)) or not hasattr(path, "__len__") or not 0 < len(path) <= MAX_PATH_POINTS:
            raise _bad("path", expected, path)
        try:
            points = np.asarray(path, dtype=np.float64)
        except (TypeError, ValueError):
            raise _bad("path", expected, path) from None
        if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)) \
                or np.any(np.abs(points) > MAX_INPUT):
            raise _bad("path", expected, path)


def check_dt(dt: Any) -> float:
    """`dt` as a float, or a StatematchError unless it is a real number of seconds in [0, MAX_DT]."""
    if not _real(dt) or not (0.0 <= dt <= MAX_DT):  # also refuses NaN (every comparison false)
        shown = repr(dt) if len(repr(dt)) <= 40 else repr(dt)[:37] + "..."
        raise StatematchError(f"update needs a finite dt >= 0 seconds (at most {MAX_DT:g}), got {shown}",
                              hint="clamp long pauses, or step them in pieces of at most 10 s")
    return float(dt)


_NO_INPUT = Inputs()
_INPUT_FIELDS = frozenset(Inputs.__dataclass_fields__)
_INPUT_DEFAULTS = dict(_NO_INPUT.__dict__)


@dataclass(frozen=True)
class Intent:
    """What the input asks for this frame: desired world velocity (3,) and facing yaw (radians)."""

    velocity: npt.NDArray[np.float64]
    facing_yaw: float
    waypoint: int = 0  # index of the AI path's current waypoint (0 without a path)


def wrap_angle(a: float) -> float:
    """Angle in (-pi, pi]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def stick_magnitude(stick: tuple[float, float], settings: IntentSettings) -> tuple[float, float, float]:
    """(x, y, magnitude) of a stick after the dead zone and response curve; x, y a unit direction."""
    x, y = float(stick[0]), float(stick[1])
    length = math.hypot(x, y)
    if length <= settings.dead_zone or length == 0.0:
        return 0.0, 0.0, 0.0
    m = min((length - settings.dead_zone) / (1.0 - settings.dead_zone), 1.0)
    return x / length, y / length, m ** settings.magnitude_exponent


def stick_world_direction(x: float, y: float, camera_yaw: float) -> tuple[float, float]:
    """World (x, z) of a stick direction seen from a camera heading `camera_yaw`."""
    c, s = math.cos(camera_yaw), math.sin(camera_yaw)
    # Camera forward is (sin, cos); camera right (facing +Z, right is -X) is (-cos, sin).
    return y * s - x * c, y * c + x * s


def local_speed_velocity(direction_xz: tuple[float, float], magnitude: float, facing_yaw: float,
                         speeds: GaitSpeeds) -> npt.NDArray[np.float64]:
    """World velocity for moving along `direction_xz` at `magnitude` of the gait's speed for that direction.

    The direction is split into the facing frame: forward uses `forward` (or `back` when negative) and
    lateral uses `side`, so strafing and backpedalling are slower than running forward.
    """
    dx, dz = direction_xz
    c, s = math.cos(facing_yaw), math.sin(facing_yaw)
    fwd = dx * s + dz * c  # component along facing (sin, cos)
    lat = dx * c - dz * s  # component along facing-left (cos, -sin) ... sign irrelevant for speed
    fwd *= speeds.forward if fwd >= 0.0 else speeds.back
    lat *= speeds.side
    vx = (fwd * s + lat * c) * magnitude
    vz = (fwd * c - lat * s) * magnitude
    return np.array([vx, 0.0, vz])


def path_velocity(position: npt.ArrayLike, path: npt.ArrayLike, waypoint: int, speed: float,
                  settings: IntentSettings) -> tuple[npt.NDArray[np.float64], int]:
    """Desired velocity toward an AI path's current waypoint, and the (possibly advanced) waypoint index.

    Intermediate waypoints are passed at full `speed` once within `waypoint_radius`; the last one is
    approached with a linear slowdown inside `arrival_radius` and a stop inside `arrival_stop`.
    """
    points = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(3), 0
    p = np.asarray(position, dtype=np.float64)
    waypoint = min(max(int(waypoint), 0), len(points) - 1)
    while waypoint < len(points) - 1:
        d = points[waypoint] - p
        if math.hypot(d[0], d[2]) > settings.waypoint_radius:
            break
        waypoint += 1
    d = points[waypoint] - p
    dist = math.hypot(d[0], d[2])
    if dist < 1e-9:
        return np.zeros(3), waypoint
    v = speed
    if waypoint == len(points) - 1:
        if dist <= settings.arrival_stop:
            return np.zeros(3), waypoint
        v = speed * min(1.0, dist / max(settings.arrival_radius, 1e-9))
    return np.array([d[0] / dist * v, 0.0, d[2] / dist * v]), waypoint


def compute_intent(inputs: Inputs, position: npt.ArrayLike, current_yaw: float, waypoint: int,
                   settings: IntentSettings) -> Intent:
    """The desired velocity and facing for one frame of input.

    position (3,) and current_yaw are the simulated character's, needed for paths and for keeping the
    facing when there is no motion; waypoint is the AI path's index carried from the previous frame.
    """
    speeds = settings.speeds(inputs.gait)
    if inputs.strafe:
        facing = inputs.facing_yaw if inputs.facing_yaw is not None else inputs.camera_yaw
    else:
        facing = None

    if inputs.desired_velocity is not None:
        v = np.array([float(inputs.desired_velocity[0]), 0.0, float(inputs.desired_velocity[2])])
    elif inputs.path is not None:
        v, waypoint = path_velocity(position, inputs.path, waypoint, speeds.forward, settings)
        if facing is not None:
            # Strafing along a path: the forward speed above is capped by the direction's gait speed.
            n = math.hypot(v[0], v[2])
            if n > 0.0:
                cap = local_speed_velocity((v[0] / n, v[2] / n), 1.0, facing, speeds)
                v = v * min(1.0, math.hypot(cap[0], cap[2]) / n)
    else:
        x, y, m = stick_magnitude(inputs.stick, settings)
        if m == 0.0:
            v = np.zeros(3)
        else:
            dx, dz = stick_world_direction(x, y, inputs.camera_yaw)
            # Without strafe the character turns to face the motion, so the forward speed applies.
            v = local_speed_velocity((dx, dz), m, facing if facing is not None else math.atan2(dx, dz), speeds)

    if facing is None:
        speed = math.hypot(v[0], v[2])
        facing = math.atan2(v[0], v[2]) if speed > 1e-6 else current_yaw
    return Intent(velocity=v, facing_yaw=wrap_angle(float(facing)), waypoint=waypoint)
