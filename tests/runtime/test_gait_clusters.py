"""The gait speeds' frame selection and two-cluster k-medians (engine.runtime.intent), which
`IntentSettings.from_database` and benchmarks/gait_clusters.py both run."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from engine.runtime.intent import GAIT_CLUSTER_STARTS, IntentSettings, moving_frames, two_medians

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "gait_clusters.py"


def _store(seed: int = 4) -> SimpleNamespace:
    """Root motion of walking (about 1.4 m/s) and running (about 3.5 m/s) frames, some sideways, some back."""
    rng = np.random.default_rng(seed)
    walk, run = rng.normal(1.4, 0.15, 300), rng.normal(3.5, 0.3, 200)
    forward = np.concatenate([walk, run])
    velocities = np.zeros((len(forward) + 40, 3))
    velocities[: len(forward), 2] = forward
    velocities[len(forward): len(forward) + 20, 0] = 1.1  # sideways
    velocities[len(forward) + 20:, 2] = -0.9  # backward
    rotations = np.tile([1.0, 0.0, 0.0, 0.0], (len(velocities), 1))
    return SimpleNamespace(root_rotations=rotations, root_velocities=velocities)


def test_frames_are_selected_by_direction():
    speed, forward, side, back = moving_frames(_store())
    assert forward.sum() == 500 and side.sum() == 20 and back.sum() == 20
    assert not (forward & back).any() and np.allclose(speed[side], 1.1)


def test_from_database_reads_walk_and_run_off_the_two_medians():
    db = _store()
    speed, forward, _, _ = moving_frames(db)
    fwd = speed[forward]
    walk, run = two_medians(fwd, *np.percentile(fwd, GAIT_CLUSTER_STARTS))
    gaits = IntentSettings.from_database(db).gaits
    assert gaits["walk"].forward == walk and gaits["run"].forward == run
    assert 1.3 < walk < 1.5 and 3.3 < run < 3.7  # the two clusters, not their mixture


def test_two_medians_stops_at_its_fixed_point_whatever_the_cap():
    fwd = moving_frames(_store(7))[0][:500]
    capped = two_medians(fwd, 0.5, 5.0)
    assert two_medians(fwd, 0.5, 5.0, iterations=100) == capped  # converged before the default cap
    assert two_medians(fwd, 0.5, 5.0, iterations=0) == (0.5, 5.0)
    lo, hi = capped
    split = fwd < 0.5 * (lo + hi)
    assert (lo, hi) == (float(np.median(fwd[split])), float(np.median(fwd[~split])))  # a fixed point


def test_the_benchmark_runs_the_same_k_medians():
    spec = importlib.util.spec_from_file_location("gait_clusters_under_test", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    fwd = moving_frames(_store())[0][:500]
    lo, hi, deviation = bench.k_medians(fwd, *np.percentile(fwd, GAIT_CLUSTER_STARTS))
    assert (lo, hi) == two_medians(fwd, *np.percentile(fwd, GAIT_CLUSTER_STARTS))
    split = fwd < 0.5 * (lo + hi)
    assert deviation == float(np.abs(fwd[split] - lo).sum() + np.abs(fwd[~split] - hi).sum())
