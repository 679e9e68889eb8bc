"""Calmer jumps: a regular search jumps only past a relative margin and after a minimum segment time;
forced searches (start, input spikes, range ends) still jump."""

from __future__ import annotations

import numpy as np
import pytest

from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, parse_scenario
from engine.runtime.character import Character
from engine.search import MatchPolicy
from engine.search.settings import SearchSettings

TURNS = """
duration: 8.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.8, stick: [0, 1]}
  - {t: 2.5, stick: [0, 1]}
  - {t: 2.8, stick: [1, 0]}
  - {t: 4.5, stick: [1, 0]}
  - {t: 4.8, stick: [0, -1]}
  - {t: 6.0, stick: [0, -1], gait: walk}
  - {t: 6.3, stick: [0, 0]}
"""


def _run(db, **rules):
    scenario = parse_scenario(TURNS)
    character = Character(db, policy=MatchPolicy(settings=SearchSettings(**rules)))
    record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, 60.0), db)
    return record


def _searches(record):
    return [e for e in record.events if e["type"] == "search"]


def test_the_rules_are_validated():
    with pytest.raises(ValueError):
        SearchSettings(jump_margin=1.0)
    with pytest.raises(ValueError):
        SearchSettings(min_segment_s=-0.1)
    assert SearchSettings(jump_margin=0.2).key() != SearchSettings().key()


def test_min_segment_holds_regular_searches(small_db):
    free = _run(small_db, jump_margin=0.0, min_segment_s=0.0)
    calm = _run(small_db, jump_margin=0.0, min_segment_s=0.6, hold_direction_deg=0.0)
    jump_t = np.asarray(calm.t)[np.asarray(calm.jumped)]
    held = [e for e in _searches(calm) if e.get("held") == "min_segment"]
    assert held, "some regular search wanted to jump inside the minimum segment"
    assert np.asarray(calm.jumped).sum() < np.asarray(free.jumped).sum()
    # Every jump inside 0.6 s of the previous one came from a forced search.
    reasons = [e["reason"] for e in _searches(calm) if not e["kept_current"]]
    gaps = np.diff(jump_t)
    assert len(reasons) == len(jump_t)
    for gap, reason in zip(gaps, reasons[1:]):
        if gap < 0.6 - 1e-9:
            assert reason != "interval", (gap, reason)


def test_jump_margin_is_relative_to_the_continuing_cost(small_db):
    # (0.9: on this small synthetic set, with the turn follow on, a winner beats continuing by over 30 % at
    # every regular search of this scenario, so the shipped 0.3 holds none here; 0.9 holds dozens)
    calm = _run(small_db, jump_margin=0.9, min_segment_s=0.0, hold_direction_deg=0.0)
    held = [e for e in _searches(calm) if e.get("held") == "jump_margin"]
    assert held
    free = _run(small_db, jump_margin=0.0, min_segment_s=0.0)
    assert np.asarray(calm.jumped).sum() < np.asarray(free.jumped).sum()


def test_forced_searches_still_jump(small_db):
    calm = _run(small_db, jump_margin=0.9, min_segment_s=100.0, hold_direction_deg=0.0)
    forced = [e for e in _searches(calm) if e["reason"] != "interval" and not e["kept_current"]]
    assert forced, "start / input-spike / range-end searches must still be able to jump"
    assert all(e["reason"] != "interval" for e in _searches(calm) if not e["kept_current"])


def test_tracking_hold_is_validated_and_keyed():
    with pytest.raises(ValueError):
        SearchSettings(hold_tracking_m=-0.1)
    with pytest.raises(ValueError):
        SearchSettings(hold_heading_deg=181.0)
    assert SearchSettings(hold_tracking_m=0.2).key() != SearchSettings().key()
    assert SearchSettings(hold_heading_deg=10.0).key() != SearchSettings().key()


def test_tracking_hold_keeps_a_clip_that_still_tracks(small_db):
    free = _run(small_db)
    # Any trajectory "tracks" within 100 m and 180 degrees: every regular search keeps its clip.
    loose = _run(small_db, hold_tracking_m=100.0, hold_heading_deg=180.0)
    held = [e for e in _searches(loose) if e.get("held") == "tracking"]
    assert held, "some regular search wanted to jump"
    assert all(e["reason"] != "interval" for e in _searches(loose) if not e["kept_current"])
    assert any(e["reason"] != "interval" and not e["kept_current"] for e in _searches(loose))
    assert np.asarray(loose.jumped).sum() < np.asarray(free.jumped).sum()
    # A tolerance of a millimetre and no facing difference keeps almost nothing: close to the free run.
    tight = _run(small_db, hold_tracking_m=1e-3, hold_heading_deg=0.0)
    assert np.asarray(tight.jumped).sum() > np.asarray(loose.jumped).sum()


def test_tracking_hold_reads_the_clip_trajectory_against_the_prediction(small_db):
    """Each held search's current frame lies within the tolerance of the request's predicted trajectory."""
    metres = 1.0
    character = Character(small_db, policy=MatchPolicy(settings=SearchSettings(hold_tracking_m=metres,
                                                                              hold_heading_deg=90.0)))
    scenario = parse_scenario(TURNS)
    script = ScriptedInput(scenario)
    now, checked = 0.0, 0
    for dt in steps(scenario.duration, 60.0):
        out = character.update(float(dt), script.at(now + 0.5 * dt).inputs)
        now += float(dt)
        for event in out.events:
            if event.get("held") != "tracking":
                continue
            checked += 1
            query = character.last_request.query.astype(np.float64)
            db = small_db
            raw = query * db.feature_scale + db.feature_mean
            own = db.features[event["current_frame"]].astype(np.float64) * db.feature_scale + db.feature_mean
            for channel in db.feature_layout.channels:
                if channel.kind != "trajectory_position":
                    continue
                last = max(channel.times)
                for k, t in enumerate(channel.times):
                    if t <= 0.0:
                        continue
                    col = channel.start + 2 * k
                    gap = np.hypot(raw[col] - own[col], raw[col + 1] - own[col + 1])
                    reach = np.hypot(own[col], own[col + 1])
                    # along the clip's path the time warp may absorb up to `time_warp` of its reach
                    assert gap <= metres * t / last + character.settings.time_warp * reach + 1e-6
    assert checked > 0


def test_jumps_must_win_by_the_default_threshold(small_db):
    """Calmer jumps by default (docs/quality.md): a search that could keep its clip jumps only when the best
    candidate beats continuing by more than `selection_threshold` cost units (the old zero threshold took
    any gain); searches with nothing to keep (start, range end) still jump."""
    threshold = SearchSettings().selection_threshold
    assert threshold == 1.0
    calm, free = _run(small_db), _run(small_db, selection_threshold=0.0, jump_margin=0.0, min_segment_s=0.0)
    jumps = [e for e in _searches(calm) if not e["kept_current"]]
    won = [e["continuing_cost"] - e["cost"] for e in jumps if e["continuing_cost"] is not None]
    assert won and min(won) > threshold
    assert any(e["continuing_cost"] is None for e in jumps)  # the start's search jumps with nothing to keep
    # With no threshold some jumps win by less: those are the ones the default keeps out.
    free_won = [e["continuing_cost"] - e["cost"] for e in _searches(free)
                if not e["kept_current"] and e["continuing_cost"] is not None]
    assert min(free_won) <= threshold


def test_forced_searches_run_without_the_threshold(small_db):
    """An input spike answers the changed command at once: only regular searches need to win by the
    threshold (as jump_margin / min_segment_s exempt forced searches)."""
    from engine.search.settings import forced_search_settings

    rules = SearchSettings(selection_threshold=2.5, jump_margin=0.1)
    assert forced_search_settings(rules) == SearchSettings(jump_margin=0.1, selection_threshold=0.0)
    # One object per settings object (plans are kept per settings object: no new plan per search).
    assert forced_search_settings(rules) is forced_search_settings(rules)
    assert forced_search_settings(SearchSettings(selection_threshold=0.0)) == SearchSettings(selection_threshold=0.0)
    # The request each search sends (compiled frame and Python frame alike): regular searches carry the
    # policy's threshold, forced ones none.
    from engine.runtime.settings import CharacterSettings
    from engine.runtime.warp import WarpSettings

    scenario = parse_scenario(TURNS)
    seen = set()
    for warp in (False, True):  # warping runs the Python frame
        character = Character(small_db, policy=MatchPolicy(settings=SearchSettings(selection_threshold=1e6)),
                              settings=CharacterSettings(warp=WarpSettings(orientation=warp)))
        record = run_scenario(character, ScriptedInput(scenario), steps(scenario.duration, 60.0), small_db)
        for e in _searches(record):
            expected = 1e6 if e["reason"] == "interval" else 0.0
            assert record.search_requests[e["request"]].settings.selection_threshold == expected, e["reason"]
            assert e["kept_current"] or e["reason"] != "interval"  # nothing wins by a million
            seen.add((warp, e["reason"]))
    assert {(False, "input"), (True, "input"), (False, "interval"), (True, "interval")} <= seen


def test_the_holds_give_way_to_a_clip_travelling_the_wrong_way(small_db, monkeypatch):
    """`hold_direction_deg` (engine.search.calm): the holds keep a clip only while its own travel over the first
    trajectory sample lies within the angle of the prediction's; a query that stands is held whatever."""
    from engine.search.calm import holds_give_way
    from engine.search.request import SearchRequest

    db = small_db
    col = next(c.start for c in db.feature_layout.channels if c.kind == "trajectory_position")
    raw = db.features.astype(np.float64) * db.feature_scale + db.feature_mean
    frame = int(np.argmax(np.hypot(raw[:, col], raw[:, col + 1])))  # a frame that travels
    x, z = raw[frame, col], raw[frame, col + 1]

    def request(qx, qz, degrees=30.0, current=frame):
        q = raw[frame].copy()
        q[col], q[col + 1] = qx, qz
        norm = ((q - db.feature_mean) / db.feature_scale).astype(np.float32)
        return SearchRequest(query=norm, current_frame=current, settings=SearchSettings(hold_direction_deg=degrees))

    assert not holds_give_way(db, request(x, z))  # the clip goes where asked: held
    assert holds_give_way(db, request(-z, x))  # asked 90 degrees off: not held
    assert not holds_give_way(db, request(-z, x, degrees=0.0))  # off: held whatever
    assert not holds_give_way(db, request(-z, x, current=None))  # nothing to keep
    assert not holds_give_way(db, request(0.0, 0.0))  # the prediction stands: held
    assert holds_give_way(db, request(4.0 * x, 4.0 * z))  # the clip covers under half the distance asked
    c, s = np.cos(np.radians(20.0)), np.sin(np.radians(20.0))
    assert not holds_give_way(db, request(c * x - s * z, s * x + c * z))  # 20 degrees: within 30

    # In a run: with the minimum segment holding every regular search, only the wrong-way clips jump.
    free = _run(db, min_segment_s=100.0, jump_margin=0.0, hold_direction_deg=30.0, hold_winner_deg=0.0)
    held = _run(db, min_segment_s=100.0, jump_margin=0.0, hold_direction_deg=0.0)
    regular = [e for e in _searches(free) if e["reason"] == "interval" and not e["kept_current"]]
    assert regular, "a 90-degree turn leaves some clip travelling the wrong way"
    assert all(holds_give_way(db, free.search_requests[e["request"]]) for e in regular)
    assert not [e for e in _searches(held) if e["reason"] == "interval" and not e["kept_current"]]
    # With `hold_winner_deg` the wrong-way clips jump only to a winner that travels the asked way: fewer regular
    # jumps, and some of the searches it holds are ones the sixth pass's rule would have let jump. The seventh
    # pass's form (half the distance or nothing: no gain rule) holds the most; the gain rule lets some back in.
    import engine.search.calm as calm_rule

    def jumps(record):
        return len([e for e in _searches(record) if e["reason"] == "interval" and not e["kept_current"]])

    shipped = jumps(_run(db, min_segment_s=100.0, jump_margin=0.0, hold_direction_deg=30.0, hold_winner_deg=90.0))
    monkeypatch.setattr(calm_rule, "WINNER_GAIN", float("inf"))
    calm = _run(db, min_segment_s=100.0, jump_margin=0.0, hold_direction_deg=30.0, hold_winner_deg=90.0)
    wanted = [e for e in _searches(calm) if e["reason"] == "interval" and e.get("held") == "min_segment"]
    assert jumps(calm) < len(regular)
    assert jumps(calm) <= shipped <= len(regular)
    assert any(holds_give_way(db, calm.search_requests[e["request"]]) for e in wanted)  # the old rule would jump


def test_the_holds_give_way_only_to_a_winner_that_travels_the_asked_way(small_db):
    """`hold_winner_deg` (engine.search.calm): a wrong-way clip's holds are lifted only for a winner whose own
    travel lies within that angle of the prediction's (and covers half its distance); a jump from one wrong-way
    clip to another is held, and at 0 (the rule off) any winner lifts them."""
    from engine.search.calm import holds_give_way, holds_lifted
    from engine.search.request import SearchRequest

    db = small_db
    col = next(c.start for c in db.feature_layout.channels if c.kind == "trajectory_position")
    raw = db.features.astype(np.float64) * db.feature_scale + db.feature_mean
    speed = np.hypot(raw[:, col], raw[:, col + 1])
    right = int(np.argmax(speed))  # a winner travelling the asked way (the query asks its own travel)
    order = np.argsort(speed)
    current, wrong = int(order[0]), int(order[1])  # two clips that barely move: under half the asked distance
    assert speed[current] < 0.5 * speed[right] and speed[wrong] < 0.5 * speed[right]
    query = ((raw[right] - db.feature_mean) / db.feature_scale).astype(np.float32)

    def request(on):
        return SearchRequest(query=query, current_frame=current,
                             settings=SearchSettings(hold_direction_deg=30.0, hold_winner_deg=60.0 if on else 0.0))

    assert holds_give_way(db, request(False), wrong) and holds_give_way(db, request(False), right)
    assert holds_give_way(db, request(True), right)  # the jump buys direction: not held
    assert not holds_give_way(db, request(True), wrong)  # wrong way to wrong way: held
    assert holds_give_way(db, request(True))  # no winner named: as with the rule off
    assert not holds_lifted(db, request(True), True, 0.2, 0.3, wrong)
    assert holds_lifted(db, request(True), True, 0.2, 0.3, right)
    assert SearchSettings(hold_winner_deg=45.0).key() != SearchSettings(hold_winner_deg=60.0).key()


def test_the_holds_read_the_nearest_future_sample_not_a_past_one():
    """A layout with past samples first (`times: [-0.333, 0.333, ...]`, docs/database-manifests.md) must compare
    where the clip goes: the first *future* sample's columns, not the past one's."""
    from types import SimpleNamespace

    from engine.database.model import FeatureChannel, FeatureLayout
    from engine.search.calm import _first_sample

    past_first = FeatureChannel(name="traj", kind="trajectory_position", start=3, stop=11,
                                times=(-0.333, 0.333, 0.667, 1.0))
    db = SimpleNamespace(feature_layout=FeatureLayout(channels=(past_first,)))
    assert _first_sample(db) == (5, 0.333)
    only_past = FeatureChannel(name="traj", kind="trajectory_position", start=0, stop=4, times=(-0.5, -0.25))
    assert _first_sample(SimpleNamespace(feature_layout=FeatureLayout(channels=(only_past,)))) is None


def test_a_nan_travel_keeps_the_holds():
    """A NaN travel of the current frame holds, as the rule's first form did (its comparisons
    were "own < half" and "dot < cos" for giving way, both false for NaN); a NaN winner lifts them as with
    `hold_winner_deg` off."""
    from types import SimpleNamespace

    from engine.database.model import FeatureChannel, FeatureLayout
    from engine.search.calm import holds_give_way, holds_lifted
    from engine.search.request import SearchRequest

    traj = FeatureChannel(name="traj", kind="trajectory_position", start=0, stop=2, times=(0.5,))
    features = np.array([[1.0, 0.0], [np.nan, 0.0], [0.0, 1.0], [0.0, -1.0]], dtype=np.float32)
    db = SimpleNamespace(feature_layout=FeatureLayout(channels=(traj,)), features=features, num_frames=4,
                         feature_mean=np.zeros(2), feature_scale=np.ones(2))

    def request(query, current, winner=0.0):
        return SearchRequest(query=np.array(query, dtype=np.float32), current_frame=current,
                             settings=SearchSettings(hold_direction_deg=30.0, hold_winner_deg=winner))

    assert holds_give_way(db, request([1.0, 0.0], 2))  # a clean wrong-way clip: lifted (the test can fail)
    assert not holds_give_way(db, request([1.0, 0.0], 0))  # the asked way: held
    assert not holds_give_way(db, request([1.0, 0.0], 1))  # the current frame's travel NaN: held
    assert not holds_lifted(db, request([1.0, 0.0], 1), True, 0.2, 0.3)
    assert holds_give_way(db, request([1.0, 0.0], 2, 60.0), 1)  # a NaN winner: as with the rule off
    assert not holds_give_way(db, request([1.0, 0.0], 2, 60.0), 3)  # a clean wrong-way winner: held


def test_a_winner_that_sets_off_the_asked_way_lifts_the_holds():
    """`hold_winner_deg` (on by default, 90°; docs/quality.md "Jumps, ninth pass"): a winner short of half the asked
    distance still lifts a wrong-way clip's holds when it gains `WINNER_GAIN` of the asked distance over the clip
    along the asked direction (a strafe's or a reversal's first step from a standstill); one that gains less (the
    next slow pivot of a flick's cascade), or travels more than the angle off, is held."""
    from types import SimpleNamespace

    from engine.database.model import FeatureChannel, FeatureLayout
    from engine.search.calm import WINNER_GAIN, holds_give_way, holds_lifted
    from engine.search.request import SearchRequest

    traj = FeatureChannel(name="traj", kind="trajectory_position", start=0, stop=2, times=(0.5,))
    features = np.array([
        [0.0, 0.3],    # 0: the clip playing, 90 degrees off the asked (1, 0): its holds give way
        [0.3, 0.0],    # 1: the asked way, short of half the distance, gains 0.3 along it: buys direction
        [0.05, 0.3],   # 2: within 90 degrees but gains 0.05: the next wrong-way clip, held
        [0.6, 0.1],    # 3: covers half the distance within the angle: buys direction
        [-0.3, 0.0],   # 4: travels back: held
    ], dtype=np.float32)
    db = SimpleNamespace(feature_layout=FeatureLayout(channels=(traj,)), features=features, num_frames=5,
                         feature_mean=np.zeros(2), feature_scale=np.ones(2))
    assert SearchSettings().hold_winner_deg == 90.0  # on by default
    request = SearchRequest(query=np.array([1.0, 0.0], dtype=np.float32), current_frame=0, settings=SearchSettings())
    assert 0.05 < WINNER_GAIN <= 0.3
    assert holds_give_way(db, request, 1)  # the half-distance rule alone held this one
    assert not holds_give_way(db, request, 2)
    assert holds_give_way(db, request, 3)
    assert not holds_give_way(db, request, 4)
    assert holds_lifted(db, request, True, 0.2, 0.3, 1) and not holds_lifted(db, request, True, 0.2, 0.3, 2)
    off = SearchRequest(query=request.query, current_frame=0, settings=SearchSettings(hold_winner_deg=0.0))
    assert all(holds_give_way(db, off, k) for k in (1, 2, 3, 4))  # 0: any winner lifts them
