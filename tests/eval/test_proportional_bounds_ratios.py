"""benchmarks/proportional_bounds.py's --ratios pairs: (0, 0) is the shipped bounds, else both ratios > 0."""

import pytest


@pytest.fixture(scope="module")
def bounds(benchmark_script):
    return benchmark_script("proportional_bounds")


@pytest.mark.parametrize("text, pair", [("0,0", (0.0, 0.0)), ("0.7,0.85", (0.7, 0.85))])
def test_shipped_or_both_positive_pairs_are_read(bounds, text, pair):
    assert bounds.ratio_pair(text) == pair


@pytest.mark.parametrize("text", ["0,0.85", "0.7,0", "-0.5,0.8"])
def test_a_single_zero_or_a_negative_ratio_is_refused(bounds, text):
    with pytest.raises(SystemExit, match=r"--ratios A,B: both 0 \(shipped\) or both > 0"):
        bounds.ratio_pair(text)


def test_a_pair_that_is_not_two_numbers_is_refused_by_flag(bounds):
    with pytest.raises(SystemExit, match="--ratios '0.7': expected A,B"):
        bounds.ratio_pair("0.7")


def test_a_bad_pair_stops_before_the_database_is_read(bounds, tmp_path):
    with pytest.raises(SystemExit, match="--ratios A,B"):
        bounds.main(["--database", str(tmp_path / "missing.npz"), "--causes", "x.json", "--ratios", "0,1"])
