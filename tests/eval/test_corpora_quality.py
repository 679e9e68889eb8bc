"""Output-only motion quality on three corpora (issue 12; docs/quality.md), every scenario of graphs/scenarios.

Corpora: Bandai (`bandai.yaml`, the tuning corpus), LaFAN1 (`lafan1.yaml`) and the Bandai "proud" style
alone (`bandai-heldout.yaml`, never tuned on). Figures are the means over the scenarios (`(mean)` of
`statematch eval`); ratios are of those means (mm over the raw clips the runs played, like for like).

Where the motion meets an issue-12 goal, the goal is asserted. Where it does not, today's level is
guarded with a stated margin (MARGIN on ratios and rates, DIRECTION_MARGIN points on direction
compliance), so it cannot silently get worse; the goal and the measured figure are both written beside
each guard. Measured with `statematch eval --database graphs/databases/NAME.yaml` (docs/quality.md).
Cost: one eval per corpus (about 40 s of CPU each); the Bandai table is shared with test_real_quality.py.
"""

from __future__ import annotations

import pytest

from engine.eval.evaluate import summary_row

MARGIN = 1.15  # guards: no more than 15 % worse than measured
DIRECTION_MARGIN = 5.0  # guards: no more than 5 points below the measured direction compliance

GOALS = {"bandai": 1.15, "lafan1": 1.3, "bandai-heldout": 1.3}  # skate ÷ raw
# Measured with the shipped manifests' feature schemas (the default 27-D plus foot_contact and foot_phase;
# docs/quality.md), the foot lock's toe pivot and kinematic catching of early landings
# (engine.runtime.footlock), its release at the lock's own velocity (`release_moving`, release_halflife 0.2,
# engage_speed 2.5), its catch at a bounded deceleration (engage_decel 25 m/s², issue 12's fifth runtime
# pass) and the swing-foot lift through blends (engine.runtime.footlift), means over
# the 14 scenarios: (skate ÷ raw, acc p99 ratio, skid mm, skid raw, direction %, jumps/s, heading response s).
MEASURED = {
    # With calmer jumps (selection_threshold 1.0 for regular searches, docs/quality.md) since issue 12's
    # fourth matching pass; before it: Bandai 0.766 / 1.225 / 2.37 / 3.36 / 88.7 / 4.03 / 0.473, LaFAN1
    # 0.734 / 0.953 / 0.239 / 0.554 / 92.3 / 2.91 / 0.499. Before the bounded catch (engage_halflife 0.02
    # alone): Bandai skate 0.802, acc 1.184, skid 2.62; LaFAN1 1.077, 1.039, 0.537 (same clips, same jumps). Direction compliance reads each played clip's
    # travel over a centred 0.5 s window since the fifth direction pass (MetricSettings.direction_window_s);
    # with the frame's own root velocity it read Bandai 87.5, LaFAN1 91.6, held-out 93.9 on the same runs.
    # The holds of the sixth jumps pass (jump_margin 0.3, min_segment_s 0.2, hold_direction_deg 30; docs/quality.md)
    # since; before them Bandai 0.901 / 1.169 / 2.64 / 3.28 / 87.75 / 2.94 / 0.485, LaFAN1 1.071 / 1.009 / 0.529 /
    # 0.554 / 96.18 / 1.98 / 0.476. The turn follow (adjustment_turn_follow_rate 1.0, docs/quality.md "Heading and
    # direction, sixth pass") since; before it Bandai 0.946 / 1.168 / 2.80 / 3.30 / 87.91 / 2.57 / 0.483, LaFAN1
    # 1.159 / 1.010 / 0.539 / 0.554 / 96.39 / 1.86 / 0.483.
    # The release at a bounded acceleration (release_accel 30) with a distance release returning before it
    # locks again (relock_distance 0.05) and the heading of a foot pitched over 60° left alone (toe-off;
    # docs/quality.md, seventh pass) since; before them Bandai 0.870 / 1.157 / 2.88, LaFAN1 1.056 / 0.976 /
    # 0.548 (skate, acc, skid; the rest unchanged: same clips). hold_winner_deg 90 with the winner's progress gain
    # (docs/quality.md "Jumps, ninth pass") since; before it the two rows below read Bandai 0.876 / 1.135 / 2.89 /
    # 3.34 / 88.50 / 2.50 / 0.450, LaFAN1 1.071 / 0.971 / 0.546 / 0.554 / 96.11 / 1.83 / 0.448.
    # Bandai's fixed facing floor (trajectory_direction min_std 0.3, docs/quality.md "Direction, ninth pass") since, with
    # hold_winner_deg on; with the winner rule alone Bandai read 0.893 / 1.140 / 2.88 / 3.26 / 90.38 / 2.19 / 0.447.
    # The floor relative to the trajectory positions' spread (min_std_ratio 0.8, docs/quality.md "Direction, tenth
    # pass") since; with the fixed 0.3 Bandai read 0.926 / 1.131 / 2.70 / 3.09 / 92.02 / 1.91 / 0.472 (its raw clips
    # moved too: the played clips changed). LaFAN1's features are bit-identical (its own spread is above the floor).
    "bandai": dict(skate_ratio=0.852, acc=1.129, skid=2.40, raw_skid=3.29, direction=91.88, jumps=1.97, heading=0.469),
    "lafan1": dict(skate_ratio=1.103, acc=1.002, skid=0.541, raw_skid=0.554, direction=96.33, jumps=1.85, heading=0.451),
    # Held out: the schema is Bandai's, never chosen here, and no runtime setting was chosen on it. Against
    # the default schema it complies less (94.0 % against 95.2 %) and jumps less. Calmer jumps, measured here
    # only after they were chosen: 4.75 -> 3.67 jumps/s (skate 0.581, acc 1.342, skid 1.60 before). The
    # bounded catch, measured here only after it was chosen: skate 0.573 -> 0.589, acc 1.396 -> 1.392, skid 1.40 -> 1.47.
    # The sixth jumps pass's holds, measured here only after they were chosen: skate 0.589 -> 0.627, acc 1.392 ->
    # 1.390, skid 1.47 -> 1.69, direction 93.57 -> 95.49, jumps 3.67 -> 3.26, heading 0.611 -> 0.610. The turn
    # follow, chosen on Bandai and LaFAN1 (the held-out style seen on two scenarios while diagnosing): skate 0.627 ->
    # 0.734, acc 1.390 -> 1.360, skid 1.69 -> 1.69, direction 95.49 -> 95.55, jumps 3.26 -> 3.08, heading 0.610 -> 0.466.
    # The bounded release and the return before re-locking, chosen on Bandai and LaFAN1 and measured here once:
    # skate 0.734 -> 0.771, acc 1.360 -> 1.364, skid 1.69 -> 1.57; then the toe-off heading (found on this
    # style's straight_run, checked on Bandai and LaFAN1): skate 0.771 -> 0.721, acc 1.364 -> 1.303, skid 1.57 -> 1.73.
    # hold_winner_deg 90 with the winner's progress gain, chosen on Bandai and LaFAN1 and measured here once: skate
    # 0.721 -> 0.658, acc 1.303 -> 1.317, skid 1.73 -> 1.45, direction 95.55 -> 95.54, jumps 3.08 -> 2.39.
    # Bandai's facing floor (its manifest copies Bandai's features; chosen on Bandai only) with hold_winner_deg on,
    # measured here once on the merged tree: skate 0.658 -> 0.471, acc 1.317 -> 1.236, skid 1.45 -> 1.57,
    # direction 95.54 -> 91.94, jumps 2.39 -> 1.16, heading 0.465 -> 0.485. The relative floor (min_std_ratio 0.8,
    # chosen on Bandai, LaFAN1 and the single-style tuning corpus bandai-normal), measured here once: skate 0.471 ->
    # 0.489, acc 1.236 -> 1.270, skid 1.57 -> 1.49, direction 91.94 -> 92.76, jumps 1.16 -> 1.21, heading 0.485 -> 0.480.
    "bandai-heldout": dict(skate_ratio=0.489, acc=1.270, skid=1.49, raw_skid=2.02, direction=92.76, jumps=1.21,
                           heading=0.480),
}
CORPORA = list(MEASURED)


@pytest.fixture(scope="module")
def means(corpus_table):
    return {name: summary_row(corpus_table(name)) for name in CORPORA}


@pytest.mark.slow
@pytest.mark.parametrize("corpus", CORPORA)
def test_foot_skate_against_the_raw_clips(means, corpus):
    mm, raw, base = means[corpus]["mm"], means[corpus]["raw"], means[corpus]["baseline"]
    ratio = mm["foot_skate_cm_s"] / raw["foot_skate_cm_s"]
    measured = MEASURED[corpus]["skate_ratio"]
    if measured <= GOALS[corpus]:
        assert ratio <= GOALS[corpus]
    else:  # goal missed today (docs/quality.md says where): guard the level
        assert ratio <= measured * MARGIN, (ratio, measured)
    assert 0.0 < raw["foot_skate_cm_s"] < 20.0  # the mocap's own weighted skate: a few cm/s
    if corpus == "bandai":  # on the tuning corpus motion matching skates less than the baseline
        assert mm["foot_skate_cm_s"] < base["foot_skate_cm_s"]


@pytest.mark.slow
@pytest.mark.parametrize("corpus", CORPORA)
def test_joint_acceleration_against_the_raw_clips(means, corpus):
    ratio = means[corpus]["mm"]["acc_p99_ratio"]
    measured = MEASURED[corpus]["acc"]
    if measured <= 1.15:  # goal: joint-acceleration p99 ≤ 1.15 × raw
        assert ratio <= 1.15
    else:
        assert ratio <= measured * MARGIN, (ratio, measured)


@pytest.mark.slow
@pytest.mark.parametrize("corpus", CORPORA)
def test_touchdown_skid_against_the_raw_clips(means, corpus):
    mm, raw = means[corpus]["mm"]["touchdown_skid_m_s"], means[corpus]["raw"]["touchdown_skid_m_s"]
    m = MEASURED[corpus]
    if m["skid"] <= m["raw_skid"]:  # goal: skid p95 ≤ the raw clips' p95
        assert mm <= raw
    else:
        assert mm <= raw * (m["skid"] / m["raw_skid"]) * MARGIN, (mm, raw)


@pytest.mark.slow
@pytest.mark.parametrize("corpus", CORPORA)
def test_direction_compliance(means, corpus):
    value = means[corpus]["mm"]["direction_compliance"]
    measured = MEASURED[corpus]["direction"]
    if measured >= 95.0:  # goal: ≥ 95 % of moving frames play a clip travelling the commanded way
        assert value >= 95.0
    else:
        assert value >= measured - DIRECTION_MARGIN, (value, measured)


@pytest.mark.slow
@pytest.mark.parametrize("corpus", CORPORA)
def test_jumps_per_second(means, corpus):
    value = means[corpus]["mm"]["jumps_per_s"]
    measured = MEASURED[corpus]["jumps"]
    if measured <= 2.0:  # goal: ≤ 2.0 jumps per second (met on all three: Bandai 1.97, LaFAN1 1.85, held-out 1.21)
        assert value <= 2.0, value
    else:  # a corpus that misses it: guard the level
        assert value <= measured * MARGIN, (value, measured)


@pytest.mark.slow
@pytest.mark.parametrize("corpus", CORPORA)
def test_kept_goals_tracking_responses_tags(means, corpus, corpus_table):
    mm, base = means[corpus]["mm"], means[corpus]["baseline"]
    assert mm["tracking_error_m"] <= 0.10  # goal met on all three
    assert mm["speed_response_s"] <= base["speed_response_s"]  # no slower than the baseline
    assert all(row["mm"]["tag_compliance"] == 100.0 for row in corpus_table(corpus).values())
    measured = MEASURED[corpus]["heading"]
    if measured <= 0.5:  # goal: 90 % heading response ≤ 0.5 s
        assert mm["heading_response_s"] <= 0.5
    else:
        assert mm["heading_response_s"] <= measured * MARGIN, (mm["heading_response_s"], measured)
