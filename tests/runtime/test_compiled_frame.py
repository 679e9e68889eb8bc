"""A character's frame on the crowd's compiled kernels with N = 1 (`engine.runtime.compiled_frame`) equals its
Python frame (`Character._python_steps`) bit for bit: every FrameOutput field, the events, the search
requests and the state the frame carries — bare and graph characters, over the shipped scenarios, under
changing policies and blends, and with the settings that route frames back to the Python path."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings as hyp_settings, strategies as st

from engine.data import DATA_DIR
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.graph.machine import all_policies
from engine.runtime import crowd_kernels
from engine.runtime.character import Character
from engine.runtime.engine import Engine
from engine.runtime.settings import CharacterSettings
from engine.runtime.warp import WarpSettings

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "graphs" / "scenarios").glob("*.yaml"))
DT = 1.0 / 60.0
needs_numba = pytest.mark.skipif(not crowd_kernels.NUMBA, reason="the compiled frame needs numba")
_STATE = ("sim_pos", "sim_vel", "sim_acc", "sim_yaw", "sim_w", "has_prev", "prev_dv", "prev_dyaw", "prev_vc",
          "prev_rc", "clock", "search_timer", "spike_timer", "last_jump_clock", "started", "range_index", "time",
          "root_pos", "root_yaw", "rate", "frame_start_yaw", "animation_move", "root_off", "offset_halflife",
          "off_rot", "off_av", "off_pos", "off_vel", "lock_state", "lift_state")


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))


def _python_only(c: Character) -> Character:
    """Character c with its frames on the Python path (what `steps` decides per settings object)."""
    c._covered_for, c._compiled = c.settings, False
    return c


def _equal(a, b, where: str) -> None:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), (where, f.name)
        elif f.name != "search":
            assert type(x) is type(y) and x == y, (where, f.name)
    assert (a.search is None) == (b.search is None), where


def _same_state(a: Character, b: Character, where: str) -> None:
    for name in _STATE:
        assert np.array_equal(getattr(a._st, name), getattr(b._st, name), equal_nan=True), (where, name)
    assert a._selected == b._selected, where
    if a._lift is not None:
        assert (a._lift.pending, a._lift.active, a._lift.watch) == (b._lift.pending, b._lift.active,
                                                                   b._lift.watch), where


def _requests_equal(a: Character, b: Character, where: str) -> None:
    ra, rb = a.last_request, b.last_request
    assert type(ra) is type(rb) and ra.query.dtype == rb.query.dtype and np.array_equal(ra.query, rb.query), where
    assert (ra.tags, ra.current_frame, ra.settings, ra.history) == (rb.tags, rb.current_frame, rb.settings,
                                                                    rb.history), where


def _inputs(path: Path, frames: int):
    script = ScriptedInput(load_scenario(path))
    return [script.at(((k + 0.5) * DT) % script.duration).inputs for k in range(frames)]


@needs_numba
@pytest.mark.parametrize("variant", ["default", "no_lock", "no_lift", "no_time_warp", "cut_blends"])
def test_bare_character_frames_equal_the_python_frames(demo_engine, variant):
    db = demo_engine.db
    base = demo_engine.settings
    settings = {
        "default": base, "cut_blends": base, "no_time_warp": dataclasses.replace(base, time_warp=0.0),
        "no_lock": dataclasses.replace(base, foot_lock=dataclasses.replace(base.foot_lock, enabled=False)),
        "no_lift": dataclasses.replace(base, foot_lock=dataclasses.replace(base.foot_lock, swing_lift_halflife=0.0)),
    }[variant]
    policies = list(all_policies(demo_engine.graph))
    searched = jumped = 0
    for path in SCENARIOS[:4] if variant == "default" else SCENARIOS[:1]:
        mine, theirs = Character(db, settings=settings), _python_only(Character(db, settings=settings))
        for k, x in enumerate(_inputs(path, 420)):
            # A policy change now and then (tags, settings, interrupt modes of the graph's states); blends too.
            policy = policies[(k // 45) % len(policies)] if k % 45 == 0 else None
            blend = (SimpleNamespace(mode="none" if k % 2 else "inertialize", halflife=0.05 * (k % 3) or None)
                     if variant == "cut_blends" else None)
            a = mine.update(DT, x, policy=policy, blend=blend)
            b = theirs.update(DT, x, policy=policy, blend=blend)
            where = f"{path.stem} frame {k}"
            _equal(a, b, where)
            _same_state(mine, theirs, where)
            if a.searched:
                _requests_equal(mine, theirs, where)
            searched += a.searched
            jumped += a.jumped
        assert mine._frame is not None and theirs._frame is None, "both paths ran"
    assert searched > 10 and jumped > 3


@needs_numba
def test_graph_character_frames_equal_the_python_frames(demo_engine):
    """The demo's own scenario (a montage at 6 s) and the shipped ones, through the graph layer."""
    variables = demo_engine.graph.variables
    for path in [DATA_DIR / "demo" / "scenario.yaml"] + SCENARIOS[:2]:
        script = ScriptedInput(load_scenario(path))
        mine, theirs = demo_engine.spawn(), demo_engine.spawn()
        _python_only(theirs.character)
        for k in range(min(int(script.duration / DT), 600)):
            now = k * DT
            sample = script.at(now + 0.5 * DT)
            row = {f.name: getattr(sample.inputs, f.name) for f in dataclasses.fields(sample.inputs)
                   if getattr(sample.inputs, f.name) is not None}
            row.update({n: v for n, v in sample.variables.items() if n in variables})
            row.update({n: True for n in script.triggers_between(now, now + DT) if n in variables})
            a, b = mine.update(DT, row), theirs.update(DT, row)
            _equal(a, b, f"{path.stem} frame {k}")
            assert mine.state == theirs.state
        _same_state(mine.character, theirs.character, path.stem)
        assert mine.character._frame is not None and theirs.character._frame is None


@needs_numba
def test_frames_the_kernels_do_not_cover_take_the_python_path(demo_engine):
    """Warping and past samples keep a character on the Python path; a desired-velocity or AI-path frame,
    or a policy holding tracking clips, takes it for that frame only — the motion as a wholly Python one's."""
    db = demo_engine.db
    warped = Character(db, settings=dataclasses.replace(demo_engine.settings, warp=WarpSettings(orientation=True)))
    warped.update(DT, {"stick": (0.0, 1.0)})
    assert warped._frame is None
    mine, theirs = Character(db, settings=demo_engine.settings), _python_only(Character(db, settings=demo_engine.settings))
    policy = next(iter(all_policies(demo_engine.graph)))
    tracking = policy.model_copy(update={"settings": policy.settings.model_copy(update={"hold_tracking_m": 0.2})})
    for k, x in enumerate(_inputs(SCENARIOS[0], 300)):
        row: dict = {"stick": x.stick}
        use = None
        if 60 <= k < 90:
            row = {"desired_velocity": (1.0, 0.0, 0.5)}
        elif 120 <= k < 150:
            row["path"] = ((2.0, 0.0, 3.0), (4.0, 0.0, 0.0))
        elif k == 200:
            use = tracking
        elif k == 260:
            use = policy
        _equal(mine.update(DT, row, policy=use), theirs.update(DT, row, policy=use), f"frame {k}")
    _same_state(mine, theirs, "end")


def test_state_attributes_read_fresh_objects_and_write_the_row(demo_engine):
    c = Character(demo_engine.db, settings=demo_engine.settings)
    c.update(DT, {"stick": (0.0, 1.0)})
    root = c.root_position
    root[0] += 5.0  # a copy: the character is not moved
    assert c.root_position[0] != root[0]
    c.root_position = root
    assert c.root_position[0] == root[0] == c._st.root_pos[0, 0]
    sim = c.sim
    c.sim = dataclasses.replace(sim, yaw=1.25)
    assert c.sim.yaw == 1.25 and c.sim.position is not sim.position
    c.time, c.range_index = 0.5, 0
    assert (type(c.time), type(c.range_index), c.time, c.range_index) == (float, int, 0.5, 0)
    assert c._foot_lock.data.base is not None and np.shares_memory(c._foot_lock.data, c._st.lock_state)


@needs_numba
@hyp_settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True))
def test_kernel_hypot_is_pythons_to_the_last_bit(x, y):
    mine, theirs = crowd_kernels._hypot(x, y), math.hypot(x, y)
    assert (math.isnan(mine) and math.isnan(theirs)) or mine == theirs


@needs_numba
def test_kernel_hypot_on_many_values():
    rng = np.random.default_rng(7)
    values = rng.normal(size=(20000, 2)) * 10.0 ** rng.uniform(-310, 300, size=(20000, 2))
    for x, y in values.tolist():
        assert crowd_kernels._hypot(x, y) == math.hypot(x, y), (x, y)


def test_default_settings_run_on_the_kernels_when_numba_is_there(demo_engine):
    c = Character(demo_engine.db, settings=CharacterSettings())
    c.update(DT, {"stick": (0.0, 1.0)})
    assert (c._frame is not None) == crowd_kernels.NUMBA


@needs_numba
def test_settings_replaced_mid_run_take_effect_as_on_the_python_path(demo_engine):
    """Settings replaced between frames — foot lock, search interval, gait speeds, warping on and back
    off — reach the compiled frame's settings row, heights and lock parameters on the next frame, as the
    Python frame reads them."""
    from engine.runtime.intent import GaitSpeeds, IntentSettings

    base = demo_engine.settings
    fast = dataclasses.replace(base.intent, gaits={**IntentSettings().gaits,
                                                   "walk": GaitSpeeds(forward=2.5, side=2.0, back=1.5)})
    changes = {
        60: lambda s: dataclasses.replace(s, foot_lock=dataclasses.replace(s.foot_lock, release_halflife=0.05,
                                                                           engage_speed=1.0)),
        120: lambda s: dataclasses.replace(s, search_interval=0.05),
        180: lambda s: dataclasses.replace(s, intent=fast),
        240: lambda s: dataclasses.replace(s, warp=WarpSettings(orientation=True)),
        300: lambda s: dataclasses.replace(s, warp=WarpSettings()),
        330: lambda s: dataclasses.replace(s, foot_lock=dataclasses.replace(s.foot_lock, enabled=False)),
    }
    mine, theirs = Character(demo_engine.db, settings=base), _python_only(Character(demo_engine.db, settings=base))
    compiled = set()
    for k, x in enumerate(_inputs(SCENARIOS[1], 420)):
        if k in changes:
            mine.settings = changes[k](mine.settings)
            theirs.settings = changes[k](theirs.settings)
            _python_only(theirs)
        a, b = mine.update(DT, x), theirs.update(DT, x)
        _equal(a, b, f"frame {k}")
        _same_state(mine, theirs, f"frame {k}")
        if mine._compiled:
            compiled.add(k // 60)
    assert {0, 1, 2, 3, 5, 6} <= compiled and 4 not in compiled, "the kernels ran before and after warping"
    assert mine.update(DT, {"stick": (0.0, 1.0)}).warp_angle == 0.0


def _turning_sticks(frames: int) -> list[dict]:
    """A stick swung a quarter turn every 1.5 s (then a half turn): the simulated facing turns fast."""
    headings = (0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 2)
    return [{"stick": (math.sin(headings[(k // 90) % 5]), math.cos(headings[(k // 90) % 5]))} for k in range(frames)]


@needs_numba
def test_the_turn_follow_runs_on_the_kernels_as_on_the_python_path(demo_engine):
    """`adjustment_turn_follow_rate` on: the compiled frame applies it (it stays on the kernels) and equals the
    Python frame bit for bit; and it does change the motion (the same run with it off differs)."""
    on = dataclasses.replace(demo_engine.settings, adjustment_turn_follow_rate=1.0)
    mine, theirs = Character(demo_engine.db, settings=on), _python_only(Character(demo_engine.db, settings=on))
    off = Character(demo_engine.db, settings=dataclasses.replace(demo_engine.settings, adjustment_turn_follow_rate=0.0))
    differs = 0
    for k, x in enumerate(_turning_sticks(540)):
        a, b, c = mine.update(DT, x), theirs.update(DT, x), off.update(DT, x)
        _equal(a, b, f"frame {k}")
        _same_state(mine, theirs, f"frame {k}")
        differs += abs(math.remainder(mine.root_yaw - off.root_yaw, math.tau)) > 1e-3
        assert mine._compiled, f"frame {k} ran on the kernels"
    assert theirs._frame is None
    assert differs > 60, "the turn follow turned the root sooner on some frames"
