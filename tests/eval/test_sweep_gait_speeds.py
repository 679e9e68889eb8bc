"""benchmarks/lock_sweep.py's `with_gait_speeds` (also used by benchmarks/acc_causes.py --gaits): a gait's
forward speed replaced, its side and back speeds scaled alike, the gaits kept in order."""

import pytest

from engine.runtime.intent import GaitSpeeds, IntentSettings


@pytest.fixture(scope="module")
def lock_sweep(benchmark_script):
    return benchmark_script("lock_sweep")


GAITS = {"walk": GaitSpeeds(1.0, 0.8, 0.6), "run": GaitSpeeds(1.5, 1.2, 0.9), "sprint": GaitSpeeds(3.0, 2.4, 1.8)}


def test_a_gait_speed_is_replaced_and_its_side_and_back_scale_alike(lock_sweep):
    intent = lock_sweep.with_gait_speeds(IntentSettings(gaits=GAITS), {"run": 3.0})
    assert intent.gaits["run"] == pytest.approx(GaitSpeeds(3.0, 2.4, 1.8))
    assert intent.gaits["walk"] == GAITS["walk"]
    assert intent.gaits["sprint"] == GAITS["sprint"]


def test_a_run_faster_than_sprint_raises_sprint_to_it(lock_sweep):
    intent = lock_sweep.with_gait_speeds(IntentSettings(gaits=GAITS), {"run": 4.0})
    assert intent.gaits["sprint"].forward == pytest.approx(4.0)


def test_no_change_leaves_the_settings_alone(lock_sweep):
    intent = IntentSettings(gaits=GAITS)
    assert lock_sweep.with_gait_speeds(intent, {}).gaits == intent.gaits


@pytest.mark.parametrize("bad", [{"jog": 2.0}, {"run": 0.0}])
def test_an_unknown_gait_or_a_speed_not_above_zero_is_refused_by_name(lock_sweep, bad):
    with pytest.raises(SystemExit, match="--gaits"):
        lock_sweep.with_gait_speeds(IntentSettings(gaits=GAITS), bad)


@pytest.mark.parametrize("change, slow", [({"walk": 2.0}, "walk"), ({"sprint": 1.2}, "run"),
                                          ({"walk": 3.5, "run": 3.2}, "walk")])
def test_speeds_left_out_of_order_are_refused_naming_the_flag(lock_sweep, change, slow):
    with pytest.raises(SystemExit, match=f"--gaits: {slow} .* is faster than"):
        lock_sweep.with_gait_speeds(IntentSettings(gaits=GAITS), change)


def test_speeds_that_stay_in_order_pass_the_check(lock_sweep):
    intent = lock_sweep.with_gait_speeds(IntentSettings(gaits=GAITS), {"walk": 1.5, "sprint": 1.5})
    assert [intent.gaits[n].forward for n in ("walk", "run", "sprint")] == pytest.approx([1.5, 1.5, 1.5])
