"""The membership set: which subsets a state's nearest database frame lies in, without the database,
and the runtime cutting rollouts where they leave the active subset (tag compliance)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from engine.learned.kernels import nearest_labels
from engine.learned.membership import membership_set

QUERIES = ("", "walk", "run", "idle")


def _masks(db):
    return np.stack([db.frame_mask(q or None) for q in QUERIES], axis=1)


@pytest.fixture(scope="module")
def member_arrays(demo_db):
    x = np.asarray(demo_db.features, dtype=np.float32)
    start = np.linspace(0, len(x) - 1, 64).round().astype(np.int64)
    return membership_set(x, _masks(demo_db), start, max_error=0.002, cells=32)


def _labels(arrays, xs, probe):
    return nearest_labels(np.ascontiguousarray(xs, dtype=np.float32), arrays["membership_features"],
                          arrays["membership_labels"].astype(np.int64), arrays["membership_centroids"],
                          arrays["membership_cell_starts"].astype(np.int64), probe,
                          arrays["membership_scale"], arrays["membership_offset"])


def test_it_places_database_frames_as_the_database_does(member_arrays, demo_db):
    masks = _masks(demo_db)
    want = (masks.astype(np.int64) << np.arange(len(QUERIES))).sum(1)
    got = _labels(member_arrays, demo_db.features, probe=len(member_arrays["membership_centroids"]))
    assert np.mean(got == want) >= 0.998
    assert len(member_arrays["membership_features"]) < demo_db.num_frames  # condensed, not the database


def test_probes_off_the_frames_are_placed_as_the_database_places_them(demo_db):
    """Hart's rule only guarantees the database's frames; states between them (the stepper's) can land in
    another subset's cell of the condensed set. Probes make the set place those as the database does."""
    x = np.asarray(demo_db.features, dtype=np.float32)
    masks = _masks(demo_db)
    want_of = (masks.astype(np.int64) << np.arange(len(QUERIES))).sum(1)
    rng = np.random.default_rng(3)
    probes = (x[rng.integers(0, len(x), 600)] + 0.5 * rng.standard_normal((600, x.shape[1]))).astype(np.float32)
    truth = want_of[np.argmin(((probes[:, None, :] - x[None]) ** 2).sum(-1), axis=1)]
    start = np.linspace(0, len(x) - 1, 64).round().astype(np.int64)
    plain = membership_set(x, masks, start, max_error=0.002, cells=32)
    probed = membership_set(x, masks, start, max_error=0.002, cells=32, probes=probes)
    every = len(plain["membership_centroids"])
    wrong = lambda arrays: np.mean(_labels(arrays, probes, every) != truth)  # noqa: E731
    assert wrong(probed) <= 0.002 + 1e-9 < wrong(plain)
    assert np.mean(_labels(probed, x, every) == want_of) >= 0.998  # the frames stay placed


def test_the_cell_index_finds_the_nearest_member(member_arrays, demo_db):
    rng = np.random.default_rng(1)
    xs = np.asarray(demo_db.features[::7], dtype=np.float32)
    xs = xs + 0.2 * rng.standard_normal(xs.shape).astype(np.float32)
    members = member_arrays["membership_features"] * member_arrays["membership_scale"] + member_arrays["membership_offset"]
    exact = member_arrays["membership_labels"].astype(np.int64)[
        np.argmin(((xs[:, None, :] - members[None]) ** 2).sum(-1), axis=1)]
    every_cell = _labels(member_arrays, xs, probe=len(member_arrays["membership_centroids"]))
    assert np.array_equal(every_cell, exact)
    assert np.mean(_labels(member_arrays, xs, probe=4) == exact) >= 0.97


def test_learned_runs_keep_to_the_subset_with_the_membership_set(torch, demo_db, tiny_settings):
    from engine.learned.train import train_model
    from engine.runtime.character import Character
    from engine.runtime.player import playback_data
    from engine.search import MatchPolicy

    model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(iterations=30, subsets=QUERIES),
                              log=lambda s: None)
    assert "membership_features" in model.arrays
    uncut = replace(model, arrays={k: v for k, v in model.arrays.items() if not k.startswith("membership_")})

    def share_inside(m, query, stick):
        mask = demo_db.frame_mask(query)
        c = Character(demo_db, learned=m, policy=MatchPolicy(tags=query))
        outs = [c.update(1 / 60, {"stick": (stick[0] * np.sin(k / 40), stick[1])}) for k in range(300)]
        return np.mean([mask[o.db_frame] for o in outs[30:]])

    # The same networks without the set stay inside on about half of idle's frames (9 % with the stepper's
    # state-only loss of earlier versions); with it on about 98 %.
    walk, idle = share_inside(model, "walk", (0.3, 0.2)), share_inside(model, "idle", (0.0, 0.0))
    assert walk >= 0.95 and idle >= 0.9, (walk, idle)
    assert idle > share_inside(uncut, "idle", (0.0, 0.0)) + 0.3
    plain = train_model(demo_db, playback_data(demo_db),
                        tiny_settings(iterations=2, subsets=QUERIES, membership_error=0.0), log=lambda s: None)[0]
    assert "membership_features" not in plain.arrays


def test_too_many_subsets_for_the_set_is_refused_before_training(torch, demo_db, tiny_settings):
    from engine.core.errors import StatematchError
    from engine.learned.membership import MAX_SUBSETS
    from engine.learned.train import train_model

    queries = ("",) + ("walk",) * MAX_SUBSETS  # one too many; refused before any query is even resolved
    logged = []
    with pytest.raises(StatematchError, match="--membership-error 0"):
        train_model(demo_db, None, tiny_settings(subsets=queries), log=logged.append)
    assert not logged  # nothing trained


def test_the_runtime_cuts_at_the_run_the_models_header_names(torch, demo_db, tiny_settings):
    from engine.learned.train import train_model
    from engine.runtime.learned_source import MEMBER_RUN, LearnedSource
    from engine.runtime.player import playback_data

    grown = train_model(demo_db, playback_data(demo_db), tiny_settings(iterations=2, subsets=QUERIES),
                        log=lambda s: None)[0]
    frames_only = train_model(demo_db, playback_data(demo_db),
                              tiny_settings(iterations=2, subsets=QUERIES, membership_probes=0), log=lambda s: None)[0]
    assert grown.header["membership_run"] == 1 and frames_only.header["membership_run"] == MEMBER_RUN == 2
    # A rollout of walk frames with one idle frame among them, as the set places them.
    x = np.asarray(demo_db.features, dtype=np.float32)
    labels = _labels(grown.arrays, x, 4)
    walk_bit, slot = 1 << QUERIES.index("walk"), QUERIES.index("walk")
    inside, outside = np.flatnonzero(labels & walk_bit), np.flatnonzero(labels & walk_bit == 0)
    xs = x[[inside[0], inside[1], outside[0], inside[2], inside[3], inside[4]]]
    assert LearnedSource(grown, demo_db)._inside(xs, slot) == 2  # the two states before the first out
    unset = replace(grown, header={k: v for k, v in grown.header.items() if k != "membership_run"})
    assert LearnedSource(unset, demo_db)._inside(xs, slot) == len(xs)  # one state out alone is not a run of 2


@pytest.mark.parametrize("run", [1, 2, 3])
def test_the_runtime_cut_equals_every_label_then_the_first_run(member_arrays, demo_db, run):
    """`first_outside_run` (labels looked up one by one, stopping at the run; cells whose every member is
    farther than the best skipped) gives what labelling every state then scanning for the run gives."""
    from engine.learned.kernels import cell_radii, first_outside_run

    a = member_arrays
    codes, starts = a["membership_features"], a["membership_cell_starts"].astype(np.int64)
    radii = cell_radii(codes, starts, a["membership_centroids"], a["membership_scale"], a["membership_offset"])
    x = np.asarray(demo_db.features, dtype=np.float32)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(60):
        start = int(rng.integers(0, len(x) - 40))
        xs = np.ascontiguousarray(x[start:start + 30] + 0.3 * rng.standard_normal((30, x.shape[1])), np.float32)
        labels = _labels(a, xs, 4)
        for k in range(len(QUERIES)):
            out = (labels & (1 << k)) == 0
            window = np.convolve(out, np.ones(run), "full")[run - 1:] >= run
            want = int(np.flatnonzero(window)[0]) if window.any() else -1
            got = first_outside_run(xs, codes, a["membership_labels"].astype(np.int64), a["membership_centroids"],
                                    starts, 4, a["membership_scale"], a["membership_offset"], radii, 1 << k, run)
            assert got == want
            checked += want >= 0
    assert checked > 10  # some rollouts do leave a subset
