"""The stepper's drift check (engine.learned.drift) and the stepper's rollout-training knobs."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest


@dataclass(frozen=True)
class _Ramp:
    """A database stand-in whose features move by `rate` per frame inside each range (the demo's ranges,
    layout and rig): the exact next frame is one constant step on."""

    features: np.ndarray
    ranges: np.ndarray
    feature_layout: object
    skeleton: object
    fps: float


def _ramp(demo_db, rate: np.ndarray) -> _Ramp:
    features = np.zeros_like(np.asarray(demo_db.features, dtype=np.float32))
    for a, b in demo_db.ranges:
        features[a:b] = np.arange(b - a, dtype=np.float32)[:, None] * rate
    return _Ramp(features, np.asarray(demo_db.ranges), demo_db.feature_layout, demo_db.skeleton, float(demo_db.fps))


def _constant_stepper(model, delta: np.ndarray):
    """The model with a stepper that adds `delta` (normalised) at every step, whatever the state."""
    from engine.learned.model import LearnedModel, Mlp

    width = len(delta)
    net = Mlp(((np.zeros((width, 4), np.float32), np.zeros(4, np.float32)),
               (np.zeros((4, width), np.float32), delta.astype(np.float32))))
    arrays = {**model.arrays, "state_lo": np.full(width, -1e6, np.float32), "state_hi": np.full(width, 1e6, np.float32)}
    return LearnedModel(model.header, model.decompressor, net, model.projector, arrays)


def test_drift_is_zero_for_an_exact_stepper_and_grows_with_the_horizon_for_a_still_one(random_model, demo_db):
    from engine.learned.drift import rollout_drift

    d, latent = random_model.num_features, random_model.latent_size
    sx = random_model.arrays["x_scale"]
    rate = (0.01 * sx).astype(np.float32)  # 0.01 normalised units per frame in every feature
    db = _ramp(demo_db, rate)
    latents = np.zeros((len(db.features), latent), np.float32) + random_model.arrays["z_mean"]
    exact = _constant_stepper(random_model, np.concatenate([np.full(d, 0.01), np.zeros(latent)]))
    report = rollout_drift(exact, db, horizons=(1, 10, 40), count=64, latents=latents)
    assert report.horizons == (1, 10, 40) and report.rollouts == 64
    assert max(max(v) for v in report.errors.values()) < 1e-4
    assert report.skate_stepped == pytest.approx(report.skate_true, abs=1e-3)  # the same states decoded
    still = _constant_stepper(random_model, np.zeros(d + latent))
    report = rollout_drift(still, db, horizons=(1, 10, 40), count=64, latents=latents)
    for name, values in report.errors.items():
        expected = (0.0, 0.0, 0.0) if name == "latent" else (0.01, 0.10, 0.40)
        assert values == pytest.approx(expected, abs=1e-4), name


def test_weighted_skate_weighs_speed_by_height_as_the_output_skate_does():
    from engine.learned.drift import SKATE_HEIGHT, weighted_skate

    t = np.arange(31) / 30.0
    glide = np.zeros((31, 1, 1, 3))
    glide[..., 0, 0, 0] = t  # 1 m/s along x
    assert weighted_skate(glide, [0.0], 30.0) == pytest.approx(100.0)
    half = glide.copy()
    half[..., 1] = SKATE_HEIGHT / 2
    assert weighted_skate(half, [0.0], 30.0) == pytest.approx(100.0 * (2 - np.sqrt(2)))
    high = glide.copy()
    high[..., 1] = 2 * SKATE_HEIGHT
    assert weighted_skate(high, [0.0], 30.0) == 0.0
    assert weighted_skate(high, [2 * SKATE_HEIGHT], 30.0) == pytest.approx(100.0)  # its own ground
    still = np.zeros((31, 1, 1, 3))
    assert weighted_skate(still, [0.0], 30.0) == 0.0


def test_decoded_feet_compose_the_root_motion(random_model, demo_db):
    """A decoded sequence's feet move with the root: each step, by the velocity the decompressor predicts,
    turned by the yaw accumulated so far."""
    from engine.learned.drift import decoded_feet
    from engine.learned.inference import decode_rows, poses_from_rows
    from engine.learned.targets import foot_joints

    x = np.asarray(demo_db.features[:5], np.float32)[:, None]
    z = np.zeros((5, 1, random_model.latent_size), np.float32)
    feet = foot_joints(demo_db.skeleton)
    world = decoded_feet(random_model, np.asarray(demo_db.skeleton.parents), feet, x, z, float(demo_db.fps))
    poses = poses_from_rows(random_model, decode_rows(random_model, x[:, 0], z[:, 0]))
    from engine.motion.kinematics import forward_kinematics

    _, g = forward_kinematics(np.asarray(demo_db.skeleton.parents), poses.rotations, poses.positions)
    assert np.allclose(world[0, 0], g[0, feet])  # the first frame: root at the origin, no turn
    yaw = poses.yaw_rate[0] / demo_db.fps
    c, s = np.cos(yaw), np.sin(yaw)
    v = poses.root_velocity[0] / demo_db.fps
    root = np.array([v[0], v[1]])
    local = g[1, feet]
    expect_x = c * local[:, 0] + s * local[:, 2] + root[0]
    expect_z = -s * local[:, 0] + c * local[:, 2] + root[1]
    assert np.allclose(world[1, 0, :, 0], expect_x) and np.allclose(world[1, 0, :, 2], expect_z)


@pytest.mark.parametrize("knob, off", [("stepper_skate_weight", 0.0), ("stepper_noise", 0.0), ("stepper_clip", 0.0)])
def test_the_stepper_knobs_are_deterministic_and_change_the_stepper(torch, demo_db, tiny, tiny_settings, knob, off):
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def stepper(**extra):
        model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(codebook_size=0, **extra),
                                  stages=("stepper",), init=tiny[0], log=lambda s: None)
        return model.stepper.layers[0][0]

    on = {"stepper_skate_weight": 2.0, "stepper_noise": 0.2, "stepper_clip": 0.01}[knob]
    first = stepper(**{knob: on})
    assert np.array_equal(first, stepper(**{knob: on}))
    assert not np.allclose(first, stepper(**{knob: off}))
    if knob == "stepper_skate_weight":  # rollouts judged past the window: another stepper again
        assert not np.allclose(first, stepper(**{knob: on}, stepper_free_frames=6))


def test_longer_training_rollouts_drift_less_on_the_demo(torch, demo_db, tiny, tiny_settings):
    """What the window buys: a stepper trained on one-step rollouts drifts further from the data over a
    second than one trained (same iterations, same seed) on rollouts as long as that second."""
    from engine.learned.drift import rollout_drift
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def drift(window: int) -> float:
        settings = replace(tiny_settings(codebook_size=0), stepper_window=window, stepper_width=128)
        settings.iterations["stepper"] = 150
        model, _, latents = train_model(demo_db, playback_data(demo_db), settings, stages=("stepper",),
                                        init=tiny[0], log=lambda s: None)
        report = rollout_drift(model, demo_db, horizons=(30,), count=128, latents=tiny[2])
        return float(np.mean([v[-1] for v in report.errors.values()]))

    assert drift(30) < 0.8 * drift(2)


def test_the_skate_term_keeps_the_decoded_rollouts_feet_stiller_on_the_demo(torch, demo_db, tiny, tiny_settings):
    """What the skate term buys: the same stepper training (seed, iterations) with it skates less over a
    second of rollout, decoded, than without it (the drift check's own measure)."""
    from engine.learned.drift import rollout_drift
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def skate(weight: float) -> float:
        settings = replace(tiny_settings(codebook_size=0), stepper_window=16, stepper_width=128,
                           stepper_skate_weight=weight)
        settings.iterations["stepper"] = 150
        model, _, _ = train_model(demo_db, playback_data(demo_db), settings, stages=("stepper",),
                                  init=tiny[0], log=lambda s: None)
        return float(np.mean(rollout_drift(model, demo_db, horizons=(8, 30), count=128, latents=tiny[2]).skate_stepped))

    assert skate(4.0) < 0.8 * skate(0.0)
