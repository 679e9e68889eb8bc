"""The shared CLI progress bar: in place on a terminal (or forced), silent otherwise and with --quiet."""

from __future__ import annotations

import argparse
import io

import pytest

from engine.cli.progress import ProgressBar, add_progress_flags, counting, progress_bar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_progress_flags(parser)
    return parser.parse_args(list(argv))


def test_silent_off_terminal_and_with_quiet_forced_with_progress():
    for stream, argv, shown in ((io.StringIO(), (), False), (_Tty(), (), True), (_Tty(), ("--quiet",), False),
                                (io.StringIO(), ("--progress",), True)):
        with progress_bar(_args(*argv), stream) as bar:
            bar(1, 2, "a.bvh")
        assert (stream.getvalue() != "") == shown, argv


def test_counting_shows_items_done_as_each_starts():
    stream = io.StringIO()
    bar = ProgressBar(stream, width=4, enabled=True)
    step = counting(bar, 2)
    step("walk")
    step("run")
    bar(2, 2, "done")
    bar.close()
    lines = [line for line in stream.getvalue().split("\r") if line.strip()]
    assert any(line.startswith("  0%|    | 0/2") and line.rstrip().endswith("walk") for line in lines)
    assert any(line.startswith(" 50%|##  | 1/2") and line.rstrip().endswith("run") for line in lines)
    assert lines[-1].startswith("100%|####| 2/2") and stream.getvalue().endswith("\n")


def test_long_labels_keep_their_end_and_lines_print_above_the_bar():
    stream, out = _Tty(), io.StringIO()
    with progress_bar(_args(), stream) as bar:
        bar(1, 3, "x" * 60 + "walk_01.bvh")
        bar.write("a line", file=out)
    assert "...xxx" in stream.getvalue() and stream.getvalue().count("walk_01.bvh") >= 1
    assert out.getvalue() == "a line\n"
    quiet = progress_bar(_args("--quiet"), _Tty())
    quiet.write("plain", file=out)
    assert out.getvalue().endswith("plain\n")


def test_commands_with_progress_have_the_flags():
    from engine.cli.main import build_parser

    parser = build_parser()
    for command in ("build", "eval", "learn", "rollout", "tune"):
        sub = parser._subparsers._group_actions[0].choices[command]
        options = {o for a in sub._actions for o in a.option_strings}
        assert {"--quiet", "--progress"} <= options, command


def test_training_log_drives_the_bar_over_the_stage_budgets():
    from engine.cli.progress import training_log

    stream, out = _Tty(), io.StringIO()
    bar = ProgressBar(stream, width=10, enabled=True)
    log = training_log(bar, ["decompressor", "stepper"], 10.0)
    import sys

    real, sys.stdout = sys.stdout, out
    try:
        log("[decompressor] iteration 50  loss 0.12345  5.0 s")
        log("[decompressor] done: 99 iterations in 10.0 s, loss 0.1")
        log("[stepper] iteration 7  loss 0.5  4.0 s")
    finally:
        sys.stdout = real
        bar.close()
    drawn = stream.getvalue()
    assert "5/20" in drawn and "decompressor it 50 loss 0.12345" in drawn and "14/20" in drawn
    assert out.getvalue() == "[decompressor] done: 99 iterations in 10.0 s, loss 0.1\n"
    # No bar: every line prints as before; with --quiet only the stage summaries.
    for quiet, expected in ((False, 2), (True, 1)):
        lines = io.StringIO()
        real, sys.stdout = sys.stdout, lines
        try:
            plain = training_log(ProgressBar(io.StringIO()), ["decompressor"], 10.0, quiet=quiet)
            plain("[decompressor] iteration 50  loss 0.1  5.0 s")
            plain("[decompressor] done: 99 iterations in 10.0 s, loss 0.1")
        finally:
            sys.stdout = real
        assert len(lines.getvalue().splitlines()) == expected


def test_training_log_drives_the_bar_over_the_iteration_caps():
    from engine.cli.progress import training_log

    stream = _Tty()
    bar = ProgressBar(stream, width=10, enabled=True)
    log = training_log(bar, ["decompressor", "stepper"], 600.0, caps={"decompressor": 300, "stepper": 100,
                                                                      "projector": 5})
    import sys

    real, sys.stdout = sys.stdout, io.StringIO()
    try:
        log("[decompressor] iteration 150  loss 0.12345  5.0 s")
        log("[decompressor] done: 300 iterations in 10.0 s, loss 0.1")
        log("[stepper] iteration 40  loss 0.5  4.0 s")
    finally:
        sys.stdout = real
        bar.close()
    drawn = stream.getvalue()  # out of 400 iterations (the trained stages' caps), not 2 x 600 s
    assert "150/400" in drawn and "300/400" in drawn and "340/400" in drawn and "/1200" not in drawn


def _on_a_pty(argv: list[str], cwd) -> str:
    """Standard error of `python -m engine ARGV` when it is a real terminal (a fresh pty: 0 x 0 in size)."""
    import os
    import select
    import subprocess
    import sys

    pty = pytest.importorskip("pty", reason="needs a POSIX pseudo-terminal")
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "engine", *argv], stdout=subprocess.DEVNULL, stderr=slave,
                            stdin=subprocess.DEVNULL, cwd=cwd)
    os.close(slave)
    out = b""
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 60)
            if not ready:
                break
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed its side
                break
            if not chunk:
                break
            out += chunk
    finally:
        os.close(master)
        proc.wait(timeout=60)
    return out.decode("utf-8", "replace")


MANIFEST = "name: tiny\nclips:\n  - {generated: idle, tags: {stand: all}}\n  - {generated: walk_forward, tags: {walk: all}}\n"


def test_build_draws_a_bar_on_a_real_terminal_and_none_with_quiet(tmp_path):
    (tmp_path / "m.yaml").write_text(MANIFEST, encoding="utf-8")
    drawn = _on_a_pty(["build", "m.yaml", "-o", "a.npz"], tmp_path)
    assert "100%|" in drawn and "2/2" in drawn and "generated:walk_forward" in drawn, drawn
    quiet = _on_a_pty(["build", "m.yaml", "-o", "b.npz", "--quiet"], tmp_path)
    assert "%|" not in quiet and (tmp_path / "b.npz").is_file()
