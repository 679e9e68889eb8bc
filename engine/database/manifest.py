"""The database manifest: what a user writes in YAML to declare a motion database.

Clips (files, globs or generated motion) with ranges, mirroring, tags and marks; the skeleton role
map; auto-tag rules with their thresholds; the feature schema; clustering settings. Loaded with the
strict YAML loader, so every error names `file:line:col`.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from engine.core.cache import content_key
from engine.core.diagnostics import Diagnostic
from engine.core.errors import DatabaseError, YamlError
from engine.core.pydantic_locate import locate_validation_error
from engine.core.suggest import suggestion_hint
from engine.core.yamlio import KeyPath, YamlDoc, load_yaml, load_yaml_text
from engine.motion.roles import ROLE_NAMES

FEATURE_KINDS = ("bone_position", "bone_velocity", "trajectory_position", "trajectory_direction", "trajectory_velocity",
                 "foot_contact", "foot_phase")
FOOT_KINDS = ("foot_contact", "foot_phase")
"""Channel kinds computed from the foot-contact labels (engine.database.phase): no `bone:`, no `times:`."""
MARK_NAMES = ("exclude", "block_transition_in", "cost_bias")

DIAGNOSTIC_CODES = {
    "D100": "a database manifest must be a mapping with at least `clips:`",
    "D200": "database build problem",
    "D201": "clip file not found, or a glob that matches no files",
    "D202": "unknown generated clip name",
    "D203": "a clip file cannot be loaded (the BVH error is quoted)",
    "D204": "a clip range selects fewer than 2 frames",
    "D205": "clips with different skeletons in one database",
    "D206": "bone roles cannot be resolved (auto-detection failed or a bad override)",
    "D207": "a feature channel names an unknown bone",
    "D208": "a clustering query does not parse or names an unknown tag",
    "D209": "the clips hold no frames",
    "D210": "every frame of the database is excluded (nothing could be searched or played)",
}
"""Codes of the database layer's diagnostics (structure errors use the shared S-codes)."""

MAX_FPS = 1000.0
"""Highest database frame rate (Hz)."""

MAX_WINDOW_S = 60.0
"""Longest smoothing window or feature sample time (s) of the auto-tag rules and trajectory channels."""

MAX_FRAME = 2**31
"""Largest frame number a span may name (and the most clusters, iterations or frames a setting may ask)."""

MAX_SPAN_SECONDS = 1e6
"""Largest second a span may name."""

MAX_COST = 1e6
"""Largest magnitude of a cost bias or a feature weight (costs stay finite in float32)."""

MAX_TIMES = 64
"""Most sample times of one trajectory channel."""

NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.\-]{0,127}$"
"""A database name: a plain identifier (it names cache files, so no path separators, `..` or leading dot)."""

# "4.0s..10s", "0s..2.5s", "3s.." (to the end), "..1.5s" (from the start)
_SECONDS = re.compile(r"^\s*(?:(\d+(?:\.\d*)?|\.\d+)s)?\s*\.\.\s*(?:(\d+(?:\.\d*)?|\.\d+)s)?\s*$")


class _Model(BaseModel):
    # Every float finite unless a field says otherwise: NaN or infinite thresholds are refused where written.
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


def parse_seconds(text: str) -> tuple[float, float]:
    """`"4.0s..10s"` -> (4.0, 10.0); an open end is 0 or +inf. ValueError when it does not parse."""
    match = _SECONDS.match(text)
    if match is None or (match.group(1) is None and match.group(2) is None):
        raise ValueError(
            f"{text!r} is not a time range; write seconds as \"4.0s..10s\" (or \"3s..\" to the end), "
            "frames as [120, 300], or all"
        )
    start = float(match.group(1)) if match.group(1) is not None else 0.0
    stop = float(match.group(2)) if match.group(2) is not None else math.inf
    if start > MAX_SPAN_SECONDS or (match.group(2) is not None and stop > MAX_SPAN_SECONDS):  # digits only: no NaN
        raise ValueError(f"time range {text!r} names a time beyond {MAX_SPAN_SECONDS:g} s")
    if not start < stop:
        raise ValueError(f"time range {text!r} is empty; the start must come before the end")
    return start, stop


_SPAN_HELP = 'write all, a frame range [start, stop) in source frames, or seconds as "4.0s..10s"'


def _check_span(value: Any) -> Any:
    """A validated span: `all`, [start, stop) whole source frames, or a seconds range string."""
    if isinstance(value, str):
        if value != "all":
            parse_seconds(value)
        return value
    if isinstance(value, list):
        if len(value) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise ValueError(f"{value!r} is not a frame range: it must be two whole frame numbers [start, stop)")
        if not 0 <= value[0] < value[1]:
            raise ValueError(f"frame range {value} is empty or negative; write [start, stop) with 0 <= start < stop")
        if value[1] > MAX_FRAME:
            raise ValueError(f"frame range {value} goes beyond frame {MAX_FRAME}")
        return value
    raise ValueError(f"{value!r} is not a span; {_SPAN_HELP}")


def _check_spans(value: Any) -> Any:
    """One span, or a list of spans (a flat pair of whole numbers is one frame range)."""
    if isinstance(value, list) and value and all(isinstance(v, (list, str)) for v in value):
        for v in value:
            _check_span(v)
        return value
    return _check_span(value)


_SPAN_SCHEMA: dict[str, Any] = {
    "anyOf": [
        {"const": "all"},
        {"type": "string", "pattern": r"^\s*(\d+(\.\d*)?s)?\s*\.\.\s*(\d+(\.\d*)?s)?\s*$"},
        {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 2, "maxItems": 2},
    ],
    "description": 'all, [start, stop) source frames, or seconds "4.0s..10s"',
}


def _check_tag_name(tag: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_\-.:]*", tag):
        raise ValueError(f"tag name {tag!r} may use only letters, digits, _ - . : (and not start with - . :)")
    if tag in MARK_NAMES:
        raise ValueError(f"{tag!r} is a mark, not a tag; write it as the clip's `{tag}:` field")
    return tag


def _check_role(role: str) -> str:
    if role not in ROLE_NAMES:
        raise ValueError(f"unknown bone role {role!r}\nhint: {suggestion_hint(role, ROLE_NAMES, what='roles')}")
    return role


# Spans are checked by one plain validator each (not a pydantic union) so a bad one gives one clear error.
Span = Annotated[Any, PlainValidator(_check_span), WithJsonSchema(_SPAN_SCHEMA)]
"""`all`, a frame range `[start, stop)` in the source file's frames, or seconds `"4.0s..10s"`."""
Spans = Annotated[
    Any,
    PlainValidator(_check_spans),
    WithJsonSchema({"anyOf": [_SPAN_SCHEMA, {"type": "array", "items": _SPAN_SCHEMA}],
                    "description": "a span or a list of spans"}),
]
TagName = Annotated[str, AfterValidator(_check_tag_name)]
RoleName = Annotated[str, AfterValidator(_check_role)]


def span_list(value: Any) -> list[Any]:
    """A validated span or list of spans as a list of spans (a flat pair of ints is one frame range)."""
    if isinstance(value, list) and value and all(isinstance(v, (list, str)) for v in value):
        return list(value)
    return [value]


class CostBias(_Model):
    """A cost added to the frames of a span (positive: avoid them, negative: favour them)."""

    value: float = Field(ge=-MAX_COST, le=MAX_COST, description="Cost added to every frame of the span (within +-1e6).")
    frames: Span = Field(default="all", description="Where it applies: all, [start, stop) frames or \"4s..10s\".")


class ClipEntry(_Model):
    """One manifest clip entry: a file (or glob) or a generated clip, with its range, mirroring, tags and marks."""

    file: str | None = Field(
        default=None, description="BVH or glTF 2.0 (`.glb` / `.gltf`) path or glob (`*`, `?`, `**`), relative to the manifest file."
    )
    generated: str | None = Field(
        default=None, description="Name of a procedural clip from engine.motion.synth.CLIP_NAMES instead of a file."
    )
    name: str | None = Field(
        default=None,
        description="Range name in the database (default: the file stem or generated name); when a glob matches "
        "several files their ranges are named NAME/stem. Mirrored copies add `_mirror`.",
    )
    range: Span | None = Field(
        default=None,
        description="Part of the source to use: [start, stop) source frames (generated clips: frames at the "
        "database fps) or seconds \"1.0s..8s\" (default: all).",
    )
    mirror: Literal["none", "mirrored", "both"] = Field(
        default="none", description="none: as captured; mirrored: only the left/right mirror; both: the two copies."
    )
    tags: dict[TagName, Spans] = Field(
        default_factory=dict,
        description="Tag name -> where it applies: all, [start, stop) source frames, \"4.0s..10s\", or a list of those.",
    )
    exclude: Spans | None = Field(
        default=None, description="Frames never searched and never played (still used for future samples)."
    )
    block_transition_in: Spans | None = Field(
        default=None, description="Frames that may be played into but never jumped to."
    )
    cost_bias: Annotated[float, Field(ge=-MAX_COST, le=MAX_COST)] | list[CostBias] | None = Field(
        default=None,
        description="Cost added to this clip's frames (within +-1e6): one number for the whole clip, or spans with values.",
    )

    @model_validator(mode="after")
    def _one_source(self) -> "ClipEntry":
        if (self.file is None) == (self.generated is None):
            raise ValueError("a clip entry needs exactly one of `file:` (a BVH path or glob) or `generated:` (a name)")
        return self


class BvhOptions(_Model):
    """How BVH files are read."""

    units: Literal["auto", "cm", "m", "cmu"] | Annotated[float, Field(gt=0.0, le=1000.0)] = Field(
        default="auto",
        description="Length unit of the files: auto, cm, m, cmu (0.056444 m) or metres per unit (0 < x <= 1000).",
    )
    z_up: bool = Field(default=False, description="The files are Z-up; convert to Y-up on load.")


class SkeletonOptions(_Model):
    """The bone-role map (auto-detected; override any role by joint name)."""

    roles: dict[RoleName, str] = Field(
        default_factory=dict, description="Role -> joint name, e.g. {left_foot: Foot_L}; unlisted roles are detected."
    )


class SpeedRule(_Model):
    """Tags from the root's horizontal speed (smoothed over a window)."""

    bands: dict[str, list[float | None]] = Field(
        default_factory=lambda: {"idle": [None, 0.3], "slow": [0.3, 1.6], "fast": [1.6, None]},
        description="Tag -> [min, max) speed in m/s; null is open (no bound).",
    )
    window_s: float = Field(default=0.5, ge=0.0, le=MAX_WINDOW_S,
                            description="Centred smoothing window in seconds (0: none; at most 60).")

    @field_validator("bands")
    @classmethod
    def _bands(cls, v: dict[str, list[float | None]]) -> dict[str, list[float | None]]:
        for tag, band in v.items():
            if len(band) != 2:
                raise ValueError(f"speed band {tag!r} must be [min, max) in m/s (null for open)")
            lo = -math.inf if band[0] is None else band[0]
            hi = math.inf if band[1] is None else band[1]
            if not lo < hi:
                raise ValueError(f"speed band {tag!r} is empty: min {band[0]} is not below max {band[1]}")
        return v


class DirectionRule(_Model):
    """moving_forward / moving_back / moving_left / moving_right from the velocity relative to facing."""

    min_speed: float = Field(default=0.3, ge=0.0, le=1000.0, description="Below this speed (m/s) no direction tag is set.")
    half_angle_deg: float = Field(
        default=45.0, gt=0.0, le=90.0, description="Half-width of each direction sector in degrees (45: four quadrants)."
    )
    window_s: float = Field(default=0.5, ge=0.0, le=MAX_WINDOW_S,
                            description="Centred smoothing window of the velocity in seconds (at most 60).")
    prefix: str = Field(default="moving_", description="Tag name prefix (tags are prefix + forward/back/left/right).")


class TurnRule(_Model):
    """turning_left / turning_right from the root's yaw rate."""

    threshold_deg_s: float = Field(default=40.0, gt=0.0, le=1e5, description="Yaw rate (deg/s) above which a frame is turning.")
    window_s: float = Field(default=0.5, ge=0.0, le=MAX_WINDOW_S,
                            description="Centred smoothing window of the yaw rate in seconds (at most 60).")
    prefix: str = Field(default="turning_", description="Tag name prefix (tags are prefix + left/right).")


class HipBand(_Model):
    """A tag for frames whose hips are below and/or above a height."""

    below: float | None = Field(default=None, ge=-1000.0, le=1000.0, description="Tag frames whose hip height is below this.")
    above: float | None = Field(default=None, ge=-1000.0, le=1000.0, description="Tag frames whose hip height is above this.")
    relative_to: Literal["leg_length", "metres"] = Field(
        default="leg_length", description="leg_length: heights are fractions of the rest leg length; metres: absolute."
    )

    @model_validator(mode="after")
    def _some_bound(self) -> "HipBand":
        if self.below is None and self.above is None:
            raise ValueError("a hip-height tag needs `below:` and/or `above:`")
        return self


class HipHeightRule(_Model):
    """Tags from the hips' height above the ground (e.g. crouch)."""

    tags: dict[str, HipBand] = Field(
        default_factory=lambda: {"crouch": HipBand(below=0.85)},
        description="Tag -> height band, e.g. {crouch: {below: 0.85}}.",
    )
    window_s: float = Field(default=0.2, ge=0.0, le=MAX_WINDOW_S,
                            description="Centred smoothing window of the height in seconds (at most 60).")


class AirborneRule(_Model):
    """A tag for frames with neither foot in contact."""

    tag: str = Field(default="airborne", description="Name of the tag.")
    min_frames: int = Field(default=2, ge=1, le=MAX_FRAME, description="Shorter airborne runs (contact flicker) are not tagged.")


class AutoTags(_Model):
    """Tags computed from the motion itself; set a rule to null to turn it off."""

    speed: SpeedRule | None = Field(default_factory=SpeedRule, description="Root speed bands (idle/slow/fast).")
    direction: DirectionRule | None = Field(
        default_factory=DirectionRule, description="Moving direction relative to facing."
    )
    turning: TurnRule | None = Field(default_factory=TurnRule, description="Turning left/right by yaw rate.")
    hip_height: HipHeightRule | None = Field(default_factory=HipHeightRule, description="Hip-height bands (crouch).")
    airborne: AirborneRule | None = Field(default_factory=AirborneRule, description="Both feet off the ground.")


class ContactSettings(_Model):
    """Foot-contact detection (null keeps the motion layer's default)."""

    height_threshold: float | None = Field(default=None, ge=0.0, le=1000.0,
                                           description="Foot height (m) below which it may be in contact.")
    speed_threshold: float | None = Field(default=None, ge=0.0, le=1000.0,
                                          description="Foot speed (m/s) below which it may be in contact.")
    hysteresis: float | None = Field(default=None, ge=0.0, le=1000.0,
                                     description="Extra margin before a contact is released.")
    min_frames: int | None = Field(default=None, ge=0, le=MAX_FRAME,
                                   description="Shortest contact or flight kept, in frames.")
    ground_percentile: float | None = Field(
        default=None, ge=0.0, le=100.0, description="Percentile (0-100) of a foot's heights taken as its ground level."
    )
    ground_window: float | None = Field(
        default=None, ge=0.0, le=3600.0,
        description="Half-width (s) of the moving window the ground level is taken over (follows sloped floors); "
        "0: the whole clip.",
    )


class FeatureSpec(_Model):
    """One feature channel."""

    kind: Literal[
        "bone_position", "bone_velocity", "trajectory_position", "trajectory_direction", "trajectory_velocity",
        "foot_contact", "foot_phase",
    ] = Field(description="What the channel measures: bone and trajectory kinds in the current frame's root space; "
              "foot_contact: the left/right contact labels as 0/1 (a contact-disagreement cost); foot_phase: "
              "each foot's step phase on the unit circle (cos, sin), from its contact cycle.")
    bone: str | None = Field(
        default=None, description="Bone channels: a role (left_foot, hips...) or a joint name."
    )
    times: list[Annotated[float, Field(ge=-MAX_WINDOW_S, le=MAX_WINDOW_S)]] | None = Field(
        default=None, max_length=MAX_TIMES,
        description="Trajectory channels: sample times in seconds (negative: the past), within +-60 s, at most 64.",
    )
    weight: float = Field(default=1.0, gt=0.0, le=MAX_COST,
                          description="Weight folded into normalisation (cost scales by weight^2; 1e-6 to 1e6).")

    @field_validator("weight")
    @classmethod
    def _weight_not_tiny(cls, v: float) -> float:
        if v < 1e-6:
            raise ValueError(f"weight {v:g} is too small to normalise by (at least 1e-6)")
        return v
    group: str | None = Field(
        default=None, description="Normalisation group: its columns share one std (default: the channel's own)."
    )
    min_std: float = Field(
        default=0.0, ge=0.0, le=MAX_COST,
        description="Floor on the group's std before the weight divides it (0: off): a channel is normalised by "
        "max(std, min_std), so a corpus that barely shows a quantity (Bandai's facings barely turn) does not make "
        "every difference in it cost more than on another corpus (docs/quality.md, \"Direction, ninth pass\").",
    )
    min_std_ratio: float = Field(
        default=0.0, ge=0.0, le=MAX_COST,
        description="Floor on the group's std as a multiple of the `min_std_group` group's own std (0: off): "
        "the channel is normalised by max(std, min_std, min_std_ratio * that std), so however little a corpus "
        "shows this quantity, a difference in it costs at most 1 / min_std_ratio^2 times as much as the same "
        "normalised difference in the reference (docs/quality.md, \"Direction, tenth pass\").",
    )
    min_std_group: str = Field(
        default="trajectory_position", min_length=1,
        description="The normalisation group `min_std_ratio` is relative to (the group name: a channel's `group:`, "
        "or its name when it has none); set only with `min_std_ratio`.",
    )
    name: str | None = Field(
        default=None, description="Channel name (default: bone_position -> '<bone>_position', trajectory kinds -> kind)."
    )

    @field_validator("min_std_group")
    @classmethod
    def _group_needs_ratio(cls, v: str, info: ValidationInfo) -> str:
        if v != "trajectory_position" and info.data.get("min_std_ratio", 1.0) <= 0.0:
            raise ValueError(f"min_std_group has no effect without min_std_ratio (min_std_group: {v!r}, "
                             "min_std_ratio: 0)\nhint: set min_std_ratio (e.g. 0.8) for the floor, or remove "
                             "min_std_group")
        return v

    @model_validator(mode="after")
    def _fields_for_kind(self) -> "FeatureSpec":
        if self.kind.startswith("bone_"):
            if not self.bone:
                raise ValueError(f"a {self.kind} channel needs `bone:` (a role such as left_foot, or a joint name)")
            if self.times is not None:
                raise ValueError(f"a {self.kind} channel takes no `times:`")
        elif self.kind in FOOT_KINDS:
            if self.bone is not None or self.times is not None:
                raise ValueError(f"a {self.kind} channel takes no `bone:` or `times:` (it covers both feet)")
        else:
            if not self.times:
                raise ValueError(f"a {self.kind} channel needs `times:` (seconds, e.g. [0.333, 0.667, 1.0])")
            if self.bone is not None:
                raise ValueError(f"a {self.kind} channel takes no `bone:`")
        return self

    @property
    def channel_name(self) -> str:
        if self.name:
            return self.name
        if self.kind.startswith("bone_"):
            return f"{self.bone}_{self.kind[len('bone_'):]}"
        return self.kind


def default_features() -> list[FeatureSpec]:
    """The 27-D schema of DESIGN §5 (Holden's Motion-Matching set)."""
    times = [1.0 / 3.0, 2.0 / 3.0, 1.0]
    return [
        FeatureSpec(kind="bone_position", bone="left_foot", weight=0.75),
        FeatureSpec(kind="bone_position", bone="right_foot", weight=0.75),
        FeatureSpec(kind="bone_velocity", bone="left_foot", weight=1.0),
        FeatureSpec(kind="bone_velocity", bone="right_foot", weight=1.0),
        FeatureSpec(kind="bone_velocity", bone="hips", weight=1.0),
        FeatureSpec(kind="trajectory_position", times=times, weight=1.0),
        FeatureSpec(kind="trajectory_direction", times=times, weight=1.5),
    ]


class ClusteringSettings(_Model):
    """Per-subset k-means on the trajectory columns (clusters are built when a subset is first searched)."""

    frames_per_cluster: int = Field(
        default=256, ge=1, le=MAX_FRAME, description="Clusters per subset = frames / this (when k is not given)."
    )
    k: dict[str, Annotated[int, Field(ge=1, le=MAX_FRAME)]] = Field(
        default_factory=dict, description="Tag query -> number of clusters for that subset (at least 1)."
    )
    seed: int = Field(default=0, ge=0, le=2**32 - 1,
                      description="Seed of the k-means++ initialisation (results are deterministic).")
    max_iterations: int = Field(default=10, ge=0, le=10_000,
                                description="Most Lloyd iterations (stops earlier when stable; at most 10,000).")
    columns: Literal["trajectory", "all"] = Field(
        default="trajectory", description="Columns clustered on: the trajectory channels, or every feature column."
    )


class Manifest(_Model):
    """A motion database: clips, tags, auto-tag rules, the feature schema and clustering."""

    name: str | None = Field(
        default=None, json_schema_extra={"pattern": NAME_PATTERN},
        description="Name of the database (default: the manifest's file stem): a plain identifier of letters, digits, "
        "_ . - (it names cache files).",
    )
    fps: float = Field(default=30.0, gt=0.0, le=MAX_FPS, description="Frame rate every clip is resampled to (1 to 1000).")
    bvh: BvhOptions = Field(default_factory=BvhOptions, description="How BVH files are read (units, Z-up).")
    skeleton: SkeletonOptions = Field(default_factory=SkeletonOptions, description="Bone-role overrides.")
    clips: list[ClipEntry] = Field(min_length=1, description="The clips, in database order.")
    mirror_swap_tags: bool = Field(
        default=True,
        description="On mirrored copies, swap left/right in tag names (walk-left <-> walk-right).",
    )
    auto_tags: AutoTags | None = Field(default_factory=AutoTags, description="Tags computed from kinematics (null: none).")
    contacts: ContactSettings = Field(default_factory=ContactSettings, description="Foot-contact detection settings.")
    features: list[FeatureSpec] = Field(
        default_factory=default_features, min_length=1, description="The feature schema (default: 27-D, DESIGN §5)."
    )
    clustering: ClusteringSettings = Field(default_factory=ClusteringSettings, description="Clustering of subsets.")
    trajectory_past_end: Literal["clamp", "extrapolate"] = Field(
        default="clamp",
        description="Trajectory samples past a clip's ends: hold its first/last frame, or carry on along the end "
        "frame's velocity and turning rate (clips that end mid-stride then do not look like stops).",
    )
    trajectory_end_bias: float = Field(
        default=0.0, ge=0.0, le=1e6,
        description="Cost added to a clip's frames whose furthest future trajectory sample lies past its end, "
        "rising linearly from 0 to this at its last frame (a clamped end looks like a stop); 0: none.",
    )

    _source_path: str | None = PrivateAttr(default=None)
    _doc: YamlDoc | None = PrivateAttr(default=None)

    @field_validator("fps")
    @classmethod
    def _fps_at_least_one(cls, v: float) -> float:
        if v < 1.0:
            raise ValueError(f"fps {v:g} is below 1 frame per second")
        return v

    @field_validator("name")
    @classmethod
    def _plain_name(cls, v: str | None) -> str | None:
        if v is not None and not re.fullmatch(NAME_PATTERN, v):
            raise ValueError(
                f"database name {v[:80]!r} must be a plain identifier: letters, digits and _ . - (not first), "
                "at most 128 characters, no path separators (it names cache files)"
                "\nhint: write e.g. `name: locomotion`")
        return v

    @field_validator("features")
    @classmethod
    def _unique_channels(cls, v: list[FeatureSpec]) -> list[FeatureSpec]:
        seen: set[str] = set()
        for spec in v:
            if spec.channel_name in seen:
                raise ValueError(f"two feature channels are named {spec.channel_name!r}; give one a `name:`")
            seen.add(spec.channel_name)
        return v

    @property
    def source_path(self) -> str | None:
        """The manifest file this was loaded from (None when built in code)."""
        return self._source_path

    @property
    def base_dir(self) -> Path:
        """Folder clip paths are relative to (the manifest's folder; the working directory for code-built ones)."""
        return Path(self._source_path).parent if self._source_path else Path.cwd()

    def error(
        self, message: str, where: KeyPath = (), *, hint: str | None = None, key: bool = False, code: str = "D200"
    ) -> DatabaseError:
        """A DatabaseError located at the value (or key) at `where` in the manifest source, when known.

        code: the diagnostic code (see DIAGNOSTIC_CODES); `.diagnostics` holds the one located Diagnostic.
        """
        if self._doc is None:
            field = ".".join(str(p) for p in where)
            return DatabaseError(f"{field}: {message}" if field else message, hint=hint)
        mark = self._doc.nearest_mark(where, prefer_key=key)
        error = DatabaseError(message, path=mark.file, line=mark.line, col=mark.col, hint=hint)
        error.diagnostics = [Diagnostic.at(mark, "error", code, message, hint)]  # type: ignore[attr-defined]
        error.sources = dict(self._doc.sources)  # type: ignore[attr-defined]
        return error


def manifest_json_schema() -> dict[str, Any]:
    """JSON Schema of the manifest (committed as schemas/database.schema.json)."""
    from engine.core.schema_polish import polish_schema  # titles once in editors, defaults in the hovers

    schema = polish_schema(Manifest.model_json_schema())
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://statematch.dev/schemas/database.schema.json"
    return schema


SCHEMA_PATH = Path(__file__).resolve().parents[2] / "schemas" / "database.schema.json"


def manifest_schema_text() -> str:
    """The committed form of the schema: indented JSON, sorted keys, trailing newline."""
    return json.dumps(manifest_json_schema(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def write_json_schema(path: str | Path = SCHEMA_PATH) -> Path:
    """Write the manifest JSON Schema (regenerate after changing the models)."""
    from engine.core.atomic import atomic_write_text

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, manifest_schema_text())
    return path


# Top-level fields added after stores and learned models were in users' hands, with the value that builds exactly
# what a store built before the field existed: at that value they stay out of the hash, so adding a field does
# not make every existing store (and every model trained on one) read as built from another manifest.
HASH_NEUTRAL_DEFAULTS: dict[str, Any] = {"trajectory_end_bias": 0.0}
FEATURE_HASH_NEUTRAL_DEFAULTS: dict[str, Any] = {  # the same, per `features:` entry
    "min_std": 0.0, "min_std_ratio": 0.0, "min_std_group": "trajectory_position",
}


def manifest_hash(manifest: Manifest) -> str:
    """sha256 of the manifest's content (defaults expanded, so a changed default schema changes it; fields of
    HASH_NEUTRAL_DEFAULTS at their neutral value left out)."""
    content = manifest.model_dump(mode="json")
    for name, neutral in HASH_NEUTRAL_DEFAULTS.items():
        if content.get(name) == neutral:
            del content[name]
    for feature in content.get("features") or ():
        for name, neutral in FEATURE_HASH_NEUTRAL_DEFAULTS.items():
            if feature.get(name) == neutral:
                del feature[name]
    return content_key(content)


def manifest_from_doc(doc: YamlDoc) -> Manifest:
    """Validate loaded YAML as a manifest; errors become one DatabaseError with every diagnostic."""
    data = doc.data
    if not isinstance(data, dict):
        mark = doc.nearest_mark(())
        raise _located(
            [Diagnostic.at(mark, "error", "D100", "a database manifest is a mapping with at least `clips:`")], doc
        )
    try:
        manifest = Manifest.model_validate(data)
    except ValidationError as error:
        raise _located(locate_validation_error(error, doc, Manifest), doc) from None
    manifest._source_path = doc.file
    manifest._doc = doc
    return manifest


def _located(diags: list[Diagnostic], doc: YamlDoc) -> DatabaseError:
    first = diags[0]
    more = f" (and {len(diags) - 1} more problem{'s' if len(diags) > 2 else ''})" if len(diags) > 1 else ""
    error = DatabaseError(first.message + more, path=first.file, line=first.line, col=first.col,
                          hint=first.hint or None)
    error.diagnostics = diags  # type: ignore[attr-defined]
    error.sources = dict(doc.sources)  # type: ignore[attr-defined]
    return error


def load_manifest(source: str | Path | Manifest) -> Manifest:
    """A Manifest from a YAML file path (or one given as a model). Raises DatabaseError or YamlError, located."""
    if isinstance(source, Manifest):
        return source
    return manifest_from_doc(load_yaml(source))


def manifest_from_text(text: str, path: str | Path = "<manifest>") -> Manifest:
    """A Manifest from YAML text; `path` names it in errors and anchors relative clip paths."""
    return manifest_from_doc(load_yaml_text(text, path))


__all__ = [
    "Manifest", "ClipEntry", "FeatureSpec", "AutoTags", "ClusteringSettings", "load_manifest", "manifest_from_text",
    "manifest_json_schema", "manifest_hash", "write_json_schema", "manifest_schema_text", "parse_seconds",
    "default_features", "YamlError",
]
