"""BVH reader/writer on small synthetic files: layouts, orders, units, Z-up, warnings, every error case."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.core import quat
from engine.core.errors import BvhError
from engine.motion.bvh import BvhWarning, detect_units, format_bvh, load_bvh, parse_bvh, save_bvh
from engine.motion.bvh_read import snapped_fps, translation_is_delta
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton

# A three-joint human-sized chain in cm: Hips (6 channels), Spine (3), Head (3) with an End Site.
HEADER = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 40 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT Head
    {
      OFFSET 0 50 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 20 0
      }
    }
  }
  JOINT LeftLeg
  {
    OFFSET 10 -90 0
    CHANNELS 3 Zrotation Yrotation Xrotation
  }
}
MOTION
"""
# HEADER occupies lines 1..26 (MOTION), "Frames:" is line 27, "Frame Time:" line 28, data from line 29.
DATA_LINE = 29
FRAMES = [
    "1 90 2 0 0 10 0 0 0 0 0 0 0 0 0",
    "2 91 3 90 0 0 0 20 0 0 0 30 0 0 0",
    "3 92 4 45 0 0 0 0 0 5 5 5 0 0 0",
]


def bvh_text(frames=FRAMES, count=None, frame_time="0.0333333", header=HEADER) -> str:
    count = len(frames) if count is None else count
    return header + f"Frames: {count}\nFrame Time: {frame_time}\n" + "\n".join(frames) + "\n"


def write(tmp_path, text, name="take.bvh", mode="w"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, newline="")
    return path


def rotation_error(a, b):
    """Largest rotation angle (radians, accurate near zero) between quaternion arrays a and b."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    chord = np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    return float(np.max(4.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))))


# ---------------------------------------------------------------------------------------------- reading


def test_reads_basic_file_in_metres(tmp_path):
    clip = load_bvh(write(tmp_path, bvh_text()))
    assert clip.skeleton.names == ("Hips", "Spine", "Head", "LeftLeg")
    assert clip.skeleton.parents.tolist() == [-1, 0, 1, 0]
    assert clip.num_frames == 3
    assert clip.fps == 30.0
    assert clip.name == "take" and clip.source_path == str(tmp_path / "take.bvh")
    assert np.allclose(clip.local_positions[:, 0], [[0.01, 0.90, 0.02], [0.02, 0.91, 0.03], [0.03, 0.92, 0.04]])
    # Joints without translation channels repeat their offset (in metres).
    assert np.allclose(clip.local_positions[:, 1], [0.0, 0.40, 0.0])
    assert np.allclose(clip.skeleton.offsets[3], [0.10, -0.90, 0.0])
    assert clip.skeleton.end_sites == {2: pytest.approx((0.0, 0.20, 0.0))}
    # Frame 1: Hips Xrotation 10 degrees (channel order Z Y X).
    expected = quat.from_euler(np.deg2rad([0.0, 0.0, 10.0]), "zyx")
    assert rotation_error(clip.local_rotations[0, 0], expected) < 1e-12
    # Frame 2: Hips Zrotation 90 carries the Spine offset around.
    g_rot, g_pos = clip.global_transforms()
    assert np.allclose(g_pos[0, 0], [0.01, 0.90, 0.02])
    hips = quat.from_euler(np.deg2rad([90.0, 0.0, 0.0]), "zyx")
    assert np.allclose(g_pos[1, 1], quat.rotate(hips, [0.0, 0.40, 0.0]) + [0.02, 0.91, 0.03])


def test_line_endings_crlf_lf_cr_and_mixed_read_identically(tmp_path):
    text = bvh_text()
    lines = text.split("\n")
    mixed = "".join(line + ("\r\n" if i % 3 == 0 else "\n" if i % 3 == 1 else "\r") for i, line in enumerate(lines))
    variants = {
        "lf": text,
        "crlf": text.replace("\n", "\r\n"),
        "cr": text.replace("\n", "\r"),
        "mixed": mixed,
        "tabs": text.replace("  ", "\t").replace(" ", " \t "),
    }
    clips = {k: load_bvh(write(tmp_path, v, f"{k}.bvh")) for k, v in variants.items()}
    for clip in clips.values():
        assert clip.num_frames == 3
        assert np.array_equal(clip.local_positions, clips["lf"].local_positions)
        assert np.array_equal(clip.local_rotations, clips["lf"].local_rotations)


def test_errors_in_crlf_files_report_the_true_line(tmp_path):
    frames = list(FRAMES)
    frames[1] = frames[1] + " 7"
    with pytest.raises(BvhError) as info:
        load_bvh(write(tmp_path, bvh_text(frames).replace("\n", "\r\n")))
    assert info.value.line == DATA_LINE + 1


def test_six_channels_on_every_joint_replace_offsets(tmp_path):
    header = """HIERARCHY
ROOT joint_Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Hips
  {
    OFFSET 0 93.9 -452.2
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    JOINT Spine
    {
      OFFSET 15 0 0
      CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 10 0 0
      }
    }
  }
}
MOTION
"""
    frames = [f"0 0 0 0 0 0 {-100 + 10 * i} {90 + i % 2} {-40 - i} 0 0 0 15 0 0 0 {i} 0" for i in range(20)]
    clip = load_bvh(write(tmp_path, bvh_text(frames, header=header)))
    hips = clip.local_positions[:, 1]
    # The horizontal motion is on Hips (not the static ROOT), read as absolute positions even though the
    # OFFSET's horizontal part is far from the take.
    assert np.allclose(hips[:, 0], (-100 + 10 * np.arange(20)) / 100.0)
    assert np.allclose(hips[:, 1], (90 + np.arange(20) % 2) / 100.0)
    assert np.allclose(clip.local_positions[:, 0], 0.0)
    assert np.allclose(clip.local_positions[:, 2], [0.15, 0.0, 0.0])
    # Rotation order Z X Y: the Yrotation channel of Spine.
    expected = quat.from_euler(np.deg2rad(np.stack([np.zeros(20), np.arange(20.0), np.zeros(20)], -1)), "zxy")
    assert rotation_error(clip.local_rotations[:, 2], expected) < 1e-12


def test_translation_channels_written_as_deltas_from_offset_are_added(tmp_path):
    # Character Creator / iClone: the root OFFSET holds the rest hips height and Yposition is relative to it.
    header = HEADER.replace("ROOT Hips\n{\n  OFFSET 0 0 0", "ROOT Hips\n{\n  OFFSET 0 105 0")
    frames = [f"{i * 0.2} {-2 + (i % 5)} {i * 2.5} 0 0 0 0 0 0 0 0 0 0 0 0" for i in range(30)]
    clip = load_bvh(write(tmp_path, bvh_text(frames, header=header)))
    assert np.allclose(clip.local_positions[:, 0, 1], (105 - 2 + np.arange(30) % 5) / 100.0)
    assert np.allclose(clip.local_positions[:, 0, 2], np.arange(30) * 0.025)


def test_absolute_translation_with_start_position_offset(tmp_path):
    # LaFAN1 style: ROOT OFFSET = first frame position; channels are absolute and travel far.
    header = HEADER.replace("ROOT Hips\n{\n  OFFSET 0 0 0", "ROOT Hips\n{\n  OFFSET -224.7 91.9 -431.6")
    frames = [f"{-224.7 + 30 * i} {91.9 - i % 3} {-431.6 + 40 * i} 0 0 0 0 0 0 0 0 0 0 0 0" for i in range(40)]
    clip = load_bvh(write(tmp_path, bvh_text(frames, header=header)))
    assert np.allclose(clip.local_positions[:, 0, 1], (91.9 - np.arange(40) % 3) / 100.0)
    assert np.allclose(clip.local_positions[0, 0], [-2.247, 0.919, -4.316])


def test_translation_rule_unit_cases():
    offset = np.array([0.0, 105.0, 0.0])
    deltas = np.stack([np.linspace(0, 500, 50), np.full(50, 3.0), np.zeros(50)], -1)
    absolute = deltas + offset
    assert translation_is_delta(deltas, offset, up=1)
    assert not translation_is_delta(absolute, offset, up=1)
    assert not translation_is_delta(deltas, np.zeros(3), up=1)  # zero offset reads the same both ways
    bone = np.tile([15.0, 0.0, 0.0], (10, 1))  # constant bone translation equal to the offset
    assert not translation_is_delta(bone, np.array([15.0, 0.0, 0.0]), up=1)
    assert translation_is_delta(np.zeros((10, 3)), np.array([15.0, 0.0, 0.0]), up=1)


@pytest.mark.parametrize("order", quat.EULER_ORDERS)
def test_every_rotation_order(tmp_path, order):
    channels = " ".join(f"{a.upper()}rotation" for a in order)
    header = f"""HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition {channels}
  JOINT Spine
  {{
    OFFSET 0 40 0
    CHANNELS 3 {channels}
  }}
}}
MOTION
"""
    rng = np.random.default_rng(3)
    angles = rng.uniform(-170, 170, (5, 2, 3))
    frames = [" ".join(["0", "90", "0"] + [f"{v:.6f}" for v in angles[f].ravel()]) for f in range(5)]
    clip = load_bvh(write(tmp_path, bvh_text(frames, header=header)))
    expected = quat.from_euler(np.deg2rad(np.round(angles, 6)), order)
    assert rotation_error(clip.local_rotations, expected) < 1e-9


def test_per_joint_orders_and_partial_channels(tmp_path):
    header = """HIERARCHY
ROOT Root
{
  OFFSET 0 90 0
  CHANNELS 3 Xposition Yposition Zposition
  JOINT Slider
  {
    OFFSET 0 10 0
    CHANNELS 4 Yrotation Yposition Xrotation Zrotation
    JOINT Hinge
    {
      OFFSET 0 30 0
      CHANNELS 1 Xrotation
      JOINT Wrist
      {
        OFFSET 0 20 0
        CHANNELS 2 Zrotation Xrotation
        JOINT Fixed
        {
          OFFSET 0 5 0
          CHANNELS 0
        }
      }
    }
  }
}
MOTION
"""
    frames = ["1 90 3  10 12 20 30  40  50 60", "2 91 4  0 14 0 0  -40  5 6"]
    clip = load_bvh(write(tmp_path, bvh_text(frames, header=header)), units="cm")
    # Position-only root: translation replaces the offset, rotation stays identity.
    assert np.allclose(clip.local_positions[:, 0], [[0.01, 0.90, 0.03], [0.02, 0.91, 0.04]])
    assert np.allclose(clip.local_rotations[:, 0], [1, 0, 0, 0])
    # Partial translation: only Y is driven, X and Z come from the offset.
    assert np.allclose(clip.local_positions[:, 1], [[0.0, 0.12, 0.0], [0.0, 0.14, 0.0]])
    # Rotation channels interleaved with a position channel compose in their listed order (Y, X, Z).
    expected = quat.from_euler(np.deg2rad([10.0, 20.0, 30.0]), "yxz")
    assert rotation_error(clip.local_rotations[0, 1], expected) < 1e-12
    hinge = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad([40.0, -40.0]))
    assert rotation_error(clip.local_rotations[:, 2], hinge) < 1e-12
    z = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.deg2rad(50.0))
    x = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(60.0))
    assert rotation_error(clip.local_rotations[0, 3], quat.mul(z, x)) < 1e-12
    assert np.allclose(clip.local_rotations[:, 4], [1, 0, 0, 0])
    assert np.allclose(clip.local_positions[:, 4], [0.0, 0.05, 0.0])


def test_header_frame_count_mismatch_warns_once_and_uses_data(tmp_path):
    path = write(tmp_path, bvh_text(count=2))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clip = load_bvh(path)
    relevant = [w for w in caught if issubclass(w.category, BvhWarning)]
    assert len(relevant) == 1
    message = str(relevant[0].message)
    assert str(path) in message and "2" in message and "3 frame" in message
    assert clip.num_frames == 3
    with pytest.warns(BvhWarning, match="Frames: 7"):
        assert load_bvh(write(tmp_path, bvh_text(count=7), "more.bvh")).num_frames == 3


def test_matching_frame_count_does_not_warn(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_bvh(write(tmp_path, bvh_text()))


def test_blank_lines_and_trailing_spaces_in_motion_are_ignored(tmp_path):
    frames = [FRAMES[0] + "   ", "", FRAMES[1] + "\t", "   ", FRAMES[2]]
    clip = load_bvh(write(tmp_path, bvh_text(frames, count=3) + "\n\n  \n"))
    assert clip.num_frames == 3


def test_joint_names_with_spaces_and_braces_on_the_same_line(tmp_path):
    text = """HIERARCHY
ROOT Hips {
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Left Up Leg {
    OFFSET 10 -40 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames:\t1
Frame Time:\t0.01
0 90 0 0 0 0 0 0 0
"""
    clip = load_bvh(write(tmp_path, text))
    assert clip.skeleton.names == ("Hips", "Left Up Leg")
    assert clip.fps == 100.0


# ---------------------------------------------------------------------------------------------- units


def scaled_header(scale: float) -> str:
    def fix(line: str) -> str:
        parts = line.split()
        if parts and parts[0] == "OFFSET":
            lead = line[: len(line) - len(line.lstrip())]
            return lead + "OFFSET " + " ".join(f"{float(v) * scale:.6f}" for v in parts[1:])
        return line

    return "\n".join(fix(line) for line in HEADER.split("\n"))


@pytest.mark.parametrize(
    "scale, unit, metres_per_unit",
    [(1.0, "cm", 0.01), (0.01, "m", 1.0), (1 / 5.6444, "cmu", 0.056444)],
)
def test_units_auto_detect_from_rest_pose(tmp_path, scale, unit, metres_per_unit):
    header = scaled_header(scale)
    frames = [" ".join(["0", f"{90 * scale:.6f}", "0"] + ["0"] * 12)]
    clip = load_bvh(write(tmp_path, bvh_text(frames, header=header)))
    assert detect_units(*_rest(header)) == unit
    # Whatever the file's unit, the figure comes out human sized in metres: head top ~ 2.0 m above hips.
    assert np.isclose(clip.local_positions[0, 0, 1], 90 * scale * metres_per_unit)
    assert np.isclose(clip.skeleton.offsets[1, 1], 40 * scale * metres_per_unit)


def _rest(header):
    clip = parse_bvh(header + "Frames: 1\nFrame Time: 0.1\n" + " ".join(["0"] * 15), units="m")
    return clip.skeleton.offsets, clip.skeleton.parents, clip.skeleton.end_sites


def test_cmu_units_match_documented_hips_height():
    # CMU cgspeed skeletons put the hips ~17 units up: 17 * 0.056444 = 0.96 m.
    header = scaled_header(17.0 / 90.0)
    clip = parse_bvh(bvh_text([" ".join(["0", "17", "0"] + ["0"] * 12)], header=header))
    assert np.isclose(clip.local_positions[0, 0, 1], 17 * 0.056444)


@pytest.mark.parametrize("units, factor", [("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("cmu", 0.056444), (0.5, 0.5)])
def test_units_explicit_override(tmp_path, units, factor):
    clip = load_bvh(write(tmp_path, bvh_text()), units=units)
    assert np.isclose(clip.skeleton.offsets[1, 1], 40 * factor)
    assert np.isclose(clip.local_positions[0, 0, 1], 90 * factor)
    assert np.isclose(clip.skeleton.end_sites[2][1], 20 * factor)


@pytest.mark.parametrize("units", ["furlong", -1.0, 0.0, float("nan"), "AUTO!"])
def test_bad_units_raise(tmp_path, units):
    with pytest.raises(BvhError, match="units"):
        load_bvh(write(tmp_path, bvh_text()), units=units)


def test_z_up_conversion(tmp_path):
    header = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Head
  {
    OFFSET 0 0 60
    CHANNELS 3 Zrotation Yrotation Xrotation
  }
  JOINT Nose
  {
    OFFSET 0 -10 60
    CHANNELS 3 Zrotation Yrotation Xrotation
  }
}
MOTION
"""
    # Hips 90 cm up along Z, walking towards -Y (forward in a Z-up, -Y-forward file).
    frames = ["5 -20 90 0 0 0 0 0 0 0 0 0"]
    path = write(tmp_path, bvh_text(frames, header=header))
    clip = load_bvh(path, z_up=True, units="cm")
    g = clip.global_positions()
    assert np.allclose(g[0, 0], [0.05, 0.90, 0.20])  # up -> +Y, -Y -> +Z
    assert np.allclose(g[0, 1], [0.05, 1.50, 0.20])
    assert np.allclose(g[0, 2], [0.05, 1.50, 0.30])  # the nose points forward (+Z)
    plain = load_bvh(path, units="cm")
    assert np.allclose(plain.global_positions()[0, 1], [0.05, -0.20, 1.50])


# ---------------------------------------------------------------------------------------------- fps


def test_fps_snapping():
    assert snapped_fps(0.033333, "0.033333") == 30.0
    assert snapped_fps(0.0083333, ".0083333") == 120.0
    assert snapped_fps(0.0333, "0.0333") == 30.0
    assert snapped_fps(0.016667, "0.016667") == 60.0
    assert snapped_fps(0.0333667, "0.0333667") == pytest.approx(29.97, abs=1e-3)
    assert snapped_fps(0.04, "0.04") == 25.0


def test_fps_snapping_can_be_turned_off(tmp_path):
    path = write(tmp_path, bvh_text(frame_time="0.033333"))
    assert load_bvh(path).fps == 30.0
    assert load_bvh(path, snap_fps=False).fps == pytest.approx(1 / 0.033333)


# ---------------------------------------------------------------------------------------------- errors


def expect_error(tmp_path, text, line, match, name="bad.bvh"):
    path = write(tmp_path, text, name)
    with pytest.raises(BvhError, match=match) as info:
        load_bvh(path)
    assert info.value.path == str(path)
    assert info.value.line == line, str(info.value)
    assert str(path) in str(info.value)
    return info.value


def test_error_empty_file(tmp_path):
    expect_error(tmp_path, "", 1, "empty")
    expect_error(tmp_path, " \r\n\n\t\n", 1, "empty", "blank.bvh")


def test_error_missing_hierarchy(tmp_path):
    expect_error(tmp_path, bvh_text().replace("HIERARCHY\n", ""), 1, "expected HIERARCHY")
    expect_error(tmp_path, "\n\nhello world\n", 3, "expected HIERARCHY", "text.bvh")


def test_error_missing_motion(tmp_path):
    expect_error(tmp_path, HEADER.replace("MOTION\n", ""), 25, "end of file; expected ROOT or MOTION")
    # MOTION replaced by junk: the reader stops at the first unexpected token, not at end of file.
    text = bvh_text().replace("MOTION\n", "MOTIONS\n")
    expect_error(tmp_path, text, 26, "expected ROOT or MOTION, found 'MOTIONS'", "b.bvh")


def test_error_hierarchy_without_root(tmp_path):
    expect_error(tmp_path, "HIERARCHY\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n", 2, "before any ROOT")


def test_error_truncated(tmp_path):
    text = bvh_text()
    # Cut in the middle of the last frame line.
    expect_error(tmp_path, text[: len(text) - 12], DATA_LINE + 2, "frame 2 has 9 values; expected 15")
    # Cut inside the hierarchy.
    expect_error(tmp_path, text[: text.index("JOINT Head") + 10], 10, "end of file", "h.bvh")
    # Cut after MOTION / after Frames.
    expect_error(tmp_path, text[: text.index("MOTION") + 7], 26, "Frames", "m.bvh")
    expect_error(tmp_path, text[: text.index("Frame Time")], 27, "Frame Time", "f.bvh")


def test_error_no_frames(tmp_path):
    expect_error(tmp_path, bvh_text([], count=0), DATA_LINE, "no frames")


def test_error_non_numeric_token(tmp_path):
    frames = list(FRAMES)
    frames[2] = frames[2].replace("45", "4x5")
    expect_error(tmp_path, bvh_text(frames), DATA_LINE + 2, "expected a number, found '4x5'")


def test_error_wrong_number_of_values(tmp_path):
    frames = list(FRAMES)
    frames[1] = frames[1] + " 1"
    expect_error(tmp_path, bvh_text(frames), DATA_LINE + 1, "frame 1 has 16 values; expected 15")
    # One value too many and one too few cancel out in the total count; still caught per line.
    frames = [FRAMES[0] + " 1", FRAMES[1].rsplit(" ", 1)[0], FRAMES[2]]
    expect_error(tmp_path, bvh_text(frames), DATA_LINE, "frame 0 has 16 values", "c.bvh")


@pytest.mark.parametrize("token", ["nan", "NaN", "inf", "-inf", "Infinity"])
def test_error_non_finite_motion(tmp_path, token):
    frames = list(FRAMES)
    frames[1] = frames[1].replace("91", token)
    expect_error(tmp_path, bvh_text(frames), DATA_LINE + 1, "finite")


def test_error_non_finite_offset(tmp_path):
    expect_error(tmp_path, bvh_text().replace("OFFSET 0 40 0", "OFFSET 0 nan 0"), 8, "finite")
    expect_error(tmp_path, bvh_text().replace("OFFSET 0 40 0", "OFFSET 0 forty 0"), 8, "expected a number",
                 "w.bvh")


def test_error_unknown_channel(tmp_path):
    text = bvh_text().replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Wrotation Xrotation", 1)
    expect_error(tmp_path, text, 9, "unknown channel 'Wrotation'")


def test_error_bad_channel_count(tmp_path):
    bad = bvh_text().replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 9 Zrotation Yrotation Xrotation", 1)
    expect_error(tmp_path, bad, 9, "from 0 to 6")
    bad = bvh_text().replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS three Zrotation", 1)
    expect_error(tmp_path, bad, 9, "channel count", "b.bvh")
    bad = bvh_text().replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Zrotation Xrotation", 1)
    expect_error(tmp_path, bad, 9, "twice", "c.bvh")


def test_error_missing_braces(tmp_path):
    # A joint never closed: MOTION shows up inside it.
    text = bvh_text().replace("      }\n    }\n  }\n", "      }\n    }\n", 1)
    expect_error(tmp_path, text, 25, "missing a closing brace")
    # No opening brace.
    text = bvh_text().replace("JOINT Spine\n  {\n", "JOINT Spine\n", 1)
    expect_error(tmp_path, text, 7, "expected '\\{' to open joint 'Spine'", "o.bvh")
    # A stray closing brace at the top level.
    text = bvh_text().replace("}\nMOTION", "}\n}\nMOTION")
    expect_error(tmp_path, text, 26, "expected ROOT or MOTION, found '}'", "s.bvh")


def test_error_missing_offset_and_duplicates(tmp_path):
    expect_error(tmp_path, bvh_text().replace("    OFFSET 10 -90 0\n", ""), 23, "has no OFFSET")
    expect_error(tmp_path, bvh_text().replace("JOINT LeftLeg", "JOINT Spine"), 20, "appears twice", "d.bvh")
    expect_error(tmp_path, bvh_text().replace("OFFSET 0 40 0", "OFFSET 0 40 0\n    OFFSET 0 40 0"), 9,
                 "second OFFSET", "e.bvh")
    expect_error(tmp_path, bvh_text().replace("JOINT LeftLeg", "JOINT"), 20, "needs a joint name", "f.bvh")


@pytest.mark.parametrize(
    "frame_time, match",
    [("abc", "frame time in seconds"), ("0", "positive"), ("-0.1", "positive"), ("nan", "positive"),
     ("inf", "positive"), ("5e-324", "positive"), ("", "frame time in seconds"),
     ("0.1 0.2", "after the frame time")],
)
def test_error_bad_frame_time(tmp_path, frame_time, match):
    expect_error(tmp_path, bvh_text(frame_time=frame_time), 28, match)


@pytest.mark.parametrize("count, match", [("x", "whole number"), ("-3", "negative"), ("1.5", "whole number")])
def test_error_bad_frame_count(tmp_path, count, match):
    expect_error(tmp_path, bvh_text(count=count), 27, match)


def test_error_nonexistent_file_and_directory(tmp_path):
    with pytest.raises(BvhError, match="no such file") as info:
        load_bvh(tmp_path / "missing.bvh")
    assert info.value.path == str(tmp_path / "missing.bvh") and info.value.line is None
    with pytest.raises(BvhError, match="directory"):
        load_bvh(tmp_path)


def test_error_no_channels(tmp_path):
    text = "HIERARCHY\nROOT A\n{\n  OFFSET 0 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n\n"
    expect_error(tmp_path, text, 2, "no channels")


def test_huge_header_frame_count_does_not_allocate(tmp_path):
    with pytest.warns(BvhWarning):
        clip = load_bvh(write(tmp_path, bvh_text(count=10**15)))
    assert clip.num_frames == 3


def test_non_utf8_names_are_read(tmp_path):
    raw = bvh_text().replace("LeftLeg", "Jambe\xe9").encode("latin-1")
    clip = load_bvh(write(tmp_path, raw))
    assert clip.skeleton.names[3] == "Jambe\xe9"


# ---------------------------------------------------------------------------------------------- bulk parse vs exact


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=15, max_size=15), min_size=1, max_size=8),
    seps=st.lists(st.sampled_from([" ", "\t", "  ", " \t"]), min_size=1, max_size=4),
    endings=st.lists(st.sampled_from(["\n", "\r\n", "\r", "\n\n", "  \n"]), min_size=1, max_size=3),
)
def test_bulk_parse_matches_exact_values(values, seps, endings):
    lines = []
    for i, row in enumerate(values):
        sep = seps[i % len(seps)]
        lines.append(sep.join(repr(v) for v in row) + endings[i % len(endings)])
    text = HEADER + f"Frames: {len(values)}\nFrame Time: 0.01\n" + "".join(lines)
    clip = parse_bvh(text, units="cm")
    data = np.array(values)
    assert clip.num_frames == len(values)
    assert np.allclose(clip.local_positions[:, 0], data[:, :3] * 0.01, rtol=0, atol=1e-12)
    expected = quat.from_euler(np.deg2rad(data[:, 12:15]), "zyx")
    assert np.allclose(np.abs(quat.dot(clip.local_rotations[:, 3], expected)), 1.0, atol=1e-9)


# ---------------------------------------------------------------------------------------------- writing


def random_clip(num_frames=40, seed=0, gimbal=False) -> Clip:
    names = ("Hips", "Spine", "Chest", "Head", "LeftUpLeg", "LeftLeg", "RightUpLeg", "Slider")
    parents = np.array([-1, 0, 1, 2, 0, 4, 0, 6])
    offsets = np.array([[0, 0.9, 0], [0, 0.1, 0], [0, 0.2, 0], [0, 0.3, 0], [0.1, -0.05, 0], [0, -0.45, 0],
                        [-0.1, -0.05, 0], [0.05, 0.05, 0.1]])
    skeleton = Skeleton(names, parents, offsets, end_sites={3: (0.0, 0.15, 0.0), 5: (0.0, -0.4, 0.05)})
    rng = np.random.default_rng(seed)
    rotations = quat.normalize(rng.normal(size=(num_frames, len(names), 4)))
    if gimbal:
        # Middle Euler angle at exactly +-90 degrees for every order's middle axis.
        for k, axis in enumerate(np.eye(3)):
            rotations[k::3, 2] = quat.from_axis_angle(axis, np.pi / 2 * (1 if k % 2 else -1))
    positions = np.broadcast_to(offsets, (num_frames, len(names), 3)).copy()
    positions[:, 0] = np.stack([np.linspace(0, 3, num_frames), 0.9 + 0.05 * np.sin(np.arange(num_frames)),
                                np.linspace(0, -2, num_frames)], -1)
    positions[:, 7, 1] += 0.1 * np.sin(np.arange(num_frames) / 3)  # a sliding (translating) non-root joint
    return Clip(skeleton, 30.0, rotations, positions, name="synthetic")


@pytest.mark.parametrize("order", quat.EULER_ORDERS)
@pytest.mark.parametrize("gimbal", [False, True])
def test_round_trip_synthetic(tmp_path, order, gimbal):
    clip = random_clip(gimbal=gimbal, seed=len(order))
    path = tmp_path / "rt.bvh"
    save_bvh(clip, path, rotation_order=order)
    back = load_bvh(path)
    assert back.skeleton.names == clip.skeleton.names
    assert back.skeleton.parents.tolist() == clip.skeleton.parents.tolist()
    assert back.fps == clip.fps and back.num_frames == clip.num_frames
    r1, p1 = clip.global_transforms()
    r2, p2 = back.global_transforms()
    assert np.max(np.abs(p1 - p2)) < 1e-4
    assert rotation_error(r1, r2) < 1e-4
    assert np.allclose(back.skeleton.offsets, clip.skeleton.offsets, atol=1e-6)
    assert set(back.skeleton.end_sites) == {3, 5}
    assert np.allclose(back.skeleton.end_sites[5], (0.0, -0.4, 0.05), atol=1e-6)
    text = path.read_text()
    # Translation channels only where needed: the root and the sliding joint.
    assert text.count("Xposition") == 2
    assert f"CHANNELS 3 {' '.join(a.upper() + 'rotation' for a in order)}" in text


@pytest.mark.parametrize("units", ["cm", "m", "cmu"])
def test_round_trip_units(tmp_path, units):
    clip = random_clip()
    save_bvh(clip, tmp_path / "u.bvh", units=units)
    back = load_bvh(tmp_path / "u.bvh")  # auto detection recovers the written unit
    assert np.max(np.abs(back.global_positions() - clip.global_positions())) < 1e-4


def test_round_trip_non_integer_fps_and_delta_offset(tmp_path):
    clip = random_clip()
    clip = clip.with_motion(clip.local_rotations, clip.local_positions, fps=29.97)
    # A root whose height stays far below its offset would read back as deltas: the writer must avoid that.
    skel = Skeleton(clip.skeleton.names, clip.skeleton.parents,
                    np.vstack([[0, 5.0, 0], clip.skeleton.offsets[1:]]), clip.skeleton.end_sites)
    clip = Clip(skel, 29.97, clip.local_rotations, clip.local_positions, name="x")
    save_bvh(clip, tmp_path / "f.bvh")
    back = load_bvh(tmp_path / "f.bvh")
    assert back.fps == pytest.approx(29.97, rel=1e-12)
    assert np.max(np.abs(back.global_positions() - clip.global_positions())) < 1e-4


def test_writer_uses_depth_first_order(tmp_path):
    skel = Skeleton(("Hips", "A", "B", "A2"), [-1, 0, 0, 1], [[0, 0.9, 0], [0.1, 0, 0], [-0.1, 0, 0], [0, -0.4, 0]])
    rng = np.random.default_rng(5)
    rot = quat.normalize(rng.normal(size=(4, 4, 4)))
    pos = np.broadcast_to(skel.offsets, (4, 4, 3)).copy()
    clip = Clip(skel, 60.0, rot, pos)
    save_bvh(clip, tmp_path / "d.bvh")
    back = load_bvh(tmp_path / "d.bvh", units="cm")  # too small (40 cm) for auto-detection to call it cm
    assert back.skeleton.names == ("Hips", "A", "A2", "B")
    order = [clip.skeleton.names.index(n) for n in back.skeleton.names]
    assert np.max(np.abs(back.global_positions() - clip.global_positions()[:, order])) < 1e-6


def test_writer_errors(tmp_path):
    clip = random_clip()
    with pytest.raises(BvhError, match="rotation order"):
        save_bvh(clip, tmp_path / "a.bvh", rotation_order="xyy")
    bad = Skeleton(("Hips", "Left {Leg}"), [-1, 0], np.zeros((2, 3)))
    with pytest.raises(BvhError, match="cannot be written"):
        format_bvh(Clip(bad, 30.0, quat.identity((1, 2)), np.zeros((1, 2, 3))))
    nan_clip = clip.with_motion(np.full_like(clip.local_rotations, np.nan), clip.local_positions)
    with pytest.raises(BvhError, match="non-finite"):
        format_bvh(nan_clip)
    with pytest.raises(BvhError, match="cannot write"):
        save_bvh(clip, tmp_path / "no" / "such" / "dir.bvh")


def test_writer_is_deterministic():
    assert format_bvh(random_clip()) == format_bvh(random_clip())


def test_public_surface():
    import engine

    assert engine.load_bvh is load_bvh
    assert engine.save_bvh is save_bvh
    assert engine.BvhError is BvhError
    assert issubclass(BvhError, engine.StatematchError)
    assert math.isclose(__import__("engine.motion.bvh", fromlist=["CMU_UNIT_M"]).CMU_UNIT_M, 0.056444)


@settings(max_examples=150, deadline=None)
@given(
    values=st.lists(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=4, max_size=4), min_size=1, max_size=6),
    seps=st.lists(st.sampled_from([" ", "\t", "  ", "\x0b", "\x0c", " \r "]), min_size=1, max_size=3),
    endings=st.lists(st.sampled_from(["\n", "\r\n", "\n \n", "\t\n"]), min_size=1, max_size=3),
)
def test_fast_and_exact_motion_readers_agree(values, seps, endings):
    from engine.motion.bvh_read import _exact_values, _fast_values, _Header

    seg = "".join(seps[i % len(seps)].join(repr(v) for v in row) + endings[i % len(endings)]
                  for i, row in enumerate(values)).encode()
    header = _Header(joints=[], header_frames=len(values), frames_line=1, frame_time=0.1, frame_time_token="0.1",
                     frame_time_line=2, data_start=0, data_line=3)
    exact = _exact_values(seg, header, 4, None)
    assert np.array_equal(exact, np.array(values))
    fast = _fast_values(seg, 4)
    assert fast is None or np.array_equal(fast, exact)  # the fast reader may decline, never disagree


def test_numbers_only_python_reads_fall_back_to_the_exact_pass(tmp_path):
    frames = [FRAMES[0].replace("90", "9_0", 1)] + FRAMES[1:]
    clip = load_bvh(write(tmp_path, bvh_text(frames)))
    assert np.isclose(clip.local_positions[0, 0, 1], 0.90)
