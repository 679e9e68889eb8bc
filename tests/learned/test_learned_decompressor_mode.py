"""The decompressor-only mode: lookup search over the features, poses decompressed from stored latents."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from engine.learned import DecompressorOnly, ModelError
from engine.runtime.character import Character
from engine.search import MatchPolicy


@pytest.fixture(scope="module")
def with_latents(random_model, demo_db):
    rng = np.random.default_rng(3)
    latents = rng.normal(0, 1, (demo_db.num_frames, random_model.latent_size)).astype(np.float32)
    return replace(random_model, arrays={**random_model.arrays, "latents": latents})


def _posless(db):
    """The database with NaN poses, zero bytes each (broadcast): the mode must never read them."""
    nan = lambda a: np.broadcast_to(np.full((1,) + a.shape[1:], np.nan, a.dtype), a.shape)  # noqa: E731
    return replace(db, local_rotations=nan(db.local_rotations), local_positions=nan(db.local_positions),
                   root_positions=nan(db.root_positions), root_rotations=nan(db.root_rotations))


def _run(c, frames=300):
    return [c.update(1 / 60, {"stick": (np.sin(k / 40), np.cos(k / 40))}) for k in range(frames)]


def test_it_plays_database_frames_of_the_subset_without_reading_poses(with_latents, demo_db):
    db = _posless(demo_db)
    c = Character(db, learned=DecompressorOnly(with_latents), policy=MatchPolicy(tags="walk"))
    outs = _run(c)
    assert all(np.isfinite(o.global_positions).all() for o in outs)
    walk = demo_db.frame_mask("walk")
    assert all(walk[o.db_frame] for o in outs)  # the lookup search and the buffer keep to the subset
    assert sum(o.jumped for o in outs) >= 2
    assert np.linalg.norm(outs[-1].root_position - outs[0].root_position) > 0.3


def test_it_searches_like_lookup(with_latents, demo_db):
    """The same search on the same features: the first answer is lookup's first answer."""
    lookup = Character(demo_db, policy=MatchPolicy(tags="run"))
    dec = Character(demo_db, learned=DecompressorOnly(with_latents), policy=MatchPolicy(tags="run"))
    a = lookup.update(1 / 60, {"stick": (0.0, 1.0)})
    b = dec.update(1 / 60, {"stick": (0.0, 1.0)})
    assert a.db_frame == b.db_frame


def test_a_model_without_latents_is_a_clear_error(random_model, demo_db):
    with pytest.raises(ModelError, match="no latents"):
        Character(demo_db, learned=DecompressorOnly(random_model))
    with pytest.raises(ModelError, match="needs the database"):
        Character(random_model, learned=DecompressorOnly(random_model))


def test_a_graph_runs_it_and_keeps_to_each_states_subset(with_latents, demo_db):
    """`Engine.load(..., learned=DecompressorOnly(model))`: no projector subset check (the lookup search
    restricts), and every frame played after a search lies in the active state's subset."""
    from engine.runtime.engine import Engine

    engine = Engine.load("engine/data/demo/graph.yaml", database=demo_db, learned=DecompressorOnly(with_latents))
    hero = engine.spawn()
    checked = 0
    start = None
    for _ in range(240):
        out = hero.update(1 / 60, {"stick": (0.0, 1.0)})
        start = out.root_position if start is None else start
        assert np.isfinite(out.global_positions).all()
        state = engine.graph.state(hero.state)
        if out.jumped and state.match is not None and not state.match_enums:
            assert demo_db.frame_mask(state.match)[out.db_frame]
            checked += 1
    assert checked >= 1
    assert np.linalg.norm(out.root_position - start) > 1.0


def test_reused_pose_vectors_are_those_of_the_frames_played(with_latents, demo_db):
    """Each buffer reuses the rows already decoded for the frames it shares with the last one: after
    every search they still equal the decompressor's rows of the database frames the buffer plays."""
    from engine.learned.inference import decode_rows

    c = Character(demo_db, learned=DecompressorOnly(with_latents))
    source, checked = c._learned, 0
    for k in range(200):
        if c.update(1 / 60, {"stick": (np.sin(k / 30), 1.0)}).searched:
            frames = source._origin
            want = decode_rows(with_latents, demo_db.features[frames], with_latents.arrays["latents"][frames])
            np.testing.assert_allclose(source.y, want, atol=1e-4)
            checked += 1
    assert checked >= 10
