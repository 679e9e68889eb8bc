"""`statematch rollout`: shards readable by our BVH reader and np.load, resumable, deterministic by seed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.cli.main import main
from engine.distributed import rollout as ro
from engine.motion.bvh import load_bvh

def _specs(store, seed=5, count=3):
    chars = ro.characters([("database", str(store))], variants=1, seed=seed)
    return ro.plan(chars, ro.random_scenarios(count, seed=seed, duration=2.0), fps=30.0)

def _motion(folder):
    return {p.parent.name: p.read_text() for p in sorted((folder / "shards").glob("*/motion.bvh"))}

def test_cli_rollout_writes_readable_shards_and_a_manifest(demo_store, short_scenarios, tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["rollout", "--out", str(out), "--database", str(demo_store), "--scenarios", str(short_scenarios[0]),
                 "--random", "1", "--random-duration", "2", "--characters", "2", "--seed", "1"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["shards_total"] == manifest["shards_done"] == 4  # 2 characters x (1 file + 1 random)
    yaws = {row["character"]["start_yaw_deg"] for row in manifest["shards"]}
    assert len(yaws) == 2 and 0.0 in yaws
    for row in manifest["shards"]:
        folder = out / row["path"]
        clip = load_bvh(folder / "motion.bvh")
        frames = np.load(folder / "frames.npz", allow_pickle=False)
        assert clip.num_frames == len(frames["t"]) == row["frames"] > 0
        assert frames["global_positions"].shape[1] == clip.skeleton.num_joints
        assert json.loads((folder / "metrics.json").read_text())["tag_compliance"] == 100.0
    assert "4 shard(s) written" in capsys.readouterr().out

def test_rollout_resumes_after_an_interrupted_run(demo_store, tmp_path):
    specs = _specs(demo_store)
    whole = tmp_path / "whole"
    ro.rollout(specs, whole)

    out = tmp_path / "part"

    def stop_after_two(name, done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ro.rollout(specs, out, progress=stop_after_two)
    manifest = json.loads((out / "manifest.json").read_text())
    assert [r["status"] for r in manifest["shards"]] == ["done", "done", "pending"]
    # A shard caught half-written (its temporary folder) and a damaged finished one are both redone.
    (out / "shards" / f".{specs[2].id}.tmp-999").mkdir()
    (out / "shards" / f".{specs[2].id}.tmp-999" / "motion.bvh").write_text("HIERARCHY\n")
    (out / "shards" / specs[1].id / "frames.npz").unlink()
    report = ro.rollout(specs, out)
    assert report.skipped == (specs[0].id,)
    assert set(report.written) == {specs[1].id, specs[2].id}
    assert not list((out / "shards").glob(".*"))
    assert _motion(out) == _motion(whole)
    assert ro.rollout(specs, out).written == ()  # nothing left to do

def test_rollout_is_deterministic_with_a_seed(demo_store, tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    ro.rollout(_specs(demo_store, seed=5), a)
    ro.rollout(_specs(demo_store, seed=5), b)
    ro.rollout(_specs(demo_store, seed=6), c)
    assert _motion(a) == _motion(b)
    for shard in _motion(a):
        fa = np.load(a / "shards" / shard / "frames.npz", allow_pickle=False)
        fb = np.load(b / "shards" / shard / "frames.npz", allow_pickle=False)
        assert all(np.array_equal(fa[k], fb[k]) for k in fa.files)
    assert list(_motion(c).values()) != list(_motion(a).values())

def test_changed_options_redo_only_the_changed_shards(demo_store, tmp_path):
    specs = _specs(demo_store, count=2)
    ro.rollout(specs, tmp_path)
    faster = ro.plan([specs[0].character], [ro.random_scenarios(2, seed=5, duration=2.0)[0]], fps=20.0)
    report = ro.rollout(faster + specs[1:], tmp_path)
    assert report.written == (faster[0].id,) and report.skipped == (specs[1].id,)

def test_rollout_on_ray_writes_the_serial_shards(ray_local, demo_store, tmp_path):
    specs = _specs(demo_store, count=2)
    ro.rollout(specs, tmp_path / "serial")
    report = ro.rollout(specs, tmp_path / "ray", workers=2)
    assert sorted(report.written) == sorted(s.id for s in specs)
    assert _motion(tmp_path / "ray") == _motion(tmp_path / "serial")

def test_rollout_needs_a_character_and_a_scenario(demo_store, tmp_path, capsys):
    assert main(["rollout", "--out", str(tmp_path), "--random", "1"]) == 1
    assert "at least one character" in capsys.readouterr().err
    assert main(["rollout", "--out", str(tmp_path), "--database", str(demo_store)]) == 1
    assert "at least one scenario" in capsys.readouterr().err
