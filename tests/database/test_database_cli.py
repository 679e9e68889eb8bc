"""`statematch build` and `statematch inspect`: summaries, exit codes and located diagnostics."""

from __future__ import annotations

import io
import re
import json

import pytest

from engine.cli.cmd_build import ProgressBar
from engine.cli.main import main
from engine.database.model import MotionDatabase

MANIFEST = """\
# yaml-language-server: $schema=../schemas/database.schema.json
name: tiny
clips:
  - generated: walk_forward
    tags: {walk: all}
  - generated: idle
    tags: {stand: [0, 30]}
"""


@pytest.fixture()
def manifest(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(MANIFEST)
    return path


def test_build_then_inspect(manifest, tmp_path, capsys):
    out = tmp_path / "tiny.npz"
    assert main(["build", str(manifest), "-o", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    db = MotionDatabase.load(out)
    assert f"2 clips in 2 ranges, {db.num_frames} frames at 30 fps" in text
    assert f"({db.num_frames / 30 / 60:.2f} min)" in text
    walk = int(db.frame_mask("walk").sum())
    assert "walk" in text and f"{walk} frames" in text
    assert f"{100 * walk / db.num_frames:6.1f} %" in text
    assert "stand" in text and "30 frames" in text
    assert f"bytes: {out.stat().st_size}" in text
    assert "clusters:" in text
    assert main(["inspect", str(out)]) == 0
    again = capsys.readouterr().out
    # inspect prints the same summary (the build adds only the "wrote" line, inspect the "built from" line)
    assert again.splitlines()[:-1] == text.splitlines()[:-1]
    assert main(["inspect", str(out), "--manifest", str(manifest)]) == 0


def test_json_summary(manifest, tmp_path, capsys):
    out = tmp_path / "tiny.npz"
    assert main(["build", str(manifest), "-o", str(out), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    db = MotionDatabase.load(out)
    assert summary["frames"] == db.num_frames
    assert summary["clips"] == 2
    tags = {t["name"]: t for t in summary["tags"]}
    assert tags["stand"]["frames"] == 30
    assert tags["walk"]["coverage"] == pytest.approx(db.frame_mask("walk").mean())
    assert summary["clusters"] == db.clusters(None).num_clusters


def test_bad_manifest_reports_file_line_col(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("clips:\n  - generated: walk_forward\n    mirorr: both\n")
    assert main(["build", str(path), "-o", str(tmp_path / "x.npz"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:3:5: error[S001] unknown field 'mirorr'" in err
    assert "    mirorr: both" in err and "^" in err
    assert "hint: did you mean 'mirror'?" in err
    assert "Traceback" not in err
    assert not (tmp_path / "x.npz").exists()


def test_bad_manifest_json_diagnostics(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("fps: 0\nclips:\n  - generated: wlak_forward\n")
    assert main(["build", str(path), "-o", str(tmp_path / "x.npz"), "--quiet", "--format", "json"]) == 1
    diags = json.loads(capsys.readouterr().err)
    assert [(d["line"], d["col"]) for d in diags] == [(1, 6)]
    path.write_text("clips:\n  - generated: wlak_forward\n")
    assert main(["build", str(path), "-o", str(tmp_path / "x.npz"), "--quiet", "--format", "json"]) == 1
    diags = json.loads(capsys.readouterr().err)
    assert [(d["line"], d["col"], d["hint"]) for d in diags] == [(2, 16, "did you mean 'walk_forward'?")]


def test_yaml_syntax_error(tmp_path, capsys):
    path = tmp_path / "broken.yaml"
    path.write_text("clips:\n  - generated: idle\n   bad: [\n")
    assert main(["build", str(path), "-o", str(tmp_path / "x.npz"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:" in err and "error[Y001]" in err


def test_inspect_bad_store(tmp_path, capsys):
    path = tmp_path / "broken.npz"
    path.write_bytes(b"PK\x03\x04 nope")
    assert main(["inspect", str(path)]) == 1
    err = capsys.readouterr().err
    assert "truncated or corrupt" in err and "statematch build MANIFEST -o" in err
    assert main(["inspect", str(tmp_path / "missing.npz")]) == 1
    assert "no database store" in capsys.readouterr().err


def test_inspect_with_a_changed_manifest(manifest, tmp_path, capsys):
    out = tmp_path / "tiny.npz"
    assert main(["build", str(manifest), "-o", str(out), "--quiet"]) == 0
    manifest.write_text(MANIFEST.replace("[0, 30]", "[0, 40]"))
    capsys.readouterr()
    assert main(["inspect", str(out), "--manifest", str(manifest)]) == 1
    err = capsys.readouterr().err
    assert "was not built from manifest" in err and f"statematch build {manifest} -o {out}" in err


def test_progress_bar_draws_in_place():
    stream = io.StringIO()
    bar = ProgressBar(stream, width=10, enabled=True)
    bar(1, 4, "a.bvh")
    bar(4, 4, "b.bvh")
    bar.close()
    text = stream.getvalue()
    assert re.search(r"\r 25%\|##\S? +\| 1/4 .*a\.bvh", text), text
    assert re.search(r"\r100%\|#{10}\| 4/4 .*b\.bvh", text) and text.endswith("\n")
    quiet = io.StringIO()
    off = ProgressBar(quiet, enabled=False)
    off(1, 1, "x")
    off.close()
    assert quiet.getvalue() == ""


def test_build_rejects_an_unwritable_output(manifest, tmp_path, capsys):
    target = tmp_path / "dir"
    target.mkdir()
    # refused before building (exit 2: an I/O refusal), one line naming the folder
    assert main(["build", str(manifest), "-o", str(target), "--quiet"]) == 2
    assert f"-o {target} is a folder" in capsys.readouterr().err
