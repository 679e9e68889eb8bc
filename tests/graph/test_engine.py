"""Engine.load / spawn on a small generated database: graph + motion matching, store cache, events."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.core.errors import GraphError
from engine.runtime.engine import Engine, load_or_build_store

MANIFEST = """\
name: tiny
clips:
  - {generated: idle, tags: {stand: all}}
  - {generated: walk_forward, tags: {walk: all}}
  - {generated: run_forward, tags: {run: all}}
"""

GRAPH = """\
database: tiny.yaml
variables:
  gait: {type: enum, values: [walk, run]}
  go: {type: bool}
states:
  idle: {match: stand}
  moving: {match: "{gait}"}
transitions:
  - {from: idle, to: moving, when: go}
  - {from: moving, to: idle, when: not go}
"""


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("engine")
    (root / "tiny.yaml").write_text(MANIFEST, encoding="utf-8")
    (root / "g.yaml").write_text(GRAPH, encoding="utf-8")
    return root


def test_store_cache_reused_and_rebuilt(project, tmp_path):
    cache = tmp_path / "cache"
    db = load_or_build_store(project / "tiny.yaml", cache_dir=cache)
    stores = list(cache.glob("tiny-*.npz"))
    assert len(stores) == 1
    stamp = stores[0].stat().st_mtime_ns
    again = load_or_build_store(project / "tiny.yaml", cache_dir=cache)
    assert stores[0].stat().st_mtime_ns == stamp and again.num_frames == db.num_frames
    assert set(db.tag_names) >= {"stand", "walk", "run"}


def test_spawned_character_plays_the_active_subset(project, tmp_path):
    engine = Engine.load(project / "g.yaml", cache_dir=tmp_path / "cache")
    hero = engine.spawn()
    out = hero.update(1 / 30, {"go": False})
    assert hero.state == "idle"
    assert out.events[0] == {"type": "state_entered", "state": "idle", "transition": None}
    db = engine.db
    frames = {"idle": [], "moving": []}
    for i in range(60):
        inputs = {"go": i >= 20, "gait": "run" if i >= 40 else "walk", "stick": (0.0, 1.0 if i >= 20 else 0.0)}
        out = hero.update(1 / 30, inputs)
        if i in (20, 40):
            assert out.searched  # a state or subset change searches on that very frame
        query = hero.last_tick.policy.tags
        frames["idle" if hero.state == "idle" else "moving"].append(db.frame_mask(query)[out.db_frame])
    assert all(frames["idle"]) and all(frames["moving"])  # tag compliance on every played frame
    assert hero.last_tick.policy.tags == "run"


def test_bad_inputs_and_graphs(project, tmp_path):
    engine = Engine.load(project / "g.yaml", cache_dir=tmp_path / "cache")
    with pytest.raises(GraphError) as info:
        engine.spawn().update(1 / 30, {"goo": True})
    assert "did you mean 'go'" in str(info.value)
    bad = project / "bad.yaml"
    bad.write_text(GRAPH.replace("match: stand", "match: stnad"), encoding="utf-8")
    with pytest.raises(GraphError) as info:
        Engine.load(bad, cache_dir=tmp_path / "cache")
    assert [d.code for d in info.value.diagnostics] == ["G003"]
    nodb = project / "nodb.yaml"
    nodb.write_text(GRAPH.replace("database: tiny.yaml\n", ""), encoding="utf-8")
    with pytest.raises(GraphError):
        Engine.load(nodb)


REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_locomotion_on_bandai_walk_and_run_comply(bandai_db):
    engine = Engine.load(REPO / "graphs" / "locomotion.yaml", database=bandai_db)
    hero = engine.spawn()
    dt = 1 / 30
    script = [(1.0, {"stick": (0.0, 0.0)}), (3.0, {"stick": (0.0, 1.0), "gait": "walk"}),
              (3.0, {"stick": (0.0, 1.0), "gait": "run"})]
    played: dict[str, list[bool]] = {}
    latency_frames = None
    for seconds, inputs in script:
        for k in range(int(round(seconds / dt))):
            out = hero.update(dt, inputs)
            query = hero.last_tick.policy.tags
            ok = bool(engine.db.frame_mask(query)[out.db_frame])
            played.setdefault(hero.state, []).append(ok)
            if inputs.get("gait") == "run" and latency_frames is None and hero.state == "run" and ok:
                latency_frames = k
    assert all(played["walk"]) and all(played["run"])  # walking input plays only walk frames, running only run
    assert latency_frames is not None and latency_frames * dt <= 0.1  # within one search interval


MONTAGE_MANIFEST = """\
name: tiny_wave
clips:
  - {generated: idle, tags: {stand: all}}
  - {generated: walk_forward, tags: {walk: all}}
  - {generated: wave, tags: {waving: all}}
"""

MONTAGE_GRAPH = """\
database: tiny_wave.yaml
variables:
  hello: {type: trigger}
  hand_up: {type: bool}
montages:
  greet:
    segments: [{clip: wave, start: 0.0, end: 1.0}]
    slot: UpperBody
    blend_in: {time: 0.1}
    blend_out: {time: 0.2}
    notifies: [{name: peak, time: 0.5}]
states:
  idle: {match: stand}
  waving:
    kind: montage
    montage: greet
    match: stand
    on_notify: {peak: {set: {hand_up: true}}}
    set_on_exit: {hand_up: false}
transitions:
  - {from: idle, to: waving, trigger: hello}
  - {from: waving, to: idle, on_montage: ended}
"""


def test_montage_states_play_and_return(tmp_path):
    (tmp_path / "tiny_wave.yaml").write_text(MONTAGE_MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(MONTAGE_GRAPH, encoding="utf-8")
    engine = Engine.load(tmp_path / "g.yaml", cache_dir=tmp_path / "cache")
    hero = engine.spawn()
    hero.update(1 / 30)
    base = hero.update(1 / 30)
    seen: list[tuple[int, str]] = []
    hand_up_at = None
    for i in range(60):
        out = hero.update(1 / 30, {"hello": i == 0})
        seen += [(i, e["type"]) for e in out.events]
        if hand_up_at is None and hero.machine.values["hand_up"]:
            hand_up_at = i
        if i == 10:
            assert hero.state == "waving"
            assert not (out.local_rotations == base.local_rotations).all()  # the upper body follows the montage
    types = [t for _, t in seen]
    assert types.index("state_entered") < types.index("notify") < types.index("montage_blending_out") \
        < types.index("montage_ended")
    assert hand_up_at is not None and 13 <= hand_up_at <= 17  # the notify at 0.5 s of the montage
    ended = next(i for i, t in seen if t == "montage_ended")
    back = [i for i, t in seen if t == "state_entered" and i > ended]
    assert back and back[0] == ended + 1 and hero.state == "idle"  # on_montage fires on the next tick
    assert hero.machine.values["hand_up"] is False  # set_on_exit


@pytest.mark.slow
def test_character_graph_waves_on_bandai(bandai_db):
    engine = Engine.load(REPO / "graphs" / "character.yaml", database=bandai_db)
    hero = engine.spawn()
    seen = []
    for i in range(120):
        out = hero.update(1 / 30, {"stick": (0.0, 1.0) if 10 <= i < 40 else (0.0, 0.0), "wave": i == 20})
        seen += [(e["type"], e.get("state", e.get("name"))) for e in out.events]
    assert ("state_entered", "waving") in seen and ("notify", "hand_up") in seen
    assert hero.machine.values["has_waved"] is True


ROOT_MOTION_GRAPH = """\
database: tiny_wave.yaml
variables:
  go: {type: trigger}
montages:
  stride:
    segments: [{clip: walk_forward, start: 0.0, end: 1.5}]
    slot: FullBody
    blend_in: {time: 0.1}
    blend_out: {time: 0.2}
    root_motion: %s
states:
  idle: {match: stand}
  striding:
    kind: montage
    montage: stride
    match: stand
transitions:
  - {from: idle, to: striding, trigger: go}
  - {from: striding, to: idle, on_montage: ended}
"""


@pytest.mark.parametrize("mode", ["apply", "ignore"])
def test_a_root_motion_montage_moves_the_character(tmp_path, mode):
    (tmp_path / "tiny_wave.yaml").write_text(MONTAGE_MANIFEST, encoding="utf-8")
    (tmp_path / "g.yaml").write_text(ROOT_MOTION_GRAPH % mode, encoding="utf-8")
    engine = Engine.load(tmp_path / "g.yaml", cache_dir=tmp_path / "cache")
    hero = engine.spawn()
    for _ in range(10):
        start = hero.update(1 / 30)
    states, step = [], []
    previous = start.root_position
    for i in range(75):  # 2.5 s, no stick input: only the montage can move the character
        out = hero.update(1 / 30, {"go": i == 0})
        states.append(hero.state)
        step.append(np.linalg.norm(out.root_position - previous))
        previous = out.root_position
        # The shown body goes where the root goes, and the simulation is carried along with it.
        assert np.linalg.norm((out.global_positions[0] - out.root_position)[[0, 2]]) < 0.5
        assert np.hypot(*(out.root_position - out.sim_position)[[0, 2]]) <= hero.character.settings.clamp_distance + 1e-9
    travelled = float(np.hypot(*(out.root_position - start.root_position)[[0, 2]]))
    assert "striding" in states and states[-1] == "idle"
    if mode == "apply":
        assert travelled > 1.0  # ~1.5 s of the walk clip's own root motion
        assert max(step) < 0.1  # smoothly: no frame jumps further than a few cm
    else:
        assert travelled < 0.3
