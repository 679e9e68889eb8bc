"""The jump landing rule (header `jump_landing`): the codebook snap, or the projector's own answer where its
rollout stays in the active subset (docs/learned.md, "LaFAN1 quality, tenth pass")."""

from __future__ import annotations

import numpy as np
import pytest

from engine.runtime.character import Character
from engine.search.policy import MatchPolicy

STEPS_IN_SUBSET = 240  # 4 s of the walk subset: long enough for jumps of both kinds on the booked model


def _landings(model, db, tags, steps=120):
    """Per jump (the projector's answer x, the landed state x, the answer's z, the settings its search used)
    of a learned character."""
    c = Character(db, learned=model, policy=MatchPolicy(tags=tags))
    source = c._learned
    project, search, answers, used, landed = source._project, source.search, [], [], []

    def spy(q, slot):
        xp, zp = project(q, slot)
        answers.append((xp.copy(), zp.copy()))
        return xp, zp

    def spy_search(character, request):
        used.append(request.settings)
        return search(character, request)

    source._project, source.search = spy, spy_search
    for k in range(steps):
        out = c.update(1 / 60, {"stick": (0.3 * np.sin(k / 20), 1.0)})
        if out.jumped:
            start = int(c.db.ranges[int(c.range_index)][0])
            landed.append((answers[-1][0], c._learned.x[start].copy(), answers[-1][1], used[-1]))
    return landed, c


def test_codebook_landing_snaps_and_projector_landing_keeps_the_projectors_answer(booked, demo_db):
    snapped, _ = _landings(booked, demo_db, None)
    assert snapped and all(not np.allclose(xp, x) for xp, x, *_ in snapped)  # a codebook state, not the answer
    book = booked.arrays["codebook_states"][:, :booked.num_features] * booked.arrays["x_scale"]
    assert all(np.abs(book - x).max(1).min() < 1e-4 for _, x, *_ in snapped)
    kept, _ = _landings(booked.landing_on_projector(), demo_db, None)
    # without a tag query every answer stays "inside": each jump lands on the projector's own answer
    assert kept and all(np.allclose(xp, x, atol=1e-5) for xp, x, *_ in kept)


def test_projector_landing_in_a_subset_keeps_the_answer_only_where_its_rollout_stays(booked, demo_db):
    from engine.learned.inference import subset_index

    model = booked.landing_on_projector()
    landed, c = _landings(model, demo_db, "walk", steps=STEPS_IN_SUBSET)
    source, slot = c._learned, subset_index(model, "walk")
    book = source._slot_book(slot)[0]
    kept = snapped = 0
    for xp, x, zp, settings in landed:
        stays = source._stays(xp, zp, slot, settings, c)  # (with the settings that search used)
        if np.allclose(xp, x, atol=1e-5):  # kept: its rollout stays in the subset as long as a snap's must
            assert stays
            kept += 1
        else:  # snapped onto the subset's codebook, and only because the answer's rollout leaves the subset
            assert not stays
            assert np.abs(book - x).max(1).min() < 1e-4
            snapped += 1
    assert kept >= 1 and snapped >= 1, (kept, snapped)  # both rules ran: not a run where every jump snaps


def test_a_jump_goes_on_from_the_stay_check_rollout_with_the_same_bits(booked, demo_db):
    """A landing kept on the projector's answer: the jump's rollout resumes the one `_stays` made, bit for
    bit the rollout it would make alone; any other answer (a snap's) rolls out afresh."""
    from engine.learned.inference import rollout, subset_index

    model = booked.landing_on_projector()
    landed, c = _landings(model, demo_db, "walk", steps=60)
    source, slot = c._learned, subset_index(model, "walk")
    reach = source.reach(c)[0]
    assert landed
    for xp, _, zp, settings in landed:
        source._stays(xp, zp, slot, settings, c)
        assert 2 <= len(source._stayed[1]) < reach
        got = source._jump_rollout(xp, zp, reach)
        want = rollout(model, xp, zp, reach, states=True)
        assert all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(got, want))
        assert source._stayed is None  # used once
        source._stays(xp, zp, slot, settings, c)
        other = xp.copy()  # another array (a snap's answer is one): rolled out afresh, the same values
        assert all(np.array_equal(a, b) for a, b in zip(source._jump_rollout(other, zp, reach), want))


def test_the_landing_rule_is_a_checked_learn_setting():
    from engine.core.settings_check import SettingsError
    from engine.learned.train import LearnSettings

    assert LearnSettings().jump_landing == "codebook"
    with pytest.raises(SettingsError, match="jump_landing"):
        LearnSettings(jump_landing="nearest")
