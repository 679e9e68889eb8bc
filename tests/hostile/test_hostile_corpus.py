"""The hostile-input corpus: over 1,000 generated cases in six families, each in a worker subprocess under
a 1 GB address-space cap and a 10 s limit, must end in a clean error or a right success.

Per-family counts are printed (run with `-s`, or see `python tests/hostile/hostile_run.py`). Cases for
outputs written over inputs, `--force` and the content-keyed cache belong to issue 13's other half and
are not here.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hostile_cases import FAMILIES, all_cases  # noqa: E402
from hostile_run import failures, run_corpus, table  # noqa: E402


def _report(results: list[dict]) -> str:
    bad = failures(results)
    lines = [f"{r['id']} {r['outcome']} {r['name'][:60]!r}: {r['detail'][-400:]!r}" for r in bad[:40]]
    return "\n".join([table(results)] + lines)


def test_corpus_is_large_and_covers_every_family():
    cases = all_cases()
    counts = Counter(c["family"] for c in cases)
    assert len(cases) >= 1000, counts
    assert set(counts) == set(FAMILIES) and min(counts.values()) >= 100, counts
    assert len({c["id"] for c in cases}) == len(cases)
    assert all(c["expect"] in ("ok", "error", "any") for c in cases)


def test_a_sample_of_each_family_ends_cleanly(tmp_path):
    """Two cases per family (a refusal and a success where there is one): the harness itself, quickly."""
    picked: list[dict] = []
    for family in FAMILIES:
        of_family = [c for c in all_cases() if c["family"] == family]
        picked += [c for c in of_family if c["expect"] == "error"][:1] + [c for c in of_family if c["expect"] == "ok"][:1]
    results = run_corpus(picked, jobs=1, work=tmp_path)
    assert len(results) == len(picked)
    assert not failures(results), _report(results)


@pytest.mark.slow
def test_every_hostile_case_ends_in_a_clean_error_or_a_right_success(tmp_path, capsys):
    results = run_corpus(all_cases(), jobs=2, work=tmp_path)
    with capsys.disabled():
        print("\nhostile-input corpus (outcomes per family):\n" + table(results))
    assert not failures(results), _report(results)
