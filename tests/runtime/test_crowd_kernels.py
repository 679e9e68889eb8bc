"""Crowds stepped in arrays (issue 14): the compiled kernels of `engine.runtime.crowd_kernels` move every
character exactly as a separate graph character — over the shipped scenarios (the montage one included),
with mixed inputs and settings where some frames take a character's own path, at any crowd size."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings as hyp_settings, strategies as st

from engine.data import DATA_DIR
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime import crowd_kernels
from engine.runtime.engine import Engine
from engine.runtime.settings import CharacterSettings
from engine.runtime.warp import WarpSettings

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "graphs" / "scenarios").glob("*.yaml"))
DT = 1.0 / 60.0


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))


def _script_rows(path: Path, frames: int, shift: float, variables) -> list[dict]:
    """A shipped scenario's inputs per frame (the character's own and the graph's variables it declares)."""
    script = ScriptedInput(load_scenario(path))
    rows = []
    for k in range(frames):
        now = (k * DT + shift) % script.duration
        sample = script.at(now + 0.5 * DT)
        row = {f.name: getattr(sample.inputs, f.name) for f in dataclasses.fields(sample.inputs)
               if getattr(sample.inputs, f.name) is not None}
        row.update({k: v for k, v in sample.variables.items() if k in variables})
        row.update({name: True for name in script.triggers_between(now, now + DT) if name in variables})
        rows.append(row)
    return rows


def _same(mine, single, where: str) -> None:
    assert np.max(np.abs(mine.global_positions - single.global_positions)) <= 1e-6, where
    assert np.max(np.abs(mine.root_position - single.root_position)) <= 1e-6, where
    assert np.max(np.abs(mine.local_rotations - single.local_rotations)) <= 1e-6, where
    assert np.max(np.abs(mine.matched_trajectory - single.matched_trajectory)) <= 1e-6, where
    assert np.max(np.abs(mine.trajectory - single.trajectory)) <= 1e-6, where
    assert abs(mine.sim_yaw - single.sim_yaw) <= 1e-9 and abs(mine.time - single.time) <= 1e-9, where
    assert (mine.db_frame, mine.range_index, mine.searched, mine.jumped) == \
        (single.db_frame, single.range_index, single.searched, single.jumped), where
    assert len(mine.events) == len(single.events), where
    for a, b in zip(mine.events, single.events):
        assert a.keys() == b.keys(), where
        for key in a:
            if isinstance(a[key], float):
                assert math.isclose(a[key], b[key], rel_tol=1e-6, abs_tol=1e-9), (where, key)
            else:
                assert a[key] == b[key], (where, key)
    assert mine.curves == single.curves, where


def _run(engine, per_char_rows, settings=None, importance=None, check_arrays=False, read_machines=True) -> dict:
    """Crowd and separate characters on the same inputs, every frame's outputs compared. With
    `read_machines` each crowd character's state and search request are compared every frame too (reads
    that wake a parked character, `engine.runtime.crowd_park`); without, only at the end, so that steady
    characters stay parked between frames (`seen["parked"]`: the character-frames run parked, i.e. begun
    parked and not woken)."""
    n, frames = len(per_char_rows), len(per_char_rows[0])
    crowd = engine.spawn_crowd(n, settings, importance=importance)
    alone = [engine.spawn(None if settings is None else settings[i]) for i in range(n)]
    seen = {"states": set(), "montage": 0, "in_arrays": 0, "own_path": 0, "searched": 0, "lifted_in_arrays": 0,
            "parked": 0}
    for k in range(frames):
        parked, woken = int(crowd._park.parked.sum()), crowd._park.woken  # (array reads: they wake no one)
        together = crowd.update(DT, [rows[k] for rows in per_char_rows])
        seen["parked"] += parked - (crowd._park.woken - woken)
        seen["in_arrays"] += crowd.stepped_in_arrays
        seen["own_path"] += n - crowd.stepped_in_arrays
        if crowd.stepped_in_arrays:  # frames whose swing lift the kernels applied (lift > 0 on some leg)
            seen["lifted_in_arrays"] += int(np.sum(np.any(crowd.state.lift_state[:, :, 4] > 0.0, axis=1)))
        for i in range(n):
            single = alone[i].update(DT, per_char_rows[i][k])
            _same(together[i], single, f"frame {k}, character {i}")
            if read_machines:
                assert crowd.characters[i].state == alone[i].state, (k, i)
            if read_machines and single.searched:  # the same request: a SearchRequest record like the character's own
                mine, theirs = crowd.characters[i].character.last_request, alone[i].character.last_request
                assert type(mine) is type(theirs) and mine.query.dtype == theirs.query.dtype == np.float32
                assert mine.query.flags.c_contiguous and np.max(np.abs(mine.query - theirs.query)) <= 1e-5
                assert (mine.tags, mine.current_frame, mine.settings) == (theirs.tags, theirs.current_frame,
                                                                          theirs.settings), (k, i)
                assert len(mine.history) == len(theirs.history) and all(
                    f == g and abs(a - b) <= 1e-9 for (f, a), (g, b) in zip(mine.history, theirs.history)), (k, i)
            seen["states"].add(alone[i].state)
            seen["montage"] += sum(e["type"].startswith(("montage_", "notify")) for e in single.events)
            seen["searched"] += single.searched
        if check_arrays:
            frame = together.frame
            for i in range(n):
                assert np.array_equal(frame.global_positions[i], together[i].global_positions)
                assert frame.db_frame[i] == together[i].db_frame and frame.searched[i] == together[i].searched
    for i in range(n):  # (wakes every parked character: its clocks written back as its steady ticks left them)
        mine, theirs = crowd.characters[i].machine, alone[i].machine
        assert crowd.characters[i].state == alone[i].state, i
        assert (mine.time, mine._times, mine.values) == (theirs.time, theirs._times, theirs.values), i
    return seen


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_shipped_scenarios_move_as_separate_characters(demo_engine):
    """One character per shipped scenario and one on the demo's own (it waves at 6 s: a montage), in one crowd."""
    variables = demo_engine.graph.variables
    rows = [_script_rows(path, 420, 0.0, variables) for path in SCENARIOS + [DATA_DIR / "demo" / "scenario.yaml"]]
    seen = _run(demo_engine, rows, check_arrays=True)
    assert seen["montage"] >= 1, "the montage scenario plays its montage"
    assert seen["in_arrays"] > 0.5 * (seen["in_arrays"] + seen["own_path"]), "most frames run on the kernels"
    assert seen["own_path"] > 0, "the montage frames take the character's own path"
    assert len(seen["states"]) >= 2 and seen["searched"] > 0


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_parked_frames_move_as_separate_characters(demo_engine):
    """Shipped scenarios and held sticks with only the outputs read between frames: the steady characters
    are parked for many frames, and move (and end, machines included) as separate characters."""
    variables = demo_engine.graph.variables
    rows = [_script_rows(path, 300, 0.0, variables) for path in SCENARIOS[:3]]
    held = [{"stick": (0.0, 0.6)}] * 150 + [{"stick": (0.5, 0.5)}] * 150
    rows += [held, held[75:] + held[:75]]
    seen = _run(demo_engine, rows, read_machines=False)
    assert seen["parked"] > 0.2 * 300 * len(rows), "many character-frames were parked"
    assert seen["in_arrays"] > 0


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_mixed_inputs_and_settings_move_as_separate_characters(demo_engine):
    """N = 7: a numeric gait and camera, strafing with a facing, desired-velocity and AI-path frames (own
    path), warping on (always its own path), other halflives / intervals / foot lock off, a cut blend."""
    variables = demo_engine.graph.variables
    base = [_script_rows(SCENARIOS[i % len(SCENARIOS)], 360, 0.7 * i, variables) for i in range(7)]
    for k in range(360):
        base[1][k].update(gait=1.5, camera_yaw=0.4)
        base[2][k].update(strafe=True, facing_yaw=0.3 + 0.01 * k, stick=(0.6, 0.2))
        if 100 <= k < 160:
            base[3][k].pop("stick", None)
            base[3][k]["desired_velocity"] = (1.0, 0.0, 0.5)
        if 200 <= k < 260:
            base[4][k]["path"] = ((2.0, 0.0, 3.0), (4.0, 0.0, 0.0))
    default = CharacterSettings()
    settings = [default, default, default, default, default,
                dataclasses.replace(default, warp=WarpSettings(orientation=True)),
                dataclasses.replace(default, search_interval=0.05, time_warp=0.0, inertialization_halflife=0.1,
                                    foot_lock=dataclasses.replace(default.foot_lock, enabled=False))]
    seen = _run(demo_engine, base, settings)
    assert seen["in_arrays"] > 0 and seen["own_path"] > 360  # the warped character, the path / velocity frames


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_swing_lift_on_and_off_moves_as_separate_characters(demo_engine):
    """The swing-foot lift (on by default) runs in the kernels and equals a separate character's; off too."""
    variables = demo_engine.graph.variables
    rows = [_script_rows(SCENARIOS[i % len(SCENARIOS)], 300, 0.4 * i, variables) for i in range(4)]
    default = CharacterSettings()
    assert default.foot_lock.swing_lift_halflife > 0.0
    off = dataclasses.replace(default, foot_lock=dataclasses.replace(default.foot_lock, swing_lift_halflife=0.0))
    slow = dataclasses.replace(default, foot_lock=dataclasses.replace(default.foot_lock, swing_lift_halflife=0.2))
    seen = _run(demo_engine, rows, [default, off, slow, default])
    assert seen["lifted_in_arrays"] > 0, "the kernels lifted a swing foot"
    seen_off = _run(demo_engine, rows[:2], [off, off])
    assert seen_off["lifted_in_arrays"] == 0


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_one_character_and_full_importance(demo_engine):
    variables = demo_engine.graph.variables
    _run(demo_engine, [_script_rows(SCENARIOS[-1], 240, 1.0, variables)])
    rows = [_script_rows(SCENARIOS[i], 240, 0.3 * i, variables) for i in range(3)]
    _run(demo_engine, rows, importance=np.ones(3))


def test_without_the_kernels_every_character_takes_its_own_path(demo_engine, monkeypatch):
    monkeypatch.setattr(crowd_kernels, "NUMBA", False)
    variables = demo_engine.graph.variables
    rows = [_script_rows(SCENARIOS[i], 90, 0.5 * i, variables) for i in range(2)]
    seen = _run(demo_engine, rows, check_arrays=True)
    assert seen["in_arrays"] == 0


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
@hyp_settings(max_examples=6, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.sampled_from([None, "walk", "run", "sprint"]),
                          st.booleans()), min_size=2, max_size=6),
       st.integers(1, 3))
def test_random_sticks_move_as_separate_characters(demo_engine, keys, n):
    """Random held sticks, gaits and strafes (each key held a quarter second), for 1-3 characters."""
    rows = []
    for i in range(n):
        char_rows = []
        for k in range(15 * len(keys)):
            x, y, gait, strafe = keys[(k // 15 + i) % len(keys)]
            row = {"stick": (float(x), float(y))}
            if gait is not None:
                row["gait"] = gait
            if strafe:
                row["strafe"] = True
            char_rows.append(row)
        rows.append(char_rows)
    _run(demo_engine, rows)


def test_bad_inputs_are_the_same_clear_errors_as_a_single_characters(demo_engine):
    """Inputs the fast check refuses go through the machine and `Inputs`, which name them."""
    from engine.core.errors import StatematchError

    for bad in ({"stick": (float("nan"), 0.0)}, {"stick": (0.0, 1.0), "gait": "jog"},
                {"stick": (0.0, 1.0), "camera_yaw": "north"}, {"stick": (0.0, 1.0), "path": ((1.0, 2.0),)}):
        with pytest.raises(StatematchError) as single:
            demo_engine.spawn().update(DT, bad)
        with pytest.raises(StatematchError) as together:
            demo_engine.spawn_crowd(2).update(DT, [{"stick": (0.0, 1.0)}, bad])
        assert str(together.value) == str(single.value) and str(single.value)


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_a_state_holding_tracking_clips_moves_as_separate_characters(tmp_path):
    """`hold_tracking_m` (a calm rule the kernels do not have) sends that state's frames down the own path;
    the other states' frames stay on the kernels."""
    text = (DATA_DIR / "demo" / "graph.yaml").read_text(encoding="utf-8")
    text = text.replace("database: manifest.yaml", f"database: {(DATA_DIR / 'demo' / 'manifest.yaml').as_posix()}")
    text = text.replace("    weights: {trajectory_position: 1.2}\n",
                        # (the other holds off, so the tracking hold is the one that keeps clips)
                        "    weights: {trajectory_position: 1.2}\n"
                        "    search: {hold_tracking_m: 0.5, jump_margin: 0.0, min_segment_s: 0.0}\n")
    assert "hold_tracking_m" in text  # on the run state only
    graph = tmp_path / "graph.yaml"
    graph.write_text(text, encoding="utf-8")
    engine = Engine.load(graph, cache_dir=tmp_path / "cache")
    variables = engine.graph.variables
    rows = [_script_rows(SCENARIOS[i % len(SCENARIOS)], 300, 0.5 * i, variables) for i in range(3)]
    crowd = engine.spawn_crowd(3)
    alone = [engine.spawn() for _ in range(3)]
    held = own = 0
    for k in range(300):
        together = crowd.update(DT, [r[k] for r in rows])
        own += 3 - crowd.stepped_in_arrays
        for i in range(3):
            single = alone[i].update(DT, rows[i][k])
            _same(together[i], single, f"frame {k}, character {i}")
            held += sum(e.get("held") == "tracking" for e in single.events)
    assert 0 < own < 900 and held > 0, (own, held)


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_settings_changed_mid_run_move_as_separate_characters(demo_engine):
    """A character's settings replaced between frames (other gait speeds, another search interval) while it
    holds its input (quiet ticks: the crowd keeps a quiet character's policy row and gait speeds) take effect
    on the next frame as on a separate character."""
    from engine.runtime.intent import GaitSpeeds, IntentSettings

    n, frames = 3, 240
    rows = [[{"stick": (0.3 * i - 0.2, 0.9), "gait": "walk"} for _ in range(frames)] for i in range(n)]
    crowd = demo_engine.spawn_crowd(n)
    alone = [demo_engine.spawn() for _ in range(n)]
    fast = dataclasses.replace(IntentSettings(), gaits={**IntentSettings().gaits,
                                                         "walk": GaitSpeeds(forward=2.5, side=2.0, back=1.5)})
    quiet_before = None
    for k in range(frames):
        if k in (90, 170):
            for i in (0, 2):
                for g in (crowd.characters[i], alone[i]):
                    s = g.character.settings
                    g.character.settings = dataclasses.replace(s, intent=fast) if k == 90 else \
                        dataclasses.replace(s, search_interval=0.05)
            quiet_before = crowd._quiet.quiet
        together = crowd.update(DT, [r[k] for r in rows])
        for i in range(n):
            single = alone[i].update(DT, rows[i][k])
            _same(together[i], single, f"frame {k}, character {i}")
    assert crowd.stepped_in_arrays == n and crowd._quiet.quiet > quiet_before, "held inputs tick quietly"


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd kernels need numba")
def test_the_turn_follow_moves_as_separate_characters(demo_engine):
    """`adjustment_turn_follow_rate` on for some characters of a crowd (the kernels apply it): as separate
    characters; and the motion differs from the same inputs with it off."""
    variables = demo_engine.graph.variables
    rows = [_script_rows(SCENARIOS[i % len(SCENARIOS)], 300, 0.5 * i, variables) for i in range(3)]
    for k in range(300):  # a stick swung a quarter turn every second
        a = (k // 60) * math.pi / 2
        rows[0][k]["stick"] = rows[2][k]["stick"] = (math.sin(a), math.cos(a))
    base = dataclasses.replace(demo_engine.settings, adjustment_turn_follow_rate=0.0)
    on = dataclasses.replace(base, adjustment_turn_follow_rate=1.0)
    seen = _run(demo_engine, rows, [on, base, dataclasses.replace(on, adjustment_turn_follow_rate=2.0)])
    assert seen["in_arrays"] > 0.5 * (seen["in_arrays"] + seen["own_path"]), "most frames run on the kernels"
    with_it, without = demo_engine.spawn(on), demo_engine.spawn(base)
    yaws = []
    for k in range(300):
        with_it.update(DT, rows[0][k])
        without.update(DT, rows[0][k])
        yaws.append((with_it.character.root_yaw, without.character.root_yaw))
    assert max(abs(math.remainder(a - b, math.tau)) for a, b in yaws) > 0.05


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd's kernels need numba")
def test_the_slerp_angle_table_gives_the_pose_kernels_pose_bit_for_bit(demo_engine):
    """`_pose_rows` with `slerp_angles` (the crowd's pose) equals `pose_kernel._kernel` (a separate
    character's) to the last bit, at any weight between two frames, with and without offsets."""
    from engine.runtime.crowd import slerp_angles
    from engine.runtime.compiled_frame import kernel_data
    from engine.runtime.pose_kernel import _kernel

    c = demo_engine.spawn().character
    data, kd = c.data, kernel_data(c)
    theta, sin_theta = slerp_angles(c.db, data, kd.starts, kd.stops)
    assert slerp_angles(c.db, data, kd.starts, kd.stops)[0] is theta  # made once per database
    rng = np.random.default_rng(3)
    joints = len(kd.parents)
    for trial in range(200):
        r = int(rng.integers(0, len(kd.starts)))
        i0 = int(rng.integers(kd.starts[r], kd.stops[r]))
        i1 = min(i0 + 1, int(kd.stops[r]) - 1)
        u = 0.0 if i1 == i0 or trial % 5 == 0 else float(rng.uniform(0.0, 1.0))
        offsets = [rng.normal(scale=0.0 if trial % 7 == 0 else 0.5, size=(joints, 3)) for _ in range(4)]
        yaw, root = float(rng.uniform(-3.0, 3.0)), rng.normal(size=3)
        outs = []
        for table in (False, True):
            off = [o.copy() for o in offsets]
            out = (np.zeros((joints, 4)), np.zeros((joints, 3)), np.zeros((joints, 3)))
            args = (kd.parents, kd.roots, data.rotations[i0], data.rotations[i1], data.positions[i0], data.positions[i1])
            if table:
                crowd_kernels._pose_rows(*args, theta[i0], sin_theta[i0], u, *off, 13.86, DT, yaw, root, *out,
                                         np.empty((joints, 4)))
            else:
                _kernel(*args, u, *off, 13.86, DT, yaw, root, *out)
            outs.append([*out, *off])
        for a, b in zip(*outs):
            assert np.array_equal(a, b), trial


@pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the crowd's kernels need numba")
def test_the_slerp_angle_table_lives_on_the_database_and_is_shared_by_its_crowds(demo_engine):
    """Two crowds of one engine pose from one table (the same arrays), kept in the database's own cache (so it
    goes with the database, held by no module global), and another range layout gets a table of its own."""
    import sys

    from engine.runtime.crowd import SLERP_ANGLES_CACHE_KEY, slerp_angles

    a, b = demo_engine.spawn_crowd(2), demo_engine.spawn_crowd(3)
    for crowd in (a, b):
        crowd.update(DT, None)
    assert a._angles is not None and a._angles[0] is b._angles[0] and a._angles[1] is b._angles[1]
    db = a.characters[0].character.db
    held = [v for k, v in db._cache.items() if isinstance(k, tuple) and k[0] == SLERP_ANGLES_CACHE_KEY]
    assert len(held) == 1 and held[0][1] is a._angles[0]
    table = a._angles[0]

    def holds(value, depth=0):  # the table, or a dict / tuple / list of module level holding it (two levels down)
        if value is table:
            return True
        if depth < 2 and isinstance(value, dict):
            return any(holds(v, depth + 1) for v in list(value.values()))
        if depth < 2 and isinstance(value, (tuple, list)):
            return any(holds(v, depth + 1) for v in value)
        return False

    for name, module in list(sys.modules.items()):  # no module-level name holds the table
        if name.startswith("engine"):
            assert not [k for k, v in list(vars(module).items()) if holds(v)], name
    data, starts, stops = a._data, a._starts, a._stops
    other = slerp_angles(db, data, starts[:1], stops[:1])  # one range only: not the table of all of them
    assert other[0] is not a._angles[0]
    assert np.isnan(other[0][stops[0]:]).all() and not np.isnan(a._angles[0][stops[0]:stops[0] + 1]).all()
    db._cache.pop((SLERP_ANGLES_CACHE_KEY, id(data.rotations), starts[:1].tobytes(), stops[:1].tobytes()))
