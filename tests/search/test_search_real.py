"""Exact backends against brute force on >= 10,000 queries built from the real Bandai database."""

from __future__ import annotations

import numpy as np
import pytest

from engine.search import SearchRequest, SearchSettings, numba_available, search, search_batch

KERNELS = ["numpy"] + (["numba"] if numba_available() else [])


def _queries(db, count: int, seed: int) -> list[SearchRequest]:
    """Pose part from a random current frame; its trajectory perturbed; mixed subsets, histories and settings."""
    rng = np.random.default_rng(seed)
    traj = np.concatenate([np.arange(c.start, c.stop) for c in db.feature_layout.channels if c.kind.startswith("trajectory")])
    tags = [None, "walk", "run | dash", "walk-back | walk-left | walk-right", "!walk & !run"]
    settings = [SearchSettings(), SearchSettings(favour_tags={"walk": 0.8}, selection_threshold=0.05),
                SearchSettings(channel_weights={db.feature_layout.channels[0].name: 2.0}, jump_threshold_s=0.0)]
    out = []
    for i in range(count):
        cur = int(rng.integers(db.num_frames))
        q = db.features[cur].astype(np.float64)
        q[traj] += rng.normal(size=len(traj)) * rng.choice([0.02, 0.1, 0.5])
        history = tuple((int(rng.integers(db.num_frames)), float(rng.uniform(0, 0.5))) for _ in range(int(rng.integers(0, 4))))
        out.append(SearchRequest(query=q, tags=tags[i % len(tags)], current_frame=cur if i % 7 else None,
                                 settings=settings[i % len(settings)], history=history))
    return out


@pytest.mark.slow
def test_exact_backends_match_brute_force_on_real_data(bandai_db) -> None:
    requests = _queries(bandai_db, 10_000, 0)
    reference = search_batch(bandai_db, requests, "brute")
    assert {r.status for r in reference} >= {"jump", "continue"}
    for backend in ("aabb", "bvh", "cluster"):
        for kernel in KERNELS:
            # The numpy cluster scan is slow (ball bounds prune little in 27-D); a tenth of the queries checks it.
            count = 1_000 if (backend, kernel) == ("cluster", "numpy") else len(requests)
            got = search_batch(bandai_db, requests[:count], backend, kernel=kernel)
            mismatches = [
                i for i, (g, r) in enumerate(zip(got, reference))
                if g.frame != r.frame or g.status != r.status or abs(g.cost - r.cost) > 1e-5 or g.discarded != r.discarded
            ]
            assert mismatches == [], f"{backend}/{kernel}: {len(mismatches)} mismatches, first at {mismatches[:5]}"
    if "numba" in KERNELS:
        # One request at a time: the compiled single-request path (cached plan, one kernel call).
        got = [search(bandai_db, r, "bvh", kernel="numba") for r in requests]
        mismatches = [
            i for i, (g, r) in enumerate(zip(got, reference))
            if (g.frame, g.status, g.cost, g.discarded, g.channel_costs, g.bias) != (r.frame, r.status, r.cost, r.discarded,
                                                                                    r.channel_costs, r.bias)
        ]
        assert mismatches == [], f"bvh single: {len(mismatches)} mismatches, first at {mismatches[:5]}"
