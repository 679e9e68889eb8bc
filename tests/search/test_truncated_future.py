"""`SearchSettings.truncated_future_cost`: a frame whose future trajectory window runs past its clip's end (the
builder holds those samples at the last frame, so the clip looks like it stops) costs more, by the share of the
window that is missing; every backend and the batch path answer the same (docs/quality.md, "End of clip, tenth
pass")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from engine.database.model import FeatureChannel, FeatureLayout, MotionDatabase
from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch
from engine.search.arrays import search_arrays
from engine.search.candidates import favour_multipliers, truncated_share
from engine.search.explain import explain

FPS = 10.0
# Two columns: one trajectory_position sample at 0.5 s and one at 1.0 s (x, z each), then one pose column.
LAYOUT = FeatureLayout((
    FeatureChannel("trajectory_position", "trajectory_position", 0, 4, times=(0.5, 1.0)),
    FeatureChannel("pose", "bone_position", 4, 5),
))


def _database(features: np.ndarray, ranges: list[list[int]]) -> MotionDatabase:
    return MotionDatabase.from_arrays(features, ranges, fps=FPS, feature_layout=LAYOUT)


def test_share_is_the_missing_part_of_the_future_window() -> None:
    db = _database(np.zeros((35, 5)), [[0, 30], [30, 35]])
    share = truncated_share(db)
    # Range 0's last frame is 29: a frame 1.0 s (10 frames) or more before it has its whole window.
    assert np.all(share[:20] == 0.0)
    assert share[24] == pytest.approx(0.5) and share[29] == pytest.approx(1.0)
    assert np.all(np.diff(share[19:30]) > 0.0)
    # A clip shorter than the horizon: even its first frame misses part of the window.
    assert share[30] == pytest.approx(0.6) and share[34] == pytest.approx(1.0)


def test_share_is_zero_without_future_samples() -> None:
    layout = FeatureLayout((FeatureChannel("a", "synthetic", 0, 2),))
    db = MotionDatabase.from_arrays(np.zeros((8, 2)), [[0, 8]], fps=FPS, feature_layout=layout)
    assert np.all(truncated_share(db) == 0.0)
    assert favour_multipliers(db, SearchSettings(truncated_future_cost=2.0)) is not None
    assert np.all(favour_multipliers(db, SearchSettings(truncated_future_cost=2.0)) == 1.0)


def _end_against_middle() -> tuple[MotionDatabase, np.ndarray, int, int]:
    """A clip whose frame 0.2 s before its end is the nearest to the query (distance 1.0, a clamped "stop"), and a
    long clip's middle frame a little further (distance 1.21)."""
    features = np.full((60, 5), 5.0)
    query = np.zeros(5)
    near_end, middle = 27, 45  # range 0 is [0, 30): frame 27 has 0.2 s left; range 1 is [30, 60)
    features[near_end] = query + np.array([1.0, 0, 0, 0, 0])
    features[middle] = query + np.array([0, 1.1, 0, 0, 0])
    return _database(features, [[0, 30], [30, 60]]), query, near_end, middle


@pytest.mark.parametrize("backend", ["brute", "aabb", "bvh", "cluster"])
def test_a_clamped_end_loses_to_a_slightly_worse_frame_that_has_its_future(backend: str) -> None:
    db, query, near_end, middle = _end_against_middle()
    plain = SearchSettings(range_end_margin_s=0.0)
    marked = SearchSettings(range_end_margin_s=0.0, truncated_future_cost=1.0)
    assert search(db, SearchRequest(query=query, settings=plain), backend=backend).frame == near_end
    result = search(db, SearchRequest(query=query, settings=marked), backend=backend)
    assert result.frame == middle
    assert result.cost == pytest.approx(1.21)  # the middle frame has its whole window: factor 1
    # The near-end frame (share 0.8) would have cost 1.0 x (1 + 0.8).
    ranked = explain(db, SearchRequest(query=query, settings=marked), top=2)
    assert ranked.frame == middle
    assert [c.frame for c in ranked.best] == [middle, near_end]
    assert ranked.best[1].cost == pytest.approx(1.8)
    assert result.cost == pytest.approx(sum(result.channel_costs.values()) + sum(result.bias.values()))


def test_a_small_factor_keeps_the_better_end() -> None:
    db, query, near_end, _ = _end_against_middle()
    # 1.0 x (1 + 0.8 k) < 1.21 for k < 0.2625: the end still wins, the factor is relative to the cost.
    settings = SearchSettings(range_end_margin_s=0.0, truncated_future_cost=0.25)
    assert search(db, SearchRequest(query=query, settings=settings)).frame == near_end


def test_continuing_a_frame_near_its_end_costs_the_factor_too() -> None:
    db, query, near_end, _ = _end_against_middle()
    settings = SearchSettings(range_end_margin_s=0.0, truncated_future_cost=1.0, selection_threshold=0.0,
                              continuing_pose_bias=0.0, jump_margin=0.0, min_segment_s=0.0)
    result = search(db, SearchRequest(query=query, settings=settings, current_frame=near_end))
    # Continuing shows the near-end frame (0.2 s left, share 0.8): its cost 1.0 x 1.8 ...
    assert result.continuing_cost == pytest.approx(1.8)
    # ... so the middle frame of the long clip (1.21) wins the jump.
    assert result.frame == 45 and result.status == "jump"


@pytest.mark.parametrize("kernel", ["numpy"] + (["numba"] if numba_available() else []))
def test_batch_and_array_paths_answer_what_single_searches_answer(kernel: str) -> None:
    rng = np.random.default_rng(5)
    features = np.cumsum(rng.normal(size=(400, 5)) * 0.2, axis=0)
    db = _database(features, [[0, 37], [37, 120], [120, 128], [128, 300], [300, 400]])
    settings = SearchSettings(truncated_future_cost=1.5, range_end_margin_s=0.1)
    n = 80
    current = np.where(rng.random(n) < 0.6, rng.integers(0, 400, n), -1).astype(np.int64)
    queries = (features[rng.integers(0, 400, n)] + rng.normal(size=(n, 5)) * 0.1).astype(np.float32)
    requests = [SearchRequest(query=queries[i], settings=settings,
                              current_frame=None if current[i] < 0 else int(current[i])) for i in range(n)]
    single = [search(db, r) for r in requests]
    batch = search_batch(db, requests, backend="bvh", kernel=kernel)
    answers = search_arrays(db, queries, current, [(None, settings)], kernel=kernel)
    assert [r.frame for r in batch] == [r.frame for r in single]
    assert answers.frame.tolist() == [r.frame for r in single]
    # The factor changed some answers, or this test would not be testing it.
    plain = [search(db, SearchRequest(query=r.query, current_frame=r.current_frame,
                                      settings=SearchSettings(range_end_margin_s=0.1))) for r in requests]
    assert any(a.frame != b.frame for a, b in zip(single, plain))


def test_the_setting_is_range_checked_and_part_of_the_key() -> None:
    assert SearchSettings().truncated_future_cost == 0.0
    assert favour_multipliers(_database(np.zeros((4, 5)), [[0, 4]]), SearchSettings()) is None
    for bad in (-0.5, math.nan, math.inf, 1000.0):
        with pytest.raises(ValidationError, match="truncated_future_cost"):
            SearchSettings(truncated_future_cost=bad)
    assert SearchSettings(truncated_future_cost=1.0).key() != SearchSettings().key()
    assert hash(SearchSettings(truncated_future_cost=1.0)) == hash(SearchSettings(truncated_future_cost=1.0))


def test_only_clamp_builds_are_marked() -> None:
    """The store's header records `trajectory_past_end`; an extrapolated build's samples past the end do not stop,
    so nothing is marked there, while the same clips built with the default clamp are."""
    from engine.database.build import build_database
    from engine.database.manifest import manifest_from_text

    text = "name: ends\nfps: 30\nclips:\n  - generated: walk_forward\n"
    clamp = build_database(manifest_from_text(text, "ends.yaml"))
    extrapolated = build_database(manifest_from_text(text + "trajectory_past_end: extrapolate\n", "ends.yaml"))
    assert clamp.header["trajectory_past_end"] == "clamp"
    assert extrapolated.header["trajectory_past_end"] == "extrapolate"
    assert truncated_share(clamp)[-1] == 1.0
    assert np.all(truncated_share(extrapolated) == 0.0)
    assert np.all(favour_multipliers(extrapolated, SearchSettings(truncated_future_cost=2.0)) == 1.0)
