"""`statematch demo` end to end (installed console script and in process), the packaged demo graph and
scenario, and the packaged demo manifest building into a database."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from engine.cli.main import main
from engine.data import demo_manifest_path
from engine.motion.bvh import load_bvh
from engine.motion.synth import CLIP_NAMES, generate_clip
from engine.viz.demo import DEMO_GRAPH, DEMO_SCENARIO, OUTPUT_FILES
from engine.viz.gltf import read_accessor, read_glb

DEMO_STATES = {"idle", "walk", "run", "crouch", "waving"}


def _console_script() -> str:
    """The installed `statematch` entry point (beside this interpreter, else on PATH)."""
    beside = Path(sys.executable).with_name("statematch")
    found = str(beside) if beside.is_file() else shutil.which("statematch")
    if found is None:
        pytest.skip("the `statematch` console script is not installed (pip install -e .)")
    return found


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """`statematch demo --out OUT` run by the console script in a fresh folder with an empty cache."""
    work = tmp_path_factory.mktemp("demo")
    env = {**os.environ, "STATEMATCH_CACHE": str(work / "cache")}
    result = subprocess.run([_console_script(), "demo", "--out", "out"], capture_output=True, text=True,
                            timeout=120, env=env, cwd=work)
    assert result.returncode == 0, result.stderr
    return work / "out", result.stdout


def _events(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]


def test_demo_writes_every_output(demo):
    out, stdout = demo
    for name in OUTPUT_FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert "wrote index.html, motion.bvh, motion.glb, metrics.json, events.jsonl, frames.npz to out/" in stdout
    # A fresh cache: the demo database was built, not loaded.
    assert re.search(r"database: 3567 frames in 27 ranges, 27-D features \(packaged demo manifest, built in", stdout)


def test_demo_metrics_and_summary_agree(demo):
    out, stdout = demo
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("foot_skate_cm_s", "locked_skate_cm_s", "touchdown_skid_m_s", "acc_p99_ratio", "direction_compliance",
                "tracking_error_m", "heading_response_s", "speed_response_s", "raw_foot_skate_cm_s",
                "tag_compliance", "jumps_per_s", "mean_segment_s", "raw_locked_skate_cm_s", "state_changes",
                "tag_compliance_by_state", "montage_events", "states", "state_path", "searches", "jumps"):
        assert key in metrics, key
    assert metrics["tag_compliance"] == 100.0
    assert set(metrics["tag_compliance_by_state"]) == DEMO_STATES
    assert all(v == 1.0 for v in metrics["tag_compliance_by_state"].values())
    events = _events(out)
    assert metrics["searches"] == sum(e["type"] == "search" for e in events) > 0
    assert metrics["jumps"] == sum(e["type"] == "jump" for e in events) > 0
    assert f"searches: {metrics['searches']}, jumps: {metrics['jumps']}" in stdout
    assert "tag compliance 100.0 %" in stdout
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        n = frames["t"].shape[0]
        assert metrics["frames"] == n == 1710 and frames["global_positions"].shape == (n, 22, 3)
        states = frames["state"]
        assert set(states) == DEMO_STATES and frames["in_subset"].all()
        dt = np.diff(np.concatenate([[0.0], frames["t"]]))
        for name, entry in metrics["states"].items():
            assert entry["seconds"] == pytest.approx(dt[states == name].sum())
            assert f"{name} {entry['seconds']:.1f} s ({entry['visits']}x)" in stdout
        # The character went somewhere: walking, running and crouching cover ground.
        root = frames["root_positions"]
        assert np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1).sum() > 20.0
        assert frames["desired_trajectory"].shape[:1] == (n,) and frames["matched_trajectory"].shape[:1] == (n,)
    assert "path: " + " -> ".join(metrics["state_path"]) in stdout


def test_demo_events_enter_every_state_and_wave(demo):
    out, _ = demo
    events = _events(out)
    times = [e["t"] for e in events]
    assert times == sorted(times)
    entered = [e["state"] for e in events if e["type"] == "state_entered"]
    assert set(entered) == DEMO_STATES and entered[0] == "idle"
    # Wave while walking, and again standing: each wave plays the montage to its end.
    assert [(a, b) for a, b in zip(entered, entered[1:]) if b == "waving"] == [("walk", "waving"), ("idle", "waving")]
    wave = [e for e in events if e.get("montage") == "wave"]
    kinds = [e["type"] for e in wave]
    assert kinds.count("notify") == kinds.count("montage_blending_out") == kinds.count("montage_ended") == 2
    assert all(e["name"] == "hand_up" for e in wave if e["type"] == "notify")
    # The montage's blend-out is what sends the machine back to walking / standing.
    exits = [e for e in events if e["type"] == "state_exited" and e["state"] == "waving"]
    assert [e["transition"] for e in exits] == ["wave_walk_on", "waved"]


def test_demo_bvh_and_glb_load_back(demo):
    out, _ = demo
    clip = load_bvh(out / "motion.bvh")
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        assert clip.num_frames == frames["t"].shape[0]
        assert clip.fps == pytest.approx(60.0)
        assert tuple(clip.skeleton.names) == tuple(frames["joint_names"])
        np.testing.assert_allclose(clip.global_positions(), frames["global_positions"], atol=2e-3)
    doc, binary = read_glb(out / "motion.glb")
    assert doc["asset"]["version"] == "2.0"
    assert [a["name"] for a in doc["animations"]] == ["demo"]
    names = [node.get("name") for node in doc["nodes"]]
    assert set(clip.skeleton.names) <= set(names)
    animation = doc["animations"][0]
    hips = next(c for c in animation["channels"] if c["target"]["path"] == "translation")
    assert names[hips["target"]["node"]] == clip.skeleton.names[0]
    sampler = animation["samplers"][hips["sampler"]]
    np.testing.assert_allclose(read_accessor(doc, binary, sampler["output"]), clip.local_positions[:, 0], atol=1e-4)
    assert len(read_accessor(doc, binary, sampler["input"])) == clip.num_frames


def test_demo_page_embeds_the_run(demo):
    out, _ = demo
    html = (out / "index.html").read_text()
    assert not re.search(r"https?://", html)
    assert '"title":"statematch demo: demo"' in html
    match = re.search(r'"state":\{"names":(\[[^\]]*\])', html)
    assert match and set(json.loads(match.group(1))) == DEMO_STATES
    assert '"type":"montage_ended"' in html


def test_demo_in_process_cache_fps_and_determinism(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    assert main(["demo", "--out", str(tmp_path / "a"), "--fps", "30"]) == 0
    first = capsys.readouterr().out
    assert "packaged demo manifest, built in" in first and "frames at 30 Hz" in first
    assert main(["demo", "--out", str(tmp_path / "b"), "--fps", "30"]) == 0  # second run: the cached database
    assert "packaged demo manifest, loaded from the cache in" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert metrics["fps"] == 30.0 and metrics["frames"] == 855
    # Same inputs, same outputs, bit for bit, whether the database was built or loaded from the cache.
    for name in ("metrics.json", "events.jsonl", "motion.bvh", "motion.glb", "index.html"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    with np.load(tmp_path / "a" / "frames.npz") as a, np.load(tmp_path / "b" / "frames.npz") as b:
        for name in a.files:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert main(["demo", "--out", str(tmp_path / "c"), "--no-cache", "--fps", "30"]) == 0
    assert "packaged demo manifest, built in" in capsys.readouterr().out


def test_demo_on_user_files(tmp_path, capsys, monkeypatch):
    """--graph / --manifest / --scenario go through the same run (here: copies of the packaged files)."""
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    graph = tmp_path / "mine.yaml"
    graph.write_text(DEMO_GRAPH.read_text().replace("name: demo", "name: mine")
                     .replace("database: manifest.yaml", f"database: {demo_manifest_path()}"))
    scenario = tmp_path / "short.yaml"
    scenario.write_text("name: short\nduration: 4.0\nkeys:\n  - {t: 0.0, stick: [0, 0]}\n"
                        "  - {t: 1.0, stick: [0, 1]}\n  - {t: 3.0, stick: [1, 0]}\n")
    assert main(["demo", "--graph", str(graph), "--scenario", str(scenario), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "graph mine, scenario short: 240 frames at 60 Hz" in out
    assert str(demo_manifest_path()) in out  # the graph's own database
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["state_path"][:2] == ["idle", "walk"] and "run" in metrics["state_path"]
    assert list((tmp_path / "cache").glob("demo-*.npz")), "the manifest's store is cached"
    assert main(["demo", "--graph", str(graph), "--manifest", str(demo_manifest_path()),
                 "--scenario", str(scenario), "--out", str(tmp_path / "p")]) == 0
    assert "(" + str(demo_manifest_path()) + ", loaded" in capsys.readouterr().out


def test_demo_bad_input_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    assert main(["demo", "--out", str(tmp_path / "e"), "--fps", "0"]) == 1
    assert "--fps must be positive" in capsys.readouterr().err
    graph = tmp_path / "g.yaml"
    graph.write_text(DEMO_GRAPH.read_text())
    assert main(["demo", "--graph", str(graph), "--out", str(tmp_path / "e")]) == 1
    assert "pass --scenario" in capsys.readouterr().err
    scenario = tmp_path / "s.yaml"
    scenario.write_text("duration: 2.0\nkeys:\n  - {t: 0.5, variables: {crouh: true}}\n")
    assert main(["demo", "--scenario", str(scenario), "--out", str(tmp_path / "e")]) == 1
    err = capsys.readouterr().err
    assert "s.yaml:3" in err and "crouh" in err and "crouch" in err  # located, with a did-you-mean
    assert not (tmp_path / "e").exists()


def test_packaged_demo_graph_validates_clean(capsys):
    assert main(["validate", str(DEMO_GRAPH), "--database", str(demo_manifest_path()), "--strict"]) == 0
    assert "no problems" in capsys.readouterr().out
    assert main(["validate", str(DEMO_GRAPH), "--strict"]) == 0
    assert DEMO_SCENARIO.is_file()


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


def test_demo_open_hands_the_page_to_the_browser(tmp_path, capsys, monkeypatch):
    import engine.cli.cmd_demo as cmd_demo

    opened: list[str] = []
    monkeypatch.setattr(cmd_demo.webbrowser, "open", opened.append)
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    assert main(["demo", "--out", str(tmp_path / "o"), "--fps", "20", "--open"]) == 0
    assert opened == [(tmp_path / "o" / "index.html").resolve().as_uri()]
    assert "(or run with --open)" not in capsys.readouterr().out


@pytest.mark.slow
def test_demo_on_bandai_with_a_wave(mocap_dir, tmp_path, capsys, monkeypatch):
    """The user's path on real data: graphs/character.yaml (its manifest built into a fresh cache) through
    the walk-wave-stop scenario."""
    repo = Path(__file__).resolve().parents[2]
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    assert main(["demo", "--graph", str(repo / "graphs" / "character.yaml"),
                 "--scenario", str(repo / "graphs" / "scenarios" / "walk_wave_stop.yaml"),
                 "--out", str(tmp_path / "o")]) == 0
    stdout = capsys.readouterr().out
    assert "graph character, scenario walk_wave_stop: 720 frames at 60 Hz" in stdout
    out = tmp_path / "o"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["tag_compliance"] == 100.0
    assert {"idle", "walk", "waving"} <= set(metrics["states"])
    assert metrics["montages"]["wave"]["montage_ended"] == 1
    clip = load_bvh(out / "motion.bvh")
    with np.load(out / "frames.npz", allow_pickle=False) as frames:
        assert clip.num_frames == frames["t"].shape[0] == 720
        assert tuple(clip.skeleton.names) == tuple(frames["joint_names"])
    doc, _ = read_glb(out / "motion.glb")
    assert set(clip.skeleton.names) <= {node.get("name") for node in doc["nodes"]}
