"""The self-contained viewer page: payload building, and the page itself in a real headless Chromium."""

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

from engine.core.errors import StatematchError
from engine.motion.synth import generate_clip
from engine.motion.synth.sequence import stitch_clips
from engine.viz.rundir import write_run_dir
from engine.viz.viewer import load_run, viewer_payload, write_viewer

sys.path.insert(0, str(Path(__file__).parent))
from pngread import read_png  # noqa: E402

STATES = ("idle_state", "walk_state", "run_state")


def _run_arrays(full: bool = True) -> tuple[dict, list[dict]]:
    pieces = [generate_clip(n, fps=30.0) for n in ("idle", "walk_forward", "run_forward")]
    clip, ranges = stitch_clips(pieces)
    n = clip.num_frames
    g = clip.global_positions()
    root = g[:, 0] * np.array([1.0, 0.0, 1.0])
    arrays = {
        "t": np.arange(n) / 30.0,
        "joint_names": np.array(clip.skeleton.names),
        "parents": clip.skeleton.parents,
        "global_positions": g.astype(np.float32),
    }
    events: list[dict] = []
    if full:
        segment = np.searchsorted(ranges[:, 1], np.arange(n), side="right")
        ahead = np.clip(np.arange(n)[:, None] + np.array([10, 20, 30]), 0, n - 1)
        jumped = np.zeros(n, dtype=bool)
        jumped[ranges[1:, 0]] = True
        arrays.update(
            root_positions=root, root_yaw=np.zeros(n), sim_positions=root + 0.05,
            desired_trajectory=root[ahead], matched_trajectory=root[ahead] + 0.1,
            db_frame=np.arange(n), range_index=segment, state=np.array([STATES[i] for i in segment]),
            searched=np.arange(n) % 3 == 0, jumped=jumped,
        )
        for i, (a, _) in enumerate(ranges):
            events.append({"t": a / 30.0, "frame": int(a), "type": "state_entered", "state": STATES[i]})
        events.append({"t": 12.0, "frame": 360, "type": "notify", "name": "</script><b>x"})
        events.append({"t": 12.5, "frame": 375, "type": "montage_ended", "montage": "wave"})
    return arrays, events


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    arrays, events = _run_arrays(full=True)
    out = write_run_dir(tmp_path_factory.mktemp("run"), arrays, events, {"foot_skate_cm_s": 0.5, "jumps": 2})
    write_viewer(out)
    return out


@pytest.fixture(scope="module")
def bare_run_dir(tmp_path_factory):
    arrays, _ = _run_arrays(full=False)
    out = tmp_path_factory.mktemp("bare")
    np.savez(out / "frames.npz", **arrays)  # no events.jsonl, no metrics.json, no optional arrays
    write_viewer(out)
    return out


# ---- the page as text ----

def test_page_is_self_contained(run_dir):
    html = (run_dir / "index.html").read_text()
    assert not re.search(r"https?://", html)
    assert not re.search(r"\b(fetch|XMLHttpRequest|WebSocket|EventSource|importScripts)\s*\(", html)
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)\s*=", html)
    assert "Content-Security-Policy" in html and "default-src 'none'" in html
    # Event text cannot close the data script early.
    data = html.split('<script id="statematch-data" type="application/json">', 1)[1].split("</script>", 1)[0]
    payload = json.loads(data)
    assert payload["events"][-2]["name"] == "</script><b>x"


def test_payload_round_trips_the_arrays(run_dir):
    run = load_run(run_dir)
    payload = viewer_payload(run)
    import base64

    positions = np.frombuffer(base64.b64decode(payload["positions"]), dtype="<f4")
    np.testing.assert_array_equal(positions, run["arrays"]["global_positions"].reshape(-1))
    assert payload["state"]["names"] == sorted(STATES)
    index = np.frombuffer(base64.b64decode(payload["state"]["index"]), dtype="<i4")
    assert [payload["state"]["names"][i] for i in index] == list(run["arrays"]["state"])
    assert payload["desired_trajectory"]["samples"] == 3 and payload["metrics"]["jumps"] == 2


def test_missing_optional_data_is_left_out(bare_run_dir):
    payload = viewer_payload(load_run(bare_run_dir))
    for key in ("state", "desired_trajectory", "matched_trajectory", "root_positions", "searched", "jumped"):
        assert key not in payload
    assert payload["events"] == [] and payload["metrics"] == {}


def test_bad_run_directories_raise_located_errors(tmp_path):
    with pytest.raises(StatematchError, match="no frames.npz"):
        load_run(tmp_path)
    np.savez(tmp_path / "frames.npz", t=np.zeros(3))
    with pytest.raises(StatematchError, match="lacks the array"):
        load_run(tmp_path)
    arrays, _ = _run_arrays(full=False)
    np.savez(tmp_path / "frames.npz", **arrays)
    (tmp_path / "events.jsonl").write_text('{"t": 0, "type": "x"}\n{oops\n')
    with pytest.raises(StatematchError) as info:
        load_run(tmp_path)
    assert info.value.line == 2 and info.value.path.endswith("events.jsonl")


def test_view_command_writes_the_page(run_dir, tmp_path, capsys):
    from engine.cli.main import main

    target = tmp_path / "page.html"
    assert main(["view", str(run_dir), "--out", str(target), "--title", "my run"]) == 0
    assert f"wrote {target}" in capsys.readouterr().out
    assert '"title":"my run"' in target.read_text()
    assert main(["view", str(tmp_path / "nowhere")]) == 1
    assert "no frames.npz" in capsys.readouterr().err


# ---- the page in a real browser ----

def _chromium() -> str:
    for name in (os.environ.get("STATEMATCH_CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    pytest.skip("no Chromium found (install the Debian `chromium` package or set STATEMATCH_CHROMIUM)")


def _browse(page: Path, tmp_path: Path, *args: str, hash_: str = "") -> subprocess.CompletedProcess:
    cmd = [
        _chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-dev-shm-usage", "--enable-logging=stderr", "--v=0", f"--user-data-dir={tmp_path / 'profile'}",
        "--window-size=800,500", "--virtual-time-budget=1500", *args, page.resolve().as_uri() + hash_,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=tmp_path)


def _console_errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if "CONSOLE" in line and ("ERROR" in line or "Uncaught" in line)]


def _screenshot(page: Path, tmp_path: Path, name: str, hash_: str) -> np.ndarray:
    shot = tmp_path / name
    result = _browse(page, tmp_path, f"--screenshot={shot}", hash_=hash_)
    assert shot.is_file(), result.stderr[-2000:]
    assert not _console_errors(result.stderr)
    return read_png(shot.read_bytes())


def test_page_loads_without_errors_and_lists_the_states(run_dir, tmp_path):
    result = _browse(run_dir / "index.html", tmp_path, "--dump-dom", hash_="#t=8")
    dom = result.stdout
    assert 'data-viewer-ready="1"' in dom, result.stderr[-2000:]
    assert not re.search(r"<body[^>]*data-viewer-errors", dom) and not _console_errors(result.stderr)
    labels = re.findall(r'<span class="state-label"[^>]*>([^<]+)</span>', dom)
    assert sorted(labels) == sorted(STATES)
    assert re.search(r"ready: \d+ frames, 22 joints", dom)
    # The frame panel shows the state active at t = 8 s (the walk segment: idle lasts 6 s).
    assert re.search(r"<td>state</td><td>walk_state</td>", dom)
    assert "8.000 s" in dom
    # Recent events list what happened up to t = 8 s, newest first, and nothing later.
    recent = re.search(r'<div id="events">(.*?)</div></div>', dom).group(1)
    assert re.findall(r"state_entered  (\w+)", recent) == ["walk_state", "idle_state"]
    assert "notify" not in recent


def test_canvas_is_drawn_and_changes_along_the_timeline(run_dir, tmp_path):
    early = _screenshot(run_dir / "index.html", tmp_path, "early.png", "#t=0.5")
    late = _screenshot(run_dir / "index.html", tmp_path, "late.png", "#t=9")
    view = early[:360, :500]  # the 3D view, left of the side panel and above the timeline
    colours = np.unique(view.reshape(-1, view.shape[2]), axis=0)
    assert len(colours) > 50
    # The skeleton colours are on screen (left side blue, right side orange).
    assert np.any(np.all(np.abs(view[..., :3].astype(int) - (0x5A, 0xB4, 0xFF)) < 12, axis=-1))
    assert np.any(np.all(np.abs(view[..., :3].astype(int) - (0xFF, 0x9A, 0x5A)) < 12, axis=-1))
    changed = np.any(early[:360, :500] != late[:360, :500], axis=-1).mean()
    assert changed > 0.01


def test_page_without_optional_arrays_still_plays(bare_run_dir, tmp_path):
    result = _browse(bare_run_dir / "index.html", tmp_path, "--dump-dom", hash_="#t=1")
    assert 'data-viewer-ready="1"' in result.stdout, result.stderr[-2000:]
    assert not re.search(r"<body[^>]*data-viewer-errors", result.stdout) and not _console_errors(result.stderr)
    assert "none (no state in this run)" in result.stdout and "no events in this run" in result.stdout


def test_a_network_request_would_be_caught(run_dir, tmp_path):
    # The check above is only worth something if a request does show up: inject one and look.
    html = (run_dir / "index.html").read_text()
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("</body>", '<script>fetch("https://example.invalid/x");</script></body>'))
    result = _browse(probe, tmp_path, "--dump-dom")
    assert re.search(r"<body[^>]*data-viewer-errors=\"[1-9]", result.stdout)
    assert "blocked request" in result.stdout or "Failed to fetch" in result.stdout


@pytest.fixture(scope="module")
def runner_dir(tmp_path_factory):
    """A real motion-matching run on the packaged demo database, written by the eval runner."""
    from engine.data import demo_manifest_path
    from engine.database.build import build_database
    from engine.eval.runner import run_scenario, steps, write_run
    from engine.eval.scenario import ScriptedInput, parse_scenario
    from engine.runtime.character import Character

    db = build_database(demo_manifest_path())
    script = ScriptedInput(parse_scenario(
        "name: short\nduration: 3.0\nkeys:\n  - {t: 0.0, stick: [0, 0]}\n  - {t: 0.5, stick: [0, 1]}\n"
        "  - {t: 2.0, stick: [1, 0]}\n", "short"))
    record = run_scenario(Character(db), script, steps(script.duration, 30.0), db)
    out = write_run(record, db, tmp_path_factory.mktemp("mm"), 30.0)
    write_viewer(out)
    return out


def test_viewer_reads_runs_written_by_the_eval_runner(runner_dir, tmp_path):
    payload = viewer_payload(load_run(runner_dir))
    assert payload["frames"] == 90 and payload["joints"] == 22
    assert payload["desired_trajectory"]["samples"] == payload["matched_trajectory"]["samples"] == 3
    assert "state" not in payload  # no graph in this run: the empty `state` array means "not recorded"
    assert any(e["type"] == "search" for e in payload["events"])
    result = _browse(runner_dir / "index.html", tmp_path, "--dump-dom", hash_="#t=2")
    assert 'data-viewer-ready="1"' in result.stdout, result.stderr[-2000:]
    assert not re.search(r"<body[^>]*data-viewer-errors", result.stdout) and not _console_errors(result.stderr)


def test_recorded_run_shows_the_search_at_the_cursor_and_readable_metrics(runner_dir, tmp_path):
    result = _browse(runner_dir / "index.html", tmp_path, "--dump-dom", hash_="#t=2")
    dom = result.stdout
    assert 'data-viewer-ready="1"' in dom and not _console_errors(result.stderr), result.stderr[-2000:]
    detail = re.search(r'<div id="search-detail">(.*?)</div>', dom, flags=re.S).group(1)
    assert re.search(r">reason</td><td>(start|policy|range_end|subset_end|input|interval)</td>", detail), detail
    assert re.search(r">cost</td><td>-?\d", detail)
    # The chosen clip by name, the cost per channel and the ranked candidates with their clips and costs.
    from engine.viz.demo_database import demo_database

    clips = set(demo_database().db.range_names)
    assert re.search(r">clip</td><td>(\w+) @ \d+\.\d\d s", detail).group(1) in clips, detail
    assert "cost per channel" in detail and "trajectory_position" in detail
    assert "best candidates" in detail
    assert "pose the selected search chose" in dom  # the ghost of the chosen pose is drawn and named
    rows = re.findall(r'<tr class="candidate-row"><td[^>]*>([^<]+)</td><td>(-?\d+\.\d+)', detail)
    assert len(rows) >= 2 and all(re.match(r"\w+ @ \d+\.\d\d s", name).group(0).split(" @")[0] in clips
                                  for name, _ in rows), rows
    # Metrics: one readable row each (underscores as spaces, the key in the tooltip), no raw JSON.
    metrics = re.search(r'<table id="metrics">(.*?)</table>', dom, flags=re.S).group(1)
    assert '<td title="foot_skate_cm_s">foot skate cm s</td>' in metrics and "{" not in metrics
    assert dom.count('class="plot-label"') >= 2


def test_two_runs_side_by_side(runner_dir, run_dir, tmp_path, capsys):
    from engine.cli.main import main

    page = tmp_path / "both.html"
    assert main(["view", str(runner_dir), "--compare", str(run_dir), "--out", str(page)]) == 0
    result = _browse(page, tmp_path, "--dump-dom", hash_="#t=1.5")
    dom = result.stdout
    assert 'data-viewer-ready="1"' in dom and not _console_errors(result.stderr), result.stderr[-2000:]
    assert f"compared run: {run_dir.name}" in dom
    metrics = re.search(r'<table id="metrics">(.*?)</table>', dom, flags=re.S).group(1)
    # One row per metric with both runs' values: the compared run's column holds its own numbers.
    row = re.search(r'<td title="foot_skate_cm_s">foot skate cm s</td><td>([^<]+)</td><td class="cmp">([^<]+)</td>',
                    metrics)
    assert row and row.group(2) == "0.5000"
    shot = _screenshot(page, tmp_path, "both.png", "#t=1.5")
    view = shot[:360, :500, :3].astype(int)
    assert np.any(np.all(np.abs(view - (0x9B, 0xE2, 0x8A)) < 12, axis=-1))  # the compared character is drawn
