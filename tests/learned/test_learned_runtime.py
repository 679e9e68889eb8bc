"""Learned motion matching in the character's frame loop, the graph's `learned:` and `statematch learn`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.cli.main import main
from engine.runtime.character import Character
from engine.search import MatchPolicy


def test_character_runs_learned_with_or_without_the_database(random_model, demo_db):
    model = random_model
    for source in (demo_db, model):
        c = Character(source, learned=model, policy=MatchPolicy(tags="walk"))
        outs, sizes = [], []
        for k in range(240):
            outs.append(c.update(1 / 60, {"stick": (np.sin(k / 50), np.cos(k / 50))}))
            sizes.append(c.db.num_frames)  # (the buffer the frame was shown from)
        assert all(np.isfinite(o.global_positions).all() for o in outs)
        assert sum(o.searched for o in outs) >= 20 and outs[0].jumped
        moved = np.linalg.norm(outs[-1].root_position - outs[0].root_position)
        assert moved > 0.3  # root motion comes from the decompressor and the sync with the stick
    frames = [o.db_frame for o in outs]
    assert all(0 <= f < n for f, n in zip(frames, sizes))  # without a database: frames of the generated buffer


def test_with_a_database_each_frame_reports_its_nearest_database_frame(random_model, demo_db):
    c = Character(demo_db, learned=random_model)
    out = c.update(1 / 60, {"stick": (0.0, 1.0)})
    x = c._learned.x[c.data.frame(c.range_index, c.time)]
    assert out.db_frame == int(((demo_db.features - x) ** 2).sum(1).argmin())


def test_every_frame_reports_its_nearest_database_frame_across_buffer_swaps(random_model, demo_db):
    """report()'s answers carry over to the next buffer's continuation (the same states): still each shown
    frame's nearest database frame (a full scan), frame after frame, swaps included."""
    c = Character(demo_db, learned=random_model)
    features = np.asarray(demo_db.features, dtype=np.float64)
    swaps, buffer = 0, None
    for k in range(180):
        out = c.update(1 / 60, {"stick": (np.sin(k / 20), np.cos(k / 30))})
        x = np.asarray(c._learned.x[c.data.frame(c.range_index, c.time)], dtype=np.float64)
        assert out.db_frame == int(((features - x) ** 2).sum(1).argmin())
        swaps += c.db is not buffer
        buffer = c.db
    assert swaps >= 10


def test_a_subset_the_projector_was_not_trained_for_is_a_clear_error(random_model, demo_db):
    from engine.core.errors import StatematchError

    c = Character(demo_db, learned=random_model, policy=MatchPolicy(tags="crouch"))
    with pytest.raises(StatematchError, match="not trained for the tag query 'crouch'"):
        c.update(1 / 60, {})


def test_learn_cli_writes_a_model_and_the_memory_figures(torch, tmp_path, capsys):
    out, report = tmp_path / "m.npz", tmp_path / "m.json"
    rc = main(["learn", "engine/data/demo/manifest.yaml", "-o", str(out), "--budget-s", "30", "--iterations", "3",
               "--latent", "4", "--width", "32", "--projector-width", "24", "--projector-layers", "2",
               "--subsets", "walk", "--json", str(report)])
    assert rc == 0
    from engine.learned import load_model

    shapes = [w.shape for w, _ in load_model(out).projector.layers]  # the projector's own width and depth
    assert [s[1] for s in shapes[:-1]] == [24, 24] and load_model(out).decompressor.layers[0][0].shape[1] == 32
    data = json.loads(report.read_text())
    assert set(data["bytes"]) == {"lookup", "decompressor", "learned"} and data["train_s"] > 0
    assert data["bytes"]["learned"] < data["bytes"]["lookup"]
    assert data["subsets"] == ["", "walk"]
    learned = data["components"]["learned"]  # with a tag subset the model carries a membership set, counted
    assert learned["membership_set"] > 0 and learned["total"] == sum(v for k, v in learned.items() if k != "total")
    text = capsys.readouterr().out
    assert "[decompressor] done: 3 iterations" in text and "[projector] done" in text


@pytest.mark.parametrize("args, message", [
    (["missing.npz", "-o", "{tmp}/m.npz"], "no database store"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.bin"], "must end in .npz"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/no/such/m.npz"], "no folder"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--budget-s", "0"], "--budget-s: expected a number > 0"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--budget-s", "nan"], "--budget-s: expected a number > 0"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--stages", "stepr"], "unknown stage 'stepr'"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--stages", "stepper"], "no model to take them from"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--subsets", "wlk"], "wlk"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--codebook", "-1"], "--codebook: expected a whole number >= 0, got -1"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--projector-layers", "0"],
     "--projector-layers: expected a whole number >= 1, got 0"),
    (["engine/data/demo/manifest.yaml", "-o", "{tmp}/m.npz", "--membership-error", "1.5"],
     "--membership-error: expected a finite number in [0, 1), got 1.5"),
])
def test_learn_refuses_bad_input_with_one_line(torch, tmp_path, capsys, args, message):
    rc = main(["learn"] + [a.replace("{tmp}", str(tmp_path)) for a in args] + ["--iterations", "1"])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("**/*.npz"))


def test_run_cli_learned_writes_the_lookup_files(random_path, tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "--database", "engine/data/demo/manifest.yaml", "--learned", str(random_path),
               "--scenario", "graphs/scenarios/start_stop.yaml", "--out", str(out)])
    assert rc == 0
    assert {p.name for p in out.iterdir()} >= {"motion.bvh", "frames.npz", "events.jsonl", "metrics.json"}
    metrics = json.loads((out / "metrics.json").read_text())
    assert np.isfinite(metrics["tracking_error_m"])


def test_a_graph_whose_queries_the_model_lacks_is_refused_at_load(random_path, demo_db):
    from engine.core.errors import GraphError
    from engine.runtime.engine import Engine

    with pytest.raises(GraphError, match="not trained for the tag query"):
        Engine.load("engine/data/demo/graph.yaml", database=demo_db, learned=random_path)


def test_the_demo_graph_runs_learned_with_a_model_trained_for_it(torch, demo_db, tmp_path, tiny_settings):
    from engine.cli.cmd_learn import graph_queries
    from engine.database.tagquery import normalise_query
    from engine.learned.train import train_model
    from engine.runtime.engine import Engine
    from engine.runtime.player import playback_data

    queries = [""] + sorted({normalise_query(q) for q in graph_queries("engine/data/demo/graph.yaml", demo_db)})
    model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(iterations=2, subsets=tuple(queries)),
                              log=lambda s: None)
    hero = Engine.load("engine/data/demo/graph.yaml", database=demo_db, learned=model).spawn()
    states = set()
    for k in range(200):
        out = hero.update(1 / 60, {"stick": (0.0, 1.0 if k > 30 else 0.0)})
        states.add(hero.state)
    assert np.isfinite(out.global_positions).all() and {"idle", "run"} <= states
    # `statematch demo --learned` writes the lookup run beside it and a viewer page comparing the two.
    model.save(tmp_path / "demo-model.npz")
    out = tmp_path / "demo"
    assert main(["demo", "--learned", str(tmp_path / "demo-model.npz"), "--out", str(out)]) == 0
    assert (out / "lookup" / "metrics.json").is_file() and (out / "metrics.json").is_file()
    assert '"compare"' in (out / "index.html").read_text(encoding="utf-8")


def test_a_search_that_plays_on_keeps_a_buffer_that_reaches_the_next_search(random_model, demo_db):
    """A playing-on search leaves the buffer as it is while it holds the states the character can reach
    before the next search (the stepper's states do not depend on when they are stepped), and otherwise
    extends it by CONTINUE_INTERVALS more; a jump steps only those reachable states."""
    from engine.runtime.character import Character

    c = Character(demo_db, learned=random_model)
    source = c._learned
    kept = extended = jumped = 0
    for k in range(600):
        before = source.db
        shown, _ = source._shown(c)
        held = int(before.ranges[int(before.range_of_frame[shown])][1]) - shown
        reach, more = source.reach(c)
        out = c.update(1 / 60, {"stick": (np.sin(k / 50), 0.5)})
        if out.searched and not out.jumped:
            if source.db is before:
                kept += 1
                assert held >= reach
            else:
                extended += 1
                assert held < reach  # extended only when short, then by CONTINUE_INTERVALS more
                assert int(source.db.ranges[0][1]) == more
        elif out.jumped and k > 0:
            jumped += 1
            assert len(source.db.ranges) == 2 and int(source.db.ranges[1][1] - source.db.ranges[1][0]) == reach
    assert kept > 0 and extended > 0 and jumped > 0, (kept, extended, jumped)
    assert reach < 14  # a third to a half of the 0.4 s the stepper rolled out before


def test_learned_runs_keep_lookups_kinematic_contacts_and_swing_lift(tiny, demo_db):
    """The foot pieces of the lookup frame loop run under both learned modes: the kinematic contacts'
    planted heights come from the learned data (not from the short buffer a character starts on), and
    the swing lift reads the foot heights of the buffer being played, refreshed whenever it changes."""
    from engine.learned import DecompressorOnly
    from engine.runtime.footlift import foot_height_table
    from engine.runtime.footlock import planted_heights

    model = tiny[0]
    lookup = Character(demo_db)
    decompressed = Character(demo_db, learned=DecompressorOnly(model))
    np.testing.assert_allclose(decompressed._planted_heights, lookup._planted_heights)
    learned = Character(demo_db, learned=model)
    source = learned._learned
    book_x = source._book[0].astype(np.float32)
    assert book_x.shape[0] > 100  # the codebook's frames, not the starting buffer's few
    for c in (decompressed, learned):
        assert c._lift is not None
        swaps = 0
        for k in range(300):
            before = c.db
            c.update(1 / 60, {"stick": (np.sin(k / 40), 0.8)})
            swaps += c.db is not before
            legs = c._lift.legs
            np.testing.assert_allclose(c._lift.table, foot_height_table(c.db, legs), atol=1e-5)
        assert swaps > 5
    found = learned._planted_heights
    if found is not None:  # the tiny model's contacts may all be off; then there is nothing to check
        assert np.isfinite(found).all()
        low = planted_heights(demo_db, learned._legs)
        assert np.abs(found - low).max() < 0.2


def test_a_player_reaching_the_end_of_an_unfinished_rollout_plays_on(random_model, demo_db):
    """A buffer range holds only the states reachable before the next search; a long frame that carries the
    player to such a range's end (no subset cut there) searches, and that search may play on (the range is
    extended from the shown state) instead of being forced to jump."""
    from engine.runtime.character import Character

    c = Character(demo_db, learned=random_model)
    source = c._learned
    played_on = 0
    for k in range(400):
        dt = 0.25 if k % 7 == 6 else 1 / 60  # every seventh frame a long one
        r = c.range_index
        was_open = r in source._open
        out = c.update(dt, {"stick": (np.sin(k / 50), 0.5)})
        ends = [e for e in out.events if e["type"] == "search" and e["reason"] == "range_end"]
        if ends and was_open:
            assert c.last_search.continuing_cost < float("inf")  # a continuation was weighed
            if not out.jumped:
                played_on += 1
                assert c.range_index == 0 and int(source.db.ranges[0][1]) > 2  # extended from the shown state
    assert played_on > 0


def _jump_gaps(model, db, limit, frames=900):
    """Seconds between consecutive jumps of a learned character whose source re-projects after `limit`."""
    from engine.runtime.character import Character
    from engine.runtime.settings import CharacterSettings

    c = Character(db, learned=model, settings=CharacterSettings(learned_play_on_limit_s=limit))
    times, gaps = [], []
    for k in range(frames):
        out = c.update(1 / 60, {"stick": (0.2 * np.sin(k / 200), 0.6)})
        if out.jumped:
            times.append(c.clock)
    return np.diff(times), c.settings.search_interval


def test_the_play_on_limit_re_projects_a_stepper_that_played_on_that_long(random_model, demo_db):
    """learned_play_on_limit_s: the first search `limit` seconds after the last jump jumps to the projector's answer,
    so no stretch without a jump is longer than the limit and one search interval; without it, longer ones
    happen on the same input."""
    free, interval = _jump_gaps(random_model, demo_db, 0.0)
    assert free.max() > 0.5 + interval + 1 / 60  # (the unlimited stepper plays on that long here)
    gaps, _ = _jump_gaps(random_model, demo_db, 0.5)
    assert gaps.max() <= 0.5 + interval + 1 / 60 + 1e-9
    assert len(gaps) > len(free)


def test_a_jump_snaps_onto_a_codebook_state_whose_rollout_stays_in_the_subset(booked, demo_db):
    """A jump never lands on a subset codebook state whose rollout leaves the subset before the next search
    (as lookup takes no candidate within range_end_margin_s of its range's end): with the projector
    answering such a state, a jump onto it would play a few frames, end its range and jump back to it,
    again and again (Bandai's dash did that every frame). The snap takes the nearest state that stays."""
    from engine.learned.inference import rollout, subset_index

    from engine.runtime.settings import CharacterSettings

    # (a longer search interval: the range-end margin, 10 frames, is what a target must stay for)
    c = Character(demo_db, learned=booked, policy=MatchPolicy(tags="walk"),
                  settings=CharacterSettings(search_interval=0.3))
    source = c._learned
    slot = subset_index(booked, "walk")
    sx, sz, _, _ = source._slot_book(slot)
    margin = c.policy.settings.range_end_margin_s * source.fps  # lookup's margin, at most until the next search
    until = (c.settings.search_interval + 0.05) * source.fps
    need = max(2, min(int(np.ceil(until - 1e-9)), int(np.ceil(margin - 1e-9))))
    xs, _ = rollout(booked, sx, sz, need)
    stays = np.array([source._inside(np.ascontiguousarray(xs[:, b]), slot, keep=1) for b in range(len(sx))])
    leaves = np.flatnonzero(stays < need)
    assert len(leaves) and (stays >= need).any()  # (the fixture has both kinds)
    bad = int(leaves[0])
    source._project = lambda q, s: (sx[bad].copy(), sz[bad].copy())  # the projector answers the state that leaves
    range_ends = jumps = 0
    for k in range(120):
        out = c.update(1 / 60, {"stick": (0.0, 1.0)})
        if out.jumped:
            jumps += 1
            r = int(c.range_index)
            start, stop = (int(v) for v in c.db.ranges[r])
            assert stop - start >= need  # the jump target's rollout reaches the next search inside the subset
            assert not np.array_equal(c._learned.x[start], sx[bad])
        range_ends += sum(e.get("reason") == "range_end" for e in out.events if e.get("type") == "search")
    assert range_ends <= 2, range_ends


def test_jump_books_are_made_at_prepare_and_shared_by_the_models_characters(booked, demo_db):
    """A jump book costs 30-80 ms a subset on Bandai: `prepare_jumps` (run by `prepare_engine` at
    Engine.load) makes every policy's, kept per model, so no character's first jump into a state makes one."""
    from engine.runtime.learned_source import _JUMP_BOOKS

    policies = [MatchPolicy(tags="walk"), MatchPolicy(tags="run")]
    first = Character(demo_db, learned=booked, policy=policies[0])
    books = _JUMP_BOOKS.get(booked)
    assert books is first._learned._jump_books  # one dict per model
    books.clear()  # (a cache: the session's earlier tests of this model filled it)
    first._learned.prepare_jumps(first, policies)
    made = set(books)
    assert {slot for slot, _ in made} == {first._learned._subset["walk"], first._learned._subset["run"]}
    second = Character(demo_db, learned=booked, policy=policies[1])
    assert second._learned._jump_books is books
    for k in range(90):  # the second character searches and jumps in both subsets: nothing new is made
        second.policy = policies[(k // 30) % 2]
        second.update(1 / 60, {"stick": (0.0, 1.0)})
    assert set(books) == made
    # (and the loop does reach the books: a character whose settings need other books makes them on its own)
    from engine.runtime.settings import CharacterSettings

    third = Character(demo_db, learned=booked, policy=policies[0], settings=CharacterSettings(search_interval=0.3))
    for k in range(90):
        third.policy = policies[(k // 30) % 2]
        third.update(1 / 60, {"stick": (0.0, 1.0)})
    assert set(books) > made
