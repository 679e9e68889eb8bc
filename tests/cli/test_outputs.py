"""Writing commands never destroy a file: atomic writes, no output onto an input, no overwrite of a file
of another kind without --force, one-line errors (exit 2) for folders where files go and vice versa."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from engine.cli.main import main
from engine.core.atomic import TEMP_PREFIX
from engine.viz.demo import DEMO_GRAPH, DEMO_SCENARIO

MANIFEST = """\
# yaml-language-server: $schema=../schemas/database.schema.json
name: tiny
clips:
  - generated: walk_forward
    tags: {walk: all}
  - generated: idle
    tags: {idle: all}
"""

GRAPH = """\
name: tiny
variables:
  go: {type: bool}
states:
  idle: {match: idle}
  walk: {match: walk}
transitions:
  - {from: idle, to: walk, when: go}
  - {from: walk, to: idle, when: not go}
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A tiny manifest and a good store built from it."""
    work = tmp_path_factory.mktemp("outputs")
    manifest = work / "tiny.yaml"
    manifest.write_text(MANIFEST, encoding="utf-8")
    store = work / "tiny.npz"
    assert main(["build", str(manifest), "-o", str(store), "--quiet"]) == 0
    return manifest, store


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_failed_build_keeps_the_old_store_byte_identical(built, tmp_path, monkeypatch, capsys):
    manifest, store = built
    target = tmp_path / "good.npz"
    target.write_bytes(store.read_bytes())
    before = target.read_bytes()
    real_savez = np.savez

    def savez_then_fail(handle, **arrays):
        real_savez(handle, **arrays)  # the whole new store is written to the temporary file...
        raise OSError(28, "No space left on device")  # ...and then the disk fills up

    monkeypatch.setattr(np, "savez", savez_then_fail)
    assert main(["build", str(manifest), "-o", str(target), "--quiet"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "No space left on device" in line and str(target) in line
    assert target.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_build_over_a_store_under_a_file_size_limit_keeps_the_old_store(built, tmp_path):
    """A real short write: the build runs in a subprocess whose RLIMIT_FSIZE is below the store's size."""
    pytest.importorskip("resource")
    manifest, store = built
    target = tmp_path / "good.npz"
    target.write_bytes(store.read_bytes())
    before = target.read_bytes()
    script = textwrap.dedent(f"""
        import resource, sys
        from engine.cli.main import main
        resource.setrlimit(resource.RLIMIT_FSIZE, ({len(before) // 2}, {len(before) // 2}))
        sys.exit(main(["build", {str(manifest)!r}, "-o", {str(target)!r}, "--quiet"]))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    _one_error_line(done.stderr)
    assert target.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TEMP_PREFIX)]


@pytest.mark.parametrize("argv", [
    ["build", "{manifest}", "-o", "{manifest}"],
    ["graph", "{graph}", "-o", "{graph}"],
    ["eval", "--database", "{store}", "--scenarios", "{scenario}", "--json", "{scenario}"],
    ["eval", "--database", "{store}", "--scenarios", "{scenario}", "--json", "{store}", "--force"],
    ["run", "--database", "{store}", "--scenario", "{scenario}", "--out", "{work}", "--force"],
])
def test_an_output_onto_an_input_is_refused_even_with_force(built, tmp_path, capsys, argv):
    manifest, store = built
    graph = tmp_path / "g.yaml"
    graph.write_text(GRAPH, encoding="utf-8")
    scenario = tmp_path / "frames.npz"  # a scenario named like a run output, so `run --out` would hit it
    scenario.write_text(DEMO_SCENARIO.read_text(encoding="utf-8"), encoding="utf-8")
    names = {"manifest": manifest, "graph": graph, "store": store, "scenario": scenario, "work": tmp_path}
    files = [manifest, graph, store, scenario]
    before = [f.read_bytes() for f in files]
    assert main([a.format(**names) for a in argv]) == 2
    assert "one of this command's inputs" in _one_error_line(capsys.readouterr().err)
    assert [f.read_bytes() for f in files] == before


def test_view_refuses_to_write_its_page_over_the_run(built, tmp_path, capsys):
    manifest, store = built
    run_dir = tmp_path / "run"
    assert main(["run", "--database", str(store), "--scenario", str(DEMO_SCENARIO), "--out", str(run_dir),
                 "--fps", "15"]) == 0
    capsys.readouterr()
    frames = (run_dir / "frames.npz").read_bytes()
    for name in ("frames.npz", "metrics.json", "events.jsonl"):
        assert main(["view", str(run_dir), "--out", str(run_dir / name), "--force"]) == 2
        assert "inputs" in _one_error_line(capsys.readouterr().err)
    assert (run_dir / "frames.npz").read_bytes() == frames
    assert main(["view", str(run_dir)]) == 0
    assert main(["view", str(run_dir)]) == 0  # its own page again: same kind, replaced


def test_a_file_of_another_kind_needs_force(built, tmp_path, capsys):
    manifest, store = built
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n", encoding="utf-8")
    assert main(["build", str(manifest), "-o", str(notes), "--quiet"]) == 2
    assert "--force" in _one_error_line(capsys.readouterr().err)
    assert notes.read_text(encoding="utf-8") == "my notes\n"
    assert main(["build", str(manifest), "-o", str(notes), "--quiet", "--force"]) == 0
    assert notes.read_bytes()[:2] == b"PK"
    # a store over a store is what build writes: no --force needed
    assert main(["build", str(manifest), "-o", str(notes), "--quiet"]) == 0


@pytest.mark.parametrize("argv, words", [
    (["run", "--database", "{store}", "--scenario", "{scenario}", "--out", "{file}"], "is a file, not a folder"),
    (["graph", "{graph}", "-o", "{dir}"], "is a folder"),
    (["eval", "--database", "{store}", "--scenarios", "{scenario}", "--json", "{dir}"], "is a folder"),
    (["build", "{manifest}", "-o", "{dir}"], "is a folder"),
    (["graph", "{graph}", "-o", "/dev/null"], "not a regular file"),
    (["view", "{file}"], "not a folder"),
    (["schema", "--out", "{file}"], "is a file, not a folder"),
    (["demo", "--out", "{file}"], "is a file, not a folder"),
])
def test_folder_and_file_mixups_are_one_line_errors(built, tmp_path, capsys, argv, words):
    manifest, store = built
    graph = tmp_path / "g.yaml"
    graph.write_text(GRAPH, encoding="utf-8")
    some_file = tmp_path / "plain.txt"
    some_file.write_text("x", encoding="utf-8")
    names = {"manifest": manifest, "graph": graph, "store": store, "scenario": DEMO_SCENARIO,
             "file": some_file, "dir": tmp_path}
    assert main([a.format(**names) for a in argv]) == 2
    assert words in _one_error_line(capsys.readouterr().err)
    assert some_file.read_text(encoding="utf-8") == "x"


def test_graph_diagram_written_atomically_and_rewritten(tmp_path, capsys):
    out = tmp_path / "g.mmd"
    assert main(["graph", str(DEMO_GRAPH), "-o", str(out)]) == 0
    first = out.read_text(encoding="utf-8")
    assert first.startswith("stateDiagram")
    assert main(["graph", str(DEMO_GRAPH), "-o", str(out), "--format", "dot"]) == 0
    assert out.read_text(encoding="utf-8").startswith("digraph")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_build_never_writes_over_a_source_file(tmp_path, capsys):
    from engine.motion.bvh import save_bvh
    from engine.motion.synth import generate_clip

    bvh = tmp_path / "walk.bvh"
    save_bvh(generate_clip("walk_forward", fps=30), bvh)
    manifest = tmp_path / "m.yaml"
    manifest.write_text("name: m\nclips:\n  - {file: walk.bvh, tags: {walk: all}}\n", encoding="utf-8")
    before = bvh.read_bytes()
    assert main(["build", str(manifest), "-o", str(bvh), "--quiet", "--force"]) == 2
    assert "one of this command's inputs" in _one_error_line(capsys.readouterr().err)
    assert bvh.read_bytes() == before
