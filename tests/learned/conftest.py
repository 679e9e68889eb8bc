"""A tiny learned model of the demo database, trained once per session (skipped without torch)."""

from __future__ import annotations

import pytest

STAGES = ("decompressor", "stepper", "projector")


def _tiny_settings(iterations: int = 20, **extra):
    from engine.learned.train import LearnSettings

    return LearnSettings(latent_size=8, compressor_width=64, decompressor_width=64, stepper_width=64,
                         projector_width=64, projector_layers=3, batch_size=32, stepper_window=8,
                         budget_s={s: 600.0 for s in STAGES}, iterations={s: iterations for s in STAGES},
                         log_every_s=1e9, **extra)


@pytest.fixture(scope="session")
def tiny_settings():
    """Small, fast training settings: `tiny_settings(iterations=..., **overrides)`."""
    return _tiny_settings


@pytest.fixture(scope="session")
def demo_db():
    from engine.viz.demo_database import demo_database

    return demo_database(cache=True).db


@pytest.fixture(scope="session")
def torch():
    return pytest.importorskip("torch", reason="training needs the `learn` extra (pip install -e '.[learn]')")


@pytest.fixture(scope="session")
def tiny(torch, demo_db):
    """(model, reports, latents) trained for 20 iterations a stage, subsets: every frame, walk, run."""
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    return train_model(demo_db, playback_data(demo_db), _tiny_settings(subsets=("", "walk", "run")), log=lambda s: None)


@pytest.fixture(scope="session")
def tiny_path(tiny, tmp_path_factory):
    path = tmp_path_factory.mktemp("learned") / "tiny.npz"
    tiny[0].save(path)
    return path


@pytest.fixture(scope="session")
def random_model(demo_db):
    """A model of the demo database with small random weights, built without torch (for the runtime tests)."""
    import numpy as np

    from engine.learned.model import LearnedModel, Mlp
    from engine.learned.targets import pose_vectors
    from engine.learned.train import _header
    from engine.runtime.player import playback_data

    rng = np.random.default_rng(7)
    x = np.asarray(demo_db.features, dtype=np.float32)
    y = pose_vectors(playback_data(demo_db), demo_db.contacts).astype(np.float32)
    dims, latent, subsets = x.shape[1], 4, ("", "walk", "run")

    def mlp(*sizes):
        return Mlp(tuple((rng.normal(0, 0.3 / np.sqrt(a), (a, b)).astype(np.float32), np.zeros(b, np.float32))
                         for a, b in zip(sizes[:-1], sizes[1:])))

    state = np.concatenate([x / np.maximum(x.std(0), 1e-3), np.zeros((len(x), latent))], axis=1)
    arrays = {"y_mean": y.mean(0), "y_std": np.maximum(y.std(0), 1e-3), "x_scale": np.maximum(x.std(0), 1e-3),
              "z_mean": np.zeros(latent, np.float32), "z_scale": np.ones(latent, np.float32),
              "state_lo": (state.min(0) - 1.0).astype(np.float32), "state_hi": (state.max(0) + 1.0).astype(np.float32),
              "start": np.concatenate([x[0], np.zeros(latent)]).astype(np.float32)}
    header = _header(demo_db, y.shape[1], latent, subsets)
    return LearnedModel(header, mlp(dims + latent, 32, y.shape[1]), mlp(dims + latent, 32, dims + latent),
                        mlp(dims + len(subsets), 32, dims + latent), arrays)


@pytest.fixture(scope="session")
def random_path(random_model, tmp_path_factory):
    path = tmp_path_factory.mktemp("learned-random") / "random.npz"
    random_model.save(path)
    return path


@pytest.fixture(scope="session")
def booked(random_model, demo_db):
    """The random model with every frame's latent, a subset codebook and a membership set (as
    `statematch learn` adds them), built without torch."""
    from dataclasses import replace

    import numpy as np

    from engine.learned.membership import membership_set
    from engine.learned.train import subset_codebook

    m = random_model
    rng = np.random.default_rng(5)
    x = np.asarray(demo_db.features, dtype=np.float32)
    z = rng.normal(0, 1, (demo_db.num_frames, m.latent_size)).astype(np.float32)
    state = np.concatenate([x / m.arrays["x_scale"], (z - m.arrays["z_mean"]) / m.arrays["z_scale"]], axis=1)
    states, members, frames = subset_codebook(demo_db, state.astype(np.float32), m.subsets, 64)
    masks = np.stack([demo_db.frame_mask(q or None) for q in m.subsets], axis=1)
    arrays = {**m.arrays, "latents": z, "codebook_states": states, "codebook_members": members,
              **membership_set(x, masks, frames, 0.01, cells=16)}
    return replace(m, arrays=arrays)
