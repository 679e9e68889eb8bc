"""BVH reader: a small exact header parser plus a bulk numpy parse of the MOTION block.

The hierarchy (a few hundred lines at most) is tokenised line by line so every problem can name its
line. The MOTION block (megabytes) goes through numpy's C text reader in one call; only when that
fails or looks off does a slower exact pass split every line in Python, which either agrees or finds
the offending line.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import BvhError
from engine.core.files import FileTooBig, NotRegularFile, read_regular
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton

#: One CMU / cgspeed unit in metres (the CMU skeleton's hips sit at about 17 units).
CMU_UNIT_M = 0.056444

#: Named unit scales (metres per file unit) accepted by `load_bvh(units=...)`.
UNIT_SCALES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "cmu": CMU_UNIT_M}

#: `units="auto"` thresholds on the rest-pose extent (see `detect_units`), in file units. Human
#: figures are ~1.7 in metres, ~30 in CMU units and ~170 in cm; the cuts sit near the geometric means.
AUTO_METRES_BELOW = 7.5
AUTO_CENTIMETRES_FROM = 70.0

MAX_FILE_BYTES = 512 * 1024 * 1024
"""Largest BVH file read (bytes)."""

MAX_JOINTS = 10_000
"""Most joints a hierarchy may declare."""

MAX_NAME_CHARS = 256
"""Longest joint name."""

MAX_ABS_VALUE = 1e9
"""Largest magnitude of an OFFSET or channel value (file units or degrees): bigger ones overflow float32."""

MIN_FRAME_TIME = 1e-4
"""Shortest `Frame Time:` accepted (s): 10,000 fps."""

MAX_FRAME_TIME = 10.0
"""Longest `Frame Time:` accepted (s)."""

MAX_UNIT_SCALE = 1000.0
"""Largest `units` scale (metres per file unit)."""

_POSITION_CHANNELS = {"xposition": 0, "yposition": 1, "zposition": 2}
_ROTATION_CHANNELS = {"xrotation": "x", "yrotation": "y", "zrotation": "z"}
_MAX_CHANNELS = 6

_FRAMES_RE = re.compile(r"frames\s*:\s*(\S*)\s*(.*)$", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(r"frame\s*time\s*:\s*(\S*)\s*(.*)$", re.IGNORECASE)


class BvhWarning(UserWarning):
    """A BVH file that loads but disagrees with itself (e.g. header frame count vs data)."""


@dataclass
class _Joint:
    """A joint as declared in the hierarchy (file units, channel names lower-cased)."""

    name: str
    parent: int
    line: int
    offset: tuple[float, float, float] | None = None
    channels: list[str] = field(default_factory=list)
    end_site: tuple[float, float, float] | None = None
    has_channels: bool = False


@dataclass(frozen=True)
class _Header:
    joints: list[_Joint]
    header_frames: int
    frames_line: int
    frame_time: float
    frame_time_token: str
    frame_time_line: int
    data_start: int  # byte offset of the first MOTION data line
    data_line: int  # 1-based line number of that line


class _Lines:
    """Lazy line-by-line tokeniser over the file's bytes (only the header is ever tokenised)."""

    def __init__(self, buf: bytes, path: str | None) -> None:
        self.buf = buf
        self.path = path
        self.pos = 0  # byte offset of the next unread line
        self.lineno = 0  # 1-based number of the current line
        self.tokens: list[str] = []
        self.k = 0

    def error(self, message: str, line: int | None = None, hint: str | None = None) -> BvhError:
        return BvhError(message, path=self.path, line=line if line is not None else max(self.lineno, 1), hint=hint)

    def _advance_line(self) -> bool:
        buf = self.buf
        if self.pos >= len(buf):
            return False
        end = buf.find(b"\n", self.pos)
        if end < 0:
            end = len(buf)
        # CRLF, LF and a lone CR all end a line (cmu-bvh11 mixes them).
        cr = buf.find(b"\r", self.pos, end)
        if cr >= 0:
            raw = buf[self.pos : cr]
            self.pos = cr + 2 if buf[cr + 1 : cr + 2] == b"\n" else cr + 1
        else:
            raw = buf[self.pos : end]
            self.pos = end + 1
        self.lineno += 1
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
        self.tokens = text.split()
        self.k = 0
        return True

    def next(self, expected: str) -> tuple[str, int]:
        """The next token and its line; a BvhError naming `expected` at end of file."""
        while self.k >= len(self.tokens):
            if not self._advance_line():
                raise self.error(f"unexpected end of file; expected {expected}")
        tok = self.tokens[self.k]
        self.k += 1
        return tok, self.lineno

    def rest_of_line(self) -> list[str]:
        """The remaining tokens of the current line (consumed)."""
        rest = self.tokens[self.k :]
        self.k = len(self.tokens)
        return rest

    def next_nonblank_line(self, expected: str) -> str:
        """The whole text of the next non-blank line (the current line must be fully consumed)."""
        while True:
            if not self._advance_line():
                raise self.error(f"unexpected end of file; expected {expected}")
            if self.tokens:
                self.k = len(self.tokens)
                return " ".join(self.tokens)


def _finite_float(lines: _Lines, what: str, line: int, tok: str) -> float:
    try:
        value = float(tok)
    except ValueError:
        raise lines.error(f"{what}: expected a number, found {tok[:40]!r}", line) from None
    if not math.isfinite(value):
        raise lines.error(f"{what}: expected a finite number, found {tok[:40]!r}", line)
    if abs(value) > MAX_ABS_VALUE:
        raise lines.error(f"{what}: {tok[:40]} is out of range (at most {MAX_ABS_VALUE:g} in magnitude)", line)
    return value


def _read_offset(lines: _Lines, what: str) -> tuple[float, float, float]:
    values = []
    for _ in range(3):
        tok, line = lines.next(f"3 numbers after OFFSET of {what}")
        values.append(_finite_float(lines, f"OFFSET of {what} (3 numbers)", line, tok))
    return (values[0], values[1], values[2])


def _open_brace(lines: _Lines, rest: list[str], what: str) -> None:
    """Consume the `{` that opens `what`, either trailing its line (`rest`) or on a later line."""
    if rest:
        if rest == ["{"]:
            return
        raise lines.error(f"unexpected {' '.join(rest)!r} after {what}; expected '{{'")
    tok, line = lines.next(f"'{{' to open {what}")
    if tok != "{":
        raise lines.error(f"expected '{{' to open {what}, found {tok!r}", line)


def _joint_name(lines: _Lines, keyword: str, line: int) -> tuple[str, list[str]]:
    rest = lines.rest_of_line()
    brace: list[str] = []
    if rest and rest[-1] == "{":
        brace = ["{"]
        rest = rest[:-1]
    if not rest:
        raise lines.error(f"{keyword} needs a joint name", line, hint=f"write '{keyword} <name>'")
    name = " ".join(rest)
    if "{" in name or "}" in name:
        raise lines.error(f"joint name {name[:60]!r} contains a brace", line)
    if len(name) > MAX_NAME_CHARS:
        raise lines.error(f"joint name of {len(name)} characters is too long (at most {MAX_NAME_CHARS})", line)
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise lines.error(f"joint name {name[:60]!r} contains a control character", line)
    return name, brace


def _read_channels(lines: _Lines, joint: _Joint, line: int) -> None:
    tok, tok_line = lines.next(f"a channel count after CHANNELS of joint {joint.name!r}")
    try:
        count = int(tok)
    except ValueError:
        raise lines.error(
            f"CHANNELS of joint {joint.name!r}: expected a channel count, found {tok!r}", tok_line
        ) from None
    if not 0 <= count <= _MAX_CHANNELS:
        raise lines.error(
            f"CHANNELS of joint {joint.name!r}: expected a count from 0 to {_MAX_CHANNELS}, found {count}", tok_line
        )
    names: list[str] = []
    for _ in range(count):
        tok, tok_line = lines.next(f"{count} channel names for joint {joint.name!r}")
        low = tok.lower()
        if low not in _POSITION_CHANNELS and low not in _ROTATION_CHANNELS:
            raise lines.error(
                f"unknown channel {tok!r} on joint {joint.name!r}; expected Xposition, Yposition, Zposition, "
                "Xrotation, Yrotation or Zrotation",
                tok_line,
            )
        if low in names:
            raise lines.error(f"channel {tok!r} listed twice on joint {joint.name!r}", tok_line)
        names.append(low)
    joint.channels = names
    joint.has_channels = True


def _parse_hierarchy(lines: _Lines) -> list[_Joint]:
    tok, line = lines.next("HIERARCHY")
    if tok.upper() != "HIERARCHY":
        # The token is not quoted: a file that is not BVH at all may be anything, and none of it is shown.
        raise lines.error("expected HIERARCHY at the start of the file", line,
                          hint="is this a BVH file?")
    lines.rest_of_line()
    joints: list[_Joint] = []
    seen: dict[str, int] = {}
    while True:
        tok, line = lines.next("ROOT or MOTION")
        upper = tok.upper()
        if upper == "MOTION":
            if not joints:
                raise lines.error("MOTION before any ROOT; the hierarchy is empty", line)
            rest = lines.rest_of_line()
            if rest:
                raise lines.error(f"unexpected {' '.join(rest)!r} after MOTION", line)
            return joints
        if upper != "ROOT":
            raise lines.error(f"expected ROOT or MOTION, found {tok!r}", line)
        _parse_root(lines, joints, seen, line)


def _parse_root(lines: _Lines, joints: list[_Joint], seen: dict[str, int], line: int) -> None:
    """Parse one ROOT block iteratively (no recursion: nesting depth is attacker-controlled)."""
    name, brace = _joint_name(lines, "ROOT", line)
    stack: list[tuple[int, bool]] = []  # (joint index, inside its End Site block)

    def open_joint(name: str, parent: int, line: int, brace: list[str]) -> None:
        if name in seen:
            raise lines.error(f"joint name {name!r} appears twice (first on line {seen[name]})", line)
        seen[name] = line
        if len(joints) >= MAX_JOINTS:
            raise lines.error(f"the hierarchy declares more than {MAX_JOINTS} joints", line)
        _open_brace(lines, brace, f"joint {name!r}")
        joints.append(_Joint(name=name, parent=parent, line=line))
        stack.append((len(joints) - 1, False))

    open_joint(name, -1, line, brace)
    while stack:
        index, in_end_site = stack[-1]
        joint = joints[index]
        if in_end_site:
            tok, line = lines.next(f"OFFSET in the End Site of joint {joint.name!r}")
            if tok.upper() != "OFFSET":
                raise lines.error(f"expected OFFSET in the End Site of joint {joint.name!r}, found {tok!r}", line)
            joint.end_site = _read_offset(lines, f"the End Site of joint {joint.name!r}")
            tok, line = lines.next(f"'}}' to close the End Site of joint {joint.name!r}")
            if tok != "}":
                raise lines.error(f"expected '}}' to close the End Site of joint {joint.name!r}, found {tok!r}", line)
            stack.pop()
            continue
        tok, line = lines.next(f"'}}' to close joint {joint.name!r}")
        upper = tok.upper()
        if upper == "OFFSET":
            if joint.offset is not None:
                raise lines.error(f"joint {joint.name!r} has a second OFFSET", line)
            joint.offset = _read_offset(lines, f"joint {joint.name!r}")
        elif upper == "CHANNELS":
            if joint.has_channels:
                raise lines.error(f"joint {joint.name!r} has a second CHANNELS line", line)
            _read_channels(lines, joint, line)
        elif upper == "JOINT":
            if joint.offset is None:
                raise lines.error(f"joint {joint.name!r} has no OFFSET before its first child", line)
            child, brace = _joint_name(lines, "JOINT", line)
            open_joint(child, index, line, brace)
        elif upper == "END":
            site, site_line = lines.next("'Site' after 'End'")
            if site.upper() != "SITE":
                raise lines.error(f"expected 'End Site', found 'End {site}'", site_line)
            if joint.end_site is not None:
                raise lines.error(f"joint {joint.name!r} has a second End Site", line)
            _open_brace(lines, lines.rest_of_line(), f"the End Site of joint {joint.name!r}")
            stack.append((index, True))
        elif tok == "}":
            if joint.offset is None:
                raise lines.error(f"joint {joint.name!r} has no OFFSET", line, hint="add 'OFFSET x y z' to the joint")
            stack.pop()
        else:
            raise lines.error(
                f"unexpected {tok!r} in joint {joint.name!r}; expected OFFSET, CHANNELS, JOINT, End Site or '}}'"
                + (" (the hierarchy is missing a closing brace?)" if upper == "MOTION" else ""),
                line,
            )


def _parse_motion_header(lines: _Lines) -> tuple[int, int, float, str, int]:
    text = lines.next_nonblank_line("'Frames: <count>' after MOTION")
    m = _FRAMES_RE.match(text)
    if m is None:
        raise lines.error(f"expected 'Frames: <count>' after MOTION, found {text[:40]!r}")
    frames_line = lines.lineno
    if m.group(2):
        raise lines.error(f"unexpected {m.group(2)[:40]!r} after the frame count")
    try:
        header_frames = int(m.group(1))
    except ValueError:
        raise lines.error(f"expected a whole number of frames after 'Frames:', found {m.group(1)!r}") from None
    if header_frames < 0:
        raise lines.error(f"'Frames:' must not be negative, found {header_frames}")
    text = lines.next_nonblank_line("'Frame Time: <seconds>' after 'Frames:'")
    m = _FRAME_TIME_RE.match(text)
    if m is None:
        raise lines.error(f"expected 'Frame Time: <seconds>' after 'Frames:', found {text[:40]!r}")
    if m.group(2):
        raise lines.error(f"unexpected {m.group(2)[:40]!r} after the frame time")
    token = m.group(1)
    try:
        frame_time = float(token)
    except ValueError:
        raise lines.error(f"expected the frame time in seconds after 'Frame Time:', found {token!r}") from None
    if not (math.isfinite(frame_time) and frame_time > 0.0 and math.isfinite(1.0 / frame_time)):
        raise lines.error(f"'Frame Time:' must be a positive number of seconds, found {token[:40]!r}",
                          hint="e.g. 'Frame Time: 0.0333333' for 30 fps")
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise lines.error(f"'Frame Time:' {token[:40]} s is out of range ({MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s)",
                          hint="e.g. 'Frame Time: 0.0333333' for 30 fps")
    return header_frames, frames_line, frame_time, token, lines.lineno


def _parse_header(buf: bytes, path: str | None) -> _Header:
    lines = _Lines(buf, path)
    joints = _parse_hierarchy(lines)
    header_frames, frames_line, frame_time, token, ft_line = _parse_motion_header(lines)
    return _Header(
        joints=joints,
        header_frames=header_frames,
        frames_line=frames_line,
        frame_time=frame_time,
        frame_time_token=token,
        frame_time_line=ft_line,
        data_start=min(lines.pos, len(buf)),
        data_line=ft_line + 1,
    )


def _locate_bad_token(seg: bytes, header: _Header, path: str | None) -> BvhError:
    """Exact slow pass: the first token Python cannot read as a number, with its line."""
    for i, raw_line in enumerate(seg.split(b"\n")):
        for tok in raw_line.split():
            try:
                if b"\x00" in tok:
                    raise ValueError(tok)
                float(tok)
            except ValueError:
                shown = tok.decode("utf-8", errors="replace")[:40]
                return BvhError(
                    f"motion data: expected a number, found {shown!r}", path=path, line=header.data_line + i,
                    hint="every frame line holds one number per channel",
                )
    return BvhError("motion data could not be read as numbers", path=path, line=header.data_line)


def _split_lines(seg: bytes) -> tuple[list[list[bytes]], npt.NDArray[np.int64]]:
    """Tokens of every line of `seg` and their counts (a trailing CR of CRLF is just whitespace)."""
    rows = [line.split() for line in seg.split(b"\n")]
    return rows, np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))


def _fast_values(seg: bytes, num_channels: int) -> npt.NDArray[np.float64] | None:
    """The (F, C) values via numpy's C text reader, or None whenever anything looks off.

    loadtxt accepts a subset of what Python's float does (no underscores, ASCII only), so a None here
    only means "let the exact pass decide"; it never accepts what the exact pass would reject.
    """
    if b"\x00" in seg:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": the exact pass reports it
            values = np.loadtxt(seg.decode("latin-1").split("\n"), dtype=np.float64, comments=None, ndmin=2)
    except (ValueError, TypeError, OverflowError):
        return None
    if values.ndim != 2 or values.shape[0] == 0 or values.shape[1] != num_channels:
        return None
    if not np.isfinite(values).all():
        return None
    return values


def _exact_values(seg: bytes, header: _Header, num_channels: int, path: str | None) -> npt.NDArray[np.float64]:
    """The (F, C) values by splitting every line in Python; raises the located BvhError if malformed."""
    rows, counts = _split_lines(seg)
    nonblank = counts > 0
    bad = nonblank & (counts != num_channels)
    if bad.any() and seg.count(b"\r") != seg.count(b"\r\n"):
        # Lone CR line breaks (rare, so only normalised when a line looks wrong).
        seg = seg.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
        rows, counts = _split_lines(seg)
        nonblank = counts > 0
        bad = nonblank & (counts != num_channels)
    if bad.any():
        k = int(np.argmax(bad))
        frame = int(np.count_nonzero(nonblank[:k]))
        raise BvhError(
            f"motion frame {frame} has {int(counts[k])} values; expected {num_channels} (one per channel)",
            path=path, line=header.data_line + k,
            hint="the file may be truncated or a frame line was split or joined",
        )
    frames = [row for row in rows if row]
    num_frames = len(frames)
    if num_frames == 0:
        raise BvhError("the MOTION block has no frames", path=path, line=header.data_line,
                       hint=f"expected {num_channels} numbers per frame line after 'Frame Time:'")
    try:
        values = np.array(frames, dtype=np.float64).reshape(num_frames, num_channels)
    except ValueError:
        raise _locate_bad_token(seg, header, path) from None
    if b"\x00" in seg:  # numpy drops trailing NULs of byte strings; Python's float (the exact pass) does not
        raise _locate_bad_token(seg, header, path)
    finite = np.isfinite(values)
    if not finite.all():
        frame, channel = np.unravel_index(int(np.argmin(finite)), values.shape)
        k = int(np.flatnonzero(nonblank)[frame])
        shown = frames[frame][channel].decode("ascii", errors="replace")
        raise BvhError(f"motion data: expected a finite number, found {shown!r}", path=path,
                       line=header.data_line + k)
    return values


def _parse_motion(buf: bytes, header: _Header, path: str | None) -> npt.NDArray[np.float64]:
    """The (F, C) channel values; F counts the non-blank data lines, whatever the header says."""
    num_channels = sum(len(j.channels) for j in header.joints)
    if num_channels == 0:
        raise BvhError("the hierarchy declares no channels, so there is no motion to read", path=path,
                       line=header.joints[0].line, hint="give the joints CHANNELS lines")
    seg = buf[header.data_start :]
    values = _fast_values(seg, num_channels)
    if values is None:
        values = _exact_values(seg, header, num_channels, path)
    big = np.abs(values) > MAX_ABS_VALUE
    if big.any():
        frame, channel = np.unravel_index(int(np.argmax(big)), values.shape)
        nonblank = [i for i, line in enumerate(seg.split(b"\n")) if line.split()]
        raise BvhError(f"motion data: {values[frame, channel]:g} is out of range (at most {MAX_ABS_VALUE:g} in "
                       "magnitude)", path=path, line=header.data_line + nonblank[frame])
    num_frames = values.shape[0]
    if header.header_frames != num_frames:
        warnings.warn(
            f"{path or '<bvh>'}: header says 'Frames: {header.header_frames}' but the MOTION block has "
            f"{num_frames} frame lines; using the {num_frames} frames of data",
            BvhWarning,
            stacklevel=4,
        )
    return values


def detect_units(offsets: npt.ArrayLike, parents: npt.ArrayLike, end_sites: dict[int, tuple] | None = None) -> str:
    """Guess the length unit of a skeleton from its rest pose: "m", "cmu" or "cm".

    The rule: place every joint and End Site by its OFFSETs (rotations ignored, the roots' own
    offsets dropped since they often hold a world start position) and take the largest side of the
    bounding box, i.e. the figure's height or arm span. Below `AUTO_METRES_BELOW` it is metres, from
    `AUTO_CENTIMETRES_FROM` on centimetres, in between CMU units (0.056444 m). An all-zero skeleton is
    taken as centimetres, the most common BVH unit.
    """
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    rest = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        rest[j] = 0.0 if p < 0 else rest[p] + offsets[j]
    points = [rest]
    if end_sites:
        sites = [rest[j] + np.asarray(o, dtype=np.float64) for j, o in end_sites.items()]
        points.append(np.array(sites).reshape(-1, 3))
    pts = np.concatenate(points, axis=0)
    extent = float(np.max(pts.max(axis=0) - pts.min(axis=0))) if pts.size else 0.0
    if extent == 0.0:
        return "cm"
    if extent < AUTO_METRES_BELOW:
        return "m"
    if extent < AUTO_CENTIMETRES_FROM:
        return "cmu"
    return "cm"


def unit_scale(units: str | float, joints_offsets: npt.ArrayLike, parents: npt.ArrayLike,
               end_sites: dict[int, tuple] | None = None, path: str | None = None) -> float:
    """Metres per file unit for a `units` argument ("auto", a UNIT_SCALES name or a positive float)."""
    if isinstance(units, str):
        key = units.lower()
        if key == "auto":
            key = detect_units(joints_offsets, parents, end_sites)
        if key not in UNIT_SCALES:
            raise BvhError(f"unknown units {units!r}", path=path,
                           hint=f"use 'auto', {', '.join(repr(k) for k in UNIT_SCALES)} or metres per unit as a number")
        return UNIT_SCALES[key]
    try:
        scale = float(units)
    except (TypeError, ValueError):
        raise BvhError(f"units must be a name or a number, got {units!r}", path=path) from None
    if not (math.isfinite(scale) and 0.0 < scale <= MAX_UNIT_SCALE):
        raise BvhError(f"units scale must be a positive number of metres per unit (at most {MAX_UNIT_SCALE:g}), "
                       f"got {units!r}", path=path)
    return scale


def translation_is_delta(values: npt.ArrayLike, offset: npt.ArrayLike, up: int | None = None) -> bool:
    """Whether a joint's translation channels are deltas from its OFFSET rather than replacing it.

    values: (F, K) channel values; offset: (K,) the OFFSET components those channels drive; up: the
    column of `values` that drives the file's up axis, if any. Most exporters write absolute
    translations (LaFAN1, Bandai: the OFFSET holds a start or rest position, or zero); Character
    Creator / iClone writes deltas from an OFFSET holding the rest hips height. The horizontal part
    of a travelling joint's OFFSET is arbitrary (Bandai's Hips OFFSET sits 4.5 m from the take), its
    height is not. So when the OFFSET has a height, the channels are deltas iff their median height
    is nearer zero than the OFFSET height. Otherwise every driven axis votes, weighted by 1 / variance
    (steady axes decide): deltas iff `sum_k o_k (2 median_k - o_k) / var_k < 0`. A zero OFFSET (both
    readings agree) and ties read as absolute.
    """
    values = np.asarray(values, dtype=np.float64)
    offset = np.asarray(offset, dtype=np.float64)
    if not offset.any() or values.shape[0] == 0:
        return False
    median = np.median(values, axis=0)
    if up is not None and offset[up] != 0.0:
        return float(offset[up] * (2.0 * median[up] - offset[up])) < 0.0
    # The floor keeps constant channels (variance 0) finite and decisive, in proportion to the offset.
    floor = (1e-6 * float(np.max(np.abs(offset)))) ** 2
    weight = 1.0 / (values.var(axis=0) + floor)
    return float(np.sum(weight * offset * (2.0 * median - offset))) < 0.0


def snapped_fps(frame_time: float, token: str) -> float:
    """1 / frame_time, or the integer frame rate whose frame time the token's digits round to.

    Files write e.g. `0.033333` or `.0083333`; taking the reciprocal would give 30.0003 or 120.0005 fps.
    When `1 / round(fps)` matches the written value to within half a unit of its last digit, the
    integer rate is what the file meant.
    """
    fps = 1.0 / frame_time
    rate = round(fps)
    if rate < 1:
        return fps
    try:
        exponent = Decimal(token).as_tuple().exponent
    except InvalidOperation:
        return fps
    if not isinstance(exponent, int):
        return fps
    try:
        half_unit = 0.5 * 10.0**exponent
    except OverflowError:
        return fps
    if abs(1.0 / rate - frame_time) <= half_unit + 4.0 * np.finfo(np.float64).eps * frame_time:
        return float(rate)
    return fps


# Hamilton product terms: component r of a * b is the signed sum of a[i] * b[j] over (i, j, sign).
_MUL_TERMS = (
    ((0, 0, 1.0), (1, 1, -1.0), (2, 2, -1.0), (3, 3, -1.0)),
    ((0, 1, 1.0), (1, 0, 1.0), (2, 3, 1.0), (3, 2, -1.0)),
    ((0, 2, 1.0), (1, 3, -1.0), (2, 0, 1.0), (3, 1, 1.0)),
    ((0, 3, 1.0), (1, 2, 1.0), (2, 1, -1.0), (3, 0, 1.0)),
)


def _sparse_mul(a: list, b: list) -> list:
    """Hamilton product of quaternions held as 4 component arrays, None standing for zero."""
    out: list = []
    for terms in _MUL_TERMS:
        acc = None
        for i, j, sign in terms:
            if a[i] is None or b[j] is None:
                continue
            term = a[i] * b[j]
            if acc is None:
                acc = term if sign > 0 else -term
            elif sign > 0:
                acc += term
            else:
                acc -= term
        out.append(acc)
    return out


def _rotations_from_channels(angles: npt.NDArray[np.float64], axes: str) -> npt.NDArray[np.float64]:
    """Quaternions (..., 4) from angles in radians (..., K) about `axes` (K letters, composed in order).

    Same result as `quat.from_euler` (R(axes[0]) * R(axes[1]) * ...), but multiplies only the non-zero
    components of the single-axis factors: the MOTION block's bulk of the load time otherwise.
    """
    half = 0.5 * angles
    cos, sin = np.cos(half), np.sin(half)
    q: list = [None, None, None, None]
    for i, axis in enumerate(axes):
        factor: list = [cos[..., i], None, None, None]
        factor[1 + "xyz".index(axis)] = sin[..., i]
        q = factor if i == 0 else _sparse_mul(q, factor)
    out = np.zeros(angles.shape[:-1] + (4,), dtype=np.float64)
    for c, component in enumerate(q):
        if component is not None:
            out[..., c] = component
    return out


# Rotation taking a Z-up file's axes to Y up: -90 degrees about X maps +Z to +Y and -Y to +Z.
_Z_UP_TO_Y_UP = np.array([math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0])


def _build_clip(header: _Header, values: npt.NDArray[np.float64], *, units: str | float, z_up: bool,
                snap_fps: bool, path: str | None, name: str) -> Clip:
    joints = header.joints
    num_frames = values.shape[0]
    num_joints = len(joints)
    parents = np.array([j.parent for j in joints], dtype=np.int64)
    offsets = np.array([j.offset for j in joints], dtype=np.float64).reshape(num_joints, 3)
    end_sites = {i: j.end_site for i, j in enumerate(joints) if j.end_site is not None}
    scale = unit_scale(units, offsets, parents, end_sites, path)
    up_axis = 2 if z_up else 1

    local_positions = np.broadcast_to(offsets, (num_frames, num_joints, 3)).copy()
    local_rotations = np.empty((num_frames, num_joints, 4), dtype=np.float64)
    local_rotations[...] = quat.identity()
    by_axes: dict[str, tuple[list[int], list[list[int]]]] = {}
    column = 0
    for index, joint in enumerate(joints):
        pos_cols: list[int] = []
        pos_axes: list[int] = []
        rot_cols: list[int] = []
        rot_axes = ""
        for ch in joint.channels:
            if ch in _POSITION_CHANNELS:
                pos_cols.append(column)
                pos_axes.append(_POSITION_CHANNELS[ch])
            else:
                rot_cols.append(column)
                rot_axes += _ROTATION_CHANNELS[ch]
            column += 1
        if pos_cols:
            v = values[:, pos_cols]
            o = offsets[index, pos_axes]
            up = pos_axes.index(up_axis) if up_axis in pos_axes else None
            local_positions[:, index, pos_axes] = v + o if translation_is_delta(v, o, up) else v
        if rot_cols:
            group = by_axes.setdefault(rot_axes, ([], []))
            group[0].append(index)
            group[1].append(rot_cols)
    # One Euler conversion per distinct channel order, over all frames and joints at once.
    for axes, (indices, cols) in by_axes.items():
        angles = np.deg2rad(values[:, np.array(cols)])
        local_rotations[:, indices] = _rotations_from_channels(angles, axes)

    local_positions *= scale
    offsets = offsets * scale
    end_sites_m = {i: (o[0] * scale, o[1] * scale, o[2] * scale) for i, o in end_sites.items()}
    if z_up:
        roots = np.flatnonzero(parents < 0)
        local_rotations[:, roots] = quat.mul(_Z_UP_TO_Y_UP, local_rotations[:, roots])
        local_positions[:, roots] = quat.rotate(_Z_UP_TO_Y_UP, local_positions[:, roots])
        offsets[roots] = quat.rotate(_Z_UP_TO_Y_UP, offsets[roots])

    fps = snapped_fps(header.frame_time, header.frame_time_token) if snap_fps else 1.0 / header.frame_time
    skeleton = Skeleton(names=tuple(j.name for j in joints), parents=parents, offsets=offsets,
                        end_sites=end_sites_m)
    return Clip(skeleton=skeleton, fps=fps, local_rotations=local_rotations, local_positions=local_positions,
                name=name, source_path=path)


def parse_bvh(data: bytes | str, *, path: str | None = None, name: str = "", units: str | float = "auto",
              z_up: bool = False, snap_fps: bool = True) -> Clip:
    """Parse BVH text (bytes or str) into a Clip; `path` only labels errors and `Clip.source_path`."""
    buf = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    if buf.startswith(b"\xef\xbb\xbf"):
        buf = buf[3:]
    if not buf or buf.isspace():
        raise BvhError("the file is empty; expected a BVH HIERARCHY", path=path, line=1)
    header = _parse_header(buf, path)
    values = _parse_motion(buf, header, path)
    return _build_clip(header, values, units=units, z_up=z_up, snap_fps=snap_fps, path=path, name=name)


def read_regular_file(path: str) -> bytes:
    """The bytes of a regular file of at most MAX_FILE_BYTES; BvhError for a missing file, a folder, a device
    or FIFO (opened without blocking), or one too big."""
    try:
        return read_regular(path, MAX_FILE_BYTES)
    except FileNotFoundError:
        raise BvhError("no such file", path=path, hint="check the path (relative paths start at the "
                       "current directory)") from None
    except (IsADirectoryError, NotRegularFile) as exc:
        if isinstance(exc, IsADirectoryError) or exc.kind == "a folder":
            raise BvhError("is a directory, not a BVH file", path=path) from None
        raise BvhError(f"is {exc.kind}, not a BVH file", path=path) from None
    except FileTooBig as exc:
        raise BvhError(f"the file is {exc.size} bytes, over the limit of {exc.limit}", path=path) from None
    except (OSError, ValueError) as exc:
        raise BvhError(f"cannot read the file: {getattr(exc, 'strerror', None) or 'unreadable path'}",
                       path=path) from None


def load_bvh(path: str | Path, *, units: str | float = "auto", z_up: bool = False, snap_fps: bool = True) -> Clip:
    """Read a BVH file into a Clip in metres, Y up, quaternions (w, x, y, z).

    units: "auto" (guess from the rest pose, see `detect_units`), "cm", "m", "mm", "cmu" (0.056444 m)
    or metres per file unit as a number. z_up: the file is Z up (-Y forward); rotate it to Y up
    (+Z forward). snap_fps: read a frame time like 0.033333 as exactly 30 fps (see `snapped_fps`).
    Translation channels replace a joint's OFFSET (or add to it where the file writes deltas, see
    `translation_is_delta`); joints without them repeat the OFFSET. A header frame count that differs
    from the data lines warns (BvhWarning) and the data wins. Malformed input raises BvhError with
    `.path` and `.line`.
    """
    path_str = str(path)
    raw = read_regular_file(path_str)
    return parse_bvh(raw, path=path_str, name=Path(path).stem, units=units, z_up=z_up, snap_fps=snap_fps)
