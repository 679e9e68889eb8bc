"""engine.eval.acc_sources: the output's joint-frames above the raw clips' acceleration p99, sorted by joint
group and by jump, on a short demo run."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from engine.data import DATA_DIR
from engine.eval.acc_sources import GROUPS, acceleration_sources, joint_groups
from engine.eval.metrics import foot_joints
from engine.eval.output_metrics import joint_accelerations, resample_positions
from engine.eval.quality import pose_positions
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.engine import Engine
from engine.runtime.footlock import FootLockSettings

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    engine = Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))
    scenario = load_scenario(REPO / "graphs" / "scenarios" / "zigzag.yaml")
    dts = steps(6.0, scenario.fps)
    record = run_scenario(engine.spawn().character, ScriptedInput(scenario), dts, engine.db)
    return engine.db, record


@pytest.fixture(scope="module")
def calm_demo(tmp_path_factory):
    """The same run with the foot lock off: the zigzag script drags the demo graph's idle at up to 4 m/s, so
    with the lock on each foot is let go for distance and returns on a slow spring whose tail stays above
    this run's tiny threshold (the idle's own p99, 0.06 m/s²) between jumps; unlocked, the feet follow the
    idle and have the calm frames the jolt below needs."""
    engine = Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))
    settings = dataclasses.replace(engine.settings, foot_lock=FootLockSettings(enabled=False))
    engine = Engine(engine.graph, engine.db, settings)
    scenario = load_scenario(REPO / "graphs" / "scenarios" / "zigzag.yaml")
    record = run_scenario(engine.spawn().character, ScriptedInput(scenario), steps(6.0, scenario.fps), engine.db)
    return engine.db, record


def test_every_joint_has_a_group_and_the_feet_are_feet(demo):
    db, _ = demo
    groups = joint_groups(db)
    assert len(groups) == db.skeleton.num_joints and set(groups) <= set(GROUPS)
    left, right = foot_joints(db)
    assert all(groups[j] == "foot" for j in left + right)
    assert {"foot", "leg", "core"} <= set(groups)


def test_shares_add_up_and_count_the_joint_frames_above(demo):
    db, record = demo
    out = acceleration_sources(record, db)
    assert out["threshold_m_s2"] > 0.0 and out["above"] > 0
    for table in (out["by_group"], out["by_jump"]):
        assert sum(v["above"] for v in table.values()) == out["above"]
        assert abs(sum(v["share_of_above"] for v in table.values()) - 1.0) < 1e-9
        assert abs(sum(v["base"] for v in table.values()) - 1.0) < 1e-9
        for v in table.values():
            assert abs(v["rate"] * v["base"] * out["joint_frames"] - v["above"]) < 1e-6
    assert record.jumped.any() and out["by_jump"]["jump"]["base"] > 0.0


def test_a_jolt_on_one_joint_lands_in_its_group(calm_demo):
    """A 20 cm jolt of the first foot's local position on one frame between jumps: only foot joint-frames
    above the threshold are added, and no jump-frame ones."""
    db, record = calm_demo
    before = acceleration_sources(record, db)
    foot = foot_joints(db)[0][0]
    below = set(foot_joints(db)[0]) | {j for j in range(db.skeleton.num_joints) if db.skeleton.parents[j] == foot}
    t = np.asarray(record.t)
    world = pose_positions(record.local_rotations, record.local_positions, db.skeleton.parents)
    acc = joint_accelerations(resample_positions(t, world, db.fps), db.fps)
    step = int(round(1.0 / (db.fps * (t[1] - t[0]))))  # output frames per metric frame
    jumped = np.flatnonzero(record.jumped)
    # an output frame on the metric grid, far from jumps, whose neighbouring metric frames are all calm
    frame = next(k for k in range(60, len(t) - 60, step) if np.abs(jumped - k).min() > 12
                 and (acc[k // step - 2:k // step + 1][:, sorted(below)] < 0.5 * before["threshold_m_s2"]).all())
    positions = np.array(record.local_positions, copy=True)
    positions[frame, foot, 0] += 0.2
    after = acceleration_sources(dataclasses.replace(record, local_positions=positions), db)
    assert after["threshold_m_s2"] == before["threshold_m_s2"]
    added = {g: after["by_group"][g]["above"] - before["by_group"][g]["above"] for g in before["by_group"]}
    assert added["foot"] >= 2 and all(n == 0 for g, n in added.items() if g != "foot")
    assert after["by_jump"]["jump"]["above"] == before["by_jump"]["jump"]["above"]
