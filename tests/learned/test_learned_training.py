"""Training: deterministic with a seed, a stable stepper, a projector that respects subsets."""

from __future__ import annotations

import numpy as np
import pytest


def test_training_is_deterministic_with_a_seed(torch, demo_db, tiny, tiny_settings):
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    again, _, latents = train_model(demo_db, playback_data(demo_db), tiny_settings(subsets=("", "walk", "run")),
                                    log=lambda s: None)
    model = tiny[0]
    for name in ("decompressor", "stepper", "projector"):
        for (wa, _), (wb, _) in zip(getattr(model, name).layers, getattr(again, name).layers):
            assert np.array_equal(wa, wb)
    assert np.array_equal(latents, tiny[2])
    other, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(subsets=("",), seed=1),
                              log=lambda s: None)
    assert not np.array_equal(other.stepper.layers[0][0], model.stepper.layers[0][0])


def test_every_stage_reports_progress_and_a_finite_loss(tiny):
    reports = tiny[1]
    assert [r.name for r in reports] == ["decompressor", "stepper", "projector"]
    assert all(r.iterations == 20 and np.isfinite(r.loss) and r.curve for r in reports)


def test_stepper_stays_finite_and_bounded_over_10000_frames(tiny, demo_db):
    from engine.learned.inference import rollout

    model = tiny[0]
    d = model.num_features
    start = demo_db.ranges[3][0]
    xs, zs = rollout(model, demo_db.features[start], tiny[2][start], 10_000)
    assert np.isfinite(xs).all() and np.isfinite(zs).all()
    span = np.abs(demo_db.features).max(0)
    assert (np.abs(xs) <= 1.5 * span + 1e-3).all()  # the state never leaves the data's range (+ margin)
    assert np.abs(np.diff(xs, axis=0)).max() < 10 * np.abs(np.diff(demo_db.features, axis=0)).max()
    assert xs.shape == (10_000, d)


@pytest.mark.slow
def test_conditioned_projector_moves_answers_into_the_asked_subset(torch, demo_db, tiny, tiny_settings):
    """Walk frames projected under `run` land nearer run frames than the same queries under every frame."""
    from engine.learned.inference import project
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    from dataclasses import replace

    settings = replace(tiny_settings(subsets=("", "walk", "run")), projector_width=256, batch_size=96)
    settings.iterations["projector"] = 400
    model, _, _ = train_model(demo_db, playback_data(demo_db), settings, stages=("projector",), init=tiny[0],
                              log=lambda s: None)
    x = demo_db.features
    run, walk = demo_db.frame_mask("run"), demo_db.frame_mask("walk")
    queries = x[np.flatnonzero(walk & ~run)[::7]]

    def share_in(mask, slot):
        xp, _ = project(model, queries, slot)
        nearest = ((x[None] - xp[:, None]) ** 2).sum(-1).argmin(1)
        return float(mask[nearest].mean())

    assert share_in(run, 2) > share_in(run, 0) + 0.2
    assert share_in(walk, 1) > 0.6


def test_the_subset_codebook_holds_real_frames_of_each_subset(tiny, demo_db):
    model = tiny[0]
    book, members = model.arrays["codebook_states"], model.arrays["codebook_members"] > 0.5
    d = model.num_features
    x = book[:, :d] * model.arrays["x_scale"]
    nearest = ((demo_db.features[None] - x[:, None]) ** 2).sum(-1).argmin(1)
    np.testing.assert_allclose(demo_db.features[nearest], x, atol=1e-5)  # every entry is a database frame
    for k, query in enumerate(model.subsets):
        assert (demo_db.frame_mask(query or None)[nearest] == members[:, k]).all()
        assert members[:, k].sum() >= min(8, int(demo_db.frame_mask(query or None).sum()))


def test_every_learned_jump_lands_on_a_frame_of_the_active_subset(tiny, demo_db):
    from engine.runtime.character import Character
    from engine.search import MatchPolicy

    run = demo_db.frame_mask("run")
    c = Character(demo_db, learned=tiny[0], policy=MatchPolicy(tags="run"))
    outs = [c.update(1 / 60, {"stick": (np.sin(k / 30), np.cos(k / 30))}) for k in range(240)]
    landed = [o.db_frame for o in outs if o.jumped]
    assert len(landed) >= 2 and all(run[f] for f in landed)


def test_anchored_every_search_restarts_from_a_frame_of_the_subset(tiny, demo_db):
    from engine.runtime.character import Character
    from engine.search import MatchPolicy

    walk = demo_db.frame_mask("walk")
    c = Character(demo_db, learned=tiny[0].anchored(), policy=MatchPolicy(tags="walk"))
    outs = [c.update(1 / 60, {"stick": (0.3 * np.sin(k / 30), 0.4)}) for k in range(180)]
    searched = [o for o in outs if o.searched]
    assert len(searched) >= 10 and all(o.jumped for o in searched)
    assert all(walk[o.db_frame] for o in searched)


def test_the_stepper_trained_through_the_decompressor_is_deterministic_and_differs(torch, demo_db, tiny,
                                                                                  tiny_settings):
    """The stepper's pose loss (through the init model's frozen decompressor) is reproducible with a seed,
    and it changes what the stepper learns (weight 0: the state-only loss)."""
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def stepper(weight: float):
        model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(stepper_pose_weight=weight),
                                  stages=("stepper",), init=tiny[0], log=lambda s: None)
        return model.stepper.layers[0][0]

    first = stepper(1.0)
    assert np.array_equal(first, stepper(1.0))
    assert not np.allclose(first, stepper(0.0))


def test_torch_copy_of_a_network_and_chain_kinematics_match(torch, demo_db, tiny):
    from engine.learned.targets import foot_joints, pose_vectors
    from engine.learned.train import _PoseSpace, _torch_mlp
    from engine.runtime.player import playback_data

    model = tiny[0]
    rows = np.random.default_rng(0).standard_normal((7, model.decompressor.layers[0][0].shape[0])).astype(np.float32)
    with torch.no_grad():
        copied = _torch_mlp(torch, model.decompressor)(torch.from_numpy(rows)).numpy()
    assert np.allclose(copied, model.decompressor(rows), atol=1e-5)
    y = pose_vectors(playback_data(demo_db), demo_db.contacts)[:12].astype(np.float32)
    mean, std = y.mean(0), np.maximum(y.std(0), 1e-3)
    space = _PoseSpace(torch, [int(p) for p in demo_db.skeleton.parents], torch.from_numpy(mean),
                       torch.from_numpy(std), float(demo_db.fps))
    yn = torch.from_numpy((y - mean) / std).reshape(3, 4, -1)
    feet = foot_joints(demo_db.skeleton)
    assert feet
    with torch.no_grad():
        full = space.terms(yn)[2][..., feet, :]
        chain = space.joint_positions(yn, feet)
    assert torch.allclose(full, chain, atol=1e-6)
