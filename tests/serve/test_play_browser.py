"""`statematch play` end to end: a real headless Chromium opens the page, connects, holds a key bound
to a graph input, sees the state change, sees a hot reload after an edit, and sees a broken edit's
diagnostics (file:line:col) while the old graph keeps running."""

from __future__ import annotations

import asyncio
import json
import re
import sys
from pathlib import Path

import pytest

aiohttp = pytest.importorskip("aiohttp", reason="the play server needs the `serve` extra (aiohttp)")

sys.path.insert(0, str(Path(__file__).parent))
from cdp import Browser, chromium  # noqa: E402

from engine.serve.server import PlayServer, free_port  # noqa: E402
from engine.serve.session import PlaySession  # noqa: E402

MANIFEST = """\
name: tiny_play
clips:
  - {generated: idle, tags: {stand: all}}
  - {generated: walk_forward, tags: {walk: all}}
"""

GRAPH = """\
database: tiny.yaml
variables:
  go: {type: bool, description: hold to walk}
states:
  idle: {match: stand}
  moving: {match: walk}
transitions:
  - {from: idle, to: moving, when: go}
  - {from: moving, to: idle, when: not go}
"""


@pytest.fixture()
def project(tmp_path):
    (tmp_path / "tiny.yaml").write_text(MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(GRAPH, encoding="utf-8")
    return tmp_path


def test_play_page_drives_the_graph_and_hot_reloads(project, tmp_path):
    chromium()  # skip early without a browser
    session = PlaySession(project / "g.yaml", cache_dir=tmp_path / "cache")
    assert session.bindings.get("go").keys == ("g",)
    port = free_port()
    server = PlayServer(session, "127.0.0.1", port, watch_interval=0.1)
    url = f"http://127.0.0.1:{port}/"

    async def scenario() -> None:
        listening = asyncio.Event()
        served = asyncio.create_task(server.serve(duration=120, ready=lambda _url: listening.set()))  # bounded
        try:
            await asyncio.wait_for(listening.wait(), timeout=30)
            async with aiohttp.ClientSession() as http:
                async with http.get(url + "status") as r:
                    status = await r.json()
            assert status["graph_version"] == 1 and status["state"] == "idle" and status["diagnostics"] == []
            async with Browser(url, tmp_path / "profile") as page:
                await page.wait_for("document.body.dataset.playConnected === '1'")
                await page.wait_for("window.statematchViewer.frames() > 5")
                assert await page.eval("document.body.dataset.graphVersion") == "1"
                assert await page.eval("document.body.dataset.playState") == "idle"
                bindings = await page.eval("document.getElementById('play-bindings').textContent")
                assert "go (hold)" in bindings
                # Hold G: the page sends go=true, the machine moves, the page sees the new state.
                await page.key("g", True)
                await page.wait_for("document.body.dataset.playState === 'moving'")
                assert session.state == "moving"
                await page.key("g", False)
                await page.wait_for("document.body.dataset.playState === 'idle'")
                # A valid edit reloads: the page sees version 2; the character runs on (frames keep coming).
                (project / "g.yaml").write_text(GRAPH.replace("moving", "walking"), encoding="utf-8")
                await page.wait_for("document.body.dataset.graphVersion === '2'")
                assert session.version == 2 and session.engine.graph.index.get("walking") is not None
                await page.key("g", True)
                await page.wait_for("document.body.dataset.playState === 'walking'")
                await page.key("g", False)
                # A broken edit: diagnostics with file:line:col in the page, the old graph keeps running.
                (project / "g.yaml").write_text(GRAPH.replace("when: go", "when: go and"), encoding="utf-8")
                await page.wait_for("Number(document.body.dataset.playDiagnostics) > 0")
                text = await page.eval("document.getElementById('play-diagnostics').textContent")
                assert f"{project / 'g.yaml'}:8:36  error G008: guard does not parse" in text
                frames = await page.eval("window.statematchViewer.frames()")
                await asyncio.sleep(0.5)
                assert await page.eval("window.statematchViewer.frames()") > frames
                assert await page.eval("document.body.dataset.graphVersion") == "2"
                async with aiohttp.ClientSession() as http:
                    async with http.get(url + "status") as r:
                        status = await r.json()
                errors = [d for d in status["diagnostics"] if d["severity"] == "error"]
                assert status["graph_version"] == 2 and [(d["code"], d["line"], d["col"]) for d in errors] == [
                    ("G008", 8, 36)]
                assert await page.eval("window.__viewerErrors.length") == 0
        finally:
            server.stop()
            await served

    asyncio.run(asyncio.wait_for(scenario(), timeout=150))


def test_play_command_stops_by_itself_and_serves_status(project, tmp_path):
    """The CLI end to end in a subprocess: `--duration` ends it; /status answers while it runs."""
    import subprocess
    import time
    import urllib.request

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "engine", "play", str(project / "g.yaml"), "--port", str(port),
                             "--duration", "30", "--cache-dir", str(tmp_path / "cache")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        status = None
        for _ in range(200):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=1) as r:
                    status = json.loads(r.read())
                break
            except OSError:
                time.sleep(0.1)
        assert status is not None and status["graph_version"] == 1 and status["state"] == "idle"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
            html = r.read().decode()
        assert "statematchViewer" in html and "connect-src 'self'" in html
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_non_loopback_hosts_are_refused(project, capsys):
    from engine.cli.main import main

    assert main(["play", str(project / "g.yaml"), "--host", "0.0.0.0", "--duration", "1"]) == 1
    assert "loopback addresses only" in capsys.readouterr().err


def test_a_selected_search_shows_its_channel_costs_and_clip(project, tmp_path):
    """The viewer as a search debugger: click the timeline on the first search; the Search panel shows
    its reason, the chosen clip's name, the cost per channel and the ranked candidates, as the server
    computed them."""
    chromium()
    session = PlaySession(project / "g.yaml", cache_dir=tmp_path / "cache")
    port = free_port()
    server = PlayServer(session, "127.0.0.1", port, watch_interval=0.1)

    async def scenario() -> None:
        listening = asyncio.Event()
        served = asyncio.create_task(server.serve(duration=90, ready=lambda _url: listening.set()))
        try:
            await asyncio.wait_for(listening.wait(), timeout=30)
            async with Browser(f"http://127.0.0.1:{port}/", tmp_path / "profile") as page:
                await page.wait_for("window.statematchViewer.frames() > 40")
                box = await page.eval("(function(){var r=document.getElementById('timeline').getBoundingClientRect();"
                                      "return [r.left, r.top, r.width, r.height];})()")
                # Click the middle of the timeline: the search shown is the latest one before that moment.
                x, y = box[0] + box[2] / 2, box[1] + box[3] / 2
                for kind in ("mousePressed", "mouseReleased"):
                    await page.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)
                text = await page.wait_for("(function(){var t=document.getElementById('search-detail').textContent;"
                                           "return t.indexOf('cost per channel') >= 0 ? t : '';})()")
                assert re.search(r"reason(start|policy|range_end|subset_end|input|interval)", text), text
                assert "clip" in text and ("idle" in text or "walk_forward" in text)
                channels = session.engine.db.feature_layout.names()
                assert sum(name in text for name in channels) >= 2
                # The best few candidates, ranked, each with its clip name, time and cost.
                assert "best candidates" in text
                rows = await page.eval("Array.prototype.map.call(document.querySelectorAll("
                                       "'#search-detail tr.candidate-row'), function (r) { return r.textContent; })")
                assert rows and all(re.match(r"(idle|walk_forward) @ \d+\.\d\d s.*-?\d+\.\d{3}", r) for r in rows), rows
                assert await page.eval("window.__viewerErrors.length") == 0
        finally:
            server.stop()
            await served

    asyncio.run(asyncio.wait_for(scenario(), timeout=120))
