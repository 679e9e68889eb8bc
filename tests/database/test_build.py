"""Building databases from manifests of generated clips: ranges, tags, marks, features, errors."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import DatabaseError
from engine.database.build import build_database
from engine.database.manifest import manifest_from_text
from engine.motion.root import extract_root
from engine.motion.roles import bone_roles
from engine.motion.synth import generate_clip

MANIFEST = """\
name: synthetic
fps: 30
clips:
  - generated: walk_forward
    tags: {walk: all, start: [0, 15], late: "2.0s..3s"}
    block_transition_in: [0, 6]
  - generated: run_forward
    tags: {run: all}
    exclude: "3.5s.."
    cost_bias: 0.25
  - generated: idle
    tags: {stand: all}
    cost_bias: [{value: -0.5, frames: [10, 20]}]
  - generated: walk_strafe_left
    mirror: both
    tags: {strafe-left: all}
  - generated: crouch_walk
    name: sneak
"""


def write(tmp_path: Path, text: str, name: str = "db.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def db():
    return build_database(manifest_from_text(MANIFEST, "synthetic.yaml"))


def frames_of(name: str) -> int:
    return generate_clip(name, fps=30.0).num_frames


def test_ranges_follow_the_manifest(db):
    assert db.range_names == ("walk_forward", "run_forward", "idle", "walk_strafe_left", "walk_strafe_left_mirror", "sneak")
    lengths = np.diff(db.ranges, axis=1)[:, 0]
    expected = [frames_of(n) for n in ("walk_forward", "run_forward", "idle", "walk_strafe_left", "walk_strafe_left", "crouch_walk")]
    np.testing.assert_array_equal(lengths, expected)
    assert db.ranges[0, 0] == 0 and db.ranges[-1, 1] == db.num_frames
    np.testing.assert_array_equal(db.ranges[1:, 0], db.ranges[:-1, 1])
    assert db.fps == 30.0
    assert db.features.dtype == np.float32 and db.local_rotations.dtype == np.float32
    assert db.features.shape == (db.num_frames, 27)
    assert db.local_rotations.shape == (db.num_frames, db.skeleton.num_joints, 4)


def range_mask(db, name: str) -> np.ndarray:
    r = db.range_names.index(name)
    mask = np.zeros(db.num_frames, dtype=bool)
    mask[db.ranges[r, 0] : db.ranges[r, 1]] = True
    return mask


def test_manifest_tags_cover_exactly_their_spans(db):
    walk = range_mask(db, "walk_forward")
    np.testing.assert_array_equal(db.frame_mask("walk"), walk)
    start = np.zeros(db.num_frames, dtype=bool)
    start[db.ranges[0, 0] : db.ranges[0, 0] + 15] = True
    np.testing.assert_array_equal(db.frame_mask("start"), start)
    late = np.zeros(db.num_frames, dtype=bool)
    late[db.ranges[0, 0] + 60 : db.ranges[0, 0] + 90] = True  # 2.0 s .. 3 s at 30 fps
    np.testing.assert_array_equal(db.frame_mask("late"), late)
    np.testing.assert_array_equal(db.frame_mask("run"), range_mask(db, "run_forward"))


def test_mirrored_copies_swap_left_and_right_tags(db):
    np.testing.assert_array_equal(db.frame_mask("strafe-left"), range_mask(db, "walk_strafe_left"))
    np.testing.assert_array_equal(db.frame_mask("strafe-right"), range_mask(db, "walk_strafe_left_mirror"))


def test_marks(db):
    run = range_mask(db, "run_forward")
    start = db.ranges[1, 0]
    excluded = np.zeros(db.num_frames, dtype=bool)
    excluded[start + 105 : db.ranges[1, 1]] = True  # from 3.5 s to the end
    np.testing.assert_array_equal(db.excluded, excluded)
    block = np.zeros(db.num_frames, dtype=bool)
    block[0:6] = True
    np.testing.assert_array_equal(db.block_transition_in, block)
    bias = np.zeros(db.num_frames, dtype=np.float32)
    bias[run] = 0.25
    bias[db.ranges[2, 0] + 10 : db.ranges[2, 0] + 20] = -0.5
    np.testing.assert_array_equal(db.cost_bias, bias)


def share(db, query: str, within: np.ndarray) -> float:
    return float((db.frame_mask(query) & within).sum() / within.sum())


def test_auto_tags_on_known_motion(db):
    assert share(db, "fast", range_mask(db, "run_forward")) >= 0.8
    assert share(db, "slow", range_mask(db, "walk_forward")) >= 0.8
    assert share(db, "moving_forward", range_mask(db, "walk_forward")) >= 0.8
    assert share(db, "idle", range_mask(db, "idle")) >= 0.95
    assert share(db, "moving_left", range_mask(db, "walk_strafe_left")) >= 0.8
    assert share(db, "moving_right", range_mask(db, "walk_strafe_left_mirror")) >= 0.8
    assert share(db, "crouch", range_mask(db, "sneak")) >= 0.8
    assert share(db, "crouch", range_mask(db, "walk_forward")) == 0.0
    assert share(db, "turning_left | turning_right", range_mask(db, "walk_forward")) <= 0.05
    assert share(db, "airborne", range_mask(db, "walk_forward")) == 0.0


def test_features_zero_mean_and_group_scale(db):
    np.testing.assert_allclose(db.features.mean(axis=0), 0.0, atol=2e-5)
    std = db.features.astype(np.float64).std(axis=0)
    for c in db.feature_layout.channels:
        assert std[c.columns].mean() == pytest.approx(c.weight, rel=1e-4), c.name
    np.testing.assert_allclose(db.normalize(db.denormalize(db.features)), db.features, atol=1e-5)


def test_default_schema_layout(db):
    layout = db.feature_layout
    assert layout.names() == (
        "left_foot_position", "right_foot_position", "left_foot_velocity", "right_foot_velocity",
        "hips_velocity", "trajectory_position", "trajectory_direction",
    )
    assert [c.weight for c in layout.channels] == [0.75, 0.75, 1.0, 1.0, 1.0, 1.0, 1.5]
    assert layout.channel("trajectory_position").times == pytest.approx((1 / 3, 2 / 3, 1.0))
    assert layout.channel("left_foot_position").bone == db.header["roles"]["left_foot"]


def test_raw_features_match_the_contract(db):
    clip = generate_clip("walk_forward", fps=30.0)
    roles = bone_roles(clip.skeleton)
    root = extract_root(clip, roles)
    pos = clip.global_positions()
    raw = db.denormalize(db.features[db.ranges[0, 0] : db.ranges[0, 1]])
    layout = db.feature_layout
    i = 40
    foot = clip.skeleton.index(roles["left_foot"])
    expected = quat.inv_rotate(root.rotations[i], pos[i, foot] - root.positions[i])
    np.testing.assert_allclose(raw[i, layout.channel("left_foot_position").columns], expected, atol=1e-4)
    traj = raw[i, layout.channel("trajectory_position").columns]
    for k, step in enumerate((10, 20, 30)):
        local = quat.inv_rotate(root.rotations[i], root.positions[i + step] - root.positions[i])
        np.testing.assert_allclose(traj[2 * k : 2 * k + 2], local[[0, 2]], atol=1e-4)
    # Future samples past the end clamp to the last frame: the last frame sees no motion ahead.
    last = raw[-1]
    np.testing.assert_allclose(last[layout.channel("trajectory_position").columns], 0.0, atol=1e-4)
    np.testing.assert_allclose(last[layout.channel("trajectory_direction").columns], [0, 1, 0, 1, 0, 1], atol=1e-4)
    near_end = raw[-5, layout.channel("trajectory_position").columns]
    np.testing.assert_allclose(near_end[0:2], near_end[2:4], atol=1e-4)  # +20 and +30 frames both clamp


def test_mirrored_frames_mirror_features(db):
    a = db.ranges[db.range_names.index("walk_strafe_left")]
    b = db.ranges[db.range_names.index("walk_strafe_left_mirror")]
    raw_a = db.denormalize(db.features[a[0] : a[1]])
    raw_b = db.denormalize(db.features[b[0] : b[1]])
    layout = db.feature_layout
    flip3 = np.array([-1.0, 1.0, 1.0])
    for left, right in (("left_foot_position", "right_foot_position"), ("left_foot_velocity", "right_foot_velocity")):
        np.testing.assert_allclose(raw_b[:, layout.channel(left).columns], raw_a[:, layout.channel(right).columns] * flip3, atol=2e-3)
    np.testing.assert_allclose(raw_b[:, layout.channel("hips_velocity").columns],
                               raw_a[:, layout.channel("hips_velocity").columns] * flip3, atol=2e-3)
    flip2 = np.tile([-1.0, 1.0], 3)
    for name in ("trajectory_position", "trajectory_direction"):
        np.testing.assert_allclose(raw_b[:, layout.channel(name).columns], raw_a[:, layout.channel(name).columns] * flip2, atol=2e-3)


def test_build_is_deterministic(db):
    again = build_database(manifest_from_text(MANIFEST, "synthetic.yaml"))
    for name in ("features", "tag_bits", "local_rotations", "root_positions", "contacts", "feature_scale"):
        np.testing.assert_array_equal(getattr(again, name), getattr(db, name))
    assert again.header == db.header


def test_progress_is_reported():
    calls = []
    build_database(manifest_from_text("clips:\n  - generated: idle\n  - generated: walk_forward\n", "p.yaml"),
                   progress=lambda done, total, label: calls.append((done, total, label)))
    assert calls == [(1, 2, "generated:idle"), (2, 2, "generated:walk_forward")]


def test_more_than_64_tags_is_an_error():
    tags = ", ".join(f"t{i}: all" for i in range(60))
    text = f"clips:\n  - generated: idle\n    tags: {{{tags}}}\n"
    with pytest.raises(DatabaseError) as info:
        build_database(manifest_from_text(text, "many.yaml"))
    # 60 manifest tags + 11 default auto-tags (3 speed, 4 direction, 2 turning, crouch, airborne)
    assert "71 tags" in info.value.message and "at most 64" in info.value.message
    text = f"clips:\n  - generated: idle\n    tags: {{{tags}}}\nauto_tags: null\n"
    assert len(build_database(manifest_from_text(text, "many.yaml")).tag_names) == 60


def test_unknown_generated_clip_is_located():
    text = "clips:\n  - generated: idle\n  - generated: wlak_forward\n"
    with pytest.raises(DatabaseError) as info:
        build_database(manifest_from_text(text, "gen.yaml"))
    assert (info.value.path, info.value.line, info.value.col) == ("gen.yaml", 3, 16)
    assert info.value.hint == "did you mean 'walk_forward'?"


def test_missing_file_and_empty_glob_are_located(tmp_path):
    path = write(tmp_path, """\
        clips:
          - file: nowhere/*.bvh
        """)
    with pytest.raises(DatabaseError) as info:
        build_database(path)
    assert (info.value.line, info.value.col) == (2, 11)
    assert "matches no files" in info.value.message
    path = write(tmp_path, """\
        clips:
          - file: missing.bvh
        """)
    with pytest.raises(DatabaseError) as info:
        build_database(path)
    assert (info.value.line, info.value.col) == (2, 11)
    assert "not found" in info.value.message


def test_unknown_feature_bone_is_located():
    text = "clips:\n  - generated: idle\nfeatures:\n  - {kind: bone_position, bone: left_fot}\n"
    with pytest.raises(DatabaseError) as info:
        build_database(manifest_from_text(text, "f.yaml"))
    assert (info.value.line, info.value.col) == (4, 33)
    assert "left_foot" in info.value.hint


def test_clustering_query_with_unknown_tag_is_located():
    text = "clips:\n  - generated: idle\n    tags: {stand: all}\nclustering:\n  k: {stnad: 3}\n"
    with pytest.raises(DatabaseError) as info:
        build_database(manifest_from_text(text, "c.yaml"))
    assert (info.value.line, info.value.col) == (5, 7)
    assert info.value.hint == "did you mean 'stand'?"


def test_clustering_settings_reach_the_database():
    text = "clips:\n  - generated: walk_forward\n    tags: {walk: all}\nclustering:\n  k: {'walk ': 3}\n  seed: 5\n"
    db = build_database(manifest_from_text(text, "c.yaml"))
    assert db.header["clustering"]["k"] == {"walk": 3}
    assert db.clusters("walk").num_clusters == 3
    assert db.cluster_settings.seed == 5


def test_bvh_files_with_different_skeletons_are_rejected(tmp_path):
    from engine.motion.bvh import save_bvh
    from engine.motion.skeleton import Skeleton

    clip = generate_clip("walk_forward", fps=30.0)
    save_bvh(clip, tmp_path / "a.bvh")
    names = list(clip.skeleton.names)
    names[5] = names[5] + "_renamed"
    other = clip.with_motion(clip.local_rotations, clip.local_positions,
                             skeleton=Skeleton(tuple(names), clip.skeleton.parents, clip.skeleton.offsets))
    save_bvh(other, tmp_path / "b.bvh")
    path = write(tmp_path, """\
        clips:
          - file: a.bvh
            tags: {walk: all}
          - file: b.bvh
        """)
    with pytest.raises(DatabaseError) as info:
        build_database(path)
    assert (info.value.line, info.value.col) == (4, 11)
    assert "b.bvh" in info.value.message and repr(clip.skeleton.names[5]) in info.value.message
    # The same file twice is fine, and BVH input gives the same tags as generated input.
    path = write(tmp_path, """\
        clips:
          - file: "*a.bvh"
            tags: {walk: all}
            range: [10, 70]
        """)
    db = build_database(path)
    assert db.num_frames == 60 and db.frame_mask("walk").sum() == 60
    assert db.header["source_files"]["a.bvh"]


def test_root_from_shared_fk_equals_extract_root():
    clip = generate_clip("walk_turn_left_tight", fps=30.0)
    roles = bone_roles(clip.skeleton)
    expected = extract_root(clip, roles)
    got = extract_root(clip, roles, global_transforms=clip.global_transforms())
    for name in ("positions", "rotations", "directions", "velocities", "angular_velocities"):
        np.testing.assert_allclose(getattr(got, name), getattr(expected, name), atol=1e-12, err_msg=name)


def test_range_velocities_equal_per_range_differences():
    from engine.database.features import range_velocities
    from engine.motion.kinematics import linear_velocities

    rng = np.random.default_rng(2)
    values = rng.normal(size=(20, 3))
    ranges = np.array([[0, 7], [7, 8], [8, 10], [10, 20]])
    got = range_velocities(values, ranges, 30.0)
    for a, b in ranges:
        np.testing.assert_allclose(got[a:b], linear_velocities(values[a:b], 30.0), atol=1e-12)


def test_auto_tag_smoothing_and_runs_stay_inside_ranges():
    from engine.database import autotag
    from engine.database.features import frame_bounds

    ranges = np.array([[0, 10], [10, 20]])
    bounds = frame_bounds(ranges)
    values = np.concatenate([np.zeros(10), np.ones(10)])
    smoothed = autotag.smooth(values, 0.5, 30.0, bounds)
    np.testing.assert_array_equal(smoothed, values)  # no bleeding across the boundary
    np.testing.assert_allclose(autotag.smooth(values, 0.2, 30.0)[9], 3.0 / 7.0)  # one range: frames 6..12 average
    flying = np.zeros(20, dtype=bool)
    flying[8:12] = True  # 2 frames at the end of range 0, 2 at the start of range 1
    np.testing.assert_array_equal(autotag._runs_at_least(flying, 3, bounds[0]), np.zeros(20, dtype=bool))
    np.testing.assert_array_equal(autotag._runs_at_least(flying, 3), flying)


def test_build_errors_carry_diagnostic_codes(tmp_path):
    from engine.database.manifest import DIAGNOSTIC_CODES

    cases = {
        "clips:\n  - file: missing.bvh\n": "D201",
        "clips:\n  - generated: nope\n": "D202",
        "clips:\n  - generated: idle\n    range: [0, 1]\n": "D204",
        "clips:\n  - generated: idle\nfeatures:\n  - {kind: bone_velocity, bone: tail}\n": "D207",
        "clips:\n  - generated: idle\nskeleton: {roles: {hips: Pelvis}}\n": "D206",
    }
    for text, code in cases.items():
        path = write(tmp_path, text, "case.yaml")
        with pytest.raises(DatabaseError) as info:
            build_database(path)
        assert info.value.diagnostics[0].code == code, text
        assert code in DIAGNOSTIC_CODES


def test_spans_keep_their_meaning_through_trimming_and_resampling(tmp_path):
    from engine.motion.bvh import save_bvh

    save_bvh(generate_clip("walk_forward", fps=60.0), tmp_path / "walk60.bvh")
    path = write(tmp_path, """\
        fps: 30
        clips:
          - file: walk60.bvh
            range: [30, 150]          # source frames at 60 fps: 0.5 s .. 2.5 s
            tags:
              first: [0, 60]          # the file's first second: 0.5 s .. 1 s of the range
              middle: "1.0s..2.0s"
              everything: all
        """)
    db = build_database(path)
    assert db.num_frames == 60  # 119 source intervals of 1/60 s, sampled at 30 fps
    first = np.flatnonzero(db.frame_mask("first"))
    np.testing.assert_array_equal(first, np.arange(15))  # db frame i sits at 0.5 + i/30 s
    middle = np.flatnonzero(db.frame_mask("middle"))
    np.testing.assert_array_equal(middle, np.arange(15, 45))
    assert db.frame_mask("everything").all()


def test_custom_schema_with_past_samples_and_velocities():
    text = """\
clips:
  - generated: walk_forward
features:
  - {kind: trajectory_position, times: [-0.5, 0.5], weight: 2.0}
  - {kind: trajectory_velocity, times: [0.0, 1.0], group: motion}
  - {kind: bone_velocity, bone: head, group: motion, name: head_speed}
  - {kind: bone_position, bone: RightHand}
"""
    db = build_database(manifest_from_text(text, "custom.yaml"))
    layout = db.feature_layout
    assert layout.names() == ("trajectory_position", "trajectory_velocity", "head_speed", "RightHand_position")
    assert db.num_features == 4 + 4 + 3 + 3
    assert layout.channel("head_speed").group == "motion"
    raw = db.denormalize(db.features)
    # The past sample of the first frame clamps to the first frame itself.
    np.testing.assert_allclose(raw[0, 0:2], 0.0, atol=1e-5)
    assert abs(raw[40, 1]) > 0.3  # half a second ago the character was well behind (-z)
    assert raw[40, 1] < 0 < raw[40, 3]
    # trajectory_velocity at +0 s is the root velocity now, in root space: walking forward along +z.
    assert raw[40, 5] == pytest.approx(1.3, abs=0.2)
    # A shared group gets one scale: the mean std over its 7 columns equals the weight (1.0).
    std = db.features.astype(np.float64).std(axis=0)
    motion = np.r_[4:8, 8:11]
    assert std[motion].mean() == pytest.approx(1.0, rel=1e-4)
    assert std[0:4].mean() == pytest.approx(2.0, rel=1e-4)


def test_contact_settings_reach_the_detector(db):
    walk = range_mask(db, "walk_forward")
    assert 0.3 < db.contacts[walk].mean() < 0.9  # walking: each foot down a good part of the cycle
    assert not db.contacts[walk].all(axis=1).all() and db.contacts[walk].any(axis=1).all()
    strict = build_database(manifest_from_text(
        "clips:\n  - generated: walk_forward\ncontacts: {speed_threshold: 0.01, hysteresis: 0.0, ground_window: 0}\n",
        "c.yaml"))
    assert strict.contacts.mean() < db.contacts[walk].mean()


def test_range_names_for_globs_names_and_mirrors(tmp_path):
    from engine.motion.bvh import save_bvh

    for name in ("walk_forward", "idle"):
        save_bvh(generate_clip(name, fps=30.0), tmp_path / f"{name}.bvh")
    path = write(tmp_path, """\
        clips:
          - file: "*.bvh"
            name: takes
            mirror: both
          - file: idle.bvh
          - file: idle.bvh
            name: still
        """)
    db = build_database(path)
    assert db.range_names == ("takes/idle", "takes/idle_mirror", "takes/walk_forward", "takes/walk_forward_mirror",
                              "idle", "still")
    assert db.header["num_sources"] == 2  # the same file listed three times is one source
