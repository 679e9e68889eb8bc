"""`statematch eval --workers N` gives the serial table, bit for bit; without Ray it says how to install it."""

from __future__ import annotations

import json
import sys

import pytest

from engine.cli.main import main
from engine.cli.cmd_run import character_settings
from engine.eval.evaluate import evaluate


def _bits(table):
    """The table with every float as its exact repr (so equality is bit for bit, NaN included)."""
    if isinstance(table, dict):
        return {k: _bits(v) for k, v in table.items()}
    return repr(table) if isinstance(table, float) else table


def test_parallel_eval_equals_serial_bit_for_bit(ray_local, demo_db, short_scenarios):
    from engine.distributed.eval import parallel

    settings = character_settings(demo_db)
    serial = evaluate(demo_db, short_scenarios, compare_baseline=False, settings=settings)
    seen = []
    spread = parallel(evaluate, workers=2)(demo_db, short_scenarios, compare_baseline=False, settings=settings,
                                           progress=seen.append)
    assert list(spread) == list(serial) == ["turn_short", "start_short"]
    assert _bits(spread) == _bits(serial)
    assert sorted(seen) == ["start_short", "turn_short"]


def test_eval_cli_with_workers_writes_the_serial_json(ray_local, demo_store, short_scenarios, tmp_path, capsys):
    folder = short_scenarios[0].parent
    serial, spread = tmp_path / "serial.json", tmp_path / "workers.json"
    assert main(["eval", "--database", str(demo_store), "--scenarios", str(folder), "--compare", "baseline",
                 "--json", str(serial)]) == 0
    text = capsys.readouterr().out
    assert main(["eval", "--database", str(demo_store), "--scenarios", str(folder), "--compare", "baseline",
                 "--json", str(spread), "--workers", "2"]) == 0
    assert capsys.readouterr().out == text
    assert json.loads(spread.read_text()) == json.loads(serial.read_text())
    assert set(json.loads(serial.read_text())["turn_short"]) == {"raw", "baseline", "mm"}


def test_workers_without_ray_is_one_clear_line(monkeypatch, demo_store, short_scenarios, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the extra were not installed
    code = main(["eval", "--database", str(demo_store), "--scenarios", str(short_scenarios[0]), "--workers", "2"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.strip().count("\n") == 0 and 'pip install ".[distributed]"' in err and "Traceback" not in err


@pytest.mark.parametrize("workers", ["0", "-3"])
def test_bad_worker_count_is_an_error(workers, demo_store, short_scenarios, capsys):
    pytest.importorskip("ray", reason='Ray is not installed (pip install ".[distributed]")')
    assert main(["eval", "--database", str(demo_store), "--scenarios", str(short_scenarios[0]),
                 "--workers", workers]) == 1
    assert "--workers must be a whole number >= 1" in capsys.readouterr().err


def test_a_bad_scenario_is_reported_before_any_worker_starts(demo_store, tmp_path, capsys):
    pytest.importorskip("ray", reason='Ray is not installed (pip install ".[distributed]")')
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 1\nkeys: [{t: 0, stick: [0, 9]}]\n")
    assert main(["eval", "--database", str(demo_store), "--scenarios", str(bad), "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "bad.yaml:2" in err and "Traceback" not in err
