"""`statematch demo` end to end, and the packaged demo manifest building into a database."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from engine.cli.main import main
from engine.data import demo_manifest_path
from engine.motion.bvh import load_bvh
from engine.motion.synth import CLIP_NAMES, generate_clip
from engine.viz.gltf import read_accessor, read_glb


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    env = {**os.environ, "STATEMATCH_CACHE_DIR": str(out.parent / "cache")}
    result = subprocess.run(
        [sys.executable, "-m", "engine", "demo", "--out", str(out)], capture_output=True, text=True, timeout=120, env=env
    )
    assert result.returncode == 0, result.stderr
    return out, result.stdout


def test_demo_writes_every_output(demo):
    out, stdout = demo
    for name in ("index.html", "motion.bvh", "motion.glb", "metrics.json", "events.jsonl", "frames.npz"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert f"generated {len(CLIP_NAMES)} procedural clips" in stdout
    assert re.search(r"foot skate of the generated clips: mean [\d.]+ cm/s, max [\d.]+ cm/s", stdout)
    assert "states idle -> walk -> crouch -> walk -> run" in stdout
    assert re.search(r"demo database: \d+ frames in 27 ranges, \d+ tags, 27-D features, built in", stdout)


def test_demo_metrics_are_real_measurements(demo):
    out, stdout = demo
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["generated_clips"] == len(CLIP_NAMES)
    assert metrics["generated_frames"] == sum(generate_clip(n).num_frames for n in CLIP_NAMES)
    assert metrics["foot_skate_cm_s"]["generated_max"] <= 1.0
    # The summary prints the same numbers the file holds.
    assert f"max {metrics['foot_skate_cm_s']['generated_max']:.3f} cm/s" in stdout
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        n = frames["t"].shape[0]
        assert metrics["frames"] == n and frames["global_positions"].shape == (n, 22, 3)
        root = frames["root_positions"]
        travelled = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1).sum()
        assert metrics["distance_m"] == pytest.approx(travelled)
        assert set(frames["state"]) == {"idle", "walk", "run", "crouch"}
        assert frames["desired_trajectory"].shape == (n, 3, 3)
        assert frames["jumped"].sum() == metrics["cuts"]


def test_demo_events_follow_the_states(demo):
    out, _ = demo
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    times = [e["t"] for e in events]
    assert times == sorted(times)
    entered = [e["state"] for e in events if e["type"] == "state_entered"]
    assert entered == ["idle", "walk", "crouch", "walk", "run"]
    kinds = {e["type"] for e in events}
    assert {"montage_started", "notify", "montage_ended", "jump"} <= kinds


def test_demo_bvh_and_glb_load_back(demo):
    out, _ = demo
    clip = load_bvh(out / "motion.bvh")
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        assert clip.num_frames == frames["t"].shape[0]
        assert tuple(clip.skeleton.names) == tuple(frames["joint_names"])
        np.testing.assert_allclose(clip.global_positions(), frames["global_positions"], atol=2e-3)
    doc, binary = read_glb(out / "motion.glb")
    assert [a["name"] for a in doc["animations"]] == ["demo", *CLIP_NAMES]
    hips = doc["animations"][0]["channels"][1]
    assert hips["target"] == {"node": 0, "path": "translation"}
    data = read_accessor(doc, binary, doc["animations"][0]["samplers"][hips["sampler"]]["output"])
    np.testing.assert_allclose(data, clip.local_positions[:, 0], atol=1e-4)


def test_demo_page_embeds_the_run(demo):
    out, _ = demo
    html = (out / "index.html").read_text()
    assert not re.search(r"https?://", html)
    assert '"title":"statematch demo"' in html and '"crouch"' in html


def test_demo_in_process_with_another_fps(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("STATEMATCH_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["demo", "--out", str(tmp_path / "d"), "--fps", "30"]) == 0
    assert json.loads((tmp_path / "d" / "metrics.json").read_text())["fps"] == 30.0
    assert main(["demo", "--out", str(tmp_path / "d2"), "--fps", "30"]) == 0  # second run: the cached database
    assert "loaded from the cache" in capsys.readouterr().out
    assert json.loads((tmp_path / "d2" / "metrics.json").read_text())["database"]["from_cache"] is True
    assert main(["demo", "--out", str(tmp_path / "d3"), "--no-cache"]) == 0
    assert json.loads((tmp_path / "d3" / "metrics.json").read_text())["database"]["from_cache"] is False
    assert main(["demo", "--out", str(tmp_path / "e"), "--fps", "0"]) == 1
    assert "--fps must be positive" in capsys.readouterr().err


def test_demo_manifest_lists_every_clip_and_builds(tmp_path):
    from engine.database.build import build_database
    from engine.database.manifest import load_manifest

    manifest = load_manifest(demo_manifest_path())
    assert [entry.generated for entry in manifest.clips] == list(CLIP_NAMES)
    db = build_database(demo_manifest_path())
    assert db.num_ranges == len(CLIP_NAMES)
    for tag in ("idle", "walk", "run", "crouch", "wave", "strafe_left", "strafe_right", "backward",
                "turn_left", "turn_right", "start", "stop"):
        assert tag in db.tag_names and db.frame_mask(tag).any(), tag
    assert not (db.frame_mask("walk") & db.frame_mask("run")).any()
    # The wave is exactly the wave clip, resampled to the manifest's 30 fps.
    assert db.frame_mask("wave").sum() == generate_clip("wave", fps=30.0).num_frames
    # Starts stand still before they walk off: their first frames are idle, not walk.
    start = db.range_names.index("walk_start")
    first = db.ranges[start][0]
    assert db.frame_mask("idle")[first] and not db.frame_mask("walk")[first]
