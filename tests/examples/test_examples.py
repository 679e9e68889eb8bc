"""The examples run: the fixed-step game loop prints the graph's events, the pygame-ce window runs headless."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _run(tmp_path: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "STATEMATCH_CACHE": str(tmp_path / "cache"), **(env or {})}
    result = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    return result


def test_game_loop_prints_the_graph_events(tmp_path):
    source = (EXAMPLES / "game_loop.py").read_text()
    assert len(source.splitlines()) <= 60
    out = _run(tmp_path, str(EXAMPLES / "game_loop.py")).stdout
    rows = [line.split() for line in out.splitlines() if "s frame " in line]
    entered = [r[-1] for r in rows if "state_entered" in r]
    assert entered == ["idle", "walk", "waving", "walk", "run", "crouch", "idle"]
    assert re.search(r"frame +\d+ +notify +hand_up", out)
    assert re.search(r"montage_blending_out +wave", out) and re.search(r"montage_ended +wave", out)
    # Times are printed in order, one line per event, and the run ends where the script leaves it.
    times = [float(r[0].rstrip("s")) for r in rows]
    assert times == sorted(times) and times[-1] == pytest.approx(10.02, abs=0.02)
    end = re.search(r"end in state 'idle' at \((-?[\d.]+), (-?[\d.]+)\) m", out)
    assert end and np.hypot(float(end.group(1)), float(end.group(2))) > 5.0  # it walked and ran somewhere


def test_game_loop_runs_for_the_seconds_asked(tmp_path):
    out = _run(tmp_path, str(EXAMPLES / "game_loop.py"), "--seconds", "2").stdout
    assert "state_entered        walk" in out and "waving" not in out
    assert re.search(r"^  2\.00s end in state 'walk'", out, re.M)


@pytest.mark.skipif(importlib.util.find_spec("pygame") is None,
                    reason="pygame-ce is not installed (pip install 'statematch[interactive]')")
@pytest.mark.parametrize("autopilot", [True, False], ids=["autopilot", "keyboard"])
def test_interactive_runs_headless(tmp_path, autopilot):
    import pygame

    shot = tmp_path / "shot.png"
    args = [str(EXAMPLES / "interactive.py"), "--frames", "120", "--screenshot", str(shot)]
    out = _run(tmp_path, *args, *(["--autopilot"] if autopilot else []),
               env={"SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}).stdout
    match = re.search(r"ran 120 frames \(2\.00 s\): state (\w+), (\d+) searches, (\d+) jumps", out)
    assert match, out
    # The autopilot walks off after 1 s; without input the character stands.
    assert match.group(1) == ("walk" if autopilot else "idle")
    assert int(match.group(2)) >= 10  # a search every 0.1 s at least
    pixels = pygame.surfarray.array3d(pygame.image.load(str(shot)))
    assert pixels.shape[:2] == (1280, 760)
    colours = {tuple(c) for c in pixels.reshape(-1, 3)[::37]}
    assert len(colours) > 5  # grid, skeleton, trajectories and text, not a blank window
    # The blue (left) and orange (right) limbs are drawn.
    assert ((pixels[..., 2] > 200) & (pixels[..., 0] < 120)).any() and ((pixels[..., 0] > 200) & (pixels[..., 2] < 120)).any()


GRAPHS = Path(__file__).resolve().parents[2] / "graphs"


@pytest.mark.skipif(importlib.util.find_spec("pygame") is None,
                    reason="pygame-ce is not installed (pip install 'statematch[interactive]')")
@pytest.mark.slow
@pytest.mark.parametrize("graph", sorted(p.name for p in GRAPHS.glob("*.yaml")))
def test_interactive_runs_every_shipped_graph(tmp_path, graph, bandai_store):
    """Inputs and bindings come from each graph's variables (no graph-specific code in the example)."""
    args = [str(EXAMPLES / "interactive.py"), "--graph", str(GRAPHS / graph), "--database", str(bandai_store),
            "--frames", "90", "--autopilot"]
    out = _run(tmp_path, *args, env={"SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}).stdout
    match = re.search(r"ran 90 frames \(1\.50 s\): state (\w+), (\d+) searches", out)
    assert match, out
    assert int(match.group(2)) >= 8
