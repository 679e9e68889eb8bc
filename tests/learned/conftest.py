"""A tiny learned model of the demo database, trained once per session (skipped without torch)."""

from __future__ import annotations

import pytest

STAGES = ("decompressor", "stepper", "projector")


def tiny_settings(iterations: int = 20, **extra):
    from engine.learned.train import LearnSettings

    return LearnSettings(latent_size=8, compressor_width=64, decompressor_width=64, stepper_width=64,
                         projector_width=64, projector_layers=3, batch_size=32, stepper_window=8,
                         budget_s={s: 600.0 for s in STAGES}, iterations={s: iterations for s in STAGES},
                         log_every_s=1e9, **extra)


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

    return train_model(demo_db, playback_data(demo_db), tiny_settings(subsets=("", "walk", "run")), log=lambda s: None)


@pytest.fixture(scope="session")
def tiny_path(tiny, tmp_path_factory):
    path = tmp_path_factory.mktemp("learned") / "tiny.npz"
    tiny[0].save(path)
    return path
