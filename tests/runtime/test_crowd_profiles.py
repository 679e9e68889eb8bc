"""The crowd's shortcuts change nothing: `_differs` (inputs that surely differ skip the quiet tick), the
per-character search profile (`_search_profile`, worked out once while the policy and settings objects stay
the same) and `crowd_kernels._sample_pose` (the pose kernel's slerp, one value at a time)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.data import DATA_DIR
from engine.runtime import crowd as crowd_module
from engine.runtime.engine import Engine

DT = 1.0 / 60.0
GAITS = ("walk", "run", "sprint", None)  # None: no gait input


@pytest.fixture(scope="module")
def demo_engine(tmp_path_factory):
    return Engine.load(DATA_DIR / "demo" / "graph.yaml", cache_dir=tmp_path_factory.mktemp("demo-cache"))


def _random_inputs(n: int, frames: int, seed: int = 5) -> list[list[dict]]:
    """Per frame, n mappings of a stick held for a while (random values, zeros of either sign among them) and
    now and then a new gait, so some frames repeat last frame's inputs and some surely differ."""
    rng = np.random.default_rng(seed)
    sticks, gaits, out = np.zeros((n, 2)), [None] * n, []
    for _ in range(frames):
        for i in np.flatnonzero(rng.random(n) < 0.08):
            sticks[i] = rng.choice([0.0, -0.0, 0.3, -0.6, 1.0], size=2)
        for i in np.flatnonzero(rng.random(n) < 0.03):
            gaits[i] = GAITS[int(rng.integers(len(GAITS)))]
        row = []
        for i in range(n):
            inputs = {"stick": (float(sticks[i, 0]), float(sticks[i, 1]))}
            if gaits[i] is not None:
                inputs["gait"] = gaits[i]
            row.append(inputs)
        out.append(row)
    return out


def test_the_differs_shortcut_changes_no_position_or_frame(demo_engine, monkeypatch):
    n, frames = 5, 240
    inputs = _random_inputs(n, frames)
    plain = demo_engine.spawn_crowd(n)
    plain_out = [plain.update(DT, inputs[k]) for k in range(frames)]
    same_inputs = crowd_module.Crowd._same_inputs
    forced = []

    def never_differs(self, frame_inputs, rows):
        same = same_inputs(self, frame_inputs, rows)
        forced.append(int(np.count_nonzero(self._differs)))
        self._differs = np.zeros_like(self._differs)  # every character tries its quiet tick
        return same

    monkeypatch.setattr(crowd_module.Crowd, "_same_inputs", never_differs)
    without = demo_engine.spawn_crowd(n)
    for k in range(frames):
        outs = without.update(DT, inputs[k])
        for i in range(n):
            a, b = plain_out[k][i], outs[i]
            assert np.array_equal(a.global_positions, b.global_positions), (k, i)
            assert np.array_equal(a.root_position, b.root_position), (k, i)
            assert a.db_frame == b.db_frame and a.searched == b.searched, (k, i)
    assert sum(forced) > 0, "some frames had inputs that surely differed (the shortcut had work to do)"


def _changed_settings(settings):
    return dataclasses.replace(settings, search_backend="brute", search_interval=0.05)


def _changed_policy(policy):
    search = type(policy.settings)(**{**policy.settings.model_dump(), "continuing_pose_bias": 5.0})
    return type(policy)(**{**dict(policy), "settings": search})  # (a new frozen policy object)


@pytest.mark.parametrize("what", ["settings", "policy"])
def test_a_replaced_settings_or_policy_object_is_picked_up(demo_engine, what):
    """Replacing a crowd character's settings (backend, interval) or its state's policy (a new object with
    other search settings, where the machine keeps its state's policy) mid-run moves it as a separate
    character given the same change does, and differently from one not given it."""
    n, frames, at = 3, 200, 60
    inputs = _random_inputs(n, frames, seed=9)
    crowd, alone, unchanged = demo_engine.spawn_crowd(n), demo_engine.spawn(), demo_engine.spawn()
    apart = 0.0
    for k in range(frames):
        if k == at:
            for g in (crowd.characters[1], alone):
                c = g.character
                if what == "settings":
                    c.settings = _changed_settings(c.settings)
                else:
                    state, interrupt, policy = g.machine._last_policy  # (the machine's own, per state)
                    g.machine._last_policy = (state, interrupt, _changed_policy(policy))
        together = crowd.update(DT, inputs[k])
        single, other = alone.update(DT, inputs[k][1]), unchanged.update(DT, inputs[k][1])
        assert np.max(np.abs(together[1].global_positions - single.global_positions)) <= 1e-6, k
        assert together[1].db_frame == single.db_frame and together[1].searched == single.searched, k
        apart = max(apart, float(np.max(np.abs(single.global_positions - other.global_positions))))
        if what == "settings" and k > at and together[1].searched:
            assert crowd.characters[1].character.last_search.backend == "brute", k
    assert apart > 1e-3, "the change moves the character (else this test could not tell it was picked up)"


def test_sample_pose_equals_the_pose_kernels_slerp_rows_on_float32_rows():
    pose_kernel = pytest.importorskip("engine.runtime.pose_kernel")
    if not pose_kernel.NUMBA:
        pytest.skip("numba is not installed")
    from engine.runtime import crowd_kernels

    rng = np.random.default_rng(2)
    frames, joints = 6, 7
    rotations = rng.normal(size=(frames, joints, 4)).astype(np.float32)
    rotations /= np.linalg.norm(rotations, axis=-1, keepdims=True)
    rotations[2, 3] = -rotations[1, 3]  # a pair on opposite hemispheres (the shorter arc flips one)
    rotations[4, 1] = rotations[3, 1]  # and an identical pair
    positions = rng.normal(size=(frames, joints, 3)).astype(np.float32)
    zeros = np.zeros((frames, joints, 3), np.float32)
    starts, stops = np.array([0], np.int64), np.array([frames], np.int64)
    fps = 30.0
    durations = np.array([(frames - 1) / fps])
    rot, pos, av, vel = np.empty((joints, 4)), np.empty((joints, 3)), np.empty((joints, 3)), np.empty((joints, 3))
    for t in (0.013, 1.0 / fps + 0.02, 0.05, 0.113, 0.149):  # (never on a frame: u > 0)
        crowd_kernels._sample_pose(rotations, positions, zeros, zeros, starts, stops, durations, fps, 0, t,
                                   rot, pos, av, vel)
        k = int(np.floor(t * fps))
        u = t * fps - k
        expected = np.empty((joints, 4))
        pose_kernel._slerp_rows(rotations[k].astype(np.float64), rotations[k + 1].astype(np.float64), u, expected)
        assert 0.0 < u < 1.0 and np.array_equal(rot, expected), t
