"""`statematch validate` routes each file by the schema its first line declares."""

from __future__ import annotations

import json
from pathlib import Path

from engine.cli.main import main

REPO = Path(__file__).resolve().parents[2]


def _validate_json(capsys, *paths: str) -> tuple[int, list[dict]]:
    status = main(["validate", *paths, "--format", "json"])
    return status, json.loads(capsys.readouterr().out)


def test_every_yaml_file_in_graphs_validates_clean(capsys):
    files = sorted(str(p) for p in (REPO / "graphs").rglob("*.yaml"))
    assert len(files) >= 12
    status, diags = _validate_json(capsys, *files)
    if not _mocap_present():
        # manifests' clip files and the montage clips live in ../shared: without it only those are missing
        assert all(d["code"] in ("D201", "M001") and "shared" in d["message"] for d in diags), diags
        return
    assert diags == [] and status == 0


def _mocap_present() -> bool:
    import os

    return Path(os.environ.get("STATEMATCH_MOCAP_DIR", REPO.parent / "shared" / "data" / "mocap")).is_dir()


def test_every_scenario_declares_the_scenario_schema():
    for path in (REPO / "graphs" / "scenarios").glob("*.yaml"):
        first = path.read_text(encoding="utf-8").splitlines()[0]
        assert first == "# yaml-language-server: $schema=../../schemas/scenario.schema.json", path


def test_a_broken_scenario_gets_located_scenario_diagnostics(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "# yaml-language-server: $schema=../../schemas/scenario.schema.json\n"
        "duration: -1\n"
        "keys:\n"
        "  - {t: 0, stik: [0, 1]}\n",
        encoding="utf-8",
    )
    status, diags = _validate_json(capsys, str(bad))
    assert status == 1
    where = {(d["line"], d["col"], d["code"]) for d in diags}
    assert (2, 11, "S005") in where  # duration must be > 0
    unknown = next(d for d in diags if d["code"] == "S001")
    assert (unknown["line"], unknown["col"]) == (4, 12) and "stick" in unknown["hint"]
