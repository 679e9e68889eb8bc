"""Each search rule on its own, on small hand-made databases where the right answer is obvious."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase
from engine.search import SearchRequest, SearchSettings, numba_available, search

KERNELS = ["numpy"] + (["numba"] if numba_available() else [])
EXACT = [("brute", "numpy")] + [(b, k) for b in ("aabb", "bvh", "cluster") for k in KERNELS]
NO_RULES = SearchSettings(continuing_pose_bias=0.0, selection_threshold=0.0, jump_threshold_s=0.0, reselect_history_s=0.0,
                         range_end_margin_s=0.0)


def line_db(frames: int = 100, *, fps: float = 10.0, ranges=None, **marks) -> MotionDatabase:
    """Frame f has the 1-D feature f / 10: the cost of frame f for query x is (f/10 - x)^2."""
    feats = (np.arange(frames, dtype=np.float64) / 10.0)[:, None]
    return MotionDatabase.from_arrays(feats, ranges, fps=fps, **marks)


def run(db, request):
    results = [search(db, request, b, kernel=k) for b, k in EXACT]
    for r in results[1:]:
        assert (r.frame, r.status, r.cost, r.discarded) == (results[0].frame, results[0].status, results[0].cost,
                                                           results[0].discarded)
    return results[0]


def test_plain_nearest_frame() -> None:
    r = run(line_db(), SearchRequest(query=np.array([4.21]), settings=NO_RULES))
    assert r.frame == 42 and r.status == "jump" and not r.kept_current
    assert r.cost == pytest.approx((4.2 - 4.21) ** 2, abs=1e-6)
    assert r.range_index == 0 and r.time == pytest.approx(4.2)


def test_continuing_pose_bias_keeps_the_current_frame_when_close_enough() -> None:
    db = line_db()
    # Frame 42 is nearest (cost 1e-4); the current frame 45 costs 0.0841; a bias of -0.1 makes continuing win.
    q = np.array([4.21])
    keep = run(db, SearchRequest(query=q, current_frame=45, settings=NO_RULES.model_copy(update={"continuing_pose_bias": -0.1})))
    assert keep.status == "continue" and keep.frame == 45 and keep.kept_current
    assert keep.cost == pytest.approx((4.5 - 4.21) ** 2 - 0.1, abs=1e-6)
    assert keep.bias["continuing_pose_bias"] == -0.1
    jump = run(db, SearchRequest(query=q, current_frame=45, settings=NO_RULES.model_copy(update={"continuing_pose_bias": -0.05})))
    assert jump.status == "jump" and jump.frame == 42 and jump.continuing_cost == pytest.approx((4.5 - 4.21) ** 2 - 0.05, abs=1e-6)


def test_selection_threshold_demands_a_margin_over_continuing() -> None:
    db = line_db()
    q = np.array([4.21])  # best frame 42 costs 1e-4; current 45 costs 0.0841: the gain is 0.084
    base = NO_RULES.model_copy(update={"selection_threshold": 0.08})
    assert run(db, SearchRequest(query=q, current_frame=45, settings=base)).frame == 42
    strict = NO_RULES.model_copy(update={"selection_threshold": 0.09})
    r = run(db, SearchRequest(query=q, current_frame=45, settings=strict))
    assert r.status == "continue" and r.frame == 45


def test_jump_threshold_blocks_nearby_frames_of_the_same_range_only() -> None:
    db = line_db(ranges=[[0, 50], [50, 100]])
    s = NO_RULES.model_copy(update={"jump_threshold_s": 0.5, "continuing_pose_bias": 1.0})  # 5 frames at 10 fps
    r = run(db, SearchRequest(query=np.array([4.41]), current_frame=40, settings=s))
    # Frames 35..45 are blocked; the nearest remaining frame to 4.41 is 46.
    assert r.frame == 46 and r.discarded["jump_threshold"] == 11
    # Across a range boundary the window stops at the range: current 52 blocks 50..57 only.
    r = run(db, SearchRequest(query=np.array([4.95]), current_frame=52, settings=s))
    assert r.frame == 49 and r.discarded["jump_threshold"] == 8


def test_reselect_history_blocks_recent_selections_only() -> None:
    db = line_db()
    s = NO_RULES.model_copy(update={"reselect_history_s": 0.3})
    r = run(db, SearchRequest(query=np.array([4.2]), settings=s, history=((42, 0.1), (43, 0.5))))
    assert r.frame == 41 or r.frame == 43
    assert r.frame == 41  # 41 and 43 tie at 0.01; 43 is allowed (selected 0.5 s ago) but the lower frame wins
    assert r.discarded["reselect_history"] == 1
    r = run(db, SearchRequest(query=np.array([4.2]), settings=s, history=((42, 0.3),)))
    assert r.frame == 42 and r.discarded["reselect_history"] == 0


def test_range_end_margin_removes_the_tail_of_each_range() -> None:
    db = line_db(ranges=[[0, 50], [50, 100]])
    s = NO_RULES.model_copy(update={"range_end_margin_s": 0.5})  # frames with < 5 frames left: 45..49, 95..99
    r = run(db, SearchRequest(query=np.array([4.6]), settings=s))
    assert r.frame == 44 and r.discarded["range_end"] == 10
    assert run(db, SearchRequest(query=np.array([4.6]), settings=NO_RULES)).frame == 46


def test_exclude_and_block_transition_in_marks() -> None:
    excluded = np.zeros(100, bool)
    excluded[40:43] = True
    block = np.zeros(100, bool)
    block[43] = True
    db = line_db(excluded=excluded, block_transition_in=block)
    r = run(db, SearchRequest(query=np.array([4.2]), settings=NO_RULES))
    assert r.frame == 44 and r.discarded["excluded"] == 3 and r.discarded["block_transition_in"] == 1
    # block_transition_in frames can still be continued; excluded ones cannot.
    r = run(db, SearchRequest(query=np.array([4.3]), current_frame=43, settings=NO_RULES))
    assert r.status == "continue" and r.frame == 43
    r = run(db, SearchRequest(query=np.array([4.1]), current_frame=41, settings=NO_RULES))
    assert r.status == "jump" and r.frame == 39


def test_cost_bias_marks_add_to_the_cost() -> None:
    bias = np.zeros(100, np.float32)
    bias[42] = 0.5
    db = line_db(cost_bias=bias)
    r = run(db, SearchRequest(query=np.array([4.2]), settings=NO_RULES))
    assert r.frame in (41, 43) and r.frame == 41
    bias[42] = -0.5
    db = line_db(cost_bias=bias)
    r = run(db, SearchRequest(query=np.array([4.0]), settings=NO_RULES))
    assert r.frame == 42 and r.bias["cost_bias"] == -0.5 and r.cost == pytest.approx(0.2**2 - 0.5, abs=1e-6)


def test_favour_tags_multiply_the_cost() -> None:
    db = MotionDatabase.from_arrays(np.array([[0.0], [2.0]]), [[0, 1], [1, 2]], tag_names=("calm",),
                                    tag_bits=np.array([0, 1], np.uint64))
    q = np.array([0.9])  # frame 0 costs 0.81, the calm frame 1 costs 1.21
    assert run(db, SearchRequest(query=q, settings=NO_RULES)).frame == 0
    s = NO_RULES.model_copy(update={"favour_tags": {"calm": 0.5}})
    r = run(db, SearchRequest(query=q, settings=s))
    assert r.frame == 1 and r.cost == pytest.approx(0.605, abs=1e-6)
    assert r.bias["favour_tags"] == pytest.approx(-0.605, abs=1e-6)
    assert sum(r.channel_costs.values()) + sum(r.bias.values()) == pytest.approx(r.cost, abs=1e-9)
    s = NO_RULES.model_copy(update={"favour_tags": {"calm": 2.0}})
    assert run(db, SearchRequest(query=q, settings=s)).frame == 0


def test_channel_weights_scale_each_channel() -> None:
    layout = FeatureLayout((FeatureChannel("pose", "bone_position", 0, 1), FeatureChannel("traj", "trajectory_position", 1, 2)))
    feats = np.array([[0.0, 1.0], [1.0, 0.0]] * 20)
    db = MotionDatabase.from_arrays(feats, feature_layout=layout)
    q = np.array([0.0, 0.0])  # both frames cost 1: tie → frame 0
    assert run(db, SearchRequest(query=q, settings=NO_RULES)).frame == 0
    r = run(db, SearchRequest(query=q, settings=NO_RULES.model_copy(update={"channel_weights": {"pose": 3.0}})))
    assert r.frame == 0 and r.channel_costs == {"pose": 0.0, "traj": 1.0}
    r = run(db, SearchRequest(query=q, settings=NO_RULES.model_copy(update={"channel_weights": {"traj": 3.0}})))
    assert r.frame == 1 and r.channel_costs == {"pose": 1.0, "traj": 0.0}


def test_subset_restricts_candidates_and_continuation() -> None:
    bits = np.zeros(100, np.uint64)
    bits[:50] = 1
    bits[50:] = 2
    db = line_db(tag_names=("walk", "run"), tag_bits=bits)
    r = run(db, SearchRequest(query=np.array([4.0]), tags="run", settings=NO_RULES))
    assert r.frame == 50 and r.discarded["outside_subset"] == 50
    # The current frame is outside the new subset: it cannot be continued, so the search jumps.
    r = run(db, SearchRequest(query=np.array([4.0]), tags="run", current_frame=40, settings=NO_RULES))
    assert r.status == "jump" and r.frame == 50


def test_no_candidate_keeps_the_current_pose_and_never_raises() -> None:
    db = line_db(excluded=np.ones(100, bool))
    r = run(db, SearchRequest(query=np.array([1.0]), current_frame=10))
    assert r.status == "no_candidate" and r.frame == 10 and r.kept_current and not r.found
    assert math.isinf(r.cost) and r.candidates == 0 and r.discarded["excluded"] == 100
    r = run(db, SearchRequest(query=np.array([1.0])))
    assert r.frame == -1 and not r.kept_current and r.range_index == -1
    empty = line_db()
    r = run(empty, SearchRequest(query=np.array([1.0]), tags=np.zeros(0, dtype=np.int64)))
    assert r.frame == -1 and r.discarded["outside_subset"] == 100
    assert "no candidate" in r.describe()


def test_last_frame_of_a_range_cannot_be_continued() -> None:
    db = line_db(ranges=[[0, 50], [50, 100]])
    r = run(db, SearchRequest(query=np.array([4.9]), current_frame=49, settings=NO_RULES))
    assert r.status == "jump" and r.frame != 49
    one = line_db(ranges=[[0, 1], [1, 100]])
    r = run(one, SearchRequest(query=np.array([0.0]), current_frame=0, settings=NO_RULES))
    # Frame 0 is a one-frame range: nothing to continue into, and it is its own jump window.
    assert r.status == "jump" and r.frame == 1
