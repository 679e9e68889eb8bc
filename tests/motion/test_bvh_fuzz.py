"""Corrupted BVH files (seeded random mutations and hypothesis) raise BvhError or load; nothing else.

Thousands of variants of real and synthetic files: truncation, flipped/inserted/deleted characters
and tokens, duplicated or dropped lines, numbers swapped for junk, absurd counts. Every variant must
either raise BvhError (with a line number when the problem is inside the file) or load into a sane
Clip; any other exception or a hang (guarded by an alarm) fails the test with the reproducing seed.
"""

from __future__ import annotations

import contextlib
import random
import signal
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.core.errors import BvhError
from engine.motion.bvh import parse_bvh

SYNTHETIC = (
    "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
    "\tJOINT Spine\n\t{\n\t\tOFFSET 0 40 0\n\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "\t\tJOINT Head\n\t\t{\n\t\t\tOFFSET 0 50 0\n\t\t\tCHANNELS 2 Yrotation Xrotation\n"
    "\t\t\tEnd Site\n\t\t\t{\n\t\t\t\tOFFSET 0 20 0\n\t\t\t}\n\t\t}\n\t}\n"
    "\tJOINT LeftLeg\n\t{\n\t\tOFFSET 10 -90 0\n\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n\t}\n}\n"
    "MOTION\nFrames: 4\nFrame Time: 0.0333333\n"
    + "".join(f"{i} 90 {2 * i} 0 0 {i} 0 40 0 {i} 0 0 5 5 1 2 3\n" for i in range(4))
).encode()

JUNK_TOKENS = [b"{", b"}", b"JOINT", b"ROOT", b"End", b"Site", b"OFFSET", b"CHANNELS", b"MOTION", b"Frames:",
               b"Frame", b"Time:", b"nan", b"-inf", b"1e999", b"-", b".", b"x", b"CHANNELS 6", b"CHANNELS 99999999",
               b"Frames: 99999999999999999999", b"\x00", b"\xff\xfe", b"\r", b"\n", b"\t", b"Xrotation", b"0",
               b"1e-320", b"5e-324", b"1e308", b"-1e308", b"12345678901234567890", "\u00e9".encode(), b"\x0b",
               b"\x0c", b"1_0", b"#", b"\""]


@contextlib.contextmanager
def alarm(seconds: int, what: str):
    """Fail (rather than hang forever) if the block runs longer than `seconds`."""

    def on_alarm(signum, frame):
        raise TimeoutError(f"BVH parse did not finish within {seconds} s: {what}")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def mutate(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """One random corruption of `data` and a description of it."""
    kind = rng.randrange(10)
    n = len(data)
    pos = rng.randrange(n + 1)
    if kind == 9:
        # Digit for digit: usually still a valid file, so the loaded branch is exercised too.
        digits = [i for i in range(max(0, pos - 200), min(n, pos + 200)) if 48 <= data[i] <= 57]
        if digits:
            i = rng.choice(digits)
            digit = bytes([48 + rng.randrange(10)])
            return data[:i] + digit + data[i + 1 :], f"digit {i} -> {digit!r}"
    if kind == 0:
        return data[:pos], f"truncate at {pos}"
    if kind == 1 and n:
        pos = min(pos, n - 1)
        byte = bytes([rng.randrange(256)])
        return data[:pos] + byte + data[pos + 1 :], f"flip byte {pos} to {byte!r}"
    if kind == 2:
        token = rng.choice(JUNK_TOKENS)
        return data[:pos] + token + data[pos:], f"insert {token!r} at {pos}"
    if kind == 3:
        end = min(n, pos + rng.randrange(1, 40))
        return data[:pos] + data[end:], f"delete bytes {pos}:{end}"
    lines = data.split(b"\n")
    i = rng.randrange(len(lines))
    if kind == 4:
        return b"\n".join(lines[: i + 1] + lines[i:]), f"duplicate line {i + 1}"
    if kind == 5:
        return b"\n".join(lines[:i] + lines[i + 1 :]), f"drop line {i + 1}"
    tokens = lines[i].split()
    if not tokens:
        return data[:pos] + b" " + data[pos:], f"insert space at {pos}"
    k = rng.randrange(len(tokens))
    if kind == 6:
        junk = rng.choice(JUNK_TOKENS)
        tokens[k] = junk
        what = f"line {i + 1} token {k} -> {junk!r}"
    elif kind == 7:
        del tokens[k]
        what = f"line {i + 1} drop token {k}"
    else:
        tokens.insert(k, tokens[k])
        what = f"line {i + 1} duplicate token {k}"
    lines[i] = b" ".join(tokens)
    return b"\n".join(lines), what


def check_variant(data: bytes, what: str) -> bool:
    """True when it loaded, False for a BvhError; anything else propagates with `what` attached."""
    try:
        with alarm(20, what), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            clip = parse_bvh(data, path="fuzz.bvh")
    except BvhError as exc:
        assert exc.path == "fuzz.bvh", what
        assert exc.line is None or exc.line >= 1, what
        assert str(exc), what
        return False
    except Exception as exc:  # noqa: BLE001 - the point of the test
        raise AssertionError(f"{type(exc).__name__}: {exc}  <- {what}") from exc
    f, j = clip.num_frames, clip.skeleton.num_joints
    assert f >= 1 and j >= 1, what
    assert clip.local_rotations.shape == (f, j, 4) and clip.local_positions.shape == (f, j, 3), what
    assert np.isfinite(clip.local_rotations).all(), what
    assert np.allclose(np.linalg.norm(clip.local_rotations, axis=-1), 1.0), what
    assert clip.fps > 0, what
    return True


def run_mutations(base: bytes, count: int, seed: int, max_steps: int = 3) -> tuple[int, int]:
    rng = random.Random(seed)
    loaded = failed = 0
    for variant in range(count):
        data, steps = base, []
        for _ in range(rng.randint(1, max_steps)):
            data, what = mutate(data, rng)
            steps.append(what)
        ok = check_variant(data, f"seed {seed} variant {variant}: {'; '.join(steps)}")
        loaded += ok
        failed += not ok
    return loaded, failed


def small_real(path, frames: int = 12) -> bytes:
    """The header and the first `frames` motion lines of a real file (keeps each variant fast)."""
    raw = path.read_bytes()
    head_end = raw.index(b"Frame Time")
    lines = raw[head_end:].split(b"\n")
    return raw[:head_end] + b"\n".join(lines[: frames + 1]) + b"\n"


def test_synthetic_mutations():
    loaded, failed = run_mutations(SYNTHETIC, 2500, seed=1)
    # Both outcomes must really occur, or the mutations are not exercising the reader.
    assert loaded > 100 and failed > 1000  # (175 and 2325 with this seed)


@pytest.mark.slow
def test_real_file_mutations(mocap_dir):
    firsts = {}
    for path in sorted(mocap_dir.rglob("*.bvh")):
        firsts.setdefault(path.parent, path)
    assert len(firsts) >= 7
    total_loaded = total_failed = 0
    for index, path in enumerate(firsts.values()):
        loaded, failed = run_mutations(small_real(path), 300, seed=100 + index)
        total_loaded += loaded
        total_failed += failed
        # A few corruptions of the full-size file as well (mutations deep inside megabytes of motion).
        loaded, failed = run_mutations(path.read_bytes(), 6, seed=200 + index, max_steps=2)
        total_loaded += loaded
        total_failed += failed
    assert total_loaded > 100 and total_failed > 1000  # (149 and 1993 with these seeds)


def test_absurd_counts_do_not_allocate():
    text = SYNTHETIC.replace(b"Frames: 4", b"Frames: " + b"9" * 40)
    with pytest.warns(UserWarning, match="4 frame lines"):
        assert parse_bvh(text).num_frames == 4
    with pytest.raises(BvhError, match="whole number"):
        parse_bvh(SYNTHETIC.replace(b"Frames: 4", b"Frames: " + b"9" * 5000))
    with pytest.raises(BvhError, match="from 0 to 6"):
        parse_bvh(SYNTHETIC.replace(b"CHANNELS 2", b"CHANNELS 999999999999"))


def test_deep_nesting_does_not_recurse():
    depth = 5000
    parts = [b"HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n"]
    parts += [b"JOINT J%d\n{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n" % i for i in range(1, depth)]
    parts += [b"}\n" * depth, b"MOTION\nFrames: 1\nFrame Time: 0.1\n", b"0 " * depth + b"\n"]
    clip = parse_bvh(b"".join(parts), units="cm")
    assert clip.skeleton.num_joints == depth
    with pytest.raises(BvhError, match="end of file"):
        parse_bvh(b"".join(parts[:-3]), units="cm")


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    edits=st.lists(
        st.tuples(st.floats(0.0, 1.0), st.integers(0, 40), st.binary(max_size=6)),
        min_size=1, max_size=4,
    )
)
def test_hypothesis_byte_edits(edits):
    data = SYNTHETIC
    for where, cut, insert in edits:
        pos = int(where * len(data))
        data = data[:pos] + insert + data[pos + cut :]
    check_variant(data, f"edits {edits!r}")


@settings(max_examples=200, deadline=None)
@given(line=st.integers(0, 40), replacement=st.text(max_size=30))
def test_hypothesis_line_replacement(line, replacement):
    lines = SYNTHETIC.decode().split("\n")
    lines[line % len(lines)] = replacement
    check_variant("\n".join(lines).encode("utf-8", errors="surrogatepass"), f"line {line} -> {replacement!r}")


NUMBERISH = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.text(alphabet="0123456789.eE+-_xnaif", max_size=12),
)


@settings(max_examples=300, deadline=None)
@given(frames=NUMBERISH, frame_time=NUMBERISH, offset=NUMBERISH, value=NUMBERISH)
def test_hypothesis_header_and_value_fields(frames, frame_time, offset, value):
    text = (SYNTHETIC.replace(b"Frames: 4", b"Frames: " + frames.encode())
            .replace(b"Frame Time: 0.0333333", b"Frame Time: " + frame_time.encode())
            .replace(b"OFFSET 0 40 0", b"OFFSET 0 " + offset.encode() + b" 0")
            .replace(b"\n2 90 4 ", b"\n2 " + value.encode() + b" 4 "))
    check_variant(text, f"frames={frames!r} frame_time={frame_time!r} offset={offset!r} value={value!r}")
