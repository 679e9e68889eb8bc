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
    lines = stream.getvalue().split("\r")[1:]
    assert lines[0].startswith("[----] 0/2") and "walk" in lines[0]
    assert lines[1].startswith("[##--] 1/2") and "run" in lines[1]
    assert lines[2].startswith("[####] 2/2") and stream.getvalue().endswith("\n")
