"""The example manifests on real mocap (skipped without ../shared): tags, auto-tags, features, mirroring.

The Bandai database (~80,000 frames) is built once per session; everything else reads it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.database.build import build_database
from engine.database.model import MotionDatabase
from engine.database.tags import swap_sides
from engine.motion.kinematics import linear_velocities

pytestmark = pytest.mark.slow

MANIFESTS = Path(__file__).resolve().parents[2] / "graphs" / "databases"


@pytest.fixture(scope="session")
def bandai(mocap_dir):
    cache: dict = {}
    db = build_database(MANIFESTS / "bandai.yaml", cache=cache)
    return db, cache


@pytest.fixture(scope="session")
def lafan(mocap_dir):
    cache: dict = {}
    return build_database(MANIFESTS / "lafan1.yaml", cache=cache), cache


def content_of(path: Path) -> str:
    """`dataset-1_walk-back_old_001.bvh` -> `walk-back` (the file-name convention of the dataset)."""
    return path.stem.split("_")[1]


def ranges_where(db: MotionDatabase, keep) -> np.ndarray:
    mask = np.zeros(db.num_frames, dtype=bool)
    for name, (a, b) in zip(db.range_names, db.ranges):
        if keep(name):
            mask[a:b] = True
    return mask


def test_bandai_builds_to_the_expected_size(bandai, mocap_dir):
    db, cache = bandai
    files = sorted(f for f in (mocap_dir / "bandai-namco-nc").glob("dataset-[12]/*.bvh") if "_proud_" not in f.name)
    assert len(files) == 243  # every locomotion file but the held-out "proud" style (bandai-heldout.yaml)
    assert sorted(Path(p).name for p in cache) == [f.name for f in files]
    source_frames = sum(clip.num_frames for clip, _ in cache.values())
    assert source_frames == 39_975 - 1_739  # the dataset README's totals less the 7 "proud" files it lists
    assert db.num_frames == 2 * source_frames  # every clip and its mirror, at the files' own 30 fps
    assert 72_000 <= db.num_frames <= 80_000
    assert db.num_ranges == 486
    assert db.skeleton.num_joints == 22
    assert db.features.shape == (db.num_frames, 27 + 2 + 4)  # the default 27-D + foot contact and phase


def test_bandai_tag_counts_follow_the_file_names(bandai):
    db, cache = bandai
    frames_by_content: dict[str, int] = {}
    for path, (clip, _) in cache.items():
        c = content_of(Path(path))
        frames_by_content[c] = frames_by_content.get(c, 0) + clip.num_frames
    manifest_tags = ("walk", "walk-back", "walk-left", "walk-right", "run", "dash", "walk-turn-left", "walk-turn-right")
    for tag in manifest_tags:
        # originals carry the tag; mirrored copies carry the left/right-swapped tag
        expected = frames_by_content.get(tag, 0) + frames_by_content.get(swap_sides(tag), 0)
        assert int(db.frame_mask(tag).sum()) == expected, tag
    # each manifest tag covers whole ranges: the ones whose file has that content (or its mirror image)
    for tag in manifest_tags:
        mask = db.frame_mask(tag)
        for name, (a, b) in zip(db.range_names, db.ranges):
            content = name.split("_")[1]
            expected = (content if not name.endswith("_mirror") else swap_sides(content)) == tag
            assert mask[a:b].all() == expected and mask[a:b].any() == expected, (tag, name)


def share(db, query: str, within: np.ndarray) -> float:
    return float((db.frame_mask(query) & within).sum() / within.sum())


def test_bandai_auto_tags_agree_with_the_content(bandai):
    db, _ = bandai
    run_files = [n for n in db.range_names if "_run_" in n and not n.endswith("_mirror")]
    assert run_files
    assert share(db, "fast", ranges_where(db, lambda n: "_run_" in n)) >= 0.9
    assert share(db, "fast", ranges_where(db, lambda n: n == "dataset-2_run_normal_010")) >= 0.8
    assert share(db, "fast", ranges_where(db, lambda n: "_dash_" in n)) >= 0.95
    assert share(db, "slow", ranges_where(db, lambda n: "_walk_" in n)) >= 0.9
    assert share(db, "moving_back", ranges_where(db, lambda n: "_walk-back_" in n)) >= 0.9
    assert share(db, "moving_forward", ranges_where(db, lambda n: "_walk_" in n)) >= 0.9
    assert share(db, "airborne", ranges_where(db, lambda n: "_walk_" in n)) <= 0.01
    assert share(db, "airborne", ranges_where(db, lambda n: "_dash_" in n)) >= 0.2
    turn_left = ranges_where(db, lambda n: "_walk-turn-left_" in n and not n.endswith("_mirror"))
    assert share(db, "turning_left", turn_left) >= 0.1 > share(db, "turning_right", turn_left) * 3
    assert share(db, "crouch", ranges_where(db, lambda n: True)) == 0.0


def test_bandai_walk_left_files_walk_forward_toward_plus_x(bandai):
    """The `walk-left` takes are not side-steps: the body (hips axis, toes) faces the travel direction.

    So auto-tags call them moving_forward, not moving_left; a true strafe is checked on generated motion
    (tests/database/test_build.py: walk_strafe_left is >= 80 % moving_left).
    """
    db, _ = bandai
    left = ranges_where(db, lambda n: "_walk-left_" in n and not n.endswith("_mirror"))
    assert share(db, "moving_forward", left) >= 0.8
    facing = db.root_rotations[left]
    from engine.core import quat

    forward = quat.rotate(facing.astype(np.float64), np.array([0.0, 0.0, 1.0]))
    assert np.median(forward[:, 0]) > 0.8  # facing +X, the direction they travel


def test_bandai_features_are_normalised_per_group(bandai):
    db, _ = bandai
    features = db.features.astype(np.float64)
    np.testing.assert_allclose(features.mean(axis=0), 0.0, atol=1e-4)
    std = features.std(axis=0)
    for channel in db.feature_layout.channels:
        if channel.kind == "trajectory_direction":
            # bandai.yaml floors this group's std at 0.8 times the trajectory positions' (`min_std_ratio`; the
            # facings spread less): its normalised spread is below the weight, by the raw spread over the floor
            position = next(c for c in db.feature_layout.channels if c.kind == "trajectory_position")
            position_std = float(db.feature_scale[position.start]) * position.weight
            assert db.feature_scale[channel.start] == pytest.approx(0.8 * position_std / channel.weight, rel=1e-5)
            assert 0.2 * channel.weight < std[channel.columns].mean() < channel.weight, channel.name
            continue
        assert std[channel.columns].mean() == pytest.approx(channel.weight, rel=1e-3), channel.name


def test_bandai_mirrored_frames_mirror_features(bandai):
    db, _ = bandai
    layout = db.feature_layout
    flip3 = np.array([-1.0, 1.0, 1.0])
    flip2 = np.tile([-1.0, 1.0], 3)
    checked = 0
    for r, name in enumerate(db.range_names[:40]):
        if name.endswith("_mirror"):
            continue
        m = db.range_names.index(name + "_mirror")
        (a, b), (c, d) = db.ranges[r], db.ranges[m]
        raw, mirrored = db.denormalize(db.features[a:b]), db.denormalize(db.features[c:d])
        for left, right in (("left_foot_position", "right_foot_position"), ("left_foot_velocity", "right_foot_velocity")):
            np.testing.assert_allclose(mirrored[:, layout.channel(left).columns],
                                       raw[:, layout.channel(right).columns] * flip3, atol=2e-3)
        np.testing.assert_allclose(mirrored[:, layout.channel("hips_velocity").columns],
                                   raw[:, layout.channel("hips_velocity").columns] * flip3, atol=2e-3)
        for channel in ("trajectory_position", "trajectory_direction"):
            np.testing.assert_allclose(mirrored[:, layout.channel(channel).columns],
                                       raw[:, layout.channel(channel).columns] * flip2, atol=2e-3)
        checked += 1
    assert checked == 20


def test_bandai_store_round_trip(bandai, tmp_path):
    db, _ = bandai
    path = tmp_path / "bandai.npz"
    db.save(path)
    loaded = MotionDatabase.load(path, manifest=MANIFESTS / "bandai.yaml")
    np.testing.assert_array_equal(loaded.features, db.features)
    np.testing.assert_array_equal(loaded.tag_bits, db.tag_bits)
    np.testing.assert_array_equal(loaded.local_rotations, db.local_rotations)
    assert loaded.header["source_files"] == db.header["source_files"]
    assert len(loaded.header["source_files"]) == 243


def test_lafan_standing_frames_are_idle(lafan):
    db, cache = lafan
    assert db.num_ranges == 4
    assert set(db.tag_names) >= {"idle", "slow", "fast", "moving_left", "crouch", "airborne"}
    # Standing, measured independently of the root extraction: the hips barely move for a whole second.
    hips = db.skeleton.index(db.header["roles"]["hips"])
    from engine.motion.kinematics import forward_kinematics

    _, positions = forward_kinematics(db.skeleton.parents, db.local_rotations, db.local_positions)
    standing = np.zeros(db.num_frames, dtype=bool)
    for a, b in db.ranges:
        speed = np.linalg.norm(linear_velocities(positions[a:b, hips], db.fps)[:, [0, 2]], axis=1)
        window = np.lib.stride_tricks.sliding_window_view(np.pad(speed, 15, mode="edge"), 31)
        standing[a:b] = window.max(axis=1) < 0.15
    assert standing.sum() > 1000  # the takes do stand around a lot
    assert share(db, "idle", standing) >= 0.95
    assert share(db, "fast", standing) == 0.0
    # and walking frames are not idle
    walking = np.zeros(db.num_frames, dtype=bool)
    for a, b in db.ranges:
        speed = np.linalg.norm(linear_velocities(positions[a:b, hips], db.fps)[:, [0, 2]], axis=1)
        walking[a:b] = speed > 1.0
    assert share(db, "idle", walking) <= 0.02
    assert share(db, "crouch", np.ones(db.num_frames, dtype=bool)) > 0.01  # test2 has crouching


def test_cmu_manifests_build(mocap_dir):
    db = build_database(MANIFESTS / "cmu.yaml")
    assert db.skeleton.num_joints == 100
    assert db.num_ranges == 14
    assert db.frame_mask("walk").all()
    assert share(db, "moving_forward", np.ones(db.num_frames, dtype=bool)) >= 0.9
    other = build_database(MANIFESTS / "cmu-bvh11.yaml")
    assert other.skeleton.num_joints == 31
    assert other.fps == 30.0
    assert other.frame_mask("hop").sum() + other.frame_mask("walk").sum() == other.num_frames
