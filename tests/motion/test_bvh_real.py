"""Every real BVH file under the mocap folder loads, and matches its folder README (slow).

The expected joint counts, frame counts, fps and mean root speeds are read from the README tables at
test time (never hard-coded here), so the test follows the data documentation.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from engine.motion.bvh import BvhWarning, load_bvh, save_bvh
from engine.motion.clip import Clip

pytestmark = pytest.mark.slow

HIPS_NAMES = ("hips", "cc_base_hip")
HEAD_NAMES = ("head", "cc_base_head")
STANDING_SPEED = 0.3  # m/s: below this the hips are "not travelling"
UPRIGHT_HEAD_ABOVE_HIPS = 0.4  # m: head this far above the hips means the torso is upright


@dataclass(frozen=True)
class Row:
    """One README table row (the columns the test uses; None where the table lacks them)."""

    readme: Path
    file: str
    frames: int
    joints: int | None
    fps: float | None
    duration: float | None
    speed: float | None
    note: str


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def parse_readme(readme: Path) -> list[Row]:
    """Rows of every table whose first column is `file` and whose cells name a .bvh file."""
    rows: list[Row] = []
    header: list[str] | None = None
    for line in readme.read_text(encoding="utf-8").splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = _cells(line)
        if cells[0].lower() == "file":
            header = [c.lower() for c in cells]
            continue
        if header is None or not cells[0].endswith(".bvh"):
            continue
        row = dict(zip(header, cells))

        def number(*keys: str) -> float | None:
            for key in keys:
                if row.get(key):
                    return float(row[key].split()[0])
            return None

        rows.append(Row(
            readme=readme,
            file=cells[0],
            frames=int(row["frames"]),
            joints=int(row["joints"]) if row.get("joints") else None,
            fps=number("fps"),
            duration=number("duration (s)"),
            speed=number("mean root speed (m/s)", "mean root speed"),
            note=row.get("note", ""),
        ))
    return rows


def prose_number(readme: Path, unit: str) -> int | None:
    """A folder-wide figure stated in README prose, e.g. '22 joints' or '30 fps' (first mention)."""
    match = re.search(rf"\b(\d+) {unit}\b", readme.read_text(encoding="utf-8"))
    return int(match.group(1)) if match else None


def documented_frame_quirks(readme: Path) -> dict[str, tuple[int, int]]:
    """Files the README says declare one frame count but hold another: name -> (header, data)."""
    text = readme.read_text(encoding="utf-8")
    pattern = r"`([\w.-]+\.bvh)` declares `Frames: (\d+)` but contains (\d+) motion lines"
    return {m.group(1): (int(m.group(2)), int(m.group(3))) for m in re.finditer(pattern, text)}


@pytest.fixture(scope="session")
def catalogue(mocap_dir) -> dict[str, list[tuple[Row, Path]]]:
    """README rows grouped by the folder holding the file, each with the file's path."""
    groups: dict[str, list[tuple[Row, Path]]] = {}
    for readme in sorted(mocap_dir.glob("*/README.md")):
        for row in parse_readme(readme):
            found = sorted(readme.parent.rglob(row.file))
            assert len(found) == 1, f"{readme}: {row.file} found {len(found)} times"
            folder = str(found[0].parent.relative_to(mocap_dir))
            groups.setdefault(folder, []).append((row, found[0]))
    return groups


@pytest.fixture(scope="session")
def loaded(catalogue) -> dict[Path, tuple[Clip, list[str]]]:
    """Every catalogued file loaded once, with the BvhWarning messages its load raised."""
    out = {}
    for rows in catalogue.values():
        for _, path in rows:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                clip = load_bvh(path)
            out[path] = (clip, [str(w.message) for w in caught if issubclass(w.category, BvhWarning)])
    return out


def joint(clip: Clip, names: tuple[str, ...]) -> int:
    lowered = [n.lower() for n in clip.skeleton.names]
    return next(lowered.index(n) for n in names if n in lowered)


def test_every_bvh_file_is_catalogued(mocap_dir, catalogue):
    on_disk = {p for p in mocap_dir.rglob("*.bvh")}
    listed = {path for rows in catalogue.values() for _, path in rows}
    assert on_disk == listed, f"not in any README: {sorted(on_disk - listed)[:5]}"
    assert len(on_disk) >= 291


FOLDERS = [
    "bandai-namco-nc/dataset-1",
    "bandai-namco-nc/dataset-2",
    "bandai-namco-nc/dataset-2-actions",
    "cmu-bvh11",
    "cmu-iclone",
    "debian-assimp-testmodels",
    "lafan1-bvhtools-nc",
]


@pytest.mark.parametrize("folder", FOLDERS)
def test_counts_match_readme(folder, catalogue, loaded):
    rows = catalogue[folder]
    problems = []
    for row, path in rows:
        clip, warned = loaded[path]
        quirks = documented_frame_quirks(row.readme)
        joints = row.joints if row.joints is not None else prose_number(row.readme, "joints")
        fps = row.fps if row.fps is not None else prose_number(row.readme, "fps")
        frames = row.frames
        if row.file in quirks:
            # The README documents a header count that disagrees with the data lines: the data wins, and
            # the loader must say so once, naming both counts.
            header_count, data_count = quirks[row.file]
            assert header_count == row.frames
            frames = data_count
            if len(warned) != 1 or str(header_count) not in warned[0] or str(data_count) not in warned[0]:
                problems.append(f"{row.file}: expected one frame-count warning, got {warned}")
        elif warned:
            problems.append(f"{row.file}: unexpected warnings {warned}")
        if clip.skeleton.num_joints != joints:
            problems.append(f"{row.file}: {clip.skeleton.num_joints} joints, README {joints}")
        if clip.num_frames != frames:
            problems.append(f"{row.file}: {clip.num_frames} frames, README {frames}")
        if clip.fps != fps:
            problems.append(f"{row.file}: {clip.fps} fps, README {fps}")
        # README durations are F / fps rounded to 0.1 s, without a prepended T-pose frame where noted.
        seconds = (row.frames - ("T-pose" in row.note)) / clip.fps
        if row.duration is not None and abs(seconds - row.duration) > 0.0501:
            problems.append(f"{row.file}: duration {seconds:.3f} s, README {row.duration}")
    assert not problems, "\n".join(problems)


def horizontal_speed(positions: np.ndarray, fps: float, stride: int) -> np.ndarray:
    """(F,) hips ground speed over `stride`-frame windows (the last windows repeat the final value)."""
    step = np.linalg.norm(positions[stride:, [0, 2]] - positions[:-stride, [0, 2]], axis=-1) * fps / stride
    return np.concatenate([step, np.repeat(step[-1:], stride)]) if step.size else np.zeros(len(positions))


@pytest.mark.parametrize("folder", FOLDERS)
def test_hips_height_on_standing_frames(folder, catalogue, loaded):
    problems = []
    in_range = total = 0
    for row, path in catalogue[folder]:
        clip, _ = loaded[path]
        g = clip.global_positions()
        hips, head = joint(clip, HIPS_NAMES), joint(clip, HEAD_NAMES)
        # Height above the frame's lowest joint, so walks over raised terrain (cmu-iclone 003_*) count too.
        height = g[:, hips, 1] - g[:, :, 1].min(axis=1)
        speed = horizontal_speed(g[:, hips], clip.fps, max(1, round(0.1 * clip.fps)))
        upright = g[:, head, 1] - g[:, hips, 1] > UPRIGHT_HEAD_ABOVE_HIPS
        standing = upright & (speed < STANDING_SPEED)
        if standing.sum() < 10:  # clips that never slow down (runs, dashes lean forward): all frames
            standing = np.ones_like(upright)
        h = height[standing]
        median = float(np.median(h))
        if not 0.7 <= median <= 1.2:
            problems.append(f"{row.file}: median standing hips height {median:.3f} m")
        in_range += int(np.count_nonzero((h >= 0.7) & (h <= 1.2)))
        total += h.size
    assert not problems, "\n".join(problems)
    # Crouches (LaFAN1 test2) and the boxer sitting on the canvas are the only excursions.
    assert in_range / total >= 0.7


@pytest.mark.parametrize("folder", FOLDERS)
def test_root_speed_matches_readme(folder, catalogue, loaded):
    """README "mean root speed": the hips' horizontal path length, sampled every 0.1 s, over F / fps.

    That is the definition that reproduces every figure (all 276 listed speeds within 2.2 %, median
    ratio 1.000); per-frame path length over-counts mocap jitter (up to +9 %), and net displacement
    misses turns (LaFAN1 walks in circles). Files whose note says frame 0 is a prepended T-pose are
    measured without it, as the README says.
    """
    rows = [(row, path) for row, path in catalogue[folder] if row.speed is not None]
    if folder == "bandai-namco-nc/dataset-2-actions":
        assert not rows  # its table lists frames and fps only
        return
    assert rows
    problems = []
    for row, path in rows:
        clip, _ = loaded[path]
        g = clip.global_positions()[:, joint(clip, HIPS_NAMES)]
        if "T-pose" in row.note:
            g = g[1:]
        stride = max(1, round(0.1 * clip.fps))
        samples = g[::stride][:, [0, 2]]
        path_length = float(np.linalg.norm(np.diff(samples, axis=0), axis=-1).sum())
        speed = path_length / (len(g) / clip.fps)
        if abs(speed - row.speed) > 0.1 * row.speed:
            problems.append(f"{row.file}: {speed:.3f} m/s, README {row.speed}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("folder", FOLDERS)
def test_round_trip_one_file_per_folder(folder, catalogue, loaded, tmp_path):
    _, path = catalogue[folder][0]
    clip, _ = loaded[path]
    for order in ("zyx", "xzy"):
        out = tmp_path / f"{path.stem}_{order}.bvh"
        save_bvh(clip, out, rotation_order=order)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # our own files must be self-consistent
            back = load_bvh(out)
        assert back.skeleton.names == clip.skeleton.names
        assert back.num_frames == clip.num_frames and back.fps == clip.fps
        r1, p1 = clip.global_transforms()
        r2, p2 = back.global_transforms()
        assert np.max(np.abs(p1 - p2)) < 1e-4
        chord = np.minimum(np.linalg.norm(r1 - r2, axis=-1), np.linalg.norm(r1 + r2, axis=-1))
        assert np.max(4 * np.arcsin(np.clip(chord / 2, 0, 1))) < 1e-4
        assert np.allclose(np.linalg.norm(r2, axis=-1), 1.0)


def test_units_detected_per_folder(catalogue, loaded):
    """CMU cgspeed files are in 0.056444 m units, everything else in cm (root README "Units")."""
    for folder, rows in catalogue.items():
        for row, path in rows:
            clip, _ = loaded[path]
            g = clip.global_positions()
            heights = g[:, :, 1].max(axis=1) - g[:, :, 1].min(axis=1)
            assert 1.0 < float(np.median(heights)) < 2.4, f"{folder}/{row.file}: figure height {np.median(heights)}"
