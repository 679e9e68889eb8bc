"""The shared CLI progress bar: in place on a terminal (or forced), silent otherwise and with --quiet."""

from __future__ import annotations

import argparse
import io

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
